"""``thermal-attitude modes``: the fixed-base and coupled modes of a configuration, as a table and as JSON."""

from __future__ import annotations

import json
from pathlib import Path

from ..model import loader, modes


def register(sub) -> None:
    """Add the ``modes`` subcommand."""
    ap = sub.add_parser("modes", help="fixed-base modes per appendage and direction (f, zeta, tip mass share, "
                        "Boley B) and the coupled modes of the free spacecraft (f, zeta, appendage)")
    ap.add_argument("config", help="parameter YAML (node_name: ros__parameters: layout); an appendage list "
                    "selects the 3-axis engine")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a parameter")
    ap.add_argument("--json", metavar="OUT", help="also write the report as JSON (fixed_base, coupled)")
    ap.set_defaults(func=run)


def run(args) -> int:
    """Print the tables; write the JSON when asked."""
    out = Path(args.json) if args.json else None
    if out is not None and not out.parent.is_dir():
        raise ValueError(f"--json: directory {str(out.parent)!r} does not exist")
    report = modes.modes_report(loader.load_config(args.config, args.set))
    print(modes.format_report(report))
    if out is not None:
        out.write_text(json.dumps(report, indent=2) + "\n")
        print(f"wrote {out}")
    return 0
