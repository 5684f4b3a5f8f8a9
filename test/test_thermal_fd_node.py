"""The plant node steps a finite-difference thermal model with the physics, over real DDS, as the batch run does.

The node (its own process, fast mode, reliable telemetry) runs the solar panel with
``thermal.model: honeycomb_panel_fd``; the test publishes a sunrise while it runs.  The flux reaches
the FD model at the first thermal boundary at or after the step t_S at which the node applied it, and
the batch run with ``sun.sunrise_time = t_S`` holds it the same way, so ΔT and θ agree at every stamp.
"""

from __future__ import annotations

import numpy as np
import pytest
from geometry_msgs.msg import Vector3Stamped
from ros_util import CONFIG, params, start_node, wait_until
from sensor_msgs.msg import Imu, Temperature
from std_msgs.msg import Float64
from std_srvs.srv import SetBool

from thermal_attitude.model import params as P
from thermal_attitude.model.planar.simulate import simulate
from thermal_attitude.ros.qos import qos
from thermal_attitude.topics import planar as M

pytestmark = pytest.mark.ros

pytest_plugins = ["ros_util"]

DT, RATE, STOP = 0.01, 20.0, 20.0
N_SAMPLES = int(STOP * RATE) + 1


def test_fd_panel_node_matches_batch(probe):
    plant = start_node("plant_node", *params(
        thermal__model="honeycomb_panel_fd", node__autostart=False, node__real_time_factor=5.0,
        node__publish_rate=RATE, node__stop_time=STOP, node__telemetry_reliability="reliable",
        node__telemetry_depth=2 * N_SAMPLES,
    ), params_file=CONFIG / "solar_panel.yaml")
    reliable = qos(M.TELEMETRY, "reliable", 2 * N_SAMPLES)
    imu = probe.record("imu", Imu, reliable)
    delta_T = probe.record("delta_T", Temperature, reliable)
    applied = probe.record("sun_flux_applied", Vector3Stamped, reliable)
    flux = probe.publisher("sun_flux", Float64, qos(M.COMMAND))
    probe.wait_recording(plant)
    probe.wait_matched(flux, plant)
    assert probe.call(SetBool, "/plant/run", SetBool.Request(data=True), plant).success
    wait_until(lambda: imu and M.stamp_ns(imu[-1].header) >= 1e9, 30, "1 s of sim time", plant)
    S0 = P.SCHEMA["thermal.S0"].default
    flux.publish(Float64(data=S0))
    wait_until(lambda: len(imu) >= N_SAMPLES and len(delta_T) >= N_SAMPLES and len(applied) >= N_SAMPLES, 90,
               "all samples", plant)
    t_S = next(m.vector.y for m in applied if m.vector.x == S0)
    _, base = P.load_yaml(CONFIG / "solar_panel.yaml")
    batch = simulate(P.validate({"thermal.model": "honeycomb_panel_fd", "sun.sunrise_time": t_S}, base=base),
                     duration=STOP, dt=DT)
    k = np.array([round(M.stamp_ns(m.header) * 1e-9 / DT) for m in delta_T])
    got = np.array([m.temperature for m in delta_T])
    assert np.max(np.abs(got - batch["dT"][k])) < 1e-9 * np.max(np.abs(batch["dT"]))
    k_imu = np.array([round(M.stamp_ns(m.header) * 1e-9 / DT) for m in imu])
    theta = np.array([M.theta_from_quaternion(m.orientation) for m in imu])
    assert np.max(np.abs(theta - batch["theta"][k_imu])) < 1e-6 * np.max(np.abs(batch["theta"]))
    assert np.max(batch["dT"]) > 3.0  # the panel heated: the test saw the FD model respond
