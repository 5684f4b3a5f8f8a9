"""``thermal-attitude linearize``: export the plant as a linear state space (.npz, .mat or .json)."""

from __future__ import annotations

from ..model import linear, loader


def register(sub) -> None:
    """Add the ``linearize`` subcommand."""
    ap = sub.add_parser("linearize", help="export A, B, C, D (and the ZOH pair at sim.dt) to .npz, .mat or .json")
    ap.add_argument("config", help="parameter YAML (node_name: ros__parameters: layout); an appendage list "
                    "selects the 3-axis engine")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a parameter")
    ap.add_argument("--flux", type=float, metavar="S_OP",
                    help="operating sun flux, W/m^2 (default: thermal.S0, or sun.S0 for the 3-axis engine)")
    ap.add_argument("--out", required=True, help="output .npz (numpy.load), .mat (scipy.io.loadmat) or .json")
    ap.set_defaults(func=run)


def linearize_config(path: str, overrides: list[str], S_op: float | None) -> linear.LinearPlant:
    """The export of the engine a config selects: planar, or 3-axis about rest when it lists appendages."""
    from ..model import spacecraft

    p = loader.load_config(path, overrides)
    if spacecraft.is_spacecraft(p):
        return linear.linearize_spacecraft(p, S_op=S_op)
    return linear.linearize(p, S_op=S_op)


def run(args) -> int:
    """Linearise and write the file."""
    linear.check_format(args.out)
    lin = linearize_config(args.config, args.set, args.flux)
    linear.save(lin, args.out)
    print(f"wrote {len(lin.states)} states, inputs {', '.join(lin.inputs)}, {len(lin.outputs)} outputs "
          f"(S_OP = {lin.u_op[0]:g} W/m^2, dt = {lin.dt:g} s) to {args.out}")
    return 0
