"""The plant node with a 3-axis config over real DDS: the live run is the batch 3-axis run.

The plant runs as its own process (unlimited pacing, reliable telemetry so
that no sample is lost).  While it is paused at t = 0 the test turns the
sunlight on, sends a 3-axis control torque stamped 0 and a new sun vector
in N; then it runs to ``node.stop_time``.  The batch
:func:`thermal_attitude.model.spacecraft.simulate` with the same inputs from
t = 0 must give the same quaternion, body rate, disturbance torque, angular
momentum, tip deflections and ΔT at every received stamp, to 1e-12 of each
signal's peak (the same compiled step, so only round-off may differ).

The second test closes the 3-axis loop through the ``pd_controller`` node
(quaternion law) in lockstep and compares it with the same loop run in this
process: the plant stepped sample by sample, the torque of each sample from
:func:`~thermal_attitude.ros.pd_controller.quaternion_torque`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import QuaternionStamped, Vector3Stamped, WrenchStamped
from ros_util import CONFIG, params, start_node, wait_until
from sensor_msgs.msg import Imu
from std_srvs.srv import SetBool

import procs
from thermal_attitude.model import params as P
from thermal_attitude.model import spacecraft
from thermal_attitude.ros import pd_controller
from thermal_attitude.ros.qos import qos
from thermal_attitude.runtime.spacecraft import SpacecraftRuntimePlant
from thermal_attitude.topics import planar as M

pytestmark = pytest.mark.ros

pytest_plugins = ["ros_util"]

SHIPPED = CONFIG / "two_wing.yaml"
DT, RATE, STOP = 0.01, 20.0, 30.0
N_SAMPLES = int(STOP * RATE) + 1
TORQUE = (0.3, -0.2, 0.1)
SUN_N = (0.0, 0.6, 0.8)
TOL = 1e-12


def vec(v) -> list[float]:
    return [v.x, v.y, v.z]


def by_step(msgs, value) -> dict[int, np.ndarray]:
    return {round(M.stamp_ns(m.header) * 1e-9 / DT): np.asarray(value(m), dtype=float) for m in list(msgs)}


def assert_matches(name: str, received: dict, batch: np.ndarray, n: int) -> None:
    """Every sample received equals the batch at its step, to TOL of the signal's peak; n samples, none missing."""
    ks = np.array(sorted(received))
    assert len(ks) == n, f"{name}: {len(ks)} of {n} samples"
    got = np.array([received[k] for k in ks])
    scale = np.max(np.abs(batch))
    assert scale > 0, name
    err = np.max(np.abs(got - batch[ks])) / scale
    assert err <= TOL, f"{name}: max error {err:.3g} of peak {scale:.3g}"


@pytest.fixture
def config_file() -> Path:
    """The shipped two-wing config, passed to the node as a user would (rcl's parser reads it as it is)."""
    return SHIPPED


def paused_spacecraft(config_file: Path):
    return start_node("plant_node", *params(
        node__autostart=False, node__real_time_factor=0.0, node__publish_rate=RATE, node__stop_time=STOP,
        node__telemetry_reliability="reliable", node__telemetry_depth=2 * N_SAMPLES, node__diagnostics_period=0.2,
    ), params_file=config_file)


def test_live_3_axis_plant_matches_the_batch_run(probe, config_file):
    _, values = spacecraft.load_yaml(config_file)
    names = values["appendages.names"]
    plant = paused_spacecraft(config_file)
    reliable = qos(M.TELEMETRY, "reliable", 2 * N_SAMPLES)
    boxes = {"attitude": probe.record("attitude", QuaternionStamped, reliable),
             "imu": probe.record("imu", Imu, reliable),
             "disturbance_torque": probe.record("disturbance_torque", WrenchStamped, reliable),
             "angular_momentum": probe.record("angular_momentum", Vector3Stamped, reliable),
             "control_torque_applied": probe.record("control_torque_applied", WrenchStamped, reliable)}
    for name in names:
        boxes[f"tip/{name}"] = probe.record(f"tip_deflection/{name}", Vector3Stamped, reliable)
        boxes[f"dT/{name}"] = probe.record(f"delta_T/{name}", Vector3Stamped, reliable)
    diag = probe.record(M.DIAGNOSTICS_TOPIC, DiagnosticArray, qos(M.COMMAND))
    torque_pub = probe.publisher("control_torque", WrenchStamped, qos(M.COMMAND))
    sun_pub = probe.publisher("sun_vector", Vector3Stamped, qos(M.COMMAND))
    probe.wait_recording(plant)
    probe.wait_matched(torque_pub, plant)
    probe.wait_matched(sun_pub, plant)

    assert probe.call(SetBool, "/plant/set_sunlight", SetBool.Request(data=True), plant).success
    u = WrenchStamped(header=M.header(0, "body"))
    u.wrench.torque.x, u.wrench.torque.y, u.wrench.torque.z = TORQUE
    torque_pub.publish(u)
    s = Vector3Stamped(header=M.header(0, "inertial"))
    s.vector.x, s.vector.y, s.vector.z = SUN_N
    sun_pub.publish(s)

    def accepted():
        for array in reversed(diag):
            for status in array.status:
                if status.name == "plant: inputs":
                    v = {kv.key: kv.value for kv in status.values}
                    return v["accepted_control_torque"] == "1" and v["accepted_sun_vector"] == "1"
        return False

    wait_until(accepted, 30, "the torque and the sun vector", plant)
    assert probe.call(SetBool, "/plant/run", SetBool.Request(data=True), plant).success
    wait_until(lambda: all(len(b) >= N_SAMPLES for b in boxes.values()), 120, f"{N_SAMPLES} samples of each", plant)

    batch = spacecraft.simulate(values, duration=STOP, dt=DT, illumination=lambda t: np.ones_like(t),
                                sun=lambda t: np.tile(SUN_N, (len(t), 1)),
                                torque=lambda t: np.tile(TORQUE, (len(t), 1)))
    cols = lambda *keys: np.column_stack([batch[k] for k in keys])  # noqa: E731
    q = lambda m: [m.quaternion.w, m.quaternion.x, m.quaternion.y, m.quaternion.z]  # noqa: E731
    assert_matches("attitude", by_step(boxes["attitude"], q), cols("qw", "qx", "qy", "qz"), N_SAMPLES)
    assert_matches("imu rate", by_step(boxes["imu"], lambda m: vec(m.angular_velocity)), cols("wx", "wy", "wz"),
                   N_SAMPLES)
    assert_matches("disturbance torque", by_step(boxes["disturbance_torque"], lambda m: vec(m.wrench.torque)),
                   cols("Tx", "Ty", "Tz"), N_SAMPLES)
    assert_matches("angular momentum", by_step(boxes["angular_momentum"], lambda m: vec(m.vector)),
                   cols("Hx", "Hy", "Hz"), N_SAMPLES)
    applied = by_step(boxes["control_torque_applied"], lambda m: vec(m.wrench.torque))
    assert all(np.array_equal(v, TORQUE) for v in applied.values()), "the torque acts from t = 0 on all axes"
    for name in names:
        assert_matches(f"tip {name}", by_step(boxes[f"tip/{name}"], lambda m: vec(m.vector)),
                       cols(f"{name}.tip_x", f"{name}.tip_y", f"{name}.tip_z"), N_SAMPLES)
        dT = f"{name}.dT" if f"{name}.dT" in batch else f"{name}.dT_1"
        assert_matches(f"dT {name}", by_step(boxes[f"dT/{name}"], lambda m: m.vector.x), batch[dT], N_SAMPLES)
        assert_matches(f"S {name}", by_step(boxes[f"dT/{name}"], lambda m: m.vector.z), batch[f"{name}.S"],
                       N_SAMPLES)


LOOP_STOP, LOOP_RATE = 20.0, 10.0
GAINS = {"kp": 200.0, "kd": 900.0, "max_torque": 5.0}
Q_REF = (float(np.cos(0.05)), 0.0, 0.0, float(np.sin(0.05)))  # 0.1 rad about B3


def test_3_axis_pd_loop_in_lockstep_is_the_in_process_loop(probe, config_file):
    _, values = spacecraft.load_yaml(config_file)
    n = int(LOOP_STOP * LOOP_RATE) + 1
    plant = start_node("plant_node", *params(
        node__autostart=False, node__real_time_factor=0.0, node__publish_rate=LOOP_RATE, node__stop_time=LOOP_STOP,
        node__lockstep=True, node__lockstep_timeout=10.0, node__telemetry_reliability="reliable",
        node__telemetry_depth=2 * n), params_file=config_file)
    controller = start_node("pd_controller", *params(law="quaternion", q_ref=list(Q_REF), imu_reliability="reliable",
                                                     **GAINS))
    attitude = probe.record("attitude", QuaternionStamped, qos(M.TELEMETRY, "reliable", 2 * n))
    probe.wait_recording(plant)
    wait_until(lambda: probe.node.count_subscribers("imu") >= 1 and probe.node.count_publishers("control_torque") >= 1
               and probe.node.count_subscribers("control_torque") >= 1, 30, "the controller matched", controller)
    assert probe.call(SetBool, "/plant/run", SetBool.Request(data=True), plant).success
    wait_until(lambda: len(attitude) >= n, 120, f"{n} samples", plant)
    got = by_step(attitude, lambda m: [m.quaternion.w, m.quaternion.x, m.quaternion.y, m.quaternion.z])

    gains = P.validate({**GAINS, "law": "quaternion"}, schema=pd_controller.SCHEMA)
    q_ref = pd_controller.target_quaternion(Q_REF)
    p = SpacecraftRuntimePlant(spacecraft.SpacecraftPlant(values))  # the live plant: the config's sun schedule
    steps = round(1.0 / (LOOP_RATE * DT))
    expected = {}
    for k in range(n):
        out = p.outputs()
        q = np.array([out["qw"], out["qx"], out["qy"], out["qz"]])
        expected[k * steps] = q
        p.set_torque(pd_controller.quaternion_torque(q, [out["wx"], out["wy"], out["wz"]], gains, q_ref))
        p.step(steps)
    assert sorted(got) == sorted(expected), "every sample, none missing"
    err = max(np.max(np.abs(got[k] - expected[k])) for k in got)
    assert err <= 1e-12, f"live loop differs from the in-process loop by {err:.3g}"
    turned = 2 * np.arctan2(expected[max(expected)][3], expected[max(expected)][0])
    assert 0.05 < turned < 0.15, f"the loop turns the spacecraft towards q_ref (0.1 rad about B3): {turned:.3g}"


def test_live_3_axis_plant_mirrors_to_rerun_what_it_publishes(probe, tmp_path):
    """rerun.mode save with the 3-axis engine: the .rrd holds, at every sample, the quaternion the plant published."""
    from thermal_attitude.viz import record as R

    rrd, stop, rate = tmp_path / "live.rrd", 2.0, 10.0
    n = int(stop * rate) + 1
    plant = start_node("plant_node", *params(
        node__autostart=False, node__real_time_factor=0.0, node__publish_rate=rate, node__stop_time=stop,
        node__telemetry_reliability="reliable", node__telemetry_depth=4 * n, rerun__mode="save",
        rerun__path=str(rrd)), params_file=CONFIG / "boom_3axis.yaml")
    attitude = probe.record("attitude", QuaternionStamped, qos(M.TELEMETRY, "reliable", 4 * n))
    probe.wait_recording(plant)
    assert probe.call(SetBool, "/plant/run", SetBool.Request(data=True), plant).success
    wait_until(lambda: len(attitude) >= n, 120, "every sample", plant)
    assert procs.stop(plant) == 0, procs.output(plant)

    published = sorted((M.stamp_ns(m.header), [m.quaternion.w, m.quaternion.x, m.quaternion.y, m.quaternion.z])
                       for m in list(attitude))
    for i, axis in enumerate(("qw", "qx", "qy", "qz")):
        t_ns, got = R.read_series(rrd, f"attitude/{axis}")
        assert t_ns.tolist() == [t for t, _ in published], axis
        np.testing.assert_array_equal(got, [q[i] for _, q in published], err_msg=axis)
