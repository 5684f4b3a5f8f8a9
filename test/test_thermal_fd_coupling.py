"""One-way coupling of the FD thermal models: first-order hold, batch vs Plant, sweeps, conservation."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.integrate import solve_ivp

from thermal_attitude.model import params as P
from thermal_attitude.model.flux import FluxSchedule
from thermal_attitude.model.planar.assembly import lag_target
from thermal_attitude.model.planar.coupled import SCALAR_OUTPUTS, CoupledModel
from thermal_attitude.model.planar.plant import Plant
from thermal_attitude.model.planar.presets import PRESETS, coupled_model, thermal_model
from thermal_attitude.model.planar.propagate import ExactPropagator
from thermal_attitude.model.planar.simulate import simulate
from thermal_attitude.studies import sweep

S0 = 1367.0
FD = {"boom": "boom_tube_fd", "solar_panel": "honeycomb_panel_fd"}


def params(preset, fd=True, **overrides):
    base = P.validate(PRESETS[preset])
    extra = {"thermal.model": FD[preset]} if fd else {}
    return P.validate({**extra, **{k.replace("__", "."): v for k, v in overrides.items()}}, base=base)


def scale_of(values):
    return np.max(np.abs(values))


def test_first_order_hold_with_held_inputs_is_the_zero_order_hold_propagator():
    p = params("boom", fd=False)
    model = coupled_model(p)
    prop = ExactPropagator(model, 0.01)
    K = 3000
    k = np.arange(K)
    W = np.column_stack((np.where((k >= 100) & (k < 2000), 11.05, 0.0), np.where(k >= 1500, 0.02, 0.0)))
    z0 = prop.initial_state()
    Z_zoh = prop.run(z0, W)
    knots = np.flatnonzero(np.concatenate(([True], np.any(W[1:] != W[:-1], axis=1))))
    Z_foh = prop.run_ramps(z0, knots, W[knots], np.zeros((knots.size, 2)), K)
    assert np.max(np.abs(Z_foh - Z_zoh), axis=0) == pytest.approx(0.0, abs=1e-10 * scale_of(Z_zoh))
    zr = np.concatenate((z0, W[0], [0.0, 0.0]))
    for j in range(200):  # the one-step form the Plant uses
        zr[model.n_state : model.n_state + 2] = W[j]
        zr = prop.step_ramp(zr)
    assert_allclose(zr[: model.n_state], Z_zoh[200], rtol=0, atol=1e-12 * scale_of(Z_zoh[:201]))


def piecewise_linear_reference(model, t_knots, dT_knots, t_eval):
    """Eq 20 by DOP853 for M_T = c_M ΔT, ΔT linear between knots (from rest, ΔT(0) = dT_knots[0]).

    Between knots M̈_T = 0 and Ṁ_T = c_M s_j; at each knot Ṁ_T jumps, and M ΔẊ = G ΔṀ_T (the impulse of M̈_T).
    """
    M, C, K, G, D = model.M, model.C, model.K, model.G, model.D
    Minv = np.linalg.inv(M)
    n = M.shape[0]
    slopes = model.c_M * np.diff(dT_knots) / np.diff(t_knots)
    y = np.zeros(2 * n)
    out, prev = [], 0.0
    for j, Md in enumerate(slopes):
        y[n:] += Minv @ G * (Md - prev)
        prev = Md
        seg = t_eval[(t_eval >= t_knots[j] - 1e-9) & (t_eval < t_knots[j + 1] - 1e-9)]
        sol = solve_ivp(lambda s, x, Md=Md: np.concatenate((x[n:], Minv @ (D * Md - C @ x[n:] - K @ x[:n]))),
                        (t_knots[j], t_knots[j + 1]), y, t_eval=np.append(seg, t_knots[j + 1]), method="DOP853",
                        rtol=1e-11, atol=1e-16)
        out.append(sol.y[0, :-1])
        y = sol.y[:, -1]
    return np.concatenate(out + [y[:1]])  # t_eval ends at the last knot


@pytest.mark.parametrize("preset", ["boom", "solar_panel"])
def test_first_order_hold_is_exact_for_a_piecewise_linear_thermal_moment(preset):
    """θ(t) from the FOH path equals an independent integration of Eq 20 with M_T piecewise linear."""
    p = params(preset, fd=False)
    model, dt, m = coupled_model(p), 0.01, 37
    prop = ExactPropagator(model, dt)
    rng = np.random.default_rng(4)
    J = 12
    dT = np.concatenate(([0.0], np.cumsum(rng.normal(0.2, 0.3, J))))
    slope = np.diff(dT) / (m * dt)
    knots = np.arange(J) * m
    W = np.column_stack((lag_target(dT[:-1], slope, model.tau, 0.0), np.zeros(J)))
    z0 = prop.initial_state()
    Z = prop.run_ramps(z0, knots, W, np.column_stack((slope, np.zeros(J))), J * m)
    t = np.arange(J * m + 1) * dt
    assert_allclose(Z[::m, -1], dT, rtol=0, atol=1e-12 * scale_of(dT))  # the lag state follows ΔT
    theta = piecewise_linear_reference(model, np.arange(J + 1) * m * dt, dT, t)
    assert np.max(np.abs(Z[:, 0] - theta)) < 1e-8 * scale_of(theta)


def test_the_lag_models_delta_T_through_the_first_order_hold_converges_to_todays_run():
    """The lag's ΔT is exponential, not piecewise linear: fed through the FOH path at thermal steps of m dt, θ
    approaches the zero-order-hold lag run at second order in m dt (the interpolation error of ΔT)."""
    p = params("solar_panel", fd=False)
    lag = simulate(p, duration=60.0, dt=0.01)
    model = coupled_model(p)
    prop = ExactPropagator(model, 0.01)
    errors = []
    for m in (20, 10, 5):
        t_j = np.arange(0, 6000 + m, m) * 0.01
        dT = lag["dT"][-1] * -np.expm1(-t_j / model.tau)  # Eq 1 at the knots
        slope = np.diff(dT) / (m * 0.01)
        J = 6000 // m
        W = np.column_stack((lag_target(dT[:J], slope[:J], model.tau, 0.0), np.zeros(J)))
        Z = prop.run_ramps(prop.initial_state(), np.arange(J) * m, W, np.column_stack((slope[:J], np.zeros(J))),
                           6000)
        errors.append(np.max(np.abs(Z[:, 0] - lag["theta"])) / scale_of(lag["theta"]))
    assert errors[0] / errors[1] > 3.5 and errors[1] / errors[2] > 3.5
    assert errors[2] < 1e-3


def test_the_response_does_not_depend_on_the_conversion_time_constant():
    """The lag's τ only converts ΔT(t) into held targets: any τ gives the same structure response."""
    p = params("boom")
    plant = Plant(p)
    m, J = plant.fd_steps, 180
    out = simulate(p, duration=m * J * 0.01, dt=0.01)
    base = coupled_model(p)
    other = CoupledModel.build(base.hub, base.app, 3.7, base.c_M)
    prop = ExactPropagator(other, 0.01)
    dT = out["dT"][::m]
    slope = np.diff(dT) / (m * 0.01)
    W = np.column_stack((lag_target(dT[:J], slope, 3.7, 0.0), np.zeros(J)))
    z0 = prop.initial_state()
    z0[-1] = dT[0]
    Z = prop.run_ramps(z0, np.arange(J) * m, W, np.column_stack((slope, np.zeros(J))), J * m)
    assert np.max(np.abs(Z[:, 0] - out["theta"])) < 1e-9 * scale_of(out["theta"])


@pytest.mark.parametrize("preset", ["boom", "solar_panel"])
def test_plant_steps_the_fd_model_like_the_batch_run(preset):
    """Flux changes on and between thermal boundaries, a torque step: every output agrees to round-off."""
    p = params(preset, sim__dt=0.01)
    plant = Plant(p)
    m, K = plant.fd_steps, 20 * plant.fd_steps
    on, off, ramp, again = 3 * m * 0.01, (7 * m + 3) * 0.01, 2.5 * m * 0.01, (12 * m + 1) * 0.01
    # sunrise on a thermal boundary; a sunset ramp from between boundaries; a jump to 0.6 S0 between them
    flux = FluxSchedule([on, on, off, off + ramp, again, again], [0.0, S0, S0, 0.0, 0.0, 0.6 * S0])
    torque = FluxSchedule([0.0, 5 * m * 0.01, 5 * m * 0.01], [0.0, 0.0, 0.03])
    batch = simulate(p, duration=K * 0.01, dt=0.01, flux=flux, torque=torque)
    rows = []
    for k in range(K + 1):
        S, u = float(flux(k * 0.01)), float(torque(k * 0.01))
        if S != plant.S:
            plant.set_flux(S)
        plant.set_torque(u)
        rows.append(plant.outputs())
        plant.step()
    for key in SCALAR_OUTPUTS:
        ours = np.array([r[key] for r in rows])
        assert np.max(np.abs(ours - batch[key])) <= 1e-9 * scale_of(batch[key]) + 1e-300, key
    assert scale_of(batch["dT"]) > 0.5


def test_fd_runs_carry_the_fd_delta_T_and_keep_angular_momentum_zero():
    p = params("boom")
    plant = Plant(p)
    m = plant.fd_steps
    out = simulate(p, duration=400 * m * 0.01, dt=0.01)
    th, model = thermal_model(p), coupled_model(p)
    own = th.delta_T(th.solve(np.full(400, S0), m * 0.01))  # the thermal model on its own
    assert_allclose(out["dT"][::m], own, rtol=0, atol=1e-12 * scale_of(own))
    assert_allclose(out["M_T"], th.c_M * out["dT"], rtol=1e-13)
    assert scale_of(out["H"]) < 1e-12 * model.I_sc * scale_of(out["theta_dot"])
    # the steady state: the mean temperature takes hours to settle, and ΔT with it
    late = simulate(p, duration=4e4, dt=2.0)
    assert_allclose(late["dT"][-1], th.dT_steady(S0), rtol=1e-6)
    assert late["dT"][int(600 / 2.0)] > 1.02 * th.dT_steady(S0)


def test_sweeps_run_the_fd_model():
    """evaluate_point calls simulate: with an FD model its θ_ss comes from the FD steady ΔT and the run follows it."""
    fd, lag = params("boom"), params("boom", fd=False)
    m_fd, m_lag = sweep.evaluate_point(fd, 300.0, 0.01), sweep.evaluate_point(lag, 300.0, 0.01)
    th, model = thermal_model(fd), coupled_model(fd)
    assert_allclose(m_fd["theta_ss_deg"], math.degrees(model.theta_ss(th.c_M * th.dT_steady(S0))), rtol=1e-12)
    ratio = th.dT_steady(S0) / thermal_model(lag).dT_steady(S0)
    assert_allclose(m_fd["theta_ss_deg"] / m_lag["theta_ss_deg"], ratio, rtol=1e-12)
    assert ratio < 0.98  # the FD steady state is Eq 23 with the radiating τ, not Eq 2's
    assert m_fd["theta_peak_deg"] != m_lag["theta_peak_deg"]


def test_fd_batch_and_plant_reject_what_they_cannot_do():
    p = params("solar_panel")
    with pytest.raises(ValueError, match="exact"):
        simulate(p, duration=1.0, method="central_difference")
    plant = Plant(p)
    plant.set_flux(S0)
    plant.step(7)
    state = plant.z.copy()
    for bad in (math.nan, -1.0, math.inf):
        with pytest.raises(ValueError, match="sun flux"):
            plant.set_flux(bad)
    assert np.array_equal(plant.z, state) and plant.S == S0
    plant.reset()
    assert plant.k == 0 and plant.S == 0.0 and plant.outputs()["dT"] == 0.0


def test_a_penumbra_ramp_is_followed_at_the_physics_step():
    """During a 10 s ramp the thermal steps are one physics step long, then double back to m: the boom's jitter
    after the ramp matches the run whose every thermal step is a physics step (a staircase of 0.88 s thermal
    steps would excite the 0.1 Hz mode several times more, the smooth ramp almost not at all).  Lightly damped,
    ζ = 1e-4, so that what the ramp started still rings at 150 s."""
    ramp = FluxSchedule.eclipses(S0, [0.0], ramp=10.0)
    jitter = {}
    for name, fd_dt in (("auto", 0.0), ("physics step", 0.01)):
        out = simulate(params("boom", thermal__fd_dt=fd_dt, appendage__zeta=1e-4), duration=300.0, dt=0.01,
                       flux=ramp)
        late = out["t"] > 150.0
        j = (out["theta"] - out["theta_qs"])[late]
        jitter[name] = j.max() - j.min()
    assert_allclose(jitter["auto"], jitter["physics step"], rtol=0.1)
    lag = simulate(params("boom", fd=False, appendage__zeta=1e-4), duration=300.0, dt=0.01, flux=ramp)
    j = (lag["theta"] - lag["theta_qs"])[lag["t"] > 150.0]
    assert jitter["physics step"] < 2.0 * (j.max() - j.min())  # of the lag's order: a smooth ramp
