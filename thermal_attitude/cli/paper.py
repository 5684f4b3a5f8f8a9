"""``thermal-attitude paper``: the paper's numbers beside ours (:mod:`thermal_attitude.studies.paper`) and figures."""

from __future__ import annotations

import json
import math
from pathlib import Path

from ..studies import thermal_fd_study
from ..studies.paper import PAPER, application_run, format_table, paper_table, write_figures


def register(sub) -> None:
    """Add the ``paper`` subcommand."""
    ap = sub.add_parser("paper", help="reproduce the paper's numbers (table) and figures")
    ap.add_argument("--json", metavar="PATH", help="also write the table as JSON")
    ap.add_argument("--figures", metavar="DIR", default="docs/figures", help="figure directory (default: %(default)s)")
    ap.add_argument("--no-figures", action="store_true", help="skip the figures")
    ap.add_argument("--damping", choices=("modal", "distributed"),
                    help="damping reading of both presets (default: theirs, modal; distributed = Eq 7 and 19 as "
                    "printed)")
    ap.set_defaults(func=run)


def _json_safe(table: dict) -> dict:
    """NaN (e.g. an unmeasurable frequency) → null, so the file is strict JSON."""
    def clean(v):
        return None if isinstance(v, float) and not math.isfinite(v) else v

    return {app: {k: {f: clean(v) for f, v in row.items()} for k, row in rows.items()} for app, rows in table.items()}


def run(args) -> int:
    """Compute the table, print it, write the JSON and the figures."""
    if args.json:
        json_path = Path(args.json)
        if not json_path.parent.is_dir():
            raise ValueError(f"--json: directory {str(json_path.parent)!r} does not exist")
    runs = {name: application_run(name, damping=args.damping) for name in PAPER}
    table = paper_table(runs=runs)
    print(format_table(table))
    print(f"Damping reading: {runs['boom'].params['appendage.damping']} (appendage.damping).")
    if args.json:
        fd_table = thermal_fd_study.add_paper_rows(table)  # + tau63_fd_s, dT_ss_fd_K, dT_fd_at_K (docs/thermal.md)
        json_path.write_text(json.dumps(_json_safe(fd_table), indent=2, allow_nan=False) + "\n")
        print(f"wrote {json_path}")
    if not args.no_figures:
        for path in write_figures(args.figures, runs, damping=args.damping):
            print(f"wrote {path}")
    return 0
