"""Plant inputs over DDS: valid commands act, corrupt ones (NaN, ±inf, negative flux, 1e30) are rejected with a
throttled warning and a /diagnostics counter and leave the state unchanged; services reset, pause and light it.
"""

from __future__ import annotations

import math

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import Vector3Stamped, WrenchStamped
from ros_util import CONFIG, params, start_node, wait_until
from sensor_msgs.msg import Imu
from std_msgs.msg import Bool, Float64
from std_srvs.srv import SetBool, Trigger

import procs
from thermal_attitude.model import params as P
from thermal_attitude.ros.qos import qos
from thermal_attitude.topics import planar as M

pytestmark = pytest.mark.ros

pytest_plugins = ["ros_util"]

S0 = P.SCHEMA["thermal.S0"].default
BAD = {
    "sun_flux": [math.nan, math.inf, -math.inf, -5.0, 1e30],
    "illumination": [math.nan, 1.5, -0.1, math.inf],
    "control_torque": [("torque", "z", math.nan), ("torque", "z", 1e30), ("torque", "z", -math.inf),
                       ("force", "x", math.inf), ("torque", "x", 1e30)],
}


def wrench(part: str = "torque", axis: str = "z", value: float = 0.0) -> WrenchStamped:
    msg = WrenchStamped()
    setattr(getattr(msg.wrench, part), axis, value)
    return msg


def diag_values(array: DiagnosticArray, name: str) -> tuple[int, dict]:
    for status in array.status:
        if status.name == name:
            return status.level, {kv.key: kv.value for kv in status.values}
    raise KeyError(name)


def start_plant(probe):
    plant = start_node("plant_node", *params(sun__mode="dark", node__real_time_factor=20.0, node__publish_rate=10.0,
                                             node__telemetry_reliability="reliable", node__telemetry_depth=500,
                                             node__diagnostics_period=0.2),
                       params_file=CONFIG / "boom.yaml")
    reliable = qos(M.TELEMETRY, "reliable", 500)
    boxes = {
        "applied": probe.record("sun_flux_applied", Vector3Stamped, reliable),
        "torque": probe.record("control_torque_applied", WrenchStamped, reliable),
        "imu": probe.record("imu", Imu, reliable),
        "diag": probe.record(M.DIAGNOSTICS_TOPIC, DiagnosticArray, qos(M.COMMAND)),
    }
    pubs = {name: probe.publisher(name, M.TOPICS[name][0], qos(M.COMMAND)) for name in M.INPUT_TOPICS}
    probe.wait_recording(plant)
    for pub in pubs.values():
        probe.wait_matched(pub, plant)
    # the plant runs from start-up: see it untouched before any input, so the recorded sets hold the initial values
    wait_until(lambda: boxes["applied"] and boxes["torque"] and boxes["imu"], 30, "the first samples", plant)
    return plant, boxes, pubs


def test_corrupt_inputs_are_rejected_and_counted_state_unchanged(probe):
    plant, box, pub = start_plant(probe)
    applied, torque = box["applied"], box["torque"]
    flux_is = lambda S: lambda: applied and applied[-1].vector.x == S  # noqa: E731

    pub["sun_flux"].publish(Float64(data=1000.0))
    wait_until(flux_is(1000.0), 30, "flux 1000 applied", plant)
    t_lit = applied[-1].vector.y
    for value in BAD["sun_flux"]:
        pub["sun_flux"].publish(Float64(data=value))
    for value in BAD["illumination"]:
        pub["illumination"].publish(Float64(data=value))
    for part, axis, value in BAD["control_torque"]:
        pub["control_torque"].publish(wrench(part, axis, value))
    # valid markers behind the bad messages (reliable, in order): once they act, the bad ones were handled
    pub["control_torque"].publish(wrench(value=0.5))
    wait_until(lambda: torque and torque[-1].wrench.torque.z == 0.5, 30, "the valid torque", plant)
    pub["illumination"].publish(Float64(data=0.5))
    wait_until(flux_is(0.5 * S0), 30, "illumination 0.5 applied", plant)

    fluxes = {m.vector.x for m in applied}
    assert fluxes == {0.0, 1000.0, 0.5 * S0}, f"no corrupt value reached the plant: {fluxes}"
    assert {m.vector.y for m in applied if m.vector.x == 1000.0} == {t_lit}, "state unchanged by the rejections"
    assert {m.wrench.torque.z for m in torque} == {0.0, 0.5}
    assert all(math.isfinite(M.theta_from_quaternion(m.orientation)) for m in box["imu"])

    def counted():
        if not box["diag"]:
            return None
        level, values = diag_values(box["diag"][-1], "plant: inputs")
        counts = {k: int(values[f"rejected_{k}"]) for k in BAD}
        return (level, values) if counts == {k: len(v) for k, v in BAD.items()} else None

    level, values = wait_until(counted, 30, "the rejection counters", plant)
    assert level == DiagnosticStatus.WARN and int(values["rejected_total"]) == sum(map(len, BAD.values()))
    assert values["last_rejection"].startswith(("sun_flux", "illumination", "control_torque"))
    warnings = procs.output(plant).count("input rejected, state unchanged")
    assert 1 <= warnings < sum(map(len, BAD.values())), f"{warnings} warnings: throttled, but not silent"

    # eclipse holds the flux at 0 and gives it back
    pub["eclipse"].publish(Bool(data=True))
    wait_until(flux_is(0.0), 30, "eclipse: flux 0", plant)
    pub["eclipse"].publish(Bool(data=False))
    wait_until(flux_is(0.5 * S0), 30, "eclipse over: flux back", plant)


def test_services_light_pause_and_reset(probe):
    plant, box, _ = start_plant(probe)
    applied, imu, diag = box["applied"], box["imu"], box["diag"]
    response = probe.call(SetBool, "/plant/set_sunlight", SetBool.Request(data=True), plant)
    assert response.success and "sunlight on" in response.message
    wait_until(lambda: applied and applied[-1].vector.x == S0, 30, "sunlight", plant)
    wait_until(lambda: imu and abs(M.theta_from_quaternion(imu[-1].orientation)) > 1e-4, 30, "a pointing error",
               plant)

    assert probe.call(SetBool, "/plant/run", SetBool.Request(data=False), plant).success
    n = len(diag)
    wait_until(lambda: len(diag) >= n + 3, 30, "diagnostics while paused", plant)
    times = [diag_values(d, "plant: timing")[1] for d in diag[-2:]]
    assert [t["state"] for t in times] == ["paused", "paused"]
    assert times[0]["sim_time_s"] == times[1]["sim_time_s"], "paused: sim time stands still"

    before = len(imu)
    response = probe.call(Trigger, "/plant/reset", Trigger.Request(), plant)
    assert response.success and "t = 0" in response.message
    assert probe.call(SetBool, "/plant/run", SetBool.Request(data=True), plant).success
    wait_until(lambda: any(M.stamp_ns(m.header) == 0 for m in imu[before:]), 30, "the sample at t = 0", plant)
    first = next(m for m in imu[before:] if M.stamp_ns(m.header) == 0)
    assert M.theta_from_quaternion(first.orientation) == 0.0 and first.angular_velocity.z == 0.0
    wait_until(lambda: applied and M.stamp_ns(applied[-1].header) > 1e9, 30, "1 s after the reset", plant)
    assert applied[-1].vector.x == 0.0, "reset: the sun.* schedule again (dark here), the sunlight input gone"
