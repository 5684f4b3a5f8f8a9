"""The modal model (v = v_qs + Σ q_n φ_n, Eq 17–20) against the independent FE hub + Hermite-beam model.

Agreement is measured as max|modal − FE| / max|FE| over 0–200 s with ζ = 0 (the modal damping of
Eq 19 has no FE counterpart).  Measured gaps (boom, 40 elements): θ 7e-9 and tip 2e-8 for N ≥ 5,
3.5e-5 for N = 1; panel (80 elements): tip 1e-5 at N = 5, 1.5e-6 at N ≥ 10 (the FE floor).
"""

import math

import numpy as np
import pytest
from fe_reference import FEReference
from numpy.testing import assert_allclose

from thermal_attitude.model import params as P
from thermal_attitude.model.planar.presets import PRESETS, thermal_model
from thermal_attitude.model.planar.simulate import simulate

S0 = 1367.0
T_END, DT = 200.0, 0.05


def params(name, N):
    return P.validate({"appendage.zeta": 0.0, "appendage.N_modes": N}, base=P.validate(PRESETS[name]))


def fe_model(p, n_el):
    return FEReference.build(I_hub=p["hub.I_hub"], R_sc=p["hub.R_sc"], L=p["appendage.L"], rhoA=p["appendage.rhoA"],
                             EI=p["appendage.EI"], m_tip=p["appendage.m_tip"], n_el=n_el)


def load(p):
    th = thermal_model(p)
    return th.c_M * th.dT_steady(S0), th.tau


def gap(a, b):
    return np.abs(a - b).max() / np.abs(b).max()


_FE_CACHE = {}


def fe_response(name, n_el):
    if (name, n_el) not in _FE_CACHE:
        p = params(name, 5)
        _FE_CACHE[name, n_el] = fe_model(p, n_el).step_response(np.arange(0.0, T_END + DT / 2, DT), *load(p))
    return _FE_CACHE[name, n_el]


# --- the FE reference checked on its own -----------------------------------------------------------


def test_fe_static_deflection_is_eq14():
    """Hermite cubics hold x² exactly, so a constant M_T gives v(L) = −M_T L²/(2EI) to rounding."""
    p = params("boom", 5)
    fe = fe_model(p, 12)
    assert_allclose(fe.static_tip(0.7), -0.7 * 7.5**2 / (2 * 84.0), rtol=1e-11)


def test_fe_cantilever_roots():
    fe = FEReference.build(I_hub=1.0, R_sc=0.0, L=2.0, rhoA=3.0, EI=5.0, m_tip=0.0, n_el=40)
    lam = fe.fixed_base_frequencies()[:2] ** 0.5 * (3.0 * 2.0**4 / 5.0) ** 0.25  # λ = (ω² ρA L⁴/EI)^¼
    assert_allclose(lam, [1.87510406871196, 4.69409113297418], rtol=1e-7)


def test_fe_closed_form_matches_time_stepping():
    """Mode superposition against exact stepping of the augmented first-order FE system."""
    p = params("solar_panel", 5)
    fe = fe_model(p, 8)
    M_Tss, tau = load(p)
    stepped = fe.integrate(0.05, 1200, M_Tss, tau)
    closed = fe.step_response(np.arange(1201) * 0.05, M_Tss, tau)
    for key in ("theta", "theta_dot", "tip", "T_TID"):
        assert gap(stepped[key], closed[key]) < 1e-7, key


@pytest.mark.parametrize("name,n_el", [("boom", 40), ("solar_panel", 80)])
def test_fe_conserves_angular_momentum(name, n_el):
    r = fe_response(name, n_el)
    assert np.abs(r["H"]).max() < 1e-13
    assert np.abs(r["theta_dot"]).max() > 1e-5


# --- modal model against FE --------------------------------------------------------------------------


@pytest.mark.parametrize("name,N,n_el", [("boom", 5, 40), ("boom", 20, 40), ("solar_panel", 10, 80),
                                         ("solar_panel", 20, 80)])
def test_modal_matches_fe(name, N, n_el):
    out = simulate(params(name, N), duration=T_END, dt=DT)
    ref = fe_response(name, n_el)
    assert gap(out["theta"], ref["theta"]) < 1e-5
    assert gap(out["tip"], ref["tip"]) < 1e-5
    assert gap(out["theta_dot"], ref["theta_dot"]) < 1e-4
    # T_TID holds undamped high-mode content that converges slowly in both models (see module docstring)
    assert_allclose(np.abs(out["T_TID"]).max(), np.abs(ref["T_TID"]).max(), rtol=2e-3)


def test_gap_shrinks_with_modes():
    """Truncation is what the FE comparison sees: one mode is visibly off, five are not (boom)."""
    ref = fe_response("boom", 40)
    gaps = [gap(simulate(params("boom", N), duration=T_END, dt=DT)["tip"], ref["tip"]) for N in (1, 2, 3)]
    assert gaps[0] > 1e-5 and gaps[0] > gaps[1] > gaps[2]


def test_modal_initial_velocity_matches_fe_at_the_step():
    """Just after the flux step the FE hub is still at rest; the modal θ̇(0+) = 0 up to truncation."""
    out = simulate(params("solar_panel", 20), duration=1.0, dt=0.01)
    ref = fe_response("solar_panel", 80)
    assert ref["theta_dot"][0] == 0.0
    assert abs(out["theta_dot"][0]) < 1e-6 * np.abs(ref["theta_dot"]).max()
    assert math.isfinite(out["T_TID"][0])
