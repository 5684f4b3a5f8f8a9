"""Damaged and interrupted recordings: recovery, signals, and clear errors for bad files.

A recording killed with SIGKILL keeps every chunk already written; the
recovering reader returns all messages before the open chunk, whose log-time
span is below ``chunk_span`` (0.5 s), so at most 0.5 s of data is lost.
SIGINT/SIGTERM close the file completely.  A truncated file, a non-MCAP
file and a missing path give one-line messages from ``info`` and ``replay``.
"""

from __future__ import annotations

import functools
import json
import os
import random
import signal
import subprocess
import time

import pytest
from cli_util import run_here
from mcap.reader import make_reader
from std_msgs.msg import Float64

import procs
from thermal_attitude.io.mcap_reader import McapReader, McapReadError
from thermal_attitude.io.mcap_writer import McapLogger, install_signal_close, log_simulation
from thermal_attitude.model import params as P
from thermal_attitude.model.planar.presets import SOLAR_PANEL
from thermal_attitude.model.planar.simulate import simulate

CLI = [procs.PYTHON, "-m", "thermal_attitude.cli"]
REPLAY = [procs.PYTHON, "-m", "thermal_attitude.ros.replay"]


@pytest.fixture(scope="module")
def complete(tmp_path_factory):
    """A complete 20 s solar-panel recording and its messages as the mcap library reads them."""
    path = tmp_path_factory.mktemp("recovery") / "panel.mcap"
    p = P.validate(SOLAR_PANEL)
    log_simulation(simulate(p, duration=20.0), path, p)
    with open(path, "rb") as f:
        reader = make_reader(f)
        messages = [(c.topic, m.log_time, m.sequence, m.data) for _, c, m in reader.iter_messages(log_time_order=False)]
        chunks = reader.get_summary().chunk_indexes
    return path, messages, chunks


def recovered(path) -> list[tuple]:
    reader = McapReader(path)
    return [(m.topic, m.log_time, m.sequence, m.data) for m in reader.messages()]


@pytest.mark.slow
def test_truncated_file_gives_back_every_chunk_before_the_cut(complete, tmp_path):
    path, messages, chunks = complete
    data = path.read_bytes()
    ends = [c.chunk_start_offset + c.chunk_length for c in chunks]
    rng = random.Random(7)
    cuts = sorted({e + d for e in ends[::7] for d in (-1, 0, 1)} | {rng.randrange(len(data)) for _ in range(10)})
    for cut in cuts:
        cut_path = tmp_path / "cut.mcap"
        cut_path.write_bytes(data[:cut])
        reader = McapReader(cut_path)
        expected = sum(chunk_messages(c, messages) for c, end in zip(chunks, ends, strict=True) if end <= cut)
        assert reader.recovered and reader.truncated and reader.problem
        got = recovered(cut_path)
        assert got == messages[:expected], cut
        assert reader.message_count == expected


def chunk_messages(chunk, messages) -> int:
    """Messages in ``chunk``: those with log times in its range (chunks do not overlap here)."""
    return sum(1 for m in messages if chunk.message_start_time <= m[1] <= chunk.message_end_time)


def test_corrupt_chunk_stops_the_recovery_cleanly(complete, tmp_path):
    path, messages, chunks = complete
    data = bytearray(path.read_bytes())
    bad = chunks[5]
    data[bad.chunk_start_offset + bad.chunk_length // 2] ^= 0xFF  # inside the compressed data
    (tmp_path / "x.mcap").write_bytes(bytes(data[:bad.chunk_start_offset + bad.chunk_length + 100]))
    reader = McapReader(tmp_path / "x.mcap")
    assert reader.truncated and "corrupt" in reader.problem
    expected = sum(chunk_messages(c, messages) for c in chunks[:5])
    assert recovered(tmp_path / "x.mcap") == messages[:expected]


KILLED_WRITER = """
import sys, time
from geometry_msgs.msg import WrenchStamped
from std_msgs.msg import Float64
from thermal_attitude.io.mcap_writer import McapLogger
log = McapLogger(sys.argv[1], background=sys.argv[2] == "1")  # default bounds: 1 MiB, 0.5 s of log time and of wall
t0 = time.monotonic()
for k in range(10**6):  # 100 Hz in real time, three topics, like a live plant
    delay = t0 + 0.01 * k - time.monotonic()
    if delay > 0:
        time.sleep(delay)
    stamp = 10_000_000 * k
    w = WrenchStamped()
    w.header.stamp.sec, w.header.stamp.nanosec = divmod(stamp, 10**9)
    w.wrench.torque.z = 1e-3 * k
    log.write("disturbance_torque", w, stamp)
    log.write("theta", Float64(data=float(k)), stamp)
    log.write("/clock_like", Float64(data=-float(k)), stamp)
    print(k, flush=True)
"""


@pytest.mark.slow
@pytest.mark.parametrize("background", ["0", "1"])
def test_sigkill_loses_at_most_the_open_chunk(tmp_path, background):
    """Written in the caller's thread, or queued for the writer thread (printed once queued)."""
    path = tmp_path / "killed.mcap"
    proc = procs.spawn([procs.PYTHON, "-c", KILLED_WRITER, str(path), background], procs.ros_env(),
                       stdout=subprocess.PIPE)
    lines = []
    deadline = time.monotonic() + 25
    while len(lines) < 300 and time.monotonic() < deadline:  # >= 3 s of data
        line = proc.stdout.readline()
        assert line, f"writer exited: {procs.output(proc)}"
        lines.append(line)
    assert len(lines) >= 300
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=10)
    lines += proc.stdout.readlines()
    last = int(lines[-1])  # the last step whose three writes completed
    reader = McapReader(path)
    assert reader.recovered
    msgs = list(reader.messages())
    theta = [m for m in msgs if m.topic == "/theta"]
    # a prefix: every step from 0 on, in order, complete on each topic
    assert [m.sequence for m in theta] == list(range(len(theta)))
    assert [Float64Value(m.data) for m in theta] == [float(k) for k in range(len(theta))]
    assert {t.count for t in reader.topics.values()} == {len(theta)}
    lost_steps = last - theta[-1].log_time // 10_000_000  # steps written by the writer but not recovered
    assert lost_steps <= 50, f"lost {lost_steps} steps = {lost_steps / 100:.2f} s of data"  # chunk_span = 0.5 s
    assert len(msgs) >= 3 * (last + 1 - 50)


def Float64Value(data: bytes) -> float:  # noqa: N802 - reads like the type it decodes
    from rclpy.serialization import deserialize_message

    return deserialize_message(data, Float64).data


SIGNALLED_WRITER = """
import sys, time
from std_msgs.msg import Float64
from thermal_attitude.io.mcap_writer import McapLogger, install_signal_close
log = McapLogger(sys.argv[1], background=sys.argv[2] == "1")
install_signal_close(log)
for k in range(10**7):
    log.write("theta", Float64(data=float(k)), 1_000_000 * k)
    if k % 100 == 0:
        print(k, flush=True)
    time.sleep(0.0002)
"""


@pytest.mark.parametrize("background", ["0", "1"])
@pytest.mark.parametrize("sig, status", [(signal.SIGTERM, 143), (signal.SIGINT, None)])
def test_sigint_and_sigterm_close_the_file_complete(tmp_path, sig, status, background):
    path = tmp_path / "signalled.mcap"
    proc = procs.spawn([procs.PYTHON, "-c", SIGNALLED_WRITER, str(path), background], procs.ros_env(),
                       stdout=subprocess.PIPE)
    lines = [proc.stdout.readline() for _ in range(20)]
    assert lines[-1], procs.output(proc)
    proc.send_signal(sig)
    code = proc.wait(timeout=20)
    assert code == status if status is not None else code in (-signal.SIGINT, 130, 1)
    last = int([x for x in lines + proc.stdout.readlines() if x.strip()][-1])
    reader = McapReader(path)
    assert not reader.recovered and not reader.truncated  # footer, summary, statistics: a complete file
    seq = [m.sequence for m in reader.messages()]
    assert seq == list(range(len(seq))) and len(seq) >= last + 1


def test_signal_handler_closes_then_chains_to_the_previous_handler(tmp_path):
    calls = []
    previous = signal.signal(signal.SIGUSR1, lambda num, frame: calls.append(num))
    try:
        log = McapLogger(tmp_path / "chained.mcap")
        log.write("theta", Float64(data=1.0), 0)
        install_signal_close(log, signals=(signal.SIGUSR1,))
        signal.raise_signal(signal.SIGUSR1)
        assert log.closed and calls == [signal.SIGUSR1]
        assert not McapReader(tmp_path / "chained.mcap").recovered
    finally:
        signal.signal(signal.SIGUSR1, previous)


def run(cmd, timeout=60):
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=procs.ros_env())


PROGS = (("info", "thermal-attitude info"), ("replay", "replay"))


def here(prog: str, *args) -> subprocess.CompletedProcess:
    """``thermal-attitude info ARGS`` or ``replay ARGS`` in this process (replay: what it does before its node)."""
    from thermal_attitude.ros import replay

    return run_here("info", *args) if prog == "info" else run_here(*args, main=replay.main)


@pytest.fixture
def bad_files(complete, tmp_path):
    path, _, _ = complete
    truncated = tmp_path / "truncated.mcap"
    truncated.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    not_mcap = tmp_path / "notes.mcap"
    not_mcap.write_text("just some text\n")
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    return {"truncated": truncated, "not_mcap": not_mcap, "missing": tmp_path / "nope.mcap", "empty": empty,
            "directory": tmp_path}


@pytest.mark.parametrize("kind, message", [("not_mcap", "not an MCAP file"), ("missing", "no such file"),
                                           ("empty", "empty file"), ("directory", "is a directory")])
def test_bad_files_give_one_line_errors(bad_files, kind, message):
    with pytest.raises(McapReadError, match=message):
        McapReader(bad_files[kind])
    for prog, name in PROGS:
        done = here(prog, bad_files[kind])
        assert done.returncode == 2, done
        assert "Traceback" not in done.stderr
        assert done.stderr.strip() == done.stderr.strip().splitlines()[0]
        assert done.stderr.startswith(f"{name}: error: ") and message in done.stderr


def test_a_bad_file_is_one_line_and_exit_2_from_a_real_process(bad_files):
    """What a shell sees of each program: status 2 and one line on stderr, no traceback (the checks in this
    process cannot see what a real interpreter adds: warnings, native libraries' output, an uncaught trace)."""
    for cmd, prog in ((CLI + ["info"], "thermal-attitude info"), (REPLAY, "replay")):
        done = run(cmd + [str(bad_files["not_mcap"])])
        assert done.returncode == 2 and "Traceback" not in done.stderr
        assert done.stderr.count("\n") == 1 and done.stderr.startswith(f"{prog}: error: ")


def test_truncated_file_is_described_with_a_warning(bad_files, complete):
    done = here("info", "--json", bad_files["truncated"])
    assert done.returncode == 0 and "Traceback" not in done.stderr
    assert done.stderr.startswith("thermal-attitude info: warning:") and "truncated" in done.stderr
    s = json.loads(done.stdout)
    _, messages, _ = complete
    assert s["truncated"] and not s["complete"] and 0 < s["messages"] < len(messages)
    assert s["readable_bytes"] <= s["bytes"]


def test_info_lists_topics_types_counts_duration_and_rates(complete):
    path, messages, _ = complete
    done = here("info", path)
    assert done.returncode == 0, done.stderr
    text = done.stdout
    assert "Status:            complete" in text and "Duration:          20.000000000s" in text
    assert f"Messages:          {len(messages)}" in text and "Compression:       zstd" in text
    line = next(x for x in text.splitlines() if "/delta_T" in x)
    assert "sensor_msgs/msg/Temperature" in line and "Count: 2001" in line and "100 Hz" in line
    assert "Serialization Format: cdr" in line
    s = json.loads(here("info", "--json", path).stdout)
    assert {t["topic"]: t["count"] for t in s["topics"]} == {t: 2001 for t in {m[0] for m in messages}}
    assert {round(t["rate_hz"], 9) for t in s["topics"]} == {100.0}


def test_messages_after_close_are_refused_and_close_is_idempotent(tmp_path):
    log = McapLogger(tmp_path / "c.mcap")
    log.write("theta", Float64(data=1.0), 0)
    log.close()
    log.close()
    with pytest.raises(ValueError, match="closed"):
        log.write("theta", Float64(data=1.0), 1)
    assert McapReader(tmp_path / "c.mcap").message_count == 1


@pytest.mark.ros
def test_corrupt_chunk_in_a_complete_file_is_a_clear_error(complete, tmp_path):
    path, _, chunks = complete
    data = bytearray(path.read_bytes())
    data[chunks[3].chunk_start_offset + chunks[3].chunk_length // 2] ^= 0xFF
    bad = tmp_path / "bitflip.mcap"
    bad.write_bytes(bytes(data))
    reader = McapReader(bad)  # the summary is intact: opening works
    assert not reader.recovered
    with pytest.raises(McapReadError, match="corrupt data in an indexed chunk"):
        list(reader.messages())
    done = run(REPLAY + [str(bad), "--rate", "1000"])
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert "replay: error: " in done.stderr and "corrupt data" in done.stderr


def shipped_boom():
    """The shipped boom bag's bytes (a fresh copy to modify), chunk indexes and messages (read by mcap)."""
    data, chunks, messages = _shipped_boom()
    return bytearray(data), chunks, messages


@functools.cache
def _shipped_boom():
    shipped = procs.REPO_ROOT / "bags" / "boom_sunrise.mcap"
    with open(shipped, "rb") as f:
        reader = make_reader(f)
        chunks = reader.get_summary().chunk_indexes
        messages = [(c.topic, m.log_time, m.sequence, m.data) for _, c, m in reader.iter_messages(log_time_order=False)]
    return shipped.read_bytes(), chunks, messages


def flip16(data: bytearray, offset: int) -> bytes:
    for i in range(offset, offset + 16):
        data[i] ^= 0xFF
    return bytes(data)


def flipped_bag(tmp_path) -> tuple:
    """16 bytes flipped inside the zstd data of the first chunk after offset 1 000 000 of the shipped boom bag."""
    data, chunks, messages = shipped_boom()
    bad = next(c for c in chunks if c.chunk_start_offset >= 1_000_000)
    assert bad.compression == "zstd"
    flip16(data, bad.chunk_start_offset + bad.chunk_length // 2)
    before = sum(chunk_messages(c, messages) for c in chunks if c.chunk_start_offset < bad.chunk_start_offset)
    complete = tmp_path / "flipped.mcap"
    complete.write_bytes(bytes(data))
    cut = tmp_path / "flipped_cut.mcap"
    cut.write_bytes(bytes(data[:bad.chunk_start_offset + bad.chunk_length + 50_000]))
    return complete, cut, messages[:before], bad


@pytest.mark.slow
def test_sixteen_bytes_flipped_at_one_million_read_cleanly(tmp_path):
    """The reported repro; in the shipped boom bag offset 1 000 000 is inside a chunk's message indexes,
    which the messages do not need: every message reads back, and ``info`` still gives 50 Hz per topic."""
    data, chunks, messages = shipped_boom()
    index = next(c for c in chunks if c.chunk_start_offset + c.chunk_length <= 1_000_000 <
                 c.chunk_start_offset + c.chunk_length + c.message_index_length)
    path = tmp_path / "flipped.mcap"
    path.write_bytes(flip16(data, 1_000_000))
    assert index.compression == "zstd"
    assert sorted(recovered(path)) == sorted(messages)
    done = here("info", "--json", path)
    assert done.returncode == 0 and done.stderr == ""
    assert {round(t["rate_hz"], 9) for t in json.loads(done.stdout)["topics"]} == {50.0}


@pytest.mark.slow
def test_corrupt_zstd_chunk_in_a_cut_file_is_recovered_up_to_it_with_a_warning(tmp_path):
    _, cut, before, bad = flipped_bag(tmp_path)
    reader = McapReader(cut)
    assert reader.truncated and f"record at byte {bad.chunk_start_offset} is corrupt" in reader.problem
    assert recovered(cut) == before and len(before) > 20_000
    done = run(CLI + ["info", "--json", str(cut)])
    assert done.returncode == 0 and "Traceback" not in done.stderr
    assert done.stderr.count("\n") == 1 and done.stderr.startswith("thermal-attitude info: warning:")
    assert "corrupt" in done.stderr and json.loads(done.stdout)["messages"] == len(before)


@pytest.mark.ros
def test_corrupt_zstd_chunk_in_a_complete_file_is_one_line_and_exit_2(tmp_path):
    complete, _, before, _ = flipped_bag(tmp_path)
    reader = McapReader(complete)
    got = []
    with pytest.raises(McapReadError, match="corrupt data in an indexed chunk"):
        got.extend((m.topic, m.log_time, m.sequence, m.data) for m in reader.messages())
    assert sorted(got, key=lambda m: m[1]) == sorted(before, key=lambda m: m[1])  # read up to the corrupt chunk
    done = run(REPLAY + [str(complete), "--rate", "1000"])
    assert done.returncode == 2 and "Traceback" not in done.stderr
    (line,) = [x for x in done.stderr.splitlines() if "error" in x]
    assert line.startswith("replay: error: ") and "corrupt data" in line


@pytest.mark.parametrize("tail", [b"", b"\x00" * 7, bytes(range(256)) * 10, b"\x01" + b"\xff" * 40])
def test_mcap_magic_followed_by_garbage_is_an_error(tmp_path, tail):
    path = tmp_path / "garbage.mcap"
    path.write_bytes(b"\x89MCAP0\r\n" + tail)
    with pytest.raises(McapReadError, match="not an MCAP file: no valid Header record after the magic"):
        McapReader(path)
    for prog, name in PROGS:
        done = here(prog, path)
        assert done.returncode == 2 and "Traceback" not in done.stderr
        assert done.stderr.count("\n") == 1 and done.stderr.startswith(f"{name}: error: ")


def rosbag2_directory(path):
    """A rosbag2 directory (metadata.yaml + one .mcap) written by rosbags, the independent writer."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)
    F64 = ts.types["std_msgs/msg/Float64"]
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conn = w.add_connection("/theta", F64.__msgtype__, typestore=ts)
        for k in range(30):
            w.write(conn, k * 100_000_000, ts.serialize_cdr(F64(data=0.5 * k), F64.__msgtype__))
    return path


def test_info_reads_a_rosbag2_directory_with_one_mcap(tmp_path):
    bag = rosbag2_directory(tmp_path / "bag")
    assert sorted(p.name for p in bag.iterdir()) == ["bag.mcap", "metadata.yaml"]
    reader = McapReader(bag)
    assert reader.path == bag / "bag.mcap" and reader.topics["/theta"].count == 30
    done = here("info", bag)
    assert done.returncode == 0, done.stderr
    assert "Topic: /theta" in done.stdout and "Count: 30" in done.stdout and "10 Hz" in done.stdout
    (bag / "second.mcap").write_bytes((bag / "bag.mcap").read_bytes())
    done = here("info", bag)
    assert done.returncode == 2 and done.stderr.count("\n") == 1 and "2 .mcap files" in done.stderr


def test_replay_help_prints_usage_and_starts_no_node(tmp_path):
    env = dict(procs.ros_env(), ROS_LOG_DIR=str(tmp_path / "roslog"))
    done = subprocess.run(REPLAY + ["--help"], capture_output=True, text=True, timeout=60, env=env)
    assert done.returncode == 0 and done.stderr == ""
    assert done.stdout.startswith("usage: replay ") and "--clock" in done.stdout and "--rate" in done.stdout
    assert "rosbag2 directory" in done.stdout and "Reference: docs/mcap.md" in done.stdout
    assert not (tmp_path / "roslog").exists()  # rclpy.init was never called: no node, no log file


def test_info_into_a_closed_pipe_ends_quietly(complete):
    """``info FILE | head``: the reader is gone before info writes; info exits 0 with nothing on stderr."""
    path, _, _ = complete
    for extra in ([], ["--json"]):
        r, w = os.pipe()
        os.close(r)  # a reader that has already gone: every write to w fails with EPIPE
        try:
            done = subprocess.run(CLI + ["info", *extra, str(path)], stdout=w, stderr=subprocess.PIPE, text=True,
                                  env=procs.ros_env(), timeout=120)
        finally:
            os.close(w)
        assert done.returncode == 0 and done.stderr == "", done.stderr


def test_info_gives_no_sim_time_rate_for_the_wall_clock_diagnostics(tmp_path):
    from diagnostic_msgs.msg import DiagnosticArray

    path = tmp_path / "diag.mcap"
    with McapLogger(path) as log:
        for k in range(5):  # every 0.5 s of wall time, at a real-time factor of 40: 20 s of sim time apart
            msg = DiagnosticArray()
            msg.header.stamp.sec = 20 * k
            log.write("/diagnostics", msg, 20 * k * 1_000_000_000)
            log.write("/x", Float64(data=1.0), 20 * k * 1_000_000_000)
    s = json.loads(here("info", "--json", path).stdout)
    rates = {t["topic"]: t["rate_hz"] for t in s["topics"]}
    assert rates["/diagnostics"] is None and rates["/x"] == pytest.approx(0.05)
    line = next(x for x in here("info", path).stdout.splitlines() if "/diagnostics" in x)
    assert "wall clock" in line and "Hz" not in line
