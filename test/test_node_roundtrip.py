"""Closed GNC loop over DDS: sun_source + plant + pd_controller as three processes.

The orbit is placed so that the spacecraft leaves the umbra shortly after the
start (cylindrical shadow: a sharp sunrise, applied by the plant at a step it
reports).  The plant is the time source (/clock, unlimited speed, lockstep:
each telemetry sample waits for the torque the controller computed from it);
sun_source and pd_controller run on sim time.

The appendage is the solar panel (thermal time constant 2 s, so the steady
state comes within a short run).  The steady pointing error is the RMS of θ
over [t_S + 20 s, t_S + 40 s].  Open loop it is the quasi-static θ_ss (0.238°,
with the panel's jitter on top; the batch simulation, which the response
test shows the node reproduces to 1e-6).  Closed loop the PD
removes it: in steady state no external torque acts, so u → 0 forces θ → 0,
and what remains is the appendage's jitter seen through the controlled hub.
The reduction factor is computed here from the controller gains: the same
model closed by the same PD law (sampled at the telemetry rate, torque held
from its sample on) with the sunrise at the reported t_S.  Lockstep makes the
three-process loop deterministic, so the received θ(t) must equal that
prediction to 1e-6 and the factor must be the computed one.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from geometry_msgs.msg import Vector3Stamped
from ros_util import CONFIG, params, shadow_exit_phase_deg, start_node, wait_until
from sensor_msgs.msg import Imu
from std_srvs.srv import SetBool

import procs
from thermal_attitude.model import params as P
from thermal_attitude.model.flux import FluxSchedule
from thermal_attitude.model.planar.plant import Plant
from thermal_attitude.model.planar.simulate import simulate
from thermal_attitude.ros import pd_controller, sun_source
from thermal_attitude.ros.qos import qos
from thermal_attitude.topics import planar as M

pytestmark = pytest.mark.ros

pytest_plugins = ["ros_util"]

DT, RATE, SUN_RATE = 0.01, 10.0, 10.0
LEAD = 5.0
"""Sim seconds from the start to the umbra exit."""
WINDOW = (20.0, 40.0)
"""Steady window, s after the sunrise."""
CONFIG_FILE = CONFIG / "solar_panel.yaml"
GAINS = {"kp": 403.0, "kd": 1128.0}
"""ω_n = 0.5 rad/s, ζ = 0.7 for the panel's I_sc = 1612 kg m² (kp = I_sc ω_n², kd = 2 ζ ω_n I_sc)."""
TOL = 1e-6
RTF = 10.0
"""Plant pacing: fast, but slow enough that sun_source's sim-time timer keeps up on a loaded machine (unlimited
pacing let the sunrise arrive 10 s of sim time late under load)."""


def closed_loop_theta(p: dict, t_S: float, t_end: float, gains: dict) -> np.ndarray:
    """θ(k dt) of the model closed in-process by the PD law: sampled at RATE, the torque of sample k held from k."""
    plant = Plant(p)
    every, K = round(1 / (RATE * DT)), round(t_end / DT)
    k_S = round(t_S / DT)
    theta = np.zeros(K + 1)
    for k in range(K + 1):
        if k == k_S:
            plant.set_flux(p["thermal.S0"])
        if k % every == 0:
            out = plant.outputs()
            plant.set_torque(pd_controller.pd_torque(out["theta"], out["theta_dot"], gains))
        theta[k] = plant.z[0]  # X[0] = θ
        plant.step()
    return theta


def rms_in_window(t: np.ndarray, theta: np.ndarray, t_S: float) -> float:
    inside = (t >= t_S + WINDOW[0] - 1e-9) & (t <= t_S + WINDOW[1] + 1e-9)
    assert inside.sum() >= (WINDOW[1] - WINDOW[0]) * RATE
    return float(np.sqrt(np.mean(theta[inside] ** 2)))


def test_closed_loop_reduces_steady_pointing_error(probe):
    sun = sun_source.orbit(P.validate({"shadow": "cylindrical"}, schema=sun_source.SCHEMA))
    start_phase = shadow_exit_phase_deg(sun.altitude) - 360.0 * LEAD / sun.period
    t_end = LEAD + WINDOW[1] + 5.0
    children = [
        start_node("plant_node", *params(
            node__autostart=False, node__real_time_factor=RTF, node__publish_rate=RATE, node__stop_time=t_end,
            node__lockstep=True, node__lockstep_timeout=10.0, node__telemetry_reliability="reliable",
            node__telemetry_depth=100, sun__mode="dark",  # the sun comes from sun_source only
        ), params_file=CONFIG_FILE),
        start_node("sun_source", *params(use_sim_time=True, publish_rate=SUN_RATE, start_phase_deg=start_phase,
                                         shadow="cylindrical")),
        start_node("pd_controller", *params(use_sim_time=True, imu_reliability="reliable", **GAINS)),
    ]
    plant = children[0]
    imu = probe.record("imu", Imu, qos(M.TELEMETRY, "reliable", 100))
    applied = probe.record("sun_flux_applied", Vector3Stamped, qos(M.TELEMETRY, "reliable", 100))
    probe.wait_recording(plant)
    graph = probe.node
    for what, check in {
        "sun_source publishing sun_flux": lambda: graph.count_publishers("sun_flux") >= 1,
        "pd_controller publishing control_torque": lambda: graph.count_publishers("control_torque") >= 1,
        "plant subscribed to sun_flux and control_torque":
            lambda: graph.count_subscribers("sun_flux") >= 1 and graph.count_subscribers("control_torque") >= 1,
        "pd_controller subscribed to imu": lambda: graph.count_subscribers("imu") >= 2,
        "sun_source and pd_controller on /clock": lambda: graph.count_subscribers("/clock") >= 2,
    }.items():
        wait_until(check, 20, what, plant)
        for child in children:
            assert child.poll() is None, procs.output(child)
    assert probe.call(SetBool, "/plant/run", SetBool.Request(data=True), plant).success
    end = round(t_end * 1e9)
    wait_until(lambda: applied and M.stamp_ns(applied[-1].header) >= end, 60, "the end of the run", plant)
    wait_until(lambda: imu and M.stamp_ns(imu[-1].header) >= end, 10, "the last imu sample", plant)

    S0 = P.SCHEMA["thermal.S0"].default
    lit = {m.vector.y for m in applied if m.vector.x == S0}
    assert len(lit) == 1, f"one sunrise expected, flux changes at {sorted(lit)}"
    t_S = lit.pop()
    assert LEAD <= t_S < LEAD + 1.0, f"sunrise at {t_S} s, expected just after {LEAD} s (sun_source at 10 Hz)"
    assert all(m.vector.x in (0.0, S0) for m in applied)

    # prediction from the model and the gains, with the sunrise where the plant applied it
    _, base = P.load_yaml(CONFIG_FILE)
    gains = P.validate(GAINS, schema=pd_controller.SCHEMA)
    theta_pred = closed_loop_theta(base, t_S, t_end, gains)
    k = np.array([round(M.stamp_ns(m.header) * 1e-9 / DT) for m in imu])
    theta_cl = np.array([M.theta_from_quaternion(m.orientation) for m in imu])
    assert len(set(k.tolist())) == round(t_end * RATE) + 1, "every sample received"
    err = np.max(np.abs(theta_cl - theta_pred[k])) / np.max(np.abs(theta_pred))
    assert err < TOL, f"closed loop over DDS differs from the in-process loop by {err:.3g} of the peak"

    # the steady errors on the telemetry sample grid
    samples = np.arange(0, round(t_end / DT) + 1, round(1 / (RATE * DT)))
    theta_ol = simulate(base, duration=t_end, dt=DT, flux=FluxSchedule.sunrise(S0, t_S))["theta"]
    ol = rms_in_window(samples * DT, theta_ol[samples], t_S)
    expected = ol / rms_in_window(samples * DT, theta_pred[samples], t_S)
    measured = ol / rms_in_window(k * DT, theta_cl, t_S)
    model = Plant(base)
    theta_ss = model.model.theta_ss(model.thermal.c_M * model.thermal.dT_steady(S0))
    inside = (samples * DT >= t_S + WINDOW[0]) & (samples * DT <= t_S + WINDOW[1])
    assert math.isclose(np.mean(theta_ol[samples][inside]), theta_ss, rel_tol=0.02), "open loop: θ_ss on average"
    assert math.isclose(ol, theta_ss, rel_tol=0.05), "open loop: the steady error is about θ_ss"
    assert expected > 30, f"the gains should cut the steady error by > 30, computed {expected:.4g}"
    assert math.isclose(measured, expected, rel_tol=1e-3), f"factor {measured:.6g}, computed {expected:.6g}"
