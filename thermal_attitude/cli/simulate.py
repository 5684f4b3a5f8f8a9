"""``thermal-attitude simulate``: headless batch run from a parameter YAML."""

from __future__ import annotations

from ..model.params import load_config
from ..model.simulate import simulate
from .tables import table_path, write_table


def register(sub) -> None:
    """Add the ``simulate`` subcommand."""
    ap = sub.add_parser("simulate", help="batch simulation to CSV or Parquet")
    ap.add_argument("config", help="parameter YAML (node_name: ros__parameters: layout)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a parameter")
    ap.add_argument("--duration", type=float, help="seconds of sim time (default: sim.duration)")
    ap.add_argument("--dt", type=float, help="physics and output step, s (default: sim.dt)")
    ap.add_argument("--method", choices=("exact", "central_difference"), default="exact")
    ap.add_argument("--out", help="output .csv or .parquet")
    ap.add_argument("--mcap", metavar="PATH", help="also record the plant's telemetry topics to this .mcap file "
                    "(compression: log.compression)")
    ap.add_argument("--topics", nargs="+", metavar="TOPIC", help="with --mcap: record only these topics")
    ap.set_defaults(func=run)


def run(args) -> int:
    """Run the simulation and write the table and/or the MCAP recording."""
    if not args.out and not args.mcap:
        raise ValueError("give --out and/or --mcap")
    if args.topics and not args.mcap:
        raise ValueError("--topics needs --mcap")
    if args.out:
        table_path(args.out)
    p = load_config(args.config, args.set)
    out = simulate(p, duration=args.duration, dt=args.dt, method=args.method)
    if args.out:
        write_table(out, args.out)
        print(f"wrote {len(out['t'])} rows x {len(out)} columns to {args.out}")
    if args.mcap:
        from ..io.mcap_writer import log_simulation

        rec = log_simulation(out, args.mcap, p, topics=args.topics, compression=p["log.compression"])
        print(f"wrote {rec['messages']} messages ({rec['bytes']} bytes) to {args.mcap}")
    return 0
