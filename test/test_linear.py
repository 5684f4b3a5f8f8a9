"""The linear export: step response, poles, low-frequency limit, zeros, the panel's slope, the discrete pair."""

import math
import subprocess
import sys

import numpy as np
import pytest
import scipy.linalg as sl
from fe_reference import FEReference
from numpy.testing import assert_allclose
from scipy import signal
from scipy.optimize import brentq

from thermal_attitude.model import params as P
from thermal_attitude.model.beam import frequency_function
from thermal_attitude.model.linear import dT_steady_slope, linearize, to_scipy
from thermal_attitude.model.planar.presets import PRESETS, thermal_model
from thermal_attitude.model.planar.simulate import simulate

NAMES = ["boom", "solar_panel"]


def params(name, **overrides):
    return P.validate({k.replace("__", "."): v for k, v in overrides.items()}, base=P.validate(PRESETS[name]))


def lti_sunrise(lin, t, S):
    """Outputs of the continuous export for the flux S held from t = 0, from x = 0, by scipy's lsim."""
    U = np.column_stack((np.full_like(t, S), np.zeros_like(t)))
    _, y, _ = signal.lsim(to_scipy(lin), U, t)
    return y


@pytest.mark.parametrize("damping", ["modal", "distributed"])
def test_boom_step_response_equals_simulate_including_the_impulse(damping):
    """Boom: ΔT_ss ∝ S, so the export from x = 0 with S = S0 is the sunrise of the batch simulator itself."""
    p = params("boom", sim__duration=120.0, appendage__damping=damping)
    lin = linearize(p)  # about S_OP = S0; for the boom the matrices hold in absolute variables
    out = simulate(p)
    y = lti_sunrise(lin, out["t"], p["thermal.S0"])
    for i, name in enumerate(lin.outputs):
        ref = out[name]
        assert_allclose(y[:, i], ref, rtol=0, atol=1e-9 * np.max(np.abs(ref)), err_msg=name)
    k = lin.outputs.index("theta_dot")
    assert out["theta_dot"][0] != 0.0  # the flux step kicks the hub at t = 0+ (the M̈_T impulse) ...
    assert y[0, k] == pytest.approx(out["theta_dot"][0], rel=1e-12)  # ... carried by the feedthrough D
    assert np.max(np.abs(y[:, lin.outputs.index("H")])) < 1e-12 * lin.I_sc * np.max(np.abs(y[:, k]))  # dH/dt = u = 0


def test_boom_export_is_independent_of_the_operating_flux():
    a, b = linearize(params("boom"), S_op=0.0), linearize(params("boom"), S_op=2000.0)
    assert_allclose(a.B, b.B, rtol=1e-14)
    assert_allclose(b.y_op, b.C @ b.x_op + b.D @ b.u_op, rtol=1e-12, atol=1e-18)  # absolute variables hold


def test_panel_sunrise_is_the_step_response_scaled_by_the_secant_over_the_slope():
    """Panel: the plant is linear in ΔT_target, so the sunrise is the export's step scaled by ΔT_ss(S0)/(k S0)."""
    p = params("solar_panel", sim__duration=60.0)
    lin = linearize(p)
    S0 = p["thermal.S0"]
    out = simulate(p)
    scale = thermal_model(p).dT_steady(S0) / (lin.dT_target_slope[0] * S0)
    assert abs(scale - 1.0) > 1e-3  # the nonlinearity is visible at full sun
    y = lti_sunrise(lin, out["t"], S0) * scale
    for i, name in enumerate(lin.outputs):
        assert_allclose(y[:, i], out[name], rtol=0, atol=1e-9 * np.max(np.abs(out[name])), err_msg=name)


def central_difference(f, S, h):
    """Richardson-extrapolated central difference, O(h⁴); h large enough that the face-temperature
    cancellation in ΔT = T_u − T_l stays below the truncation error."""
    d = [(f(S + k) - f(S - k)) / (2 * k) for k in (h, h / 2)]
    return (4 * d[1] - d[0]) / 3


@pytest.mark.parametrize("S_op", [1e-2, 100.0, 1367.0, 5000.0])
def test_panel_slope_is_the_derivative_of_the_nonlinear_face_balance(S_op):
    th = thermal_model(params("solar_panel"))
    fd = central_difference(th.dT_steady, S_op, 0.05 * S_op)
    assert dT_steady_slope(th, S_op) == pytest.approx(fd, rel=1e-8)
    assert dT_steady_slope(th, S_op) != pytest.approx(th.dT_steady(S_op) / S_op, rel=1e-8)  # not the secant


def test_panel_slope_at_zero_flux_is_the_one_sided_limit():
    th = thermal_model(params("solar_panel"))
    h = 1e-6
    fd = (4 * th.dT_steady(h) - th.dT_steady(2 * h) - 3 * th.dT_steady(0.0)) / (2 * h)  # second order, one-sided
    assert dT_steady_slope(th, 0.0) == pytest.approx(fd, rel=1e-5)


def test_boom_slope_is_eq23():
    th = thermal_model(params("boom"))
    assert dT_steady_slope(th, 700.0) == pytest.approx(th.absorptivity * th.tau / (th.rho * th.c * th.h_wall),
                                                        rel=1e-14)


def quadratic_eigenvalues(lin_params):
    """Roots of det(M s² + C s + K) = 0 from the companion pencil of Eq 20 (not from the export)."""
    from thermal_attitude.model.planar.presets import coupled_model

    m = coupled_model(lin_params)
    n = m.n_dof
    Z, I = np.zeros((n, n)), np.eye(n)
    return sl.eigvals(np.block([[Z, I], [-m.K, -m.C]]), np.block([[I, Z], [Z, m.M]])), m.tau


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("zeta", [0.0, 0.001])
def test_poles_are_the_coupled_eigenvalues(name, zeta):
    p = params(name, appendage__zeta=zeta)
    lin = linearize(p)
    poles = np.linalg.eigvals(lin.A)
    lam, tau = quadratic_eigenvalues(p)
    expected = np.concatenate((lam, [-1.0 / tau]))
    scale = np.max(np.abs(expected))
    for s in expected:  # each coupled eigenvalue is a pole (the rigid-body double zero included)
        assert np.min(np.abs(poles - s)) < 1e-9 * scale
    assert poles.size == expected.size
    f = np.sort(np.abs(poles[poles.imag > 0])) / (2 * math.pi)
    assert_allclose(f, lin.f_system, rtol=1e-9)
    assert np.all(poles.real <= 1e-12 * scale)


@pytest.mark.parametrize("name", NAMES)
def test_torque_to_attitude_is_the_rigid_double_integrator_at_low_frequency(name):
    lin = linearize(params(name))
    A, B, C, _ = lin.channel("u", "theta")
    w = 2 * math.pi * lin.f_system[0] * np.array([1e-2, 1e-3, 1e-4])
    G = np.array([(C @ np.linalg.solve(1j * wk * np.eye(A.shape[0]) - A, B)).item() for wk in w])
    err = np.abs(G * lin.I_sc * (1j * w) ** 2 - 1.0)
    assert err[-1] < 1e-7
    assert_allclose(err[1:] / err[:-1], 1e-2, rtol=0.05)  # the gap closes as ω²


def test_frequency_response_is_the_sum_over_the_poles():
    """G(s) = Σ (C vᵢ)(wᵢᵀ B)/(s − λᵢ) + D from the eigendecomposition of A over the flexible and thermal poles."""
    lin = linearize(params("boom", appendage__zeta=0.002), S_op=0.0)
    f = np.array([0.01, 0.3, 2.0, 7.0])
    s = 2j * math.pi * f
    for inp, out in [("S", "theta"), ("S", "theta_dot"), ("S", "T_TID"), ("u", "T_TID"), ("u", "tip")]:
        A, B, C, D = lin.channel(inp, out)
        lam, V = np.linalg.eig(A)
        r = (C @ V)[0] * np.linalg.solve(V, B)[:, 0]
        flexible = np.abs(lam) > 1e-9  # the rigid double pole (a Jordan block) is not seen by these channels
        G = (r[flexible] / (s[:, None] - lam[flexible])).sum(axis=1) + D[0, 0]
        assert_allclose(lin.frequency_response(inp, out, f), G, rtol=1e-8, err_msg=f"{inp}->{out}")


def fixed_base_hz(p, N):
    """Cantilever frequencies from the frequency equation, bracketed near (2n − 1)π/2, by brentq here."""
    L, rhoA, EI = p["appendage.L"], p["appendage.rhoA"], p["appendage.EI"]
    mu = p["appendage.m_tip"] / (rhoA * L)
    lam = []
    for n in range(1, N + 1):  # the n-th root is the one sign change in ((n − 1)π, nπ)
        lam.append(brentq(frequency_function, max((n - 1) * math.pi, 1e-6), n * math.pi, args=(mu,), xtol=1e-15,
                          rtol=1e-15))
    return np.array(lam) ** 2 * math.sqrt(EI / (rhoA * L**4)) / (2 * math.pi)


def invariant_zeros(A, B, C, D):
    """Finite generalised eigenvalues of the Rosenbrock pencil [[A − sI, B], [C, D]]."""
    n = A.shape[0]
    E = np.zeros((n + 1, n + 1))
    E[:n, :n] = np.eye(n)
    z = sl.eigvals(np.block([[A, B], [C, D]]), E)
    return z[np.isfinite(z)]


@pytest.mark.parametrize("name", NAMES)
def test_collocated_zeros_are_the_fixed_base_frequencies(name):
    """u → θ: holding the hub still leaves the clamped beam, so the zeros are its modes (and the thermal pole)."""
    p = params(name)
    lin = linearize(p)
    z = invariant_zeros(*lin.channel("u", "theta"))
    thermal_pole = -1.0 / thermal_model(p).tau  # ΔT is not reached by u: an input-decoupling zero
    assert np.min(np.abs(z - thermal_pole)) < 1e-9 * abs(thermal_pole)
    flexible = z[np.abs(z - thermal_pole) > 1e-6 * abs(thermal_pole)]
    f = np.sort(np.abs(flexible[flexible.imag > 0])) / (2 * math.pi)
    N = p["appendage.N_modes"]
    assert flexible.size == 2 * N
    assert_allclose(f, fixed_base_hz(p, N), rtol=1e-6)
    fe = FEReference.build(I_hub=p["hub.I_hub"], R_sc=p["hub.R_sc"], L=p["appendage.L"], rhoA=p["appendage.rhoA"],
                           EI=p["appendage.EI"], m_tip=p["appendage.m_tip"], n_el=120)
    assert_allclose(f[:3], fe.fixed_base_frequencies()[:3] / (2 * math.pi), rtol=1e-6)
    assert np.all(f < lin.f_system)  # zeros interlace below the poles (collocated pair)
    assert np.all(f[1:] > lin.f_system[:-1])


@pytest.mark.parametrize("name", NAMES)
def test_discrete_pair_is_the_zero_order_hold_and_steps_like_simulate(name):
    p = params(name, sim__duration=30.0, sim__dt=0.05)
    lin = linearize(p, S_op=0.0)
    Ad, Bd, *_ = signal.cont2discrete((lin.A, lin.B, lin.C, lin.D), lin.dt, method="zoh")
    assert_allclose(lin.Ad, Ad, rtol=0, atol=1e-12)
    assert_allclose(lin.Bd, Bd, rtol=0, atol=1e-12 * np.max(np.abs(Bd)))
    t = np.arange(601) * 0.05
    u = 0.02 * np.sin(0.7 * t)
    out = simulate(p, flux=lambda s: np.full_like(s, 0.0), torque=lambda s: 0.02 * np.sin(0.7 * s))
    _, y, _ = signal.dlsim(to_scipy(lin, discrete=True), np.column_stack((0 * t, u)), t)
    for i, name_out in enumerate(lin.outputs):
        ref = out[name_out]
        assert_allclose(y[:, i], ref, rtol=0, atol=1e-9 * max(np.max(np.abs(ref)), 1e-300), err_msg=name_out)
    assert out["H"][-1] == pytest.approx(0.05 * np.sum(u[:-1]), rel=1e-9)  # dH/dt = u, held per step


def test_names_units_and_operating_point():
    p = params("solar_panel")
    lin = linearize(p, S_op=800.0)
    n = 2 * (p["appendage.N_modes"] + 1) + 1
    assert lin.A.shape == (n, n) and lin.B.shape == (n, 2) and lin.C.shape == (8, n) and lin.D.shape == (8, 2)
    assert len(lin.states) == len(lin.state_units) == n
    assert lin.inputs == ("S", "u") and lin.input_units == ("W/m^2", "N m")
    for name in ("theta", "theta_dot", "T_TID", "tip", "dT", "M_T"):
        assert name in lin.outputs
    assert dict(zip(lin.outputs, lin.output_units, strict=True))["T_TID"] == "N m"
    dT_op = thermal_model(p).dT_steady(800.0)
    x_dot = lin.A @ lin.x_op + lin.B[:, 0] / lin.dT_target_slope[0] * dT_op  # B's flux column is ∂ż/∂ΔT_target × slope
    assert_allclose(x_dot, 0.0, atol=1e-15)  # an equilibrium with S_OP held
    y = dict(zip(lin.outputs, lin.y_op, strict=True))
    assert y["dT"] == dT_op and y["M_T"] == pytest.approx(thermal_model(p).c_M * dT_op, rel=1e-15)
    assert [y["theta"], y["theta_dot"], y["T_TID"], y["H"]] == pytest.approx([0.0] * 4, abs=1e-18)  # at rest
    assert y["tip"] == pytest.approx(-y["M_T"] * p["appendage.L"] ** 2 / (2 * p["appendage.EI"]), rel=1e-12)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -1.0])
def test_bad_operating_flux_is_rejected(bad):
    with pytest.raises(ValueError, match="S_OP"):
        linearize(params("boom"), S_op=bad)


def test_core_needs_no_python_control(tmp_path):
    """With python-control absent, the export, the scipy system and the files work; only to_control needs it."""
    code = """
import sys
sys.modules["control"] = None  # import control now raises ImportError
from thermal_attitude.model import params as P
from thermal_attitude.model.linear import linearize, save, to_control, to_scipy
lin = linearize(P.validate({}))
to_scipy(lin)
save(lin, sys.argv[1])
try:
    to_control(lin)
except ImportError:
    print("no control")
"""
    r = subprocess.run([sys.executable, "-c", code, str(tmp_path / "p.npz")], capture_output=True, text=True,
                       check=False)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "no control" and (tmp_path / "p.npz").stat().st_size > 0
