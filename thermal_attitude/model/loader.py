"""The one config loader, above both parameter schemas, and the files generated from them.

:func:`load_config` reads a parameter file, picks the schema of the engine it selects (the planar
:mod:`~thermal_attitude.model.params`, or the 3-axis :mod:`~thermal_attitude.model.spacecraft.config` built on
it) and applies ``--set`` overrides.  ``python -m thermal_attitude.model.loader config | docs`` writes
``config/boom.yaml`` and ``config/solar_panel.yaml`` (the paper's presets,
:mod:`~thermal_attitude.model.planar.presets`) and ``docs/parameters.md``.
Both schemas stand below this module; neither imports it.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

from . import params as P
from .planar.presets import PRESETS
from .spacecraft import config as spacecraft


def load_config(path: str | Path, overrides: Iterable[str] = ()) -> dict:
    """The parameter set of a ``node_name: ros__parameters:`` file with ``key=value`` overrides applied.

    A file with an appendage list is a 3-axis spacecraft, checked against the 3-axis schema
    (:mod:`thermal_attitude.model.spacecraft.config`, which imports no numba); any other file against
    :data:`~thermal_attitude.model.params.SCHEMA`.

    Parameters
    ----------
    path : str or Path
        The parameter file (:func:`~thermal_attitude.model.params.load_yaml`, or the 3-axis ``load_yaml``).
    overrides : iterable of str
        ``key=value`` texts (:func:`~thermal_attitude.model.params.parse_override`), applied in order on top of
        the file.

    Returns
    -------
    dict
        The complete, validated parameter set of the engine the file selects.  Every failure is a
        ValueError with one clear line.
    """
    three_axis = spacecraft.is_spacecraft(P.read_yaml(path)[1])
    load, check = (spacecraft.load_yaml, spacecraft.validate) if three_axis else (P.load_yaml, P.validate)
    _, values = load(path)
    return check(dict(P.parse_override(o) for o in overrides), base=values)


def config_text(preset: str) -> str:
    """The text of ``config/<preset>.yaml``: the preset completed with the schema defaults.

    Parameters
    ----------
    preset : str
        A name of :data:`~thermal_attitude.model.planar.presets.PRESETS`.

    Returns
    -------
    str
        The file's text.
    """
    header = (f"{preset} preset of Johnston & Thornton (Table 1); every name is documented in docs/parameters.md.\n"
              "Regenerate with: python -m thermal_attitude.model.loader config")
    return P.dump_yaml(P.validate(PRESETS[preset]), header=header)


def main(argv=None) -> int:
    """``python -m thermal_attitude.model.loader config [DIR] | docs [PATH]``: write the generated files.

    ``config`` writes DIR/boom.yaml and DIR/solar_panel.yaml (default DIR: config); ``docs`` writes the
    parameter reference (default PATH: docs/parameters.md).
    """
    import argparse

    ap = argparse.ArgumentParser(prog="python -m thermal_attitude.model.loader", description=main.__doc__)
    sub = ap.add_subparsers(dest="what", required=True)
    sub.add_parser("config", help="write the preset parameter files").add_argument(
        "directory", type=Path, nargs="?", default=Path("config"))
    sub.add_parser("docs", help="write the parameter reference").add_argument(
        "path", type=Path, nargs="?", default=Path("docs/parameters.md"))
    args = ap.parse_args(argv)
    if args.what == "config":
        for preset in PRESETS:
            (args.directory / f"{preset}.yaml").write_text(config_text(preset))
    else:
        args.path.write_text(P.parameters_markdown())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
