"""Time stepping: exact propagator vs scipy, conservation, the quasistatic limit, central differences, Plant."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.integrate import solve_ivp

from thermal_attitude.model import params as P
from thermal_attitude.model.flux import FluxSchedule
from thermal_attitude.model.planar.plant import Plant
from thermal_attitude.model.planar.presets import PRESETS, coupled_model, thermal_model
from thermal_attitude.model.planar.propagate import CentralDifference
from thermal_attitude.model.planar.simulate import simulate

NAMES = ["boom", "solar_panel"]
S0 = 1367.0


def params(name, **overrides):
    return P.validate({k.replace("__", "."): v for k, v in overrides.items()}, base=P.validate(PRESETS[name]))


def reference_ivp(model, thermal, t, t_sunset):
    """Eq 20 integrated by DOP853 at rtol 1e-11 for a sunrise at 0 and a sunset at t_sunset.

    M_T is analytic (Eq 4, then free decay).  At each flux jump Ṁ_T jumps by ΔṀ_T, so M̈_T has
    the impulse ΔṀ_T δ(t − t_j) and Eq 20 integrated across t_j gives M ΔẊ = G ΔṀ_T.
    """
    tau, c_M, dT_ss = thermal.tau, thermal.c_M, thermal.dT_steady(S0)
    M, C, K, G, D = model.M, model.C, model.K, model.G, model.D
    Minv = np.linalg.inv(M)
    M_T_sunset = c_M * dT_ss * -math.expm1(-t_sunset / tau)

    def M_T_dot(s):
        return c_M * dT_ss / tau * math.exp(-s / tau) if s < t_sunset else -M_T_sunset / tau * math.exp(
            -(s - t_sunset) / tau)

    def rhs(s, y, seg):
        n = M.shape[0]
        md = M_T_dot(s if seg == 0 else max(s, t_sunset))
        F = G * (-md / tau) + D * md
        return np.concatenate((y[n:], Minv @ (F - C @ y[n:] - K @ y[:n])))

    n = M.shape[0]
    y0 = np.zeros(2 * n)
    y0[n:] = Minv @ G * (c_M * dT_ss / tau)  # the impulse at sunrise
    first = t <= t_sunset
    opts = dict(method="DOP853", rtol=1e-11, atol=1e-15)
    s1 = solve_ivp(rhs, (0.0, t_sunset), y0, t_eval=t[first], args=(0,), **opts)
    y1 = s1.y[:, -1].copy()
    y1[n:] += Minv @ G * (-c_M * dT_ss / tau)  # the impulse at sunset: ΔṀ_T = −c_M ΔT_ss / τ
    s2 = solve_ivp(rhs, (t_sunset, t[-1]), y1, t_eval=t[~first], args=(1,), **opts)
    Y = np.concatenate((s1.y, s2.y), axis=1).T
    return Y[:, :n], Y[:, n:]


@pytest.mark.parametrize("name", NAMES)
def test_exact_propagator_matches_tight_scipy_integration(name):
    p = params(name, appendage__N_modes=3)  # 3 modes keep the explicit scipy run short; the method is N-blind
    thermal, model = thermal_model(p), coupled_model(p)
    t_sunset, dt = 8.0, 0.05
    flux = FluxSchedule([0.0, 0.0, t_sunset, t_sunset], [0.0, S0, S0, 0.0])
    out = simulate(p, duration=20.0, dt=dt, flux=flux)
    X, Xd = reference_ivp(model, thermal, out["t"], t_sunset)
    tip = model.tip_qs(out["M_T"]) + X[:, 1:] @ model.modes.phi_tip
    k = np.flatnonzero(out["t"] != t_sunset)  # at t_sunset the ivp gives the left limit of Ẋ
    for got, want in ((out["theta"], X[:, 0]), (out["tip"], tip), (out["theta_dot"][k], Xd[k, 0])):
        assert_allclose(got, want, rtol=0, atol=1e-9 * np.abs(want).max())
    assert np.abs(out["H"]).max() < 1e-12


@pytest.mark.parametrize("name", NAMES)
def test_angular_momentum_conserved_over_600_s(name):
    out = simulate(params(name), duration=600.0, dt=0.01)
    assert np.abs(out["H"]).max() <= 1e-9
    assert np.abs(out["theta"]).max() > 1e-3  # the hub does move


def test_hub_torque_changes_angular_momentum_by_its_impulse():
    p = params("boom", sun__mode="dark")
    out = simulate(p, duration=50.0, dt=0.01, torque=lambda t: np.where(t < 20.0, 0.05, -0.02))
    H = np.where(out["t"] <= 20.0, 0.05 * out["t"], 1.0 - 0.02 * (out["t"] - 20.0))
    assert_allclose(out["H"], H, rtol=0, atol=1e-12)


def test_exact_propagator_is_independent_of_step():
    p = params("solar_panel")
    fine = simulate(p, duration=60.0, dt=0.01)
    coarse = simulate(p, duration=60.0, dt=0.25)
    for key in ("theta", "tip", "theta_dot", "T_TID", "dT"):
        assert_allclose(coarse[key], fine[key][::25], rtol=0, atol=1e-10 * np.abs(fine[key]).max())


def test_quasistatic_limit_tracks_eq15():
    """τ ≫ period: θ follows θ_qs = θ_ss(1 − e^{−t/τ}) (Eq 15–16) to 0.1 %.

    Single-mode estimate of the residual oscillation: θ_ss/√(1+(ωτ)²) ≈ 3e-4 θ_ss for τ = 5000 s.
    """
    base = params("boom")
    L_char = math.sqrt(5000.0 * base["thermal.k"] / (base["thermal.rho"] * base["thermal.c"]))
    p = params("boom", thermal__model="generic", thermal__L_char=L_char, thermal__dT_ss=11.0, thermal__M_Tss=0.8)
    tau = L_char**2 * p["thermal.rho"] * p["thermal.c"] / p["thermal.k"]
    _, R, L, rhoA, EI, m_tip = (p[k] for k in ("hub.I_hub", "hub.R_sc", "appendage.L", "appendage.rhoA",
                                              "appendage.EI", "appendage.m_tip"))
    I_sc = p["hub.I_hub"] + rhoA * ((R + L) ** 3 - R**3) / 3 + m_tip * (R + L) ** 2
    theta_ss = 0.8 / (2 * EI * I_sc) * (rhoA * (R * L**3 / 3 + L**4 / 4) + m_tip * (R * L**2 + L**3))  # Eq 16
    out = simulate(p, duration=3 * tau, dt=0.5)
    theta_qs = theta_ss * -np.expm1(-out["t"] / tau)  # Eq 15
    assert_allclose(out["theta_qs"], theta_qs, rtol=1e-10, atol=1e-15)
    assert np.abs(out["theta"] - theta_qs).max() <= 1e-3 * theta_ss
    # the same check fails for the paper's boom (τ = 22 s), where jitter is ~7 % of θ_ss
    fast = simulate(params("boom"), duration=100.0, dt=0.05)
    assert np.abs(fast["theta"] - fast["theta_qs"]).max() > 0.05 * coupled_model(params("boom")).theta_ss(
        thermal_model(params("boom")).c_M * 11.05)


@pytest.mark.parametrize("name", NAMES)
def test_central_difference_converges_at_second_order(name):
    p = params(name)
    exact = simulate(p, duration=40.0, dt=0.0025)
    errors, H = [], []
    for dt in (0.02, 0.01):
        cd = simulate(p, duration=40.0, dt=dt, method="central_difference")
        step = int(round(dt / 0.0025))
        errors.append(np.abs(cd["theta"] - exact["theta"][::step]).max() / np.abs(exact["theta"]).max())
        H.append(np.abs(cd["H"]).max())
    assert errors[0] / errors[1] > 3.5 and H[0] / H[1] > 3.5
    assert errors[1] < 2e-3


def test_central_difference_rejects_unstable_step():
    model = coupled_model(params("boom"))
    omega_max = math.sqrt(max(np.linalg.eigvals(np.linalg.solve(model.M, model.K)).real))
    with pytest.raises(ValueError, match="central difference"):
        CentralDifference(model, 2.1 / omega_max)


def test_plant_steps_like_batch_and_rejects_bad_flux():
    p = params("solar_panel")
    batch = simulate(p, duration=5.0, dt=0.01)
    plant = Plant(p, dt=0.01)
    plant.set_flux(S0)
    plant.step(250)
    state = plant.z.copy()
    for bad in (math.nan, -1.0, math.inf):
        with pytest.raises(ValueError):
            plant.set_flux(bad)
    with pytest.raises(ValueError):
        plant.set_torque(math.nan)
    assert np.array_equal(plant.z, state) and plant.S == S0
    plant.step(250)
    out = plant.outputs()
    assert out["t"] == 500 * 0.01
    for key in ("theta", "tip", "T_TID", "dT", "H"):
        assert_allclose(out[key], batch[key][-1], rtol=1e-12, atol=1e-15)
