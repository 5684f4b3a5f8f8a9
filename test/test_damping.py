"""The two readings of ζ (``appendage.damping``): free decay of each mode, and a modal-damping reference.

* Free decay: with the hub held (I_hub = 1e9 kg m²) each fixed-base mode, started alone, rings down at a rate
  measured from the propagated time history (the peaks of q_n(t)).  ``modal``: 2σ_n = 2ζ_nω_n.
  ``distributed``: 2σ_n = 2ζ_nω_n ρA∫φ_n² with φ_n mass-normalised, i.e. 2ζ_nω_n (1 − s_n), s_n the tip's share
  of the modal mass.  ω_n and s_n come from the independent FE beam (test/fe_reference.py), not from the model.
* The sunrise response of the planar engine under ``modal`` against a Galerkin model written here: its own
  roots of the frequency equation, its own mass-normalised shapes and quadrature, K = diag(ω_n²),
  C = diag(2ζ_nω_n) acting on the whole body-frame velocity v̇ = v̇_qs + Σ η̇_n ψ_n, and its own solution
  (matrix exponential of the augmented first-order system, the flux-step impulse as an initial velocity).
"""

import math

import numpy as np
import pytest
from fe_reference import FEReference
from scipy.linalg import eigh, expm
from scipy.optimize import brentq

from thermal_attitude.model import params as P
from thermal_attitude.model.planar.presets import PRESETS, coupled_model, thermal_model
from thermal_attitude.model.planar.propagate import ExactPropagator
from thermal_attitude.model.planar.simulate import simulate
from thermal_attitude.studies import metrics
from thermal_attitude.studies import sweep as S

ZETA_N = [0.01, 0.02, 0.005, 0.015, 0.008]


def params(name, **kw):
    return P.validate({k.replace("__", "."): v for k, v in kw.items()}, base=P.validate(PRESETS[name]))


def fe_fixed_base(p):
    """ω_n (rad/s) and the tip's share of the modal mass, from the FE beam with the hub held."""
    fe = FEReference.build(I_hub=p["hub.I_hub"], R_sc=p["hub.R_sc"], L=p["appendage.L"], rhoA=p["appendage.rhoA"],
                           EI=p["appendage.EI"], m_tip=p["appendage.m_tip"], n_el=60)
    lam, Phi = eigh(fe.K[1:, 1:], fe.M[1:, 1:])  # M-normalised: Φᵀ M Φ = I
    return np.sqrt(lam[:5]), p["appendage.m_tip"] * Phi[fe.tip - 1, :5] ** 2


def decay_rate(t, y):
    """σ of y ∝ e^{−σt} cos(ω_d t + φ): slope of log(peak) against the peak times (parabolic refinement)."""
    k = np.flatnonzero((y[1:-1] > y[:-2]) & (y[1:-1] >= y[2:])) + 1
    a, b, c = y[k - 1], y[k], y[k + 1]
    shift = 0.5 * (a - c) / (a - 2 * b + c)
    peak = b - 0.25 * (a - c) * shift
    t_peak = t[k] + shift * (t[1] - t[0])
    return -np.polyfit(t_peak, np.log(peak), 1)[0]


@pytest.mark.parametrize("damping", ["modal", "distributed"])
@pytest.mark.parametrize("name", ["boom", "solar_panel"])
def test_free_decay_of_each_mode(name, damping):
    p = params(name, hub__I_hub=1e9, appendage__zeta_modes=ZETA_N, appendage__damping=damping)
    omega, tip_share = fe_fixed_base(p)
    model = coupled_model(p)
    n = model.n_dof
    for i in range(5):
        period = 2 * math.pi / omega[i]
        prop = ExactPropagator(model, period / 200)
        z0 = np.zeros(model.n_state)
        z0[1 + i] = 1e-3  # q_i = 1 mm, at rest (P = M Ẋ = 0), ΔT = 0, no flux, no torque
        Z = prop.run(z0, np.zeros((30 * 200, 2)))
        t = np.arange(Z.shape[0]) * prop.dt
        sigma = decay_rate(t, Z[:, 1 + i])
        expected = ZETA_N[i] * omega[i] * (1.0 if damping == "modal" else 1.0 - tip_share[i])
        assert abs(sigma / expected - 1) < 1e-5, (i, sigma, expected)
        others = np.delete(np.abs(Z[:, 1:n]).max(axis=0), i)
        assert others.max() < 1e-6 * 1e-3  # the modes stay uncoupled (C diagonal on mass-orthogonal modes)
    if name == "boom":  # the tip carries 91 % of mode 1: the two readings differ by that factor
        assert tip_share[0] > 0.9


def reference_modes(L, rhoA, EI, m_tip, N):
    """λ_n, ω_n and mass-normalised ψ_n(x) of the clamped beam with a tip mass (textbook form)."""
    mu = m_tip / (rhoA * L)

    def freq(lam):
        return 1 + math.cos(lam) * math.cosh(lam) + mu * lam * (math.cos(lam) * math.sinh(lam)
                                                               - math.sin(lam) * math.cosh(lam))

    grid = np.linspace(1e-3, (N + 1) * math.pi, 20000)
    f = np.array([freq(g) for g in grid])
    idx = np.flatnonzero(np.sign(f[:-1]) != np.sign(f[1:]))[:N]
    lam = np.array([brentq(freq, grid[k], grid[k + 1], xtol=1e-15, rtol=1e-15) for k in idx])
    omega = lam**2 * math.sqrt(EI / (rhoA * L**4))
    xg, wg = np.polynomial.legendre.leggauss(160)
    x, w = 0.5 * L * (xg + 1), 0.5 * L * wg

    def shapes(xs):
        b = lam[:, None] / L
        s = ((np.cosh(lam) + np.cos(lam)) / (np.sinh(lam) + np.sin(lam)))[:, None]
        return np.cosh(b * xs) - np.cos(b * xs) - s * (np.sinh(b * xs) - np.sin(b * xs))

    raw, raw_tip = shapes(x), shapes(np.array([L]))[:, 0]
    norm = np.sqrt(rhoA * (raw**2) @ w + m_tip * raw_tip**2)
    return omega, x, w, raw / norm[:, None], raw_tip / norm


def reference_sunrise(p, zeta, t, M_ss, tau):
    """θ(t) and tip(t) of the hub + N-mode Galerkin model under modal damping, M_T = M_ss(1 − e^{−t/τ})."""
    I_hub, R, L = p["hub.I_hub"], p["hub.R_sc"], p["appendage.L"]
    rhoA, EI, m, N = p["appendage.rhoA"], p["appendage.EI"], p["appendage.m_tip"], p["appendage.N_modes"]
    omega, x, w, psi, psi_L = reference_modes(L, rhoA, EI, m, N)
    n = N + 1
    M = np.eye(n)
    M[0, 0] = I_hub + rhoA * np.sum(w * (R + x) ** 2) + m * (R + L) ** 2
    M[0, 1:] = M[1:, 0] = rhoA * psi @ (w * (R + x)) + m * (R + L) * psi_L
    K = np.diag(np.r_[0.0, omega**2])
    C = np.diag(np.r_[0.0, 2 * np.asarray(zeta) * omega])
    # v_qs = −M_T x²/(2EI): its inertia moves to the right-hand side as G M̈_T; the modal damping of
    # v̇_qs (its projection on ψ_n with the mass inner product) as D Ṁ_T
    x2 = lambda f, f_L: (rhoA * f @ (w * x**2) + m * L**2 * f_L) / (2 * EI)  # noqa: E731
    G = np.r_[x2(R + x, R + L), x2(psi, psi_L)]
    D = np.r_[0.0, C.diagonal()[1:] * G[1:]]
    # y = (X, Ẋ, e = Ṁ_T), ė = −e/τ, M Ẍ = G(−e/τ) + D e − C Ẋ − K X; the M̈_T impulse at t = 0 sets Ẋ(0+)
    Minv = np.linalg.inv(M)
    A = np.zeros((2 * n + 1, 2 * n + 1))
    A[:n, n:2 * n] = np.eye(n)
    A[n:2 * n, :n], A[n:2 * n, n:2 * n] = -Minv @ K, -Minv @ C
    A[n:2 * n, 2 * n] = Minv @ (D - G / tau)
    A[2 * n, 2 * n] = -1 / tau
    y0 = np.r_[np.zeros(n), Minv @ G * M_ss / tau, M_ss / tau]
    Y = np.array([expm(A * tk) @ y0 for tk in t])
    M_T = M_ss * (1 - np.exp(-t / tau))
    return Y[:, 0], -M_T * L**2 / (2 * EI) + Y[:, 1:n] @ psi_L


@pytest.mark.parametrize("name", ["boom", "solar_panel"])
def test_planar_engine_matches_modal_damping_reference(name):
    zeta = [0.004, 0.002, 0.003, 0.001, 0.005]
    p = params(name, appendage__zeta_modes=zeta, appendage__damping="modal")
    th = thermal_model(p)
    out = simulate(p, duration=600.0, dt=0.01)
    k = np.arange(0, out["t"].size, 500)
    theta, tip = reference_sunrise(p, zeta, out["t"][k], th.c_M * th.dT_steady(p["thermal.S0"]), th.tau)
    for ours, ref in ((out["theta"][k], theta), (out["tip"][k], tip)):
        assert np.abs(ours - ref).max() < 1e-9 * np.abs(ref).max()
    # the reading matters at that tolerance: the distributed one is far off the reference for the boom
    other = simulate(P.validate({"appendage.damping": "distributed"}, base=p), duration=600.0, dt=0.01)
    gap = np.abs(other["theta"][k] - theta).max() / np.abs(theta).max()
    assert gap > (1e-3 if name == "boom" else 1e-12)


def test_zeta_modes_and_damping_are_checked():
    with pytest.raises(ValueError, match=r"^parameter 'appendage.zeta_modes': got \[0.01, 0.02\]; allowed: empty, "
                                         r"or N_modes = 5"):
        params("boom", appendage__zeta_modes=[0.01, 0.02])
    with pytest.raises(ValueError, match="appendage.zeta_modes"):
        params("boom", appendage__zeta_modes=[0.01, 0.02, 0.03, 0.04, 1.5])
    with pytest.raises(ValueError, match="appendage.damping"):
        params("boom", appendage__damping="rayleigh")
    # one ratio for every mode is the same model as N equal ratios
    a = coupled_model(params("boom", appendage__zeta=0.003))
    b = coupled_model(params("boom", appendage__zeta_modes=[0.003] * 5))
    assert np.array_equal(a.C, b.C) and np.array_equal(a.D, b.D)


def test_a_sweep_over_the_reading():
    """``sweep --vary appendage.damping=modal,distributed``: each row is the point run of its reading."""
    rows = S.run_grid(PRESETS["boom"], {"appendage.damping": ["modal", "distributed"]}, 300.0, 0.01, workers=0)
    for row in rows:
        alone = metrics.point_metrics(params("boom", appendage__damping=row["appendage.damping"]), 300.0, 0.01)
        assert row["jitter_pp_deg"] == alone["jitter_pp_deg"]
    assert rows[0]["jitter_pp_deg"] < rows[1]["jitter_pp_deg"]  # modal damps the boom's first mode 11 times more
