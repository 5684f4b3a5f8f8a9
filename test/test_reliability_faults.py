"""Faults (issue 9): signals during a plant recording, a 5 s stall, a subscriber or the Rerun server dying.

* SIGINT and SIGTERM while the plant records: exit 0, a complete MCAP (footer,
  summary, statistics), read through its index by the ``mcap`` library.
* SIGKILL while the plant records at real time: its writer process finishes the file (complete) with a prefix
  of the samples; the samples lost (published, seen by a reliable subscriber,
  but not in the file) are at most 1 s of data.
* A 5 s SIGSTOP/SIGCONT of the plant at real time: with ``node.max_lag`` = 0
  it catches up exactly (sim time is back on the wall-clock schedule,
  overruns reported); with ``node.max_lag`` = 1 s it resyncs (reported with
  the skipped wall time; sim time then trails the wall clock by that much).
  In both, every sample is there, sim time never jumps and θ(t) is the batch
  simulation.
* A subscriber process or the Rerun gRPC server (``rerun.mode connect``)
  SIGKILLed mid-run: the plant keeps publishing every sample at real time
  with no loop error, and still shuts down cleanly.
"""

from __future__ import annotations

import os
import signal
import subprocess
import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from mcap.reader import make_reader
from ros_util import CONFIG, params, schedule_drift, start_node, wait_until
from sensor_msgs.msg import Imu
from std_srvs.srv import SetBool

import procs
from thermal_attitude.io.mcap_reader import McapReader
from thermal_attitude.io.mcap_writer import serialize
from thermal_attitude.model import params as P
from thermal_attitude.model.planar.simulate import simulate
from thermal_attitude.ros.qos import qos
from thermal_attitude.topics import planar as M
from thermal_attitude.viz import servers as rv

pytestmark = pytest.mark.ros

pytest_plugins = ["ros_util"]

RATE, DT = 10.0, 0.01
PERIOD_NS = round(1e9 / RATE)
RELIABLE = qos(M.TELEMETRY, "reliable", 2000)
S0 = P.SCHEMA["thermal.S0"].default


def plant_args(**extra) -> list[str]:
    values = dict(node__autostart=False, node__publish_rate=RATE, node__telemetry_reliability="reliable",
                  node__telemetry_depth=2000, node__diagnostics_period=0.5)
    values.update(extra)
    return params(**values)


def diagnostics(box, status_name: str) -> list[dict]:
    out = []
    for array in list(box):
        for status in array.status:
            if status.name == status_name:
                out.append({kv.key: kv.value for kv in status.values})
    return out


class Timed(list):
    """(arrival wall time, stamp ns, θ) of every imu sample (reliable, deep); holds its subscription."""

    subscription = None


def timed_imu(probe) -> Timed:
    box = Timed()
    box.subscription = probe.node.create_subscription(
        Imu, "imu", lambda m: box.append((time.monotonic(), M.stamp_ns(m.header), M.theta_from_quaternion(
            m.orientation))), RELIABLE)
    return box


def start_lit(probe, plant, box: Timed) -> None:
    """Sunlight from t = 0, then run (the batch sunrise at t = 0)."""
    wait_until(lambda: box.subscription.get_publisher_count() >= 1, 20, "the plant's imu", plant)
    assert probe.call(SetBool, "/plant/set_sunlight", SetBool.Request(data=True), plant).success
    assert probe.call(SetBool, "/plant/run", SetBool.Request(data=True), plant).success
    wait_until(lambda: box, 20, "the first sample", plant)


def newest(box) -> int:
    return box[-1][1] if box else -1


def assert_every_sample_and_batch_theta(box) -> None:
    box = list(box)  # a snapshot: the probe's executor keeps appending
    stamps = [s for _, s, _ in box]
    assert stamps == [k * PERIOD_NS for k in range(len(stamps))], "every sample, in order, none skipped or repeated"
    _, base = P.load_yaml(CONFIG / "boom.yaml")
    duration = stamps[-1] * 1e-9
    batch = simulate(P.validate({"sun.sunrise_time": 0.0}, base=base), duration=duration, dt=DT)
    k = [round(s * 1e-9 / DT) for s in stamps]
    theta = np.array([th for *_, th in box])
    assert np.max(np.abs(theta - batch["theta"][k])) <= 1e-9 * np.max(np.abs(batch["theta"])), "the batch θ(t)"


# --- signals during a recording -----------------------------------------------------------------------------------


def signalled(probe, sig, path, rtf: float, sim_ns: float):
    """A recording plant at real-time factor ``rtf``, lit and run until ``sim_ns`` of sim time has arrived, then
    sent ``sig``: it exits 0; returns (the plant, the imu samples received)."""
    plant = start_node("plant_node", *plant_args(node__real_time_factor=rtf, log__mcap_path=str(path)),
                       params_file=CONFIG / "boom.yaml")
    box = timed_imu(probe)
    start_lit(probe, plant, box)
    wait_until(lambda: newest(box) >= sim_ns, 30, f"{sim_ns * 1e-9:g} s of sim time", plant)
    os.killpg(plant.pid, sig)
    assert plant.wait(timeout=30) == 0, procs.output(plant)
    return plant, box


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_in_fast_mode_stops_the_plant_without_an_error_line(probe, tmp_path, sig):
    """In fast mode the stepping thread is publishing when the signal shuts the context down: its failed
    publishes until the node closes are no error, and the plant says nothing of them."""
    plant, _ = signalled(probe, sig, tmp_path / "fast.mcap", 0.0, 200e9)
    out = procs.output(plant)
    assert "plant loop error" not in out and "Traceback" not in out and "ERROR" not in out, out


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_sigint_and_sigterm_leave_a_complete_mcap(probe, tmp_path, sig):
    path = tmp_path / "signalled.mcap"
    _, box = signalled(probe, sig, path, 4.0, 4e9)

    reader = McapReader(path)
    assert not reader.recovered and not reader.truncated, reader.problem
    with open(path, "rb") as f:
        mcap = make_reader(f)
        summary = mcap.get_summary()
        assert summary is not None and summary.statistics is not None and summary.chunk_indexes
        messages = [(c.topic, m.log_time, m.data) for _, c, m in mcap.iter_messages()]
    assert summary.statistics.message_count == len(messages)
    topics = {t for t, _, _ in messages}
    assert {f"/{name}" for name in M.OUTPUT_TOPICS} | {M.CLOCK_TOPIC, M.DIAGNOSTICS_TOPIC} <= topics, topics
    imu = [(t, d) for topic, t, d in messages if topic == "/imu"]
    assert [t for t, _ in imu] == [k * PERIOD_NS for k in range(len(imu))], "every sample up to the signal"
    received = {s for _, s, _ in box}
    assert received <= {t for t, _ in imu}, "every sample received before the signal is in the file"


def test_sigkill_of_the_plant_leaves_a_complete_file_short_of_at_most_1_s(probe, tmp_path):
    path = tmp_path / "killed.mcap"
    plant = start_node("plant_node", *plant_args(node__real_time_factor=1.0, log__mcap_path=str(path)),
                       params_file=CONFIG / "boom.yaml")
    live = probe.record("imu", Imu, RELIABLE)
    diag = probe.record(M.DIAGNOSTICS_TOPIC, DiagnosticArray, qos(M.COMMAND))
    box = timed_imu(probe)
    start_lit(probe, plant, box)
    wait_until(lambda: newest(box) >= 3e9, 30, "3 s of sim time", plant)
    import psutil

    writer = next(c for c in psutil.Process(plant.pid).children(recursive=True)
                  if "thermal_attitude.io.mcap_child" in " ".join(c.cmdline()))
    os.killpg(plant.pid, signal.SIGKILL)
    plant.wait(timeout=10)
    writer.wait(timeout=30)  # the writer process outlives the plant, finishes the file and exits
    reader = McapReader(path)
    assert not reader.recovered and not reader.truncated
    imu = [m for m in reader.messages() if m.topic == "/imu"]
    # every sample on disk was published, reliably: wait until the probe holds them all (no sleep); samples
    # still on the wire after that are not counted, which can only understate the loss bound's margin
    wait_until(lambda: {m.log_time for m in imu} <= {s for _, s, _ in box}, 30, "every recovered sample received")
    published = max(len({s for _, s, _ in box}), max((int(d["samples_total"]) for d in
                                                        diagnostics(diag, "plant: timing")), default=0))
    assert [m.log_time for m in imu] == [k * PERIOD_NS for k in range(len(imu))], "a prefix of the samples"
    by_stamp = {M.stamp_ns(m.header): serialize(m) for m in live}
    assert all(by_stamp[m.log_time] == m.data for m in imu), "recovered payloads are what was published"
    lost = published - len(imu)
    print(f"SIGKILL: recovered {len(imu)}/{published} imu samples, lost {lost / RATE:.2f} s")
    assert 0 <= lost <= RATE * 1.0, f"lost {lost} samples = {lost / RATE:.2f} s of data"
    assert len(imu) >= 20


# --- a 5 s stall --------------------------------------------------------------------------------------------------

STALL = 5.0


def wall_minus_sim(samples) -> float:
    """Smallest arrival wall time − sim stamp over samples: the schedule's offset plus the least latency."""
    return min(w - s * 1e-9 for w, s, _ in samples)


@pytest.mark.parametrize("max_lag", [0.0, 1.0], ids=["max_lag_0_catch_up", "max_lag_1_resync"])
def test_stall_of_5_s_is_caught_up_or_resynced_and_reported(probe, max_lag):
    plant = start_node("plant_node", *plant_args(node__real_time_factor=1.0, node__max_lag=max_lag),
                       params_file=CONFIG / "boom.yaml")
    diag = probe.record(M.DIAGNOSTICS_TOPIC, DiagnosticArray, qos(M.COMMAND))
    box = timed_imu(probe)
    start_lit(probe, plant, box)
    wait_until(lambda: newest(box) >= 2e9, 30, "2 s of sim time", plant)
    os.killpg(plant.pid, signal.SIGSTOP)
    time.sleep(STALL)  # the stall itself
    os.killpg(plant.pid, signal.SIGCONT)
    resumed = time.monotonic()
    wait_until(lambda: box[-1][0] > resumed + 2.5, 30, "2.5 s after the stall", plant)
    n_before = sum(1 for w, _, _ in box if w < resumed - STALL)
    before, after = box[:n_before], [b for b in box if b[0] > resumed + 1.0]
    shift = wall_minus_sim(after) - wall_minus_sim(before)
    timing = wait_until(lambda: (d := diagnostics(diag, "plant: timing")) and d[-1]["state"] == "running" and
                        float(d[-1]["sim_time_s"]) > after[0][1] * 1e-9 and d, 30, "diagnostics after", plant)
    last = timing[-1]
    print(f"stall {STALL} s, max_lag {max_lag}: wall-sim shift {shift:.3f} s, overruns {last['overruns_total']},"
          f" resyncs {last['resyncs_total']}, skipped {last['resync_skipped_s']} s,"
          f" max lateness {max(float(d['lateness_max_ms']) for d in timing):.0f} ms")
    assert_every_sample_and_batch_theta(box)
    assert int(last["loop_errors"]) == 0
    if max_lag == 0.0:
        assert abs(shift) < 0.25, f"caught up: back on the wall-clock schedule (shift {shift:.3f} s)"
        assert int(last["overruns_total"]) >= 0.9 * STALL / DT, "each step run late is reported as an overrun"
        assert max(float(d["lateness_max_ms"]) for d in timing) >= 0.9 * STALL * 1e3
        assert "catching up" in procs.output(plant)
    else:
        skipped = float(last["resync_skipped_s"])
        assert int(last["resyncs_total"]) == 1
        assert STALL - 0.2 < skipped < STALL + 1.0, skipped
        assert abs(shift - skipped) < 0.25, f"sim time trails the wall clock by the reported {skipped} s"
        drift, span = schedule_drift([(w, s) for w, s, _ in after], window=0.5)  # the rule, not one sample
        assert span >= 0.5 and abs(drift) < 0.1, f"no catch-up burst after a resync: drift {drift:.3f} s"
        assert "schedule restarted" in procs.output(plant)


# --- a subscriber or the Rerun server dying -----------------------------------------------------------------------

SUBSCRIBER = """
import rclpy
from sensor_msgs.msg import Imu
from thermal_attitude.topics import planar as M
from thermal_attitude.ros.qos import qos

rclpy.init()
node = rclpy.create_node("doomed_subscriber")
count = [0]
def on_imu(msg):
    count[0] += 1
    print(count[0], flush=True)
node.create_subscription(Imu, "imu", on_imu, qos(M.TELEMETRY, "reliable", 2000))
rclpy.spin(node)
"""


def assert_keeps_running(plant, box, diag) -> None:
    """After a kill: every sample still comes, at real time, without a loop error; the plant then stops cleanly."""
    since, sim_since = time.monotonic(), newest(box) * 1e-9
    wait_until(lambda: box[-1][0] > since + 3.0, 30, "3 s after the kill", plant)
    assert plant.poll() is None, procs.output(plant)
    stamps = [s for _, s, _ in box]
    assert stamps == [k * PERIOD_NS for k in range(len(stamps))], "no sample lost or repeated"
    # real time, by its rule: the schedule's offset (least latency per second) drifts less than 0.1 s over the
    # ~2 s between the first and the last second of samples after the kill (5 %)
    drift, span = schedule_drift([(w, s) for w, s, _ in box if w > since + 0.5])
    assert span >= 1.0 and abs(drift) < 0.1, f"real time: schedule drift {drift:.3f} s over {span:.2f} s"
    windows = wait_until(lambda: [d for d in diagnostics(diag, "plant: timing")
                                  if float(d["sim_time_s"]) > sim_since + 1.0], 30, "diagnostics after the kill", plant)
    assert all(int(d["loop_errors"]) == 0 and int(d["sink_errors"]) == 0 for d in windows)
    assert "[ERROR]" not in procs.output(plant)
    assert procs.stop(plant) == 0, procs.output(plant)


def test_a_subscriber_dying_does_not_disturb_the_plant(probe):
    plant = start_node("plant_node", *plant_args(node__real_time_factor=1.0), params_file=CONFIG / "boom.yaml")
    diag = probe.record(M.DIAGNOSTICS_TOPIC, DiagnosticArray, qos(M.COMMAND))
    box = timed_imu(probe)
    doomed = procs.spawn([procs.PYTHON, "-c", SUBSCRIBER], procs.ros_env(), stdout=subprocess.PIPE)
    wait_until(lambda: probe.node.count_subscribers("imu") >= 2, 20, "the second subscriber", doomed)
    start_lit(probe, plant, box)
    for _ in range(10):
        assert doomed.stdout.readline(), procs.output(doomed)
    os.killpg(doomed.pid, signal.SIGKILL)
    doomed.wait(timeout=10)
    assert_keeps_running(plant, box, diag)


def test_the_rerun_server_dying_does_not_disturb_the_plant(probe):
    port = rv.free_port("127.0.0.1")
    server = procs.spawn([rv.rerun_executable(), "--serve-grpc", "--bind", "127.0.0.1", "--port", str(port)],
                         procs.ros_env())
    rv.wait_listening("127.0.0.1", port, 30, server)
    plant = start_node("plant_node", *plant_args(node__real_time_factor=1.0, rerun__mode="connect",
                                                 rerun__url=f"rerun+http://127.0.0.1:{port}/proxy"),
                       params_file=CONFIG / "boom.yaml")
    diag = probe.record(M.DIAGNOSTICS_TOPIC, DiagnosticArray, qos(M.COMMAND))
    box = timed_imu(probe)
    start_lit(probe, plant, box)
    wait_until(lambda: any(int(d.get("rerun_sent_rows", 0)) >= 10 for d in diagnostics(diag, "plant: timing")), 30,
               "samples sent to the Rerun server", plant)
    os.killpg(server.pid, signal.SIGKILL)
    server.wait(timeout=10)
    assert_keeps_running(plant, box, diag)
