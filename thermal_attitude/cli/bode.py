"""``thermal-attitude bode``: Bode plots of the linear plant and the disturbance-torque PSD over an orbit.

``--out bode.png`` writes the Bode figure (flux → θ, u → θ, flux → T_TID,
with the coupled and the fixed-base frequencies marked) and, next to it,
``bode_psd.png`` and ``bode_psd.csv``: the Welch PSD of the thermally induced
torque T_TID from a batch run over whole orbits with eclipses.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy import signal

from ..model import params as P
from ..model.flux import OrbitSun
from ..model.linear import LinearPlant, linearize
from ..model.loader import load_config
from ..model.planar.simulate import simulate

CHANNELS = (("S", "theta"), ("u", "theta"), ("S", "T_TID"))
"""(input, output) of the three Bode columns."""


def register(sub) -> None:
    """Add the ``bode`` subcommand."""
    ap = sub.add_parser("bode", help="Bode plots of the linear plant and the disturbance-torque PSD over an orbit")
    ap.add_argument("config", help="parameter YAML (node_name: ros__parameters: layout)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a parameter")
    ap.add_argument("--flux", type=float, metavar="S_OP", help="operating sun flux, W/m^2 (default: thermal.S0)")
    ap.add_argument("--orbits", type=int, default=1, help="orbits of the PSD run (sun.* orbit settings, sim.dt)")
    ap.add_argument("--out", required=True, help="output .png; the PSD goes to <stem>_psd.png and <stem>_psd.csv")
    ap.set_defaults(func=run)


def frequency_grid(lin: LinearPlant, zeta: float, n: int = 2000) -> np.ndarray:
    """Log-spaced frequencies (Hz) from well below the thermal corner to past the last mode, refined at every
    coupled and fixed-base frequency over ±5 half-power widths (never on the frequency itself)."""
    k = lin.states.index("dT")
    f_thermal = -lin.A[k, k] / (2 * np.pi)  # 1/(2πτ): τ dΔT/dt = ΔT_target − ΔT
    lo = min(f_thermal, lin.f_system[0]) / 100.0
    grid = [np.geomspace(lo, 2.0 * lin.f_system[-1], n)]
    width = max(zeta, 1e-4) * np.linspace(-5.0, 5.0, 40)
    grid += [f * (1.0 + width) for f in np.concatenate((lin.f_system, lin.f_fixed_base))]
    return np.unique(np.concatenate(grid))


def disturbance_psd(params: dict, orbits: int) -> tuple[np.ndarray, np.ndarray, float]:
    """Welch PSD of T_TID over ``orbits`` (≥ 1) orbits with eclipses: (f Hz, PSD (N m)²/Hz, orbit period s)."""
    orbit = OrbitSun(params["sun.altitude"], params["sun.beta_deg"], params["thermal.S0"],
                     params["sun.start_phase_deg"], params["sun.shadow"])
    p = P.validate({"sun.mode": "orbit"}, base=params)
    out = simulate(p, duration=orbits * orbit.period)
    fs = 1.0 / p["sim.dt"]
    nperseg = min(out["t"].size, int(2 ** np.ceil(np.log2(orbit.period * fs / 4))))
    f, Pxx = signal.welch(out["T_TID"], fs=fs, nperseg=nperseg)
    return f, Pxx, orbit.period


def _mark_modes(ax, lin: LinearPlant) -> None:
    for i, f in enumerate(lin.f_system):
        ax.axvline(f, color="C3", lw=0.8, alpha=0.7, label="coupled $f_n$" if i == 0 else None)
    for i, f in enumerate(lin.f_fixed_base):
        ax.axvline(f, color="C2", lw=0.8, ls="--", alpha=0.7, label="fixed-base $f_n$" if i == 0 else None)


def plot_bode(lin: LinearPlant, f: np.ndarray, path: Path, title: str) -> None:
    """The three channels of :data:`CHANNELS`: magnitude and phase against frequency."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    units = dict(zip(lin.outputs, lin.output_units, strict=True))
    in_units = dict(zip(lin.inputs, lin.input_units, strict=True))
    fig, axes = plt.subplots(2, len(CHANNELS), figsize=(15, 7), sharex=True, constrained_layout=True)
    for col, (inp, out) in enumerate(CHANNELS):
        G = lin.frequency_response(inp, out, f)
        mag, phase = axes[0, col], axes[1, col]
        mag.loglog(f, np.abs(G), color="C0")
        phase.semilogx(f, np.degrees(np.unwrap(np.angle(G))), color="C0")
        mag.set_title(f"{inp} → {out}")
        mag.set_ylabel(f"|G|, {units[out]}/({in_units[inp]})")
        phase.set_ylabel("phase, deg")
        phase.set_xlabel("frequency, Hz")
        for ax in (mag, phase):
            _mark_modes(ax, lin)
            ax.grid(True, which="both", alpha=0.3)
    axes[0, 1].loglog(f, 1.0 / (lin.I_sc * (2 * np.pi * f) ** 2), color="0.5", ls=":", label="$1/(I_{sc} s^2)$")
    axes[0, 1].legend(loc="lower left", fontsize=8)
    fig.suptitle(title)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_psd(lin: LinearPlant, f: np.ndarray, Pxx: np.ndarray, period: float, path: Path, title: str) -> None:
    """The disturbance-torque PSD with the modes marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(10, 5), constrained_layout=True)
    ax.loglog(f[1:], Pxx[1:], color="C0", label="Welch PSD of $T_{TID}$")
    _mark_modes(ax, lin)
    ax.set_xlabel("frequency, Hz")
    ax.set_ylabel("PSD, (N m)$^2$/Hz")
    ax.set_title(f"{title}: disturbance torque over orbits of {period:.0f} s with eclipses")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run(args) -> int:
    """Make both figures and the PSD table."""
    if args.orbits < 1:
        raise ValueError(f"--orbits must be >= 1, got {args.orbits}")
    out = Path(args.out)
    if out.suffix != ".png":
        raise ValueError(f"--out must end in .png, got {args.out!r}")
    from ..model.spacecraft import is_spacecraft

    p = load_config(args.config, args.set)
    if is_spacecraft(p):
        raise ValueError(f"{args.config}: bode plots the planar engine; export a 3-axis config with linearize")
    lin = linearize(p, S_op=args.flux)
    title = f"{Path(args.config).stem} (S_OP = {lin.u_op[0]:g} W/m$^2$)"
    plot_bode(lin, frequency_grid(lin, p["appendage.zeta"]), out, title)
    f, Pxx, period = disturbance_psd(p, args.orbits)
    stem = out.with_name(f"{out.stem}_psd")
    plot_psd(lin, f, Pxx, period, stem.with_suffix(".png"), Path(args.config).stem)
    np.savetxt(stem.with_suffix(".csv"), np.column_stack((f, Pxx)), delimiter=",", header="f_Hz,PSD_T_TID_N2m2_per_Hz",
               comments="", fmt="%.17g")
    print(f"wrote {out}, {stem.with_suffix('.png')} and {stem.with_suffix('.csv')}")
    return 0
