"""``thermal-attitude stability``: thermal-flutter eigenvalues of a 3-axis config, and a map over sun angles."""

from __future__ import annotations

import json
from pathlib import Path

from ..model import loader
from ..studies import stability as S


def register(sub) -> None:
    """Add the ``stability`` subcommand."""
    ap = sub.add_parser("stability", help="thermal flutter: eigenvalues in full sun with slope feedback, per-mode "
                        "verdict and critical damping ratio, and a sun-angle map (docs/flutter.md)")
    ap.add_argument("config", help="3-axis parameter YAML (an appendage list)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a parameter")
    ap.add_argument("--json", metavar="OUT", help="write the results as JSON")
    ap.add_argument("--sun-angle", metavar="A:B:N", help="map: N sun angles from A to B degrees, measured from "
                    "the appendage's root->tip axis towards its first bending direction (< 90: tip towards the sun)")
    ap.add_argument("--appendage", metavar="NAME", help="the appendage of the map (default: the first heated one)")
    ap.add_argument("--plot", metavar="OUT.png", help="plot the map (needs --sun-angle)")
    ap.set_defaults(func=run)


def _out_path(flag: str, out: str | None, suffix: str) -> Path | None:
    if out is None:
        return None
    path = Path(out)
    if path.suffix != suffix:
        raise ValueError(f"{flag} must end in {suffix}, got {out!r}")
    if not path.parent.is_dir():
        raise ValueError(f"{flag}: directory {str(path.parent)!r} does not exist")
    return path


def _fmt(v, spec: str) -> str:
    return "-" if v is None else format(v, spec)


def _print_modes(res: dict) -> None:
    print(f"sun in B: [{', '.join(f'{c:.4g}' for c in res['sun_B'])}]; growth_rate_max = "
          f"{res['growth_rate_max']:.4g} 1/s; flutter: {res['flutter']}; divergence: {res['divergence']}")
    print(f"{'mode':>4} {'appendage':>12} {'dir':>3} {'f_Hz':>10} {'zeta':>11} {'growth_1/s':>11} "
          f"{'zeta_modal':>11} {'zeta_cr':>11}  verdict")
    for k, m in enumerate(res["modes"], 1):
        print(f"{k:>4} {m['appendage']:>12} {m['direction']:>3} {m['f_hz']:>10.5g} {_fmt(m['zeta'], '>11.4g')} "
              f"{m['growth_rate']:>11.4g} {_fmt(m['zeta_modal'], '>11.4g')} {_fmt(m['zeta_cr'], '>11.4g')}  "
              f"{m['verdict']}")


def _print_map(res: dict) -> None:
    print(f"sun-angle map of {res['appendage']} (theta from its root->tip axis towards b_1; < 90: tip towards "
          "the sun)")
    print(f"{'theta_deg':>9} {'growth_1/s':>11} {'zeta_cr_1':>11} {'zeta_cr_max':>11}  verdict")
    for r in res["rows"]:
        zc = [z for z in r["zeta_cr"] if z is not None]
        first = r["zeta_cr"][0] if r["zeta_cr"] else None
        print(f"{r['theta_deg']:>9.4g} {r['growth_rate_max']:>11.4g} {_fmt(first, '>11.4g')} "
              f"{_fmt(max(zc) if zc else None, '>11.4g')}  {r['verdict']}")


def run(args) -> int:
    """Analyse, print the tables, write the JSON and the plot."""
    from ..model import spacecraft

    json_path = _out_path("--json", args.json, ".json")
    plot_path = _out_path("--plot", args.plot, ".png")
    angles = None if args.sun_angle is None else S.parse_angles(args.sun_angle)
    if plot_path is not None and angles is None:
        raise ValueError("--plot draws the sun-angle map: give --sun-angle A:B:N too")
    p = loader.load_config(args.config, args.set)
    if not spacecraft.is_spacecraft(p):
        raise ValueError(f"{args.config}: stability needs a 3-axis config (an appendage list)")
    if args.appendage is not None and args.appendage not in p["appendages.names"]:
        raise ValueError(f"--appendage: no appendage named {args.appendage!r}; have {list(p['appendages.names'])}")
    res = S.analyse(p)
    _print_modes(res)
    if angles is not None:
        res["map"] = S.sun_angle_map(p, angles, args.appendage)
        _print_map(res["map"])
        if plot_path is not None:
            S.plot_map(res["map"], str(plot_path), f"{Path(args.config).name}: thermal flutter against sun angle")
            print(f"wrote {plot_path}")
    if json_path is not None:
        json_path.write_text(json.dumps(res, indent=1))
        print(f"wrote {json_path}")
    return 0
