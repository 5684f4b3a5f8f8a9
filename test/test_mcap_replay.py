"""``replay`` over real DDS: messages, order, stamps and timing; options; foreign files; a live round trip.

The schedule.  replay sends message i at the absolute deadline
t0 + (log_time_i - log_time_0) / rate.  Each arrival is late by the replay
process's wake-up and scheduling delay, DDS loopback delivery and the probe's
executor thread: a few ms on an idle core, hundreds of ms for a few messages
when the shared cores stall, so no bound on single arrivals is asserted.  What
is asserted is the behaviour: every message, in order, with its recorded
stamp, and arrival spacing that follows the recorded spacing divided by the
rate.  The spacing is the Theil-Sen slope of arrival time against schedule
(the median of all pairwise slopes), which a stall that delays a few messages
cannot move; it must be within 5 % of 1.  A replay that ignored ``--rate 2``
would have slope 2, one that applied it twice 0.5.
"""

from __future__ import annotations

import numpy as np
import pytest
from geometry_msgs.msg import QuaternionStamped
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from ros_util import CONFIG, Probe, params, start_node, wait_until
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from std_srvs.srv import SetBool

import procs
from thermal_attitude.io.mcap_reader import McapReader
from thermal_attitude.io.mcap_writer import log_simulation, serialize
from thermal_attitude.model import params as P
from thermal_attitude.model.planar.presets import SOLAR_PANEL
from thermal_attitude.model.planar.simulate import simulate
from thermal_attitude.ros.qos import qos
from thermal_attitude.topics import planar as M

pytestmark = pytest.mark.ros

pytest_plugins = ["ros_util"]

RELIABLE_ALL = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
TIMEOUT = 30.0


def start_replay(path, *options: str, boxes=()):
    """Start replay; if ``boxes`` are given, wait until their subscriptions see its publishers.

    replay's --wait-for-subscribers covers the publishers' side of discovery and its --delay (2 s
    here) the subscribers' side: data sent to a reader that has not yet matched the writer arrives
    only with a later reliable retransmission, which would look like a timing error.
    """
    proc = procs.spawn([procs.PYTHON, "-m", "thermal_attitude.ros.replay", str(path), *options], procs.ros_env())
    for box in boxes:
        wait_until(lambda box=box: box.subscription.get_publisher_count() > 0, TIMEOUT, "replay's publishers", proc)
    return proc


class Timed(list):
    """(monotonic arrival time, message) pairs."""


def record_timed(probe: Probe, topic: str, msg_type, qos_profile) -> Timed:
    import time

    box = Timed()
    box.subscription = probe.node.create_subscription(msg_type, topic, lambda m: box.append((time.monotonic(), m)),
                                                      qos_profile)
    return box


def assert_on_schedule(arrivals, log_times, rate: float) -> None:
    """The schedule criterion of the module docstring: in order, spaced as the recording divided by the rate."""
    from scipy.stats import theilslopes

    arrivals = np.asarray(arrivals) - arrivals[0]
    schedule = (np.asarray(log_times) - log_times[0]) * 1e-9 / rate
    assert np.all(np.diff(schedule) > 0) and np.all(np.diff(arrivals) >= 0)
    slope = theilslopes(arrivals, schedule).slope
    assert abs(slope - 1.0) < 0.05, slope


@pytest.fixture(scope="module")
def panel_recording(tmp_path_factory):
    """4 s of the solar panel sunrise at 25 Hz, every telemetry topic."""
    p = P.validate(SOLAR_PANEL)
    path = tmp_path_factory.mktemp("replay") / "panel.mcap"
    log_simulation(simulate(p, duration=4.0, dt=0.04), path, p)
    return path


def recorded(path, topic: str):
    return [m for m in McapReader(path).messages([topic])]


def test_replay_sends_the_recorded_messages_in_order_on_schedule(probe, panel_recording):
    boxes = {t: record_timed(probe, "/" + t, M.TOPICS[t][0], RELIABLE_ALL) for t in M.OUTPUT_TOPICS}
    proc = start_replay(panel_recording, "--rate", "2", "--reliable", "--wait-for-subscribers", "1", "--delay", "2",
                        boxes=boxes.values())
    expected = {t: recorded(panel_recording, "/" + t) for t in M.OUTPUT_TOPICS}
    assert len(expected["theta"]) == 101
    wait_until(lambda: all(len(boxes[t]) >= len(expected[t]) for t in boxes), TIMEOUT, "every replayed message", proc)
    wait_until(lambda: proc.poll() is not None, TIMEOUT, "replay to finish")
    assert proc.returncode == 0, procs.output(proc)
    for t in M.OUTPUT_TOPICS:
        got = [serialize(m) for _, m in boxes[t]]
        assert got == [m.data for m in expected[t]], t  # same messages, same order, same bytes
    stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for _, m in boxes["attitude"]]
    assert stamps == [m.log_time for m in expected["attitude"]]
    assert_on_schedule([a for a, _ in boxes["theta"]], [m.log_time for m in expected["theta"]], rate=2.0)


def test_replay_offers_the_recorded_qos_unless_told_otherwise(probe, panel_recording):
    for options, reliability in (((), ReliabilityPolicy.BEST_EFFORT), (("--reliable",), ReliabilityPolicy.RELIABLE)):
        proc = start_replay(panel_recording, "--delay", "60", *options)  # advertise, then wait
        probe.wait_publishers("/theta", proc)
        (info,) = probe.node.get_publishers_info_by_topic("/theta")
        assert info.qos_profile.reliability == reliability  # the file says best effort (sensor-data profile)
        assert info.qos_profile.durability == DurabilityPolicy.VOLATILE
        procs.stop(proc)
        wait_until(lambda: probe.node.count_publishers("/theta") == 0, TIMEOUT, "the replay to leave")


def test_replay_start_offset_topic_filter_loop_and_clock(probe, panel_recording):
    theta = record_timed(probe, "/theta", Float64, RELIABLE_ALL)
    clock = record_timed(probe, "/clock", Clock, RELIABLE_ALL)
    proc = start_replay(panel_recording, "--topics", "theta", "--start", "3", "--rate", "4", "--loop", "--clock",
                        "--reliable", "--wait-for-subscribers", "1", "--delay", "2", boxes=[theta, clock])
    full = recorded(panel_recording, "/theta")
    tail = [m for m in full if m.log_time >= 3_000_000_000]
    assert len(tail) == 26
    wait_until(lambda: len(theta) >= 2 * len(tail) + 1, TIMEOUT, "two loops of /theta", proc)
    assert probe.node.count_publishers("/attitude") == 0  # filtered out: not even advertised
    procs.stop(proc)
    values = [m.data for _, m in theta]
    once = [Float64Value(m.data) for m in tail]
    assert values[: 2 * len(tail)] == once + once
    stamps = [m.clock.sec * 10**9 + m.clock.nanosec for _, m in clock]
    assert min(stamps) >= 3_000_000_000 and max(stamps) <= tail[-1].log_time
    assert {m.log_time for m in tail} <= set(stamps)  # /clock carries each message's recorded time
    jumps = [i for i in range(1, len(stamps)) if stamps[i] < stamps[i - 1]]
    assert len(jumps) >= 1 and all(stamps[i] == tail[0].log_time for i in jumps)  # back to the start per loop
    # while playing, /clock also ticks between messages (40 ms of recording = 10 ms of wall time at x4)
    assert len(set(stamps)) > len(tail)


def Float64Value(data: bytes) -> float:  # noqa: N802 - reads like the type it decodes
    from rclpy.serialization import deserialize_message

    return deserialize_message(data, Float64).data


def test_replay_decodes_a_foreign_recording_with_its_own_schema(probe, tmp_path):
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)
    JS, H, T = (ts.types[n] for n in ("sensor_msgs/msg/JointState", "std_msgs/msg/Header",
                                       "builtin_interfaces/msg/Time"))
    sent = []
    with Writer(tmp_path / "bag", version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conn = w.add_connection("/joints", JS.__msgtype__, typestore=ts)
        for k in range(40):
            m = JS(header=H(stamp=T(sec=k, nanosec=7), frame_id="arm"), name=["shoulder", "elbow"][: 1 + k % 2],
                   position=np.array([0.1 * k, -1.5])[: 1 + k % 2], velocity=np.array([], dtype=float),
                   effort=np.array([2.5 * k]))
            w.write(conn, 1_000_000_000 + k * 50_000_000, ts.serialize_cdr(m, JS.__msgtype__))
            sent.append(m)
    reader = McapReader(tmp_path / "bag" / "bag.mcap")
    assert reader.topics["/joints"].schema_text.startswith("std_msgs/Header header")  # rosbags' own text
    joints = record_timed(probe, "/joints", JointState, RELIABLE_ALL)
    # the rosbag2 directory itself, as `ros2 bag play` takes it
    proc = start_replay(tmp_path / "bag", "--wait-for-subscribers", "1", "--delay", "2", boxes=[joints])
    wait_until(lambda: len(joints) >= 40, TIMEOUT, "the replayed joint states", proc)
    wait_until(lambda: proc.poll() is not None, TIMEOUT, "replay to finish")
    assert proc.returncode == 0, procs.output(proc)
    for (_, got), want in zip(joints, sent, strict=True):
        assert (got.header.stamp.sec, got.header.stamp.nanosec, got.header.frame_id) == (want.header.stamp.sec, 7,
                                                                                         "arm")
        assert list(got.name) == list(want.name)
        assert list(got.position) == list(want.position) and list(got.effort) == list(want.effort)
        assert list(got.velocity) == []
    assert_on_schedule([a for a, _ in joints], [1_000_000_000 + k * 50_000_000 for k in range(40)], rate=1.0)


def test_live_plant_recording_round_trips_through_replay(probe, tmp_path):
    path = tmp_path / "live.mcap"
    telemetry = qos(M.TELEMETRY, depth=1000)
    live = probe.record("/attitude", QuaternionStamped, telemetry)
    plant = start_node("plant_node", *params(node__autostart=False, node__real_time_factor=2.0, node__stop_time=3.0,
                                             log__mcap_path=str(path)), params_file=CONFIG / "boom.yaml")
    probe.wait_recording(plant)
    assert probe.call(SetBool, "/plant/set_sunlight", SetBool.Request(data=True), plant).success
    assert probe.call(SetBool, "/plant/run", SetBool.Request(data=True), plant).success
    wait_until(lambda: live and live[-1].header.stamp.sec >= 3, TIMEOUT, "the plant to reach t = 3 s", plant)
    assert procs.stop(plant) == 0, procs.output(plant)  # SIGINT: the node closes the file
    reader = McapReader(path)
    assert not reader.recovered, reader.problem
    assert set(reader.topics) >= {"/" + t for t in M.OUTPUT_TOPICS}
    file_msgs = {t: recorded(path, "/" + t) for t in M.OUTPUT_TOPICS}
    by_stamp = {m.log_time: m.data for m in file_msgs["attitude"]}
    assert all(m.publish_time == m.log_time for m in file_msgs["attitude"])  # publish_time is the sim-time stamp
    # what went over DDS live is what was recorded (best effort: every received sample is in the file)
    assert len(live) > 0.8 * len(file_msgs["attitude"])
    for msg in live:
        assert serialize(msg) == by_stamp[msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec]
    assert max(np.abs([Float64Value(m.data) for m in file_msgs["theta"]])) > 0  # sunlight bent the boom

    fresh = Probe("fresh_subscriber")
    try:
        boxes = {t: record_timed(fresh, "/" + t, M.TOPICS[t][0], RELIABLE_ALL) for t in M.OUTPUT_TOPICS}
        proc = start_replay(path, "--reliable", "--wait-for-subscribers", "1", "--delay", "2",
                            "--topics", *["/" + t for t in M.OUTPUT_TOPICS], boxes=boxes.values())
        wait_until(lambda: all(len(boxes[t]) >= len(file_msgs[t]) for t in boxes), TIMEOUT, "the replay", proc)
        wait_until(lambda: proc.poll() is not None, TIMEOUT, "replay to finish")
        for t in M.OUTPUT_TOPICS:
            assert [serialize(m) for _, m in boxes[t]] == [m.data for m in file_msgs[t]], t
        stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for _, m in boxes["imu"]]
        assert stamps == [m.log_time for m in file_msgs["imu"]]
        assert_on_schedule([a for a, _ in boxes["imu"]], stamps, rate=1.0)
    finally:
        fresh.close()


@pytest.mark.parametrize("while_", ["playing", "waiting"])
def test_sigint_stops_replay_without_a_stray_rosout_line(probe, panel_recording, while_):
    theta = record_timed(probe, "/theta", Float64, RELIABLE_ALL)
    options = ("--rate", "0.5") if while_ == "playing" else ("--delay", "600")
    proc = start_replay(panel_recording, "--topics", "theta", "--reliable", "--wait-for-subscribers", "1", *options,
                        boxes=[theta])
    if while_ == "playing":
        wait_until(lambda: len(theta) >= 3, TIMEOUT, "replayed samples", proc)
    assert procs.stop(proc) == 0, procs.output(proc)  # SIGINT
    out = procs.output(proc)
    assert "interrupted after" in out and "replayed" not in out
    assert "Failed to publish log message to rosout" not in out and "Traceback" not in out, out
