"""Coupled hub + appendage equations (Eq 8–20): matrices, quasistatic solution, frequencies, outputs."""

import math

import numpy as np
import pytest
from fe_reference import FEReference
from numpy.testing import assert_allclose
from scipy.integrate import quad

from thermal_attitude.model import params as P
from thermal_attitude.model.planar.coupled import boley_parameter, composite_inertia, dynamic_amplification
from thermal_attitude.model.planar.presets import PRESETS, coupled_model, thermal_model
from thermal_attitude.model.planar.simulate import simulate

NAMES = ["boom", "solar_panel"]


def params(name, **overrides):
    return P.validate({k.replace("__", "."): v for k, v in overrides.items()}, base=P.validate(PRESETS[name]))


def geometry(p):
    return p["hub.I_hub"], p["hub.R_sc"], p["appendage.L"], p["appendage.rhoA"], p["appendage.EI"], p["appendage.m_tip"]


@pytest.mark.parametrize("name", NAMES)
def test_composite_inertia_eq9(name):
    p = params(name)
    I_hub, R, L, rhoA, _, m_tip = geometry(p)
    integral, _ = quad(lambda x: rhoA * (R + x) ** 2, 0.0, L)
    model = coupled_model(p)
    assert_allclose(model.I_sc, I_hub + integral + m_tip * (R + L) ** 2, rtol=1e-13)
    assert model.I_sc == composite_inertia(model.hub, model.app)


@pytest.mark.parametrize("name", NAMES)
def test_quasistatic_angle_eq16_from_eq8(name):
    """Integrating Eq 8 twice with v = v_qs = −M_T x²/(2EI) (Eq 14) gives θ_qs I_sc = −∫ρA(R+x)v_qs − m(R+L)v_qs(L)."""
    p = params(name)
    _, R, L, rhoA, EI, m_tip = geometry(p)
    M_T = 0.8
    v_qs = lambda x: -M_T * x**2 / (2 * EI)  # noqa: E731
    integral, _ = quad(lambda x: rhoA * (R + x) * v_qs(x), 0.0, L)
    model = coupled_model(p)
    theta_qs = -(integral + m_tip * (R + L) * v_qs(L)) / model.I_sc
    assert_allclose(model.theta_ss(M_T), theta_qs, rtol=1e-13)
    bracket = rhoA * (R * L**3 / 3 + L**4 / 4) + m_tip * (R * L**2 + L**3)  # Eq 16 as printed
    assert_allclose(theta_qs, M_T * bracket / (2 * EI * model.I_sc), rtol=1e-13)
    assert_allclose(model.tip_qs(M_T), v_qs(L), rtol=1e-15)


@pytest.mark.parametrize("damping", ["modal", "distributed"])
@pytest.mark.parametrize("name", NAMES)
def test_matrices_eq18_eq19(name, damping):
    """Eq 18–19 by quadrature; C and D as printed (``distributed``) or as modal damping of ratio ζ (``modal``)."""
    p = params(name, appendage__damping=damping)
    _, R, L, rhoA, EI, m_tip = geometry(p)
    model = coupled_model(p)
    modes, n = model.modes, model.n_dof
    kinetic = rhoA * L + m_tip * modes.phi_tip**2
    M = model.M
    assert_allclose(M, M.T, rtol=0, atol=1e-14 * np.abs(M).max())
    assert np.all(np.linalg.eigvalsh(M) > 0)
    for i in range(model.app.N):
        b, _ = quad(lambda x, i=i: rhoA * (R + x) * modes.phi([x])[i, 0], 0.0, L, limit=200, epsrel=1e-13)
        assert_allclose(M[0, 1 + i], b + m_tip * (R + L) * modes.phi_tip[i], rtol=1e-10)
        x2, _ = quad(lambda x, i=i: x**2 * modes.phi([x])[i, 0], 0.0, L, limit=200, epsrel=1e-13)
        assert_allclose(model.G[1 + i], (rhoA * x2 + m_tip * L**2 * modes.phi_tip[i]) / (2 * EI), rtol=1e-10)
        two_zeta_omega = 2 * p["appendage.zeta"] * modes.omega[i]
        if damping == "distributed":  # Eq 7 and Eq 19 as printed: c_n = 2ζω_nρA on ∫φ_n² = L and on v̇_qs
            assert_allclose(model.D[1 + i], two_zeta_omega * rhoA * x2 / (2 * EI), rtol=1e-10)
            assert_allclose(model.C[1 + i, 1 + i], two_zeta_omega * rhoA * L, rtol=1e-12)
        else:  # 2ζω_n on the modal mass, and on the modal projection of v̇_qs, tip mass included
            assert_allclose(model.D[1 + i], two_zeta_omega * (rhoA * x2 + m_tip * L**2 * modes.phi_tip[i]) / (2 * EI),
                            rtol=1e-10)
            assert_allclose(model.C[1 + i, 1 + i], two_zeta_omega * kinetic[i], rtol=1e-12)
    assert np.count_nonzero(model.C - np.diag(np.diag(model.C))) == 0
    # mass-orthogonal fixed-base modes: M_qq and K diagonal, K_nn = ω_n² M_nn (the stated diagonal K of Eq 20)
    assert_allclose(M[1:, 1:], np.diag(kinetic), rtol=1e-12, atol=1e-12 * kinetic.max())
    K_expected = np.zeros((n, n))
    K_expected[1:, 1:] = np.diag(modes.omega**2 * kinetic)
    assert_allclose(model.K, K_expected, rtol=1e-10, atol=1e-10 * K_expected.max())
    assert model.G[0] == model.g and model.D[0] == 0.0


@pytest.mark.parametrize("name", NAMES)
def test_system_frequencies_match_fe(name):
    p = params(name)
    names = ("I_hub", "R_sc", "L", "rhoA", "EI", "m_tip")
    fe = FEReference.build(**dict(zip(names, geometry(p), strict=True)), n_el=40)
    model = coupled_model(params(name, appendage__N_modes=10))
    # the fundamental: Hermite error ~h⁴ ≪ 1e-8 at 40 elements; the next two to the FE's own accuracy
    assert_allclose(model.system_frequencies[0] * 2 * math.pi, fe.system_frequencies()[0], rtol=1e-8)
    assert_allclose(model.system_frequencies[:3] * 2 * math.pi, fe.system_frequencies()[:3], rtol=3e-6)


def test_system_frequency_approaches_fixed_base_from_above():
    """The paper's Fig 6 trend: as I_hub grows the unconstrained frequency decreases to the fixed-base one."""
    f = [coupled_model(params("boom", hub__I_hub=I)).f_system for I in (125.0, 1250.0, 12500.0, 1e7)]
    f_fixed = coupled_model(params("boom")).f_fixed_base
    assert f[0] > f[1] > f[2] > f[3] > f_fixed
    assert_allclose(f[3], f_fixed, rtol=1e-5)


def test_boley_parameter_eq21():
    assert_allclose(boley_parameter(22.02, 0.096), math.sqrt(22.02 / (1 / 0.096)), rtol=1e-15)
    assert_allclose(dynamic_amplification(1.45), 1 + 1 / math.sqrt(1 + 1.45**2), rtol=1e-15)  # Eq 22 as printed


@pytest.mark.parametrize("name", NAMES)
def test_velocity_jump_keeps_physical_velocity_continuous(name):
    """At the flux step the exact θ̇(0+) is 0 (the FE model, loaded by M_T itself, starts at rest).

    The modal impulse response M ΔẊ = G ΔṀ_T projects the jump of v̇_qs onto the modes; the
    residual θ̇(0+) must vanish as N grows, like λ_N^−4 (roughly 16× per doubling of N).
    """
    th = thermal_model(params(name))
    jumps = [abs(coupled_model(params(name, appendage__N_modes=N)).velocity_jump(th.dT_steady(1367.0))[0])
             for N in (5, 10, 20, 40)]
    assert all(a / b > 8.0 for a, b in zip(jumps[:-1], jumps[1:], strict=True))
    model = coupled_model(params(name, appendage__N_modes=20))
    dX = model.velocity_jump(th.dT_steady(1367.0))
    # total angular momentum unchanged by the impulse: I_sc Δθ̇ + b·Δq̇ − g ΔṀ_T = 0
    dMT = th.c_M * th.dT_steady(1367.0) / th.tau
    assert_allclose(model.M[0] @ dX, model.g * dMT, rtol=1e-12)


def test_twenty_modes_well_conditioned():
    model = coupled_model(params("boom", appendage__N_modes=20))
    assert np.linalg.cond(model.M) < 1e4
    assert np.all(np.diff(model.system_frequencies) > 0)


@pytest.mark.parametrize("name", NAMES)
def test_outputs_consistent_with_definitions(name):
    p = params(name)
    model = coupled_model(p)
    out = simulate(p, duration=20.0, dt=1e-3)
    # T_TID (Eq 10) = I_sc θ̈ (Eq 8): compare with a central difference of the θ̇ output
    dtheta = (out["theta_dot"][2:] - out["theta_dot"][:-2]) / 2e-3
    scale = np.abs(out["T_TID"]).max()
    assert_allclose(model.I_sc * dtheta[10:], out["T_TID"][1:-1][10:], rtol=0, atol=2e-4 * scale)
    # θ̇ is the derivative of θ
    dth = (out["theta"][2:] - out["theta"][:-2]) / 2e-3
    assert_allclose(dth, out["theta_dot"][1:-1], rtol=0, atol=1e-5 * np.abs(out["theta_dot"]).max())


@pytest.mark.parametrize("name", NAMES)
def test_angular_momentum_output_is_eq5(name):
    """H = ∂T/∂θ̇ (Eq 5) rebuilt from the deflection rate v̇ = v̇_qs + Σ q̇_n φ_n by quadrature."""
    from thermal_attitude.model.planar.plant import Plant

    p = params(name)
    plant = Plant(p, dt=0.01)
    plant.set_flux(1367.0)
    plant.set_torque(0.3)  # a hub torque makes H non-zero: H(t) = 0.3 t
    plant.step(537)
    out = plant.outputs()
    model, z = plant.model, plant.z
    _, R, L, rhoA, EI, m_tip = geometry(p)
    o = model.outputs(z, plant._w)
    M_T_dot = model.c_M * (plant.thermal.dT_steady(1367.0) - o["dT"]) / model.tau

    def v_dot(x):
        return -M_T_dot * x**2 / (2 * EI) + o["q_dot"] @ model.modes.phi([x])[:, 0]

    integral, _ = quad(lambda x: rhoA * (R + x) * v_dot(x), 0.0, L, limit=200, epsrel=1e-12)
    H = model.I_sc * out["theta_dot"] + integral + m_tip * (R + L) * v_dot(L)
    assert_allclose(H, out["H"], rtol=1e-9)
    assert_allclose(out["H"], 0.3 * plant.t, rtol=1e-10)
    assert_allclose(plant.shape([L])[0], out["tip"], rtol=1e-13)


@pytest.mark.parametrize("name", NAMES)
def test_peak_attitude_follows_single_mode_amplification(name):
    """One mode driven by M_T = M_Tss(1 − e^{−t/τ}) peaks at 1 + 1/√(1 + (ωτ)²) times its static value.

    The attitude response is dominated by the fundamental system mode, so its peak ratio
    max θ / θ_ss follows that closed form with ω = 2π f_system (the paper's Eq 22 with B² = τ/t_s
    does not: it gives 1.57 for the boom and 1.83 for the panel).  The closed form is for an undamped mode, so
    ζ = 0 (with the preset's modal ζ = 0.001 the boom's first mode loses 7 % of its swing in 120 s); the higher
    modes, undamped too, then move the peak by up to 0.65 % (the panel: 1.3157 against 1.3073).
    """
    p = params(name, appendage__zeta=0.0)
    model = coupled_model(p)
    th = thermal_model(p)
    out = simulate(p, duration=120.0, dt=0.005)
    ratio = out["theta"].max() / model.theta_ss(th.c_M * th.dT_steady(1367.0))
    wt = 2 * math.pi * model.f_system * th.tau
    assert_allclose(ratio, 1 + 1 / math.sqrt(1 + wt**2), rtol=7e-3)
