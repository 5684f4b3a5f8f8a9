"""``thermal-attitude sweep``: a grid sweep or Monte Carlo study (:mod:`thermal_attitude.studies.sweep`) to a table."""

from __future__ import annotations

import sys

from ..model.loader import load_config
from ..studies import sweep as S
from .tables import table_path, write_table


def register(sub) -> None:
    """Add the ``sweep`` subcommand."""
    ap = sub.add_parser("sweep", help="parameter grid sweep or Monte Carlo study to CSV or Parquet",
                        description="Grid sweep (--vary) or Monte Carlo study (--sample) of the dynamic response.")
    ap.add_argument("config", help="parameter YAML (node_name: ros__parameters: layout)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a base parameter")
    ap.add_argument("--vary", action="append", default=[], metavar="KEY=START:STOP:COUNT[:log]",
                    help="grid axis (repeat for a cartesian grid); or KEY=V1,V2,...")
    ap.add_argument("--sample", action="append", default=[], metavar="KEY=DIST:A:B",
                    help="Monte Carlo: normal:MEAN:SD, uniform:LOW:HIGH, lognormal:MEDIAN:SIGMA (repeatable)")
    ap.add_argument("--samples", type=int, default=1000, help="Monte Carlo sample count (default 1000)")
    ap.add_argument("--seed", type=int, default=0, help="Monte Carlo seed (default 0)")
    ap.add_argument("--duration", type=float, help="seconds of sim time per point (default: sim.duration)")
    ap.add_argument("--dt", type=float, help="largest output step, s (default: sim.dt)")
    ap.add_argument("--samples-per-period", type=int, default=S.SAMPLES_PER_PERIOD,
                    help=f"min samples per system period; sets dt per point (default {S.SAMPLES_PER_PERIOD})")
    ap.add_argument("--workers", type=int, help="local worker processes (default: all cores; 0: this process)")
    ap.add_argument("--scheduler", metavar="ADDRESS", help="run on an existing Dask cluster, e.g. tcp://host:8786")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar (it is off when stderr is not a TTY)")
    ap.add_argument("--out", required=True, help="output .csv or .parquet")
    ap.set_defaults(func=run)


def run(args) -> int:
    """Run the sweep or Monte Carlo study, write the table, print a summary."""
    table_path(args.out)
    if bool(args.vary) == bool(args.sample):
        raise ValueError("give either --vary (grid) or --sample (Monte Carlo), not both or neither")
    base = load_config(args.config, args.set)
    schema = S.parameter_space(base)[0]
    duration = base["sim.duration"] if args.duration is None else args.duration
    dt = base["sim.dt"] if args.dt is None else args.dt
    common = dict(scheduler=args.scheduler, workers=args.workers, samples_per_period=args.samples_per_period,
                  progress=sys.stderr.isatty() and not args.no_progress)
    if args.vary:
        vary = _unique(S.parse_vary(v, schema) for v in args.vary)
        rows = S.run_grid(base, vary, duration, dt, **common)
        write_table(rows, args.out)
        print(f"wrote {len(rows)} grid points x {len(rows[0])} columns to {args.out}")
        _print_table(rows, list(vary), S.MC_REPORT_3AXIS if "appendages.names" in base else SUMMARY)
    else:
        dists = _unique(S.parse_sample(s, schema) for s in args.sample)
        rows = S.run_samples(base, dists, args.samples, args.seed, duration, dt, **common)
        write_table(rows, args.out)
        print(f"wrote {len(rows)} samples x {len(rows[0])} columns to {args.out} (seed {args.seed})")
        _print_percentiles(S.percentiles(rows, S.MC_REPORT_3AXIS if "appendages.names" in base else S.MC_REPORT))
    return 0


def _unique(pairs) -> dict:
    out = {}
    for key, value in pairs:
        if key in out:
            raise ValueError(f"parameter {key!r} given twice")
        out[key] = value
    return out


SUMMARY = ("f_system_Hz", "B", "theta_ss_deg", "theta_peak_deg", "jitter_pp_deg", "theta_peak_over_qs")
"""Columns printed for a grid of at most 60 points."""

def _print_table(rows: list[dict], keys: list[str], summary) -> None:
    if len(rows) > 60:
        return
    cols = keys + list(summary)
    print("  ".join(f"{c:>14}" for c in cols))
    for r in rows:
        print("  ".join(f"{r[c]:>14.6g}" if isinstance(r[c], float) else f"{r[c]!s:>14}" for c in cols))


def _print_percentiles(table: dict) -> None:
    print(f"{'':>16}" + "".join(f"{'p' + format(q, 'g'):>12}" for q in S.PERCENTILES))
    for key, row in table.items():
        print(f"{key:>16}" + "".join(f"{row[q]:>12.6g}" for q in S.PERCENTILES))
