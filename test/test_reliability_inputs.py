"""Bad input (issue 9): control-torque stamps, random mixed streams (hypothesis), the torque timeout.

* Stamps (over DDS): a control torque stamped older than the newest accepted
  one, more than ``node.max_stamp_lead`` ahead of the plant's sim time,
  negative, or with nanosec >= 1e9 is rejected with a throttled warning and a
  /diagnostics counter; the trajectory is the batch one under the good torque.
* Random streams: see test_runtime_inputs.py (the runtime, without DDS).
* ``node.torque_timeout`` (over DDS): a torque not refreshed within that much
  sim time is zeroed at the step where it expires, warned about and counted.
"""

from __future__ import annotations

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from ros_util import CONFIG, params, start_node, wait_until
from sensor_msgs.msg import Imu
from std_srvs.srv import SetBool

import procs
from thermal_attitude.model import params as P
from thermal_attitude.model.planar.simulate import simulate
from thermal_attitude.ros.qos import qos
from thermal_attitude.topics import planar as M

pytestmark = pytest.mark.ros

pytest_plugins = ["ros_util"]

LEAD = P.SCHEMA["node.max_stamp_lead"].default
DT, RATE = 0.01, 10.0


def torque_msg(u: float, stamp_ns: int | None = None, sec: int | None = None, nanosec: int = 0) -> WrenchStamped:
    msg = WrenchStamped()
    msg.wrench.torque.z = u
    if stamp_ns is not None:
        sec, nanosec = divmod(stamp_ns, 1_000_000_000)
    msg.header.stamp.sec, msg.header.stamp.nanosec = sec or 0, nanosec
    return msg


def diag_inputs(box) -> dict | None:
    for array in reversed(box):
        for status in array.status:
            if status.name == "plant: inputs":
                return {kv.key: kv.value for kv in status.values}
    return None


def base_params() -> dict:
    _, base = P.load_yaml(CONFIG / "boom.yaml")
    return base


# --- (a) control_torque stamps over DDS ---------------------------------------------------------------------------

STAMP_CASES = [  # (message, words of the rejection or None if accepted); the plant is paused at t = 0
    (torque_msg(1.0, stamp_ns=800_000_000), None),  # within the lead
    (torque_msg(2.0, stamp_ns=500_000_000), "out of order"),
    (torque_msg(3.0, stamp_ns=100 * 10**9), "node.max_stamp_lead"),
    (torque_msg(5.0, stamp_ns=round(LEAD * 1e9) + 1), "node.max_stamp_lead"),  # 1 ns past the lead
    (torque_msg(6.0, sec=-3), "malformed stamp"),
    (torque_msg(7.0, sec=0, nanosec=1_500_000_000), "malformed stamp"),
    (torque_msg(4.0, stamp_ns=800_000_000), None),  # equal to the newest accepted stamp
]


def torque_rig(probe, **node_params):
    """A paused boom plant (unlimited pacing, reliable telemetry) and the probe's recorders and torque publisher.

    Returns (plant, applied torques, imu, diagnostics, control_torque publisher), all matched.
    """
    plant = start_node("plant_node", *params(
        node__autostart=False, node__real_time_factor=0.0, node__publish_rate=RATE,
        node__telemetry_reliability="reliable", node__telemetry_depth=1000, node__diagnostics_period=0.2,
        sun__mode="dark", **node_params,
    ), params_file=CONFIG / "boom.yaml")
    reliable = qos(M.TELEMETRY, "reliable", 1000)
    applied = probe.record("control_torque_applied", WrenchStamped, reliable)
    imu = probe.record("imu", Imu, reliable)
    diag = probe.record(M.DIAGNOSTICS_TOPIC, DiagnosticArray, qos(M.COMMAND))
    pub = probe.publisher("control_torque", WrenchStamped, qos(M.COMMAND))
    probe.wait_recording(plant)
    probe.wait_matched(pub, plant)
    return plant, applied, imu, diag, pub


def test_out_of_order_and_far_future_torque_stamps_are_rejected(probe):
    plant, applied, imu, diag, pub = torque_rig(probe, node__stop_time=3.0)
    n_good = n_bad = 0
    for msg, words in STAMP_CASES:
        pub.publish(msg)
        n_good, n_bad = n_good + (words is None), n_bad + (words is not None)

        def judged(good=n_good, bad=n_bad):
            v = diag_inputs(diag)
            return v if v and (v["accepted_control_torque"], v["rejected_control_torque"]) == (str(good), str(bad)) \
                else None

        values = wait_until(judged, 30, f"the verdict on stamp {M.stamp_ns(msg.header)} ns", plant)
        if words is not None:
            assert words in values["last_rejection"], values["last_rejection"]
    assert float(values["control_torque_n_m"]) == 4.0, "the last good torque is held, no bad one acted"
    assert probe.call(SetBool, "/plant/run", SetBool.Request(data=True), plant).success
    N = round(3.0 * RATE) + 1
    wait_until(lambda: len(imu) >= N and len(applied) >= N, 30, "3 s of sim time", plant)

    assert {m.wrench.torque.z for m in applied} == {4.0}
    batch = simulate(base_params(), duration=3.0, dt=DT, flux=lambda t: 0.0 * t, torque=lambda t: 4.0 + 0.0 * t)
    k = [round(M.stamp_ns(m.header) * 1e-9 / DT) for m in imu]
    theta = np.array([M.theta_from_quaternion(m.orientation) for m in imu])
    assert np.max(np.abs(theta - batch["theta"][k])) <= 1e-9 * np.max(np.abs(batch["theta"]))
    warnings = procs.output(plant).count("input rejected, state unchanged")
    assert 1 <= warnings < n_bad, f"{warnings} warnings for {n_bad} rejections: throttled, not silent"


# --- (i) torque timeout -------------------------------------------------------------------------------------------

TIMEOUT = 0.5


def test_torque_timeout_zeroes_a_stale_torque(probe):
    plant, applied, imu, diag, pub = torque_rig(probe, node__stop_time=2.0, node__torque_timeout=TIMEOUT)
    pub.publish(torque_msg(2.0, stamp_ns=0))
    wait_until(lambda: (v := diag_inputs(diag)) and v["accepted_control_torque"] == "1", 30, "the torque", plant)
    assert probe.call(SetBool, "/plant/run", SetBool.Request(data=True), plant).success
    N = round(2.0 * RATE) + 1
    wait_until(lambda: len(imu) >= N and len(applied) >= N, 30, "2 s of sim time", plant)

    u = {round(M.stamp_ns(m.header) * 1e-9, 9): m.wrench.torque.z for m in applied}
    assert all(u[t] == (2.0 if t < TIMEOUT else 0.0) for t in u), f"2 N m on [0, {TIMEOUT}) s, then 0: {u}"
    batch = simulate(base_params(), duration=2.0, dt=DT, flux=lambda t: 0.0 * t,
                     torque=lambda t: np.where(t < TIMEOUT - 1e-9, 2.0, 0.0))
    k = [round(M.stamp_ns(m.header) * 1e-9 / DT) for m in imu]
    theta = np.array([M.theta_from_quaternion(m.orientation) for m in imu])
    assert np.max(np.abs(theta - batch["theta"][k])) <= 1e-9 * np.max(np.abs(batch["theta"]))
    values = wait_until(lambda: (v := diag_inputs(diag)) and v["torque_timeouts"] == "1" and v, 30,
                        "the timeout counter", plant)
    assert float(values["control_torque_n_m"]) == 0.0
    assert procs.output(plant).count("not refreshed") == 1
