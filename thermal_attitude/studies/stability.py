"""Thermal-flutter stability of a 3-axis configuration: eigenvalues, per-mode verdicts, ζ_cr, a sun-angle map.

The analysis is the engine's own linearisation (:func:`thermal_attitude.model.linear.linearize_spacecraft`)
at the configured attitude and sun direction, in full sun (ν = 1, flux ``sun.S0``), with slope feedback on
every appendage (:mod:`thermal_attitude.model.spacecraft.slope`), under the configured damping reading.  Of the
eigenvalues λ of A:

* the rigid-body ones (attitude and rate, |λ| < :data:`RIGID_TOL`) and the real negative ones (the thermal
  lags) are not structural;
* each complex pair (Im λ > :data:`RIGID_TOL`) is a coupled structural mode: natural frequency |λ|/2π,
  damping ratio −Re λ/|λ|, growth rate Re λ; its verdict is ``flutter`` when Re λ > 0 (beyond round-off,
  :data:`ROUND_OFF` |λ|), else ``stable``;
* a real positive λ is a mode that the slope feedback has made statically unstable: ``divergence``.

Damping is reported as modal damping ratios, in the units of ``appendages.<name>.zeta`` under
``damping: modal`` (the default), whatever reading the config uses:

* ζ_cr of a mode is the modal ζ, the same on every mode of every appendage, at which its growth rate is zero.
  Re λ is affine in it (to 1e-9 of ζ_cr for the paper's boom), so ζ_cr = ζ₁ σ₀/(σ₀ − σ₁) from the growth
  σ₀ at ζ = 0 and σ₁ at modal ζ = ζ₁ (:data:`ZETA_PROBE`).  ζ_cr = 0 when the mode is stable without damping.
* ``zeta_modal`` is the configured damping as such a modal ζ: the mode's damping ratio with the slope feedback
  off at the configured damping, over its damping ratio per unit modal ζ.  It is the configured ζ itself under
  ``damping: modal`` with one ζ for every mode, and ζ times the beam's share of the modal mass (0.0935 for the
  paper's boom's first mode) under ``distributed``.  To first order the mode flutters when zeta_modal < zeta_cr.
* ``zeta`` is the coupled mode's own damping ratio −Re λ/|λ| with the feedback, which the feedback lowers (or
  makes negative: flutter), and which the hub's participation moves from the fixed-base ratio.

The sun-angle map sweeps s_B = cos θ a + sin θ b_1 of one appendage (θ from its root→tip axis a towards its
first bending direction b_1; θ < 90°: the tip points towards the sun), in the config's sun frame.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from ..model.linear import linearize_spacecraft
from ..model.spacecraft import config

RIGID_TOL = 1e-6
"""|λ| (1/s) below which an eigenvalue is a rigid-body one (attitude and rate); also the least Im λ of a mode."""
LAG_ZETA = 0.99
"""Damping ratio above which a complex pair is taken for a split thermal-lag eigenvalue, not a structural mode."""
ZETA_PROBE = 1e-3
"""ζ₁ of the ζ_cr interpolation (modal, on every mode of every appendage)."""
ROUND_OFF = 1e-9
"""Relative size below which a growth rate is round-off (the sun normal to the appendage gives exactly zero)."""
MAX_ANGLES = 3601
"""Most points of a sun-angle map."""


@dataclass(frozen=True)
class Mode:
    """One coupled structural mode (or a divergent real eigenvalue) of the linearised plant.

    ``zeta`` its damping ratio with the feedback; ``zeta_modal`` the configured damping and ``zeta_cr`` the
    critical one, both as modal damping ratios (the module docstring).
    """

    f_hz: float
    zeta: float | None
    growth_rate: float
    verdict: str
    zeta_modal: float | None
    zeta_cr: float | None
    appendage: str
    direction: int


def _with_feedback(p: dict, on: bool = True, zeta: float | None = None) -> dict:
    """``p`` with slope feedback on or off on every appendage; with ``zeta``, also modal damping at that ratio on
    every mode of every appendage (``damping: modal``, ``zeta_modes`` cleared): the units of ζ_cr."""
    names = p["appendages.names"]
    values = {f"appendages.{n}.thermal.slope_feedback": on for n in names}
    if zeta is not None:
        for n in names:
            values |= {f"appendages.{n}.damping": "modal", f"appendages.{n}.zeta_modes": [],
                       f"appendages.{n}.zeta": zeta}
    return config.validate(values, base=p)


def _eig(p: dict) -> tuple[np.ndarray, np.ndarray, tuple[str, ...], int]:
    """(λ, eigenvectors, state names, n_q) of the linearised plant; n_q the number of modal coordinates."""
    lin = linearize_spacecraft(p)
    lam, vec = np.linalg.eig(lin.A)
    n_q = sum(1 for s in lin.states if ".q" in s)
    return lam, vec, lin.states, n_q


def _oscillatory(lam: np.ndarray, n_q: int) -> np.ndarray:
    """Indices of the structural complex pairs (Im λ > 0), by increasing frequency.

    Of the eigenvalues with Im λ > RIGID_TOL and a damping ratio below :data:`LAG_ZETA`, the n_q least damped:
    the thermal lags' cluster at −1/τ is real, or split by round-off and the feedback into pairs of damping
    ratio 1 − O(ε²); one pair per modal coordinate is structural, fewer when a mode has diverged.
    """
    zeta = -lam.real / np.maximum(np.abs(lam), 1e-300)
    idx = np.flatnonzero((lam.imag > RIGID_TOL) & (zeta < LAG_ZETA))
    idx = idx[np.argsort(zeta[idx], kind="stable")][:n_q]
    return idx[np.argsort(lam[idx].imag)]


def _owner(vec: np.ndarray, states: tuple[str, ...], names: list[str]) -> tuple[str, int]:
    """The appendage and bending direction (1 or 2) whose modal displacements q carry most of an eigenvector."""
    best, score = ("", 0), -1.0
    for name in names:
        for d, tag in ((1, "q"), (1, "q1"), (2, "q2")):
            rows = [i for i, s in enumerate(states) if s.startswith(f"{name}.{tag}_")]
            e = float(np.sum(np.abs(vec[rows]) ** 2)) if rows else 0.0
            if e > score:
                best, score = (name, d), e
    return best


def heated(p: dict) -> list[str]:
    """The appendages whose thermal model responds to the sun (a non-zero steady ΔT per W/m²)."""
    from ..model.planar.presets import thermal_model

    out = []
    for name in p["appendages.names"]:
        th = thermal_model(config.appendage_params(p, name))
        th = getattr(th, "lag", th)
        if abs(th.dT_steady(p["sun.S0"])) > 0.0:
            out.append(name)
    return out


def _check_heated(p: dict) -> None:
    from ..model.spacecraft.stepper import build_model, sun_in_body

    model = build_model(_with_feedback(p))
    _, S = model.table.targets(sun_in_body(p), 1.0, p["sun.S0"])
    G = model.slope.gains(sun_in_body(p), 1.0, p["sun.S0"])
    if not heated(p) or (np.all(S == 0.0) and np.all(G == 0.0)):
        raise ValueError("no appendage is heated at this sun direction (no incident flux and no slope feedback): "
                         "nothing to analyse")


def analyse(params: dict) -> dict:
    """The stability of a validated 3-axis parameter set in full sun with slope feedback.

    Parameters
    ----------
    params : dict
        A validated 3-axis parameter set (:func:`thermal_attitude.model.spacecraft.config.validate`).

    Returns
    -------
    dict
        ``growth_rate_max`` (1/s, over the structural eigenvalues), ``flutter`` and ``divergence`` (bool),
        ``eigenvalues`` ([re, im] of every eigenvalue of A), ``modes`` (one dict per :class:`Mode`) and
        ``sun_B`` (the sun direction in B).
    """
    from ..model.spacecraft.stepper import sun_in_body

    _check_heated(params)
    p = _with_feedback(params)
    names = list(p["appendages.names"])
    lam, vec, states, n_q = _eig(p)
    osc = _oscillatory(lam, n_q)
    zeta_cr, zeta_modal = _critical_damping(p, len(osc))
    modes = []
    for k, i in enumerate(osc):
        owner = _owner(vec[:, i], states, names)
        modes.append(Mode(float(abs(lam[i]) / (2 * math.pi)), float(-lam[i].real / abs(lam[i])), float(lam[i].real),
                          "flutter" if lam[i].real > ROUND_OFF * abs(lam[i]) else "stable", zeta_modal[k], zeta_cr[k],
                          *owner))
    for i in np.flatnonzero((np.abs(lam.imag) <= RIGID_TOL) & (lam.real > RIGID_TOL)):
        owner = _owner(vec[:, i], states, names)
        modes.append(Mode(0.0, None, float(lam[i].real), "divergence", None, None, *owner))
    growth = [m.growth_rate for m in modes]
    return {
        "growth_rate_max": max(growth) if growth else float("nan"),
        "flutter": any(m.verdict == "flutter" for m in modes),
        "divergence": any(m.verdict == "divergence" for m in modes),
        "eigenvalues": [[float(v.real), float(v.imag)] for v in lam[np.argsort(-lam.real)]],
        "modes": [asdict(m) for m in modes],
        "sun_B": sun_in_body(p).tolist(),
    }


def _structural(p: dict, n: int) -> np.ndarray:
    """The n structural eigenvalues of ``p`` by increasing frequency (ValueError if their number differs)."""
    lam, _, _, n_q = _eig(p)
    osc = lam[_oscillatory(lam, n_q)]
    if osc.size != n:
        raise ValueError(f"the structural modes change in number with the damping ({osc.size} against {n})")
    return osc


def _damping_ratio(lam: np.ndarray) -> np.ndarray:
    return -lam.real / np.abs(lam)


def _critical_damping(p: dict, n: int) -> tuple[list, list]:
    """(ζ_cr, the configured damping as a modal ζ) per oscillatory mode; see the module docstring.

    Both are modal damping ratios, the ζ of ``damping: modal`` on every mode of every appendage, whatever the
    configured reading: ζ_cr from the growth with feedback at modal ζ = 0 and ζ₁ (Re λ is affine in it: a
    secant step from there moves ζ_cr of the paper's boom by 1e-9 of itself), the configured damping from the
    ratio of the mode's damping ratio, with the feedback off, at the configured damping to its damping ratio at
    modal ζ₁.
    """
    lam0 = _structural(_with_feedback(p, True, 0.0), n)
    sigma0 = lam0.real
    sigma1 = _structural(_with_feedback(p, True, ZETA_PROBE), n).real
    try:
        per_unit = _damping_ratio(_structural(_with_feedback(p, False, ZETA_PROBE), n)) / ZETA_PROBE
        configured = _damping_ratio(_structural(_with_feedback(p, False), n))
        modal = [float(c / f) for c, f in zip(configured, per_unit, strict=True)]
    except ValueError:  # the modes differ in number without the feedback (a diverged mode): no comparison
        modal = [None] * n
    grows = (sigma0 > ROUND_OFF * np.abs(lam0)) & (sigma1 < sigma0)  # else stable undamped, or damping does not help
    cr = np.where(grows, ZETA_PROBE * sigma0 / np.where(grows, sigma0 - sigma1, 1.0), 0.0)
    return [float(z) for z in cr], modal


def parse_angles(text: str) -> np.ndarray:
    """Sun angles θ (degrees) from ``A:B:N``: N evenly spaced from A to B, each in [−180, 360], A ≤ B.

    Raises ValueError with one line for a malformed, non-finite or impossible range.
    """
    parts = text.split(":")
    if len(parts) != 3:
        raise ValueError(f"--sun-angle must be A:B:N (degrees, degrees, count), got {text!r}")
    try:
        a, b = float(parts[0]), float(parts[1])
        n = int(parts[2])
    except ValueError:
        raise ValueError(f"--sun-angle must be A:B:N with numbers A, B and an integer N, got {text!r}") from None
    if not (math.isfinite(a) and math.isfinite(b)):
        raise ValueError(f"--sun-angle: A and B must be finite, got {text!r}")
    if not (-180.0 <= a <= b <= 360.0):
        raise ValueError(f"--sun-angle: need -180 <= A <= B <= 360 degrees, got {text!r}")
    if not 1 <= n <= MAX_ANGLES or (n == 1 and a != b) or (n > 1 and a == b):
        raise ValueError(f"--sun-angle: N must be 1 (A = B) or 2 to {MAX_ANGLES} (A < B), got {text!r}")
    return np.linspace(a, b, n)


def sun_at(p: dict, name: str, theta_deg: float) -> dict:
    """``p`` with the sun at θ from appendage ``name``'s axis towards its first bending direction (in sun.frame)."""
    from ..model.spacecraft.incidence import dcm

    a = np.asarray(p[f"appendages.{name}.axis"], dtype=float)
    b = np.asarray(p[f"appendages.{name}.normal"], dtype=float)
    th = math.radians(theta_deg)
    s_B = math.cos(th) * a + math.sin(th) * b
    s = s_B if p["sun.frame"] == "body" else dcm(np.asarray(p["initial.quaternion"], dtype=float)) @ s_B
    return config.validate({"sun.direction": (s / np.linalg.norm(s)).tolist()}, base=p)


def sun_angle_map(params: dict, angles: np.ndarray, name: str | None = None) -> dict:
    """The analysis at each sun angle of the map (see the module docstring).

    Parameters
    ----------
    params : dict
        A validated 3-axis parameter set.
    angles : numpy.ndarray
        θ, degrees (:func:`parse_angles`).
    name : str, optional
        The appendage whose axis and first bending direction span the sweep (default: the first heated one).

    Returns
    -------
    dict
        ``appendage``, ``theta_deg``, and per angle ``growth_rate_max``, ``verdict`` (the worst mode's) and the
        ``zeta_cr``, ``f_hz``, ``direction`` and ``zeta_modal`` of each of the appendage's modes (lists, by
        frequency).
    """
    names = heated(params)
    if not names:
        raise ValueError("no appendage is heated (every thermal model gives zero ΔT in full sun): nothing to map")
    if name is None:
        name = names[0]
    elif name not in params["appendages.names"]:
        raise ValueError(f"--appendage: no appendage named {name!r}; have {list(params['appendages.names'])}")
    rows = []
    for th in angles:
        res = analyse(sun_at(params, name, float(th)))
        own = [m for m in res["modes"] if m["appendage"] == name and m["verdict"] != "divergence"]
        worst = ("divergence" if res["divergence"] else "flutter" if res["flutter"] else "stable")
        rows.append({"theta_deg": float(th), "growth_rate_max": res["growth_rate_max"], "verdict": worst,
                     "f_hz": [m["f_hz"] for m in own], "direction": [m["direction"] for m in own],
                     "zeta_cr": [m["zeta_cr"] for m in own],
                     "zeta_modal": [m["zeta_modal"] for m in own]})
    return {"appendage": name, "rows": rows}


def plot_map(result: dict, path: str, title: str) -> None:
    """A two-panel figure of a :func:`sun_angle_map`: growth rate, and ζ_cr of the first modes against θ."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = result["rows"]
    th = np.array([r["theta_deg"] for r in rows])
    growth = np.array([r["growth_rate_max"] for r in rows])
    fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(8.0, 7.0), constrained_layout=True)
    ax1.plot(th, growth, color="k", lw=1.6)
    ax1.axhline(0.0, color="0.5", lw=0.8)
    ax1.fill_between(th, 0, growth, where=growth > 0, interpolate=True, color="tab:red", alpha=0.25,
                     label="flutter (growth > 0)")
    ax1.set_ylabel("largest growth rate Re λ (1/s),\nat the configured damping")
    ax1.set_title(title)
    ax1.legend(loc="best", fontsize=9)
    first = [k for k, d in enumerate(rows[0]["direction"]) if d == 1][:3] if rows else []  # b_1: the sun's plane
    shown = []
    for j, k in enumerate(first):
        zc = np.array([r["zeta_cr"][k] if r["zeta_cr"][k] else np.nan for r in rows], dtype=float)
        f = np.median([r["f_hz"][k] for r in rows])
        ax2.semilogy(th, zc, lw=1.6, marker="." if th.size < 40 else None, label=f"ζ_cr, mode {j + 1} ({f:.3g} Hz)")
        shown += list(zc[np.isfinite(zc)])
    zm = rows[0]["zeta_modal"][first[0]] if first and rows[0]["zeta_modal"][first[0]] else None
    if zm:
        ax2.axhline(zm, color="tab:red", ls="--", lw=1.2, label=f"configured modal ζ of mode 1 ({zm:.2g})")
        shown.append(zm)
    if shown:
        ax2.set_ylim(0.3 * min(shown), 3.0 * max(shown))
    ax2.set_ylabel("critical modal damping ratio ζ_cr\n(bending in the sun's plane, b_1)")
    ax2.set_xlabel(f"sun angle θ from {result['appendage']}'s root→tip axis towards b_1 (deg)")
    for ax in (ax1, ax2):
        ax.axvline(90.0, color="0.7", lw=0.8, ls=":")
        ax.grid(True, which="both", alpha=0.3)
    ax2.text(0.02, 0.04, "tip towards the sun  ←  90°  →  tip away from the sun", transform=ax2.transAxes,
             fontsize=9, color="0.3")
    ax2.legend(loc="best", fontsize=9)
    fig.savefig(path, dpi=150)
    plt.close(fig)
