"""The modes of a configuration: fixed-base modes of each appendage and coupled modes of the whole spacecraft.

``thermal-attitude modes`` (:mod:`thermal_attitude.cli.modes`) prints this report; it is an engineer's first look
at a configuration and works for both engines.

* **Fixed-base modes**, per appendage and bending direction (Eq 11–12 with the root clamped): frequency
  f_n = ω_n/2π, the damping ratio each mode rings down at under the appendage's damping reading
  (:func:`~thermal_attitude.model.beam.effective_zeta`: ζ_n for ``modal``, ζ_n times the beam's share of the
  modal mass for ``distributed``), the tip mass's share of the modal mass, and the Boley parameter B = ω_n τ
  (the form in which Eq 22 matches the simulation, docs/validation.md; Eq 21's √(τ/t_s) is printed beside it).
* **Coupled modes**, from the coupled M, C, K of the engine (Eq 20, or its 3-axis form) with the hub free.  The
  rigid rotations carry no stiffness and no damping, so they are condensed out exactly: the hub rows of
  M Ẍ = … give the hub's acceleration in terms of q̈, and the flexible coordinates obey
  M_s q̈ + C_qq q̇ + K_qq q = 0 with M_s = M_qq − M_qr M_rr⁻¹ M_rq (the Schur complement).  Each eigenvalue
  pair λ, λ̄ of that quadratic eigenproblem gives f = |λ|/2π (the undamped natural frequency for light damping)
  and ζ = −Re λ/|λ|.  A coupled mode is attributed to the appendage that holds the largest share of its strain
  energy, ½ qᴴ K q summed over that appendage's modal coordinates (K is block diagonal by appendage, so the
  shares add up to 1), or jointly to those within 0.01 of the largest (the symmetric and antisymmetric modes
  of two equal wings belong to both); every appendage's share is reported.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import eig

from .beam import effective_zeta, modal_mass

_TIE = 0.01
"""Appendages within this share of the largest one all own a coupled mode (two equal wings own it together)."""
_SHARE_MIN = 1e-3
"""Appendages with a smaller share of a coupled mode's strain energy are left out of its ``shares``."""


def _fixed_base_rows(name: str, direction: str, app, modes, tau: float) -> list[dict]:
    zeta = effective_zeta(modes, app.zeta_n, app.damping)
    tip_share = modal_mass(modes)[1]
    return [{"appendage": name, "direction": direction, "mode": n + 1, "f_hz": float(w / (2.0 * math.pi)),
             "zeta": float(zeta[n]), "damping": app.damping, "tip_mass_share": float(tip_share[n]),
             "boley_omega_tau": float(w * tau), "boley_eq21": float(math.sqrt(tau * w / (2.0 * math.pi)))}
            for n, w in enumerate(modes.omega)]


def coupled_modes(M: np.ndarray, C: np.ndarray, K: np.ndarray, n_rigid: int, owners: list[str]) -> list[dict]:
    """Frequencies, damping ratios and owners of the flexible modes of M Ẍ + C Ẋ + K X = 0 with X = (rigid, q).

    Parameters
    ----------
    M, C, K : numpy.ndarray
        (n, n) coupled matrices; the first ``n_rigid`` coordinates are the hub's rotations (no stiffness, no
        damping).
    n_rigid : int
        Number of rigid coordinates (1 planar, 3 for the 3-axis engine).
    owners : list of str
        The appendage each flexible coordinate belongs to, (n − n_rigid,).

    Returns
    -------
    list of dict
        One per mode, by ascending frequency: ``f_hz``, ``zeta``, ``appendage`` (the owner of the largest
        strain-energy share, or ``a+b`` for appendages within 0.01 of it) and ``shares`` (owner → share, those
        ≥ 1e-3).
    """
    r = slice(0, n_rigid)
    q = slice(n_rigid, M.shape[0])
    M_s = M[q, q] - M[q, r] @ np.linalg.solve(M[r, r], M[r, q])
    n_q = M_s.shape[0]
    A = np.zeros((2 * n_q, 2 * n_q))
    A[:n_q, n_q:] = np.eye(n_q)
    A[n_q:, :n_q] = -np.linalg.solve(M_s, K[q, q])
    A[n_q:, n_q:] = -np.linalg.solve(M_s, C[q, q])
    lam, vec = eig(A)
    names = list(dict.fromkeys(owners))
    member = np.array([[o == name for o in owners] for name in names], dtype=float)
    rows = []
    for lam_k, x in _mode_pairs(lam, vec[:n_q]):
        strain = np.real(np.conj(x) * (K[q, q] @ x))
        share = member @ strain / strain.sum()
        omega = math.sqrt(lam_k[0].real * lam_k[1].real) if lam_k[0].imag == 0.0 else abs(lam_k[0])
        zeta = -(lam_k[0].real + lam_k[1].real) / (2.0 * omega)
        owner = "+".join(n for n, s in zip(names, share, strict=True) if s >= share.max() - _TIE)
        rows.append({"f_hz": omega / (2.0 * math.pi), "zeta": float(zeta), "appendage": owner,
                     "shares": {n: float(s) for n, s in zip(names, share, strict=True) if s >= _SHARE_MIN}})
    return sorted(rows, key=lambda row: row["f_hz"])


def _mode_pairs(lam: np.ndarray, vec: np.ndarray):
    """(λ, λ̄) and the displacement eigenvector of each mode; real (overdamped) roots paired in ascending order."""
    scale = np.abs(lam).max()
    osc = np.flatnonzero(lam.imag > 1e-12 * scale)
    for k in osc:
        yield (lam[k], np.conj(lam[k])), vec[:, k]
    real = np.flatnonzero(np.abs(lam.imag) <= 1e-12 * scale)
    real = real[np.argsort(-lam[real].real)]
    for a, b in zip(real[0::2], real[1::2], strict=True):
        yield (complex(lam[a].real), complex(lam[b].real)), vec[:, a].real


def _planar_report(p: dict) -> dict:
    from .planar.presets import coupled_model, thermal_model

    thermal = thermal_model(p)
    model = coupled_model(p, thermal)
    fixed = _fixed_base_rows("appendage", "B2", model.app, model.modes, thermal.tau)
    coupled = coupled_modes(model.M, model.C, model.K, 1, ["appendage"] * model.app.N)
    return {"engine": "planar", "fixed_base": fixed, "coupled": coupled}


def _spacecraft_report(p: dict) -> dict:
    from .spacecraft import build_model

    model = build_model(p)
    fixed, owners = [], []
    for geo, thermal in zip(model.appendages, model.thermals, strict=True):
        labels = ["n"] if geo.kind == "panel" else ["b1", "b2"]
        for label in labels:
            fixed += _fixed_base_rows(geo.name, label, geo.app, geo.modes, thermal.tau)
            owners += [geo.name] * geo.app.N
    return {"engine": "3-axis", "fixed_base": fixed, "coupled": coupled_modes(model.M, model.C, model.K, 3, owners)}


def modes_report(p: dict) -> dict:
    """The fixed-base and coupled modes of a configuration.

    Parameters
    ----------
    p : dict
        Validated planar or 3-axis parameters (:func:`~thermal_attitude.model.loader.load_config`).

    Returns
    -------
    dict
        ``engine`` (``planar`` or ``3-axis``); ``fixed_base``, one dict per appendage, direction and mode with
        ``appendage``, ``direction``, ``mode``, ``f_hz``, ``zeta`` (the ratio the mode rings down at),
        ``damping`` (the reading), ``tip_mass_share``, ``boley_omega_tau`` (ω_n τ) and ``boley_eq21``
        (√(τ f_n)); ``coupled``, one dict per flexible mode of the free spacecraft (:func:`coupled_modes`).
    """
    from .spacecraft import config

    return _spacecraft_report(p) if config.is_spacecraft(p) else _planar_report(p)


def format_report(report: dict) -> str:
    """The report as two text tables (fixed-base modes, then coupled modes).

    Parameters
    ----------
    report : dict
        :func:`modes_report`'s result.

    Returns
    -------
    str
        The tables, one line per mode.
    """
    lines = [f"fixed-base modes ({report['engine']} engine; zeta = the ratio each mode rings down at)",
             f"{'appendage':<12} {'dir':<4} {'n':>2} {'f [Hz]':>11} {'zeta':>10} {'damping':<11} "
             f"{'tip share':>9} {'B=w*tau':>9} {'B (Eq21)':>9}"]
    for m in report["fixed_base"]:
        lines.append(f"{m['appendage']:<12} {m['direction']:<4} {m['mode']:>2} {m['f_hz']:>11.6g} {m['zeta']:>10.4g} "
                     f"{m['damping']:<11} {m['tip_mass_share']:>9.4f} {m['boley_omega_tau']:>9.4g} "
                     f"{m['boley_eq21']:>9.4g}")
    lines += ["", "coupled modes (hub free)",
              f"{'#':>3} {'f [Hz]':>11} {'zeta':>10} {'appendage':<12} strain-energy shares"]
    for k, m in enumerate(report["coupled"], start=1):
        shares = ", ".join(f"{n} {s:.3f}" for n, s in m["shares"].items())
        lines.append(f"{k:>3} {m['f_hz']:>11.6g} {m['zeta']:>10.4g} {m['appendage']:<12} {shares}")
    return "\n".join(lines)
