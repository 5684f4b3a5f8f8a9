"""Thermal models (Eq 1–4, 23–28) against the paper's formulas evaluated here from Table 1."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.integrate import quad
from scipy.optimize import fsolve

from thermal_attitude.model import params as P
from thermal_attitude.model.planar.presets import PRESETS, thermal_model
from thermal_attitude.model.planar.simulate import simulate
from thermal_attitude.model.thermal.lag import SIGMA_SB, GenericThermal

S0 = 1367.0
SIGMA = 5.670374419e-8  # CODATA 2018


def boom():
    return thermal_model(P.validate(PRESETS["boom"]))


def panel():
    return thermal_model(P.validate(PRESETS["solar_panel"]))


def test_stefan_boltzmann_constant():
    assert_allclose(SIGMA_SB, SIGMA, rtol=1e-12)


def test_boom_time_constants():
    R, rho, c, k, h, a, e = 9.53e-3, 8026.0, 502.0, 16.6, 2.03e-4, 0.30, 0.13
    th = boom()
    assert_allclose(th.tau_eq2, R**2 / (k / (rho * c)), rtol=1e-13)  # Eq 2 with L_char = R
    radiation = 4 * SIGMA * e / (rho * c * h) * (a * S0 / (math.pi * SIGMA * e)) ** 0.75
    assert_allclose(th.tau_tube, 1.0 / (k / (rho * c * R**2) + radiation), rtol=1e-13)  # Eq 24
    # the paper's 22.02 s is Eq 2 with the unrounded radius 3/8 in = 9.525 mm (Table values are rounded)
    assert_allclose(0.009525**2 * rho * c / k, 22.02, atol=0.005)
    assert th.tau == th.tau_eq2  # the preset uses Eq 2, as the paper's Boley parameter does


def test_boom_steady_difference_and_moment():
    th = boom()
    dT = 0.30 * S0 * th.tau_eq2 / (8026.0 * 502.0 * 2.03e-4)  # Eq 23 at t -> inf
    assert_allclose(th.dT_steady(S0), dT, rtol=1e-13)
    assert_allclose(dT, 11.0, atol=0.5)  # "a steady-state value of 11 K"
    E = 84.0 / (math.pi * 9.53e-3**3 * 2.03e-4)  # thin-wall I = pi R^3 h
    assert_allclose(th.E, E, rtol=1e-13)
    assert_allclose(th.c_M * dT, 0.5 * math.pi * E * 1.69e-5 * 2.03e-4 * 9.53e-3**2 * dT, rtol=1e-13)  # Eq 25


def test_eq25_from_eq3_over_the_tube_wall():
    """Eq 3 integrated over the thin wall with T − T_mean = (ΔT/2) cos φ (ΔT top-to-bottom) gives Eq 25."""
    th = boom()
    R, h, E, a, dT = 9.53e-3, 2.03e-4, th.E, 1.69e-5, 7.0
    M_T, _ = quad(lambda phi: E * a * 0.5 * dT * math.cos(phi) * (R * math.cos(phi)) * R * h, 0.0, 2 * math.pi)
    assert_allclose(th.c_M * dT, M_T, rtol=1e-12)


def test_panel_faces_solve_eq26_and_eq27():
    th = panel()
    a, eu, el, k, t = 0.79, 0.81, 0.86, 1.5, 9.525e-3

    def residual(T):
        Tu, Tl = T
        return [a * S0 - SIGMA * eu * Tu**4 - SIGMA * el * Tl**4,  # Eq 26
                k * (Tu - Tl) / t - SIGMA * el * Tl**4]  # Eq 27

    Tu_ref, Tl_ref = fsolve(residual, [300.0, 290.0], xtol=1e-14)
    Tu, Tl = th.face_temperatures(S0)
    assert_allclose([Tu, Tl], [Tu_ref, Tl_ref], rtol=1e-11)
    assert_allclose(th.dT_steady(S0), Tu_ref - Tl_ref, rtol=1e-8)
    assert th.dT_steady(0.0) == 0.0
    assert th.dT_steady(2 * S0) > th.dT_steady(S0) > th.dT_steady(0.5 * S0) > 0.0


def test_panel_time_constant_and_moment():
    th = panel()
    assert_allclose(th.tau, 9.525e-3**2 * 36.8 * 921.0 / 1.5, rtol=1e-13)  # Eq 2, L_char = core thickness
    # Eq 3 over the two facesheets only (Eq 28): faces at y = ±h/2, area A_f each, EI = E A_f h²/2
    E, A_f, h, dT = 68.9e9, 2.54e-4, 9.525e-3 + 2.54e-4, 3.0
    EI = E * A_f * h**2 / 2
    M_T = E * 2.3e-5 * (0.5 * dT * A_f * h / 2 - (-0.5 * dT) * A_f * h / 2)
    assert_allclose(EI * 2.3e-5 * dT / h, M_T, rtol=1e-13)
    assert_allclose(th.c_M, 817.0 * 2.3e-5 / h, rtol=1e-13)


def test_generic_model_scales_with_flux():
    th = GenericThermal(dT_ss=10.0, M_Tss=2.0, L_char=0.01, k=16.6, rho=8026.0, c=502.0, S0=1367.0)
    assert_allclose(th.dT_steady(683.5), 5.0, rtol=1e-14)
    assert_allclose(th.c_M, 0.2, rtol=1e-14)
    assert_allclose(th.tau, 0.01**2 * 8026.0 * 502.0 / 16.6, rtol=1e-14)


@pytest.mark.parametrize("bad", [math.nan, -1.0, math.inf])
@pytest.mark.parametrize("make", [boom, panel])
def test_bad_flux_rejected(make, bad):
    with pytest.raises(ValueError, match="sun flux"):
        make().dT_steady(bad)


@pytest.mark.parametrize("name", ["boom", "solar_panel"])
def test_eq1_and_eq4_step_response(name):
    """The propagated ΔT and M_T equal Eq 1 and Eq 4 for the sunrise step."""
    p = P.validate(PRESETS[name])
    th = thermal_model(p)
    out = simulate(p, duration=10 * th.tau, dt=th.tau / 50)
    dT_ss = th.dT_steady(S0)
    assert_allclose(out["dT"], dT_ss * -np.expm1(-out["t"] / th.tau), rtol=1e-12, atol=1e-13 * dT_ss)
    assert_allclose(out["M_T"], th.c_M * dT_ss * -np.expm1(-out["t"] / th.tau), rtol=1e-12, atol=1e-13)
