"""``thermal-attitude``: the command-line front end.

Each subcommand lives in its own module, which provides ``register(sub)``
(adds its parser, sets ``func``).  Errors a user can fix (bad config, bad
file) are printed as one line and exit with status 2.

Owns: the ``thermal-attitude`` subcommands, the table writer and ``make run`` (:mod:`.demo`).
May import: every other package; nothing here imports it.
"""

from __future__ import annotations

import argparse
import importlib
import sys

SUBCOMMANDS = {
    "simulate": "thermal_attitude.cli.simulate",
    "paper": "thermal_attitude.cli.paper",
    "info": "thermal_attitude.io.info",
    "view": "thermal_attitude.viz.view",
    "sweep": "thermal_attitude.cli.sweep",
    "linearize": "thermal_attitude.cli.linearize",
    "bode": "thermal_attitude.cli.bode",
    "modes": "thermal_attitude.cli.modes",
    "stability": "thermal_attitude.cli.stability",
}


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The top-level parser with every available subcommand, or with subcommand ``only`` alone.

    Each subcommand's module is imported to register it, and some import
    SciPy, Rerun or Dask: a command line that names its subcommand imports that
    module alone, so that ``thermal-attitude info FILE`` starts in a fraction
    of the time.
    """
    parser = argparse.ArgumentParser(prog="thermal-attitude", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    for name, module in SUBCOMMANDS.items():
        if only is not None and name != only:
            continue
        try:
            importlib.import_module(module).register(sub)
        except ModuleNotFoundError as exc:
            if exc.name != module:
                raise
    return parser


def _subcommand(argv: list[str]) -> str | None:
    """The subcommand that ``argv`` names first, if it names one before any option (else None: --help, errors)."""
    return argv[0] if argv and argv[0] in SUBCOMMANDS else None


def main(argv=None) -> int:
    """Entry point; returns the exit status."""
    argv = sys.argv[1:] if argv is None else list(argv)
    args = build_parser(_subcommand(argv)).parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (ValueError, OSError) as exc:
        print(f"thermal-attitude {args.command}: error: {exc}", file=sys.stderr)
        return 2
