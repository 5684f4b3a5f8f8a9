"""``thermal-attitude simulate``: headless batch run from a parameter YAML."""

from __future__ import annotations

from ..model.loader import load_config
from ..model.planar.presets import flux_history
from ..model.planar.simulate import simulate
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
    p, out = _simulate(args)
    if args.out:
        write_table(out, args.out)
        print(f"wrote {len(out['t'])} rows x {len(out)} columns to {args.out}")
    if args.mcap:
        from ..io.telemetry import flux_since

        n_pub = _publish_every(p, args)
        if "S" not in out:  # 3-axis columns: the flux in use, nu(t) S0, as the batch run held it
            out["S"] = p["sun.S0"] * flux_history({**p, "thermal.S0": 1.0})(out["t"])
        out["t_S"] = flux_since(out["t"], out["S"])  # at every step, as the node tracks it
        samples = {k: v[::n_pub] for k, v in out.items()}  # the node publishes every n_pub-th step
        rec = _log(samples, args.mcap, p, topics=args.topics, compression=p["log.compression"])
        print(f"wrote {rec['messages']} messages ({rec['bytes']} bytes) to {args.mcap}")
    return 0


def _simulate(args) -> tuple[dict, dict]:
    """(parameters, columns) from the engine the config selects: an appendage list picks the 3-axis one."""
    from ..model import spacecraft

    p = load_config(args.config, args.set)
    three_axis = spacecraft.is_spacecraft(p)  # the config module only: no numba import for a planar run
    if three_axis and args.method != "exact":
        raise ValueError("a 3-axis config runs with --method exact")
    if args.mcap:
        _publish_every(p, args)  # a rate that does not divide the step fails before the run, not after it
    if three_axis:
        return p, spacecraft.simulate(p, duration=args.duration, dt=args.dt)
    return p, simulate(p, duration=args.duration, dt=args.dt, method=args.method)


def _log(samples: dict, path: str, p: dict, **kwargs) -> dict:
    """Record the samples with the writer of their engine (an appendage list: the 3-axis topics)."""
    if "appendages.names" in p:
        from ..io.spacecraft_log import log_spacecraft_simulation

        return log_spacecraft_simulation(samples, path, p, **kwargs)
    from ..io.mcap_writer import log_simulation

    return log_simulation(samples, path, p, **kwargs)


def _publish_every(p: dict, args) -> int:
    """Physics steps per recorded sample: the node's telemetry rate at the run's step."""
    from ..runtime.planar import publish_every

    return publish_every(p | {"sim.dt": p["sim.dt"] if args.dt is None else args.dt})
