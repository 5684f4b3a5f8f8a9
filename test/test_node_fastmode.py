"""Fast mode over DDS: /clock advances monotonically, header stamps are sim time, message counts are exact.

The plant runs 20x and unlimited (real_time_factor 0) for 20 s of sim time
at 10 Hz with reliable telemetry deep enough to hold every sample, so every
topic must deliver duration x rate + 1 messages (t = 0 included), stamped
exactly k / rate, and /clock must carry the same instants in increasing order.
In real-time mode sim time must not run ahead of the wall clock.
"""

from __future__ import annotations

import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from ros_util import CONFIG, params, start_node, wait_until
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu
from std_srvs.srv import SetBool

from thermal_attitude.ros.qos import qos
from thermal_attitude.topics import planar as M

pytestmark = pytest.mark.ros

pytest_plugins = ["ros_util"]

RATE, DURATION = 10.0, 20.0
N = int(DURATION * RATE) + 1
STAMPED = [name for name in M.OUTPUT_TOPICS if hasattr(M.TOPICS[name][0], "header")]


def clock_ns(msg: Clock) -> int:
    return msg.clock.sec * 1_000_000_000 + msg.clock.nanosec


@pytest.mark.parametrize("rtf", [20.0, 0.0], ids=["x20", "unlimited"])
def test_fast_mode_clock_stamps_and_counts(probe, rtf):
    plant = start_node("plant_node", *params(
        node__autostart=False, node__real_time_factor=rtf, node__publish_rate=RATE, node__stop_time=DURATION,
        node__telemetry_reliability="reliable", node__telemetry_depth=4 * N,
    ), params_file=CONFIG / "boom.yaml")
    deep = qos(M.TELEMETRY, "reliable", 4 * N)
    clock = probe.record(M.CLOCK_TOPIC, Clock, deep)
    boxes = {name: probe.record(name, M.TOPICS[name][0], deep) for name in M.OUTPUT_TOPICS}
    probe.wait_recording(plant)
    assert probe.call(SetBool, "/plant/run", SetBool.Request(data=True), plant).success
    wait_until(lambda: len(clock) >= N and all(len(b) >= N for b in boxes.values()), 60, "every message", plant)
    time.sleep(0.5)  # nothing more may arrive once the plant holds at stop_time (checked below)

    expected = [round(k / RATE * 1e9) for k in range(N)]
    ticks = [clock_ns(m) for m in clock]
    assert ticks == expected, "/clock: one tick per sample, strictly increasing, exactly k / rate"
    for name in STAMPED:
        stamps = [M.stamp_ns(m.header) for m in boxes[name]]
        assert stamps == expected, f"{name}: header stamps are the sim time of each sample"
    assert len(boxes["theta"]) == N


def test_real_time_mode_does_not_run_ahead_of_the_wall_clock(probe):
    """Also: /diagnostics report the wake lateness and the plant's own overhead per sample, as percentiles."""
    plant = start_node("plant_node", *params(node__publish_rate=RATE, node__autostart=False,
                                             node__diagnostics_period=0.5), params_file=CONFIG / "boom.yaml")
    diag = probe.record(M.DIAGNOSTICS_TOPIC, DiagnosticArray, qos(M.COMMAND))
    arrivals = []
    probe.node.create_subscription(Imu, "imu", lambda m: arrivals.append((time.monotonic(), M.stamp_ns(m.header))),
                                   qos(M.TELEMETRY))
    clock = probe.record(M.CLOCK_TOPIC, Clock, qos(M.TELEMETRY))
    wait_until(lambda: probe.node.count_publishers("imu") >= 1, 20, "the plant", plant)
    assert probe.call(SetBool, "/plant/run", SetBool.Request(data=True), plant).success
    wait_until(lambda: arrivals and arrivals[-1][1] >= 3e9, 30, "3 s of sim time", plant)
    (w0, s0), (w1, s1) = arrivals[0], arrivals[-1]
    assert (s1 - s0) * 1e-9 <= (w1 - w0) + 0.25, "sim time must not run ahead of wall time"
    assert not clock, "no /clock at real time with publish_clock = auto"

    def timing():
        for array in reversed(list(diag)):
            for status in array.status:
                values = {kv.key: kv.value for kv in status.values}
                if status.name == "plant: timing" and int(values["lateness_samples"]) > 0:
                    return values
        return None

    values = wait_until(timing, 10, "a timing status with samples", plant)
    late = [float(values[f"lateness_{q}_ms"]) for q in ("p50", "p99", "max")]
    cost = [float(values[f"overhead_per_sample_{q}_us"]) for q in ("p50", "p99", "max")]
    assert 0.0 <= late[0] <= late[1] <= late[2], values
    assert 0.0 < cost[0] <= cost[1] <= cost[2] < 1e6, values
