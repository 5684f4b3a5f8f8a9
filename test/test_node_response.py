"""The plant node over real DDS reproduces the batch simulation of the same sunrise to 1e-6.

The plant runs as its own process (fast mode, reliable telemetry so that no
sample is lost); the test subscribes from this process and publishes the
sunrise on ``sun_flux`` while the plant runs.  The plant reports the sim time
t_S at which it applied the step (``sun_flux_applied.vector.y``); the batch
:func:`simulate` with ``sun.sunrise_time = t_S`` must then give the same
θ(t), θ̇(t), T_TID(t) and v(L, t) at every received stamp.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from geometry_msgs.msg import QuaternionStamped, Vector3Stamped, WrenchStamped
from ros_util import CONFIG, params, start_node, wait_until
from sensor_msgs.msg import Imu
from std_msgs.msg import Float64
from std_srvs.srv import SetBool

from thermal_attitude.model import params as P
from thermal_attitude.model.planar.simulate import simulate
from thermal_attitude.ros.qos import qos
from thermal_attitude.topics import planar as M

pytestmark = pytest.mark.ros

pytest_plugins = ["ros_util"]

DT, RATE, STOP = 0.01, 10.0, 60.0
N_SAMPLES = int(STOP * RATE) + 1
TOL = 1e-6


def _by_step(msgs, value) -> dict[int, float]:
    """{k: value(msg)} keyed by the sim step k = stamp / dt."""
    return {round(M.stamp_ns(m.header) * 1e-9 / DT): value(m) for m in msgs}


def _match(name: str, received: dict[int, float], batch: np.ndarray) -> None:
    """Every received sample equals the batch at the same step, to 1e-6 of the signal's peak."""
    ks = np.array(sorted(received))
    got = np.array([received[k] for k in ks])
    scale = np.max(np.abs(batch))
    assert scale > 0, name
    err = np.max(np.abs(got - batch[ks])) / scale
    assert err < TOL, f"{name}: max error {err:.3g} of peak {scale:.3g}"


def test_sunrise_matches_batch(probe):
    plant = start_node("plant_node", *params(
        node__autostart=False, node__real_time_factor=20.0, node__publish_rate=RATE, node__stop_time=STOP,
        node__telemetry_reliability="reliable", node__telemetry_depth=2 * N_SAMPLES,
        sun__mode="dark",  # the test publishes the sunrise itself
    ), params_file=CONFIG / "boom.yaml")
    reliable = qos(M.TELEMETRY, "reliable", 2 * N_SAMPLES)
    imu = probe.record("imu", Imu, reliable)
    attitude = probe.record("attitude", QuaternionStamped, reliable)
    torque = probe.record("disturbance_torque", WrenchStamped, reliable)
    tip = probe.record("tip_deflection", Vector3Stamped, reliable)
    applied = probe.record("sun_flux_applied", Vector3Stamped, reliable)
    flux = probe.publisher("sun_flux", Float64, qos(M.COMMAND))
    probe.wait_recording(plant)
    probe.wait_matched(flux, plant)
    assert probe.call(SetBool, "/plant/run", SetBool.Request(data=True), plant).success

    # the sunrise, published while the plant runs (not at a chosen step)
    wait_until(lambda: imu and M.stamp_ns(imu[-1].header) >= 2e9, 30, "2 s of sim time", plant)
    S0 = P.SCHEMA["thermal.S0"].default
    flux.publish(Float64(data=S0))
    wait_until(lambda: len(imu) >= N_SAMPLES and len(applied) >= N_SAMPLES and len(tip) >= N_SAMPLES
               and len(torque) >= N_SAMPLES and len(attitude) >= N_SAMPLES, 60, "all samples", plant)

    lit = [m for m in applied if m.vector.x == S0]
    t_S = lit[0].vector.y
    assert all(m.vector.y == t_S for m in lit), "the application time of the flux must not change"
    assert all(m.vector.x == 0.0 for m in applied if M.stamp_ns(m.header) * 1e-9 < t_S)
    assert 2.0 <= t_S < STOP - 10.0
    k_S = round(t_S / DT)
    assert t_S == k_S * DT, "the flux is applied at a step boundary"

    _, base = P.load_yaml(CONFIG / "boom.yaml")
    batch = simulate(P.validate({"sun.mode": "sunrise", "sun.sunrise_time": t_S}, base=base), duration=STOP, dt=DT)
    stamps = sorted(M.stamp_ns(m.header) for m in imu)
    assert stamps == [round(k * 10 * DT * 1e9) for k in range(N_SAMPLES)], "every sample, stamped k dt"
    _match("theta (imu)", _by_step(imu, lambda m: M.theta_from_quaternion(m.orientation)), batch["theta"])
    _match("theta (attitude)", _by_step(attitude, lambda m: M.theta_from_quaternion(m.quaternion)), batch["theta"])
    _match("theta_dot", _by_step(imu, lambda m: m.angular_velocity.z), batch["theta_dot"])
    _match("T_TID", _by_step(torque, lambda m: m.wrench.torque.z), batch["T_TID"])
    _match("tip", _by_step(tip, lambda m: m.vector.y), batch["tip"])
    # the sunrise is visible in the data: dark before t_S, the pointing error grows after it
    theta = _by_step(imu, lambda m: M.theta_from_quaternion(m.orientation))
    assert all(theta[k] == 0.0 for k in theta if k < k_S)
    assert max(abs(theta[k]) for k in theta) > 1e-3
    assert math.isclose(imu[0].linear_acceleration_covariance[0], -1.0)
