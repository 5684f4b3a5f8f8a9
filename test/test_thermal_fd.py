"""Finite-difference thermal models against Eq 23, Eq 26–27, the slab series, energy, convergence and Radau."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.integrate import quad, solve_ivp
from scipy.optimize import fsolve

from thermal_attitude.model import params as P
from thermal_attitude.model.planar.presets import PRESETS, fd_start, thermal_model
from thermal_attitude.model.thermal.fd_boom import BoomTubeFD
from thermal_attitude.model.thermal.fd_panel import HoneycombPanelFD

S0 = 1367.0
SIGMA = 5.670374419e-8
PANEL = dict(t_core=9.525e-3, t_face=2.54e-4, rho=36.8, k=1.5, c=921.0, absorptivity=0.79, emissivity=0.81,
             emissivity_lower=0.86, alpha_cte=2.3e-5, EI=817.0)
BOOM = dict(R_tube=9.53e-3, h_wall=2.03e-4, rho=8026.0, k=16.6, c=502.0, absorptivity=0.30, emissivity=0.13,
            alpha_cte=1.69e-5, EI=84.0)


def fd_params(preset):
    kind = {"boom": "boom_tube_fd", "solar_panel": "honeycomb_panel_fd"}[preset]
    return P.validate({"thermal.model": kind}, base=P.validate(PRESETS[preset]))


def sunrise(model, dt, duration, T0=None):
    """ΔT at t_j = j dt for a sunrise at t = 0."""
    S = np.full(int(round(duration / dt)), S0)
    return np.arange(S.size + 1) * dt, model.delta_T(model.solve(S, dt, T0))


@pytest.mark.parametrize("n_core", [1, 4, 16])
@pytest.mark.parametrize("S", [300.0, S0, 4000.0])
def test_panel_steady_state_is_the_eq26_27_solution(n_core, S):
    """The core carries no source: its steady profile is linear and the faces satisfy Eq 26–27 at any grid."""
    a, eu, el, k, t = 0.79, 0.81, 0.86, 1.5, 9.525e-3

    def residual(T):
        Tu, Tl = T
        return [a * S - SIGMA * eu * Tu**4 - SIGMA * el * Tl**4, k * (Tu - Tl) / t - SIGMA * el * Tl**4]

    Tu, Tl = fsolve(residual, [300.0, 290.0], xtol=1e-14)
    panel = HoneycombPanelFD(**PANEL, n_core=n_core)
    assert_allclose(panel.face_temperatures(S), (Tu, Tl), rtol=1e-11)
    assert_allclose(panel.dT_steady(S), Tu - Tl, rtol=1e-8)
    T = panel.steady_state(S)
    assert_allclose(T, Tu + (Tl - Tu) * panel.y / t, rtol=1e-11)  # linear through the core


def test_preset_fd_models_and_their_time_constants():
    panel, boom = thermal_model(fd_params("solar_panel")), thermal_model(fd_params("boom"))
    assert isinstance(panel, HoneycombPanelFD) and isinstance(boom, BoomTubeFD)
    assert_allclose(panel.face_capacity, 2700.0 * 896.0 * 2.54e-4, rtol=1e-14)  # 6061-T6 defaults
    assert_allclose(panel.tau, 9.525e-3**2 * 36.8 * 921.0 / 1.5, rtol=1e-13)  # Eq 2
    assert_allclose(boom.tau, 9.53e-3**2 * 8026.0 * 502.0 / 16.6, rtol=1e-13)
    assert_allclose(boom.c_M, 84.0 * 1.69e-5 / (2 * 9.53e-3), rtol=1e-12)  # ½πE α h R² with E = EI/(πR³h)
    assert_allclose(panel.c_M, 817.0 * 2.3e-5 / (9.525e-3 + 2.54e-4), rtol=1e-13)  # Eq 28
    assert fd_start(fd_params("boom"), boom, 0.01)[0] * 0.01 == pytest.approx(0.88)  # tau/25 in whole dt


def test_panel_without_radiation_matches_the_slab_series():
    """No emission, massless faces: a slab heated by q at y = 0, insulated at y = L (Carslaw & Jaeger §3.3).

    ΔT(t) = T(0) − T(L) = qL/(2k) − (4qL/(kπ²)) Σ_{n odd} e^{−n²π²κt/L²} / n².
    """
    panel = HoneycombPanelFD(**{**PANEL, "emissivity": 0.0, "emissivity_lower": 0.0}, rho_face=0.0, n_core=64)
    q, L, kappa = 0.79 * S0, 9.525e-3, 1.5 / (36.8 * 921.0)
    t, dT = sunrise(panel, 0.002, 3.0)
    n = np.arange(1, 400, 2)[:, None]
    series = q * L / (2 * 1.5) - 4 * q * L / (1.5 * math.pi**2) * np.sum(
        np.exp(-(n**2) * math.pi**2 * kappa * t / L**2) / n**2, axis=0)
    scale = q * L / (2 * 1.5)
    assert np.max(np.abs(dT - series)[t >= 0.02]) < 1e-3 * scale
    assert_allclose(dT[-1], scale, rtol=1e-4)


def test_boom_without_radiation_cosine_mode_is_eq23_with_the_eq2_tau():
    """Conduction only: the cosine mode obeys ρch da₁/dt = −(kh/R²) a₁ + αS/2, i.e. Eq 23 with τ = R²ρc/k."""
    boom = BoomTubeFD(**{**BOOM, "emissivity": 0.0})
    tau = 9.53e-3**2 * 8026.0 * 502.0 / 16.6
    t, dT = sunrise(boom, tau / 400, 5 * tau)
    eq23 = 0.30 * S0 * tau / (8026.0 * 502.0 * 2.03e-4) * -np.expm1(-t / tau)
    assert np.max(np.abs(dT - eq23)) < 1e-3 * eq23[-1]


@pytest.mark.parametrize("preset", ["solar_panel", "boom"])
def test_halving_grid_and_step_changes_dT_by_less_than_a_thousandth(preset):
    """Sunrise then sunset (heating and cooling, from 200 K) at the default grid and step, and at half of both."""
    p = fd_params(preset)
    coarse = thermal_model(p)
    fine = thermal_model(P.validate({"thermal.fd_cells": 2 * coarse.n_cells if preset == "boom"
                                     else 2 * coarse.n_core}, base=p))
    dt = fd_start(p, coarse, p["sim.dt"])[0] * p["sim.dt"]
    runs, n_coarse = [], int(round(5 * coarse.tau / dt))
    for model, step, n_on in ((coarse, dt, n_coarse), (fine, dt / 2, 2 * n_coarse)):
        S = np.concatenate((np.full(n_on, S0), np.zeros(n_on)))
        runs.append(model.delta_T(model.solve(S, step)))
    coarse_dT, fine_dT = runs[0], runs[1][::2]
    assert np.max(np.abs(coarse_dT - fine_dT)) < 1e-3 * np.max(np.abs(fine_dT))


@pytest.mark.parametrize("model", [HoneycombPanelFD(**PANEL), BoomTubeFD(**BOOM),
                                   BoomTubeFD(**BOOM, emissivity_inner=0.6, n_cells=24)],
                         ids=["panel", "boom", "boom_inner_radiation"])
def test_energy_balance(model):
    """Absorbed = emitted + Δstored: each step of BDF2 (backward Euler first and after each flux jump) closes
    to solver tolerance, and the run's totals agree with the time integrals to the scheme's O(dt²)."""
    dt = model.tau / 100
    n = int(round(3 * model.tau / dt))
    S = np.concatenate((np.full(n, S0), np.zeros(n), np.full(n, 0.5 * S0)))
    T = model.solve(S, dt)
    E = model.stored(T)
    Q = np.array([np.sum(model.absorbed(s) - model.emitted(T_j)) for s, T_j in zip(S, T[1:], strict=True)])
    euler = np.concatenate(([True], S[1:] != S[:-1]))
    bdf2 = np.concatenate(([0.0], 1.5 * E[2:] - 2.0 * E[1:-1] + 0.5 * E[:-2]))
    change = np.where(euler, E[1:] - E[:-1], bdf2)
    scale = dt * np.max(np.abs(model.absorbed(S0)).sum())
    assert np.max(np.abs(change - dt * Q)) < 1e-8 * scale
    # time-continuous balance: the stored change against ∫(absorbed − emitted) dt by the trapezoid rule
    # (the flux is held over each step), agreeing to O(dt²)
    emitted = np.array([np.sum(model.emitted(T_j)) for T_j in T])
    absorbed = np.array([np.sum(model.absorbed(s)) for s in S])
    integral = dt * np.sum(absorbed - 0.5 * (emitted[1:] + emitted[:-1]))
    assert abs(E[-1] - E[0] - integral) < 1e-4 * dt * absorbed.sum()


def panel_rhs():
    """The panel's semi-discrete system written out again: face nodes with facesheet + half cell."""
    n_core = 16
    dy = PANEL["t_core"] / n_core
    rc = PANEL["rho"] * PANEL["c"]
    C = np.full(n_core + 1, rc * dy)
    C[0] = C[-1] = 2700.0 * 896.0 * PANEL["t_face"] + rc * dy / 2
    G = PANEL["k"] / dy

    def f(t, T):
        flux = np.zeros_like(T)
        flux[:-1] += G * (T[1:] - T[:-1])
        flux[1:] -= G * (T[1:] - T[:-1])
        flux[0] += 0.79 * S0 - 0.81 * SIGMA * T[0] ** 4
        flux[-1] -= 0.86 * SIGMA * T[-1] ** 4
        return flux / C

    return f, lambda T: T[0] - T[-1], n_core + 1


def boom_rhs(n, eps_inner=0.0):
    """The boom's ring written out again: the fourth-order stencil, the flux sampled at the nodes, the view
    factors by double quadrature of the 2-D kernel dF = ¼ sin(|φ − φ'|/2) dφ' over the nodes' arcs."""
    R, h, rho, k, c = BOOM["R_tube"], BOOM["h_wall"], BOOM["rho"], BOOM["k"], BOOM["c"]
    dphi = 2 * math.pi / n
    phi = np.arange(n) * dphi
    C = rho * c * h * R * dphi
    G = k * h / (R * dphi)
    Q = None
    if eps_inner:
        F = np.empty((n, n))
        for j in range(n):
            for i in range(n):
                d = (i - j) * dphi

                def inner(u, d=d):
                    return quad(lambda v: 0.25 * abs(math.sin((v - u) / 2)), d - dphi / 2, d + dphi / 2)[0]

                F[j, i] = quad(inner, -dphi / 2, dphi / 2)[0] / dphi
        Q = (np.eye(n) - F) @ np.linalg.inv(np.eye(n) - (1 - eps_inner) * F) * eps_inner

    def f(t, T):
        cond = G / 12 * (-np.roll(T, 2) + 16 * np.roll(T, 1) - 30 * T + 16 * np.roll(T, -1) - np.roll(T, -2))
        net = cond + 0.30 * S0 * R * dphi * np.maximum(0.0, np.cos(phi)) - 0.13 * SIGMA * T**4 * R * dphi
        if Q is not None:
            net -= R * dphi * Q @ (SIGMA * T**4)
        return net / C

    return f, lambda T: 4.0 / n * np.cos(phi) @ T, n


@pytest.mark.parametrize("case", ["panel", "boom", "boom_inner_radiation"])
def test_independent_radau_solution_agrees(case):
    if case == "panel":
        model, (f, out, n) = HoneycombPanelFD(**PANEL), panel_rhs()
    elif case == "boom":
        model, (f, out, n) = BoomTubeFD(**BOOM, n_cells=32), boom_rhs(32)
    else:
        model, (f, out, n) = BoomTubeFD(**BOOM, n_cells=12, emissivity_inner=0.6), boom_rhs(12, 0.6)
    dt = model.auto_dt(0.01)
    t, dT = sunrise(model, dt, 4 * model.tau)
    ref = solve_ivp(f, (0.0, t[-1]), np.full(n, 200.0), method="Radau", t_eval=t, rtol=1e-10, atol=1e-10)
    ref_dT = np.array([out(T) for T in ref.y.T])
    assert np.max(np.abs(dT - ref_dT)) < 2e-3 * np.max(ref_dT)  # the default step (τ/25): BDF2 with a BE start
    dT2 = model.delta_T(model.solve(np.full(4 * (t.size - 1), S0), dt / 4))  # BDF2: the gap shrinks 16×
    assert np.max(np.abs(dT2[::4] - ref_dT)) < 1e-4 * np.max(ref_dT)


@pytest.mark.parametrize("preset", ["solar_panel", "boom"])
def test_periodic_orbit_state_repeats_and_attracts(preset):
    p = P.validate({"thermal.fd_initial": "periodic_orbit", "sun.shadow": "cylindrical", "thermal.fd_dt": 1.0},
                   base=fd_params(preset))
    model = thermal_model(p)
    m, T_periodic = fd_start(p, model, 0.01)
    from thermal_attitude.model.flux import OrbitSun

    orbit = OrbitSun(500e3, 0.0, S0, 180.0, "cylindrical")
    steps = int(round(orbit.period / (m * 0.01)))
    S = np.array([orbit.flux(x) for x in np.arange(steps) * (orbit.period / steps)])
    T_end = model.solve(S, orbit.period / steps, T_periodic)[-1]
    assert np.max(np.abs(T_end - T_periodic)) < 1e-5
    start = model.uniform(200.0)  # orbits from 200 K come no farther, and end on it
    gaps = []
    for _ in range(3):
        start = model.solve(S, orbit.period / steps, start)[-1]
        gaps.append(np.max(np.abs(start - T_periodic)))
    assert gaps[2] <= gaps[1] + 1e-9 <= gaps[0] + 2e-9
    assert gaps[2] < 0.1 * np.max(np.abs(model.uniform(200.0) - T_periodic))


def test_bad_inputs_are_clear_errors():
    panel = HoneycombPanelFD(**PANEL)
    step = panel.stepper(0.05)
    for bad in (math.nan, -1.0, math.inf):
        with pytest.raises(ValueError, match="sun flux"):
            step.step(bad)
    with pytest.raises(ValueError, match="sun flux"):
        panel.solve(np.array([S0, math.nan]), 0.05)
    with pytest.raises(ValueError, match="initial temperatures"):
        panel.stepper(0.05, np.full(panel.n_nodes, -1.0))
    with pytest.raises(ValueError, match="step"):
        panel.stepper(0.0)
    with pytest.raises(ValueError, match="radiation switched off"):
        HoneycombPanelFD(**{**PANEL, "emissivity": 0.0, "emissivity_lower": 0.0}).dT_steady(S0)
    with pytest.raises(ValueError, match="fd_cells"):
        BoomTubeFD(**BOOM, n_cells=3)
    p = P.validate({"thermal.fd_dt": 0.015}, base=fd_params("boom"))
    with pytest.raises(ValueError, match="whole multiple"):
        fd_start(p, thermal_model(p), 0.01)
    with pytest.raises(ValueError, match="fd_T0"):
        P.validate({"thermal.fd_T0": 0.0})
