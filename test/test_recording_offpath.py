"""Recording off the stepping path: the same bytes as before, nothing lost at a signal, and a slow disk never
stalls the plant.

* The logger's records are those of ``mcap.writer.Writer`` (the writer the logger used before), byte for byte:
  a stream of rows and single messages, written through :class:`McapLogger` (directly and through its background
  writer thread), through the plant's :class:`McapWriterProcess` (a writer child process) and through
  ``Writer.add_message`` one message at a time, gives the same file; bad input to the writer process ends it with
  one error line.
* A live plant (a real process, fast mode) records what it publishes: every telemetry message and /clock tick that
  a raw subscriber in this process received, written by ``Writer`` as the logger did (sequence numbers from 0,
  log and publish time = the stamp), equals the plant's own recording in topic, log time, publish time,
  sequence number and payload bytes.
* A plant at real time killed with SIGKILL loses at most the last half second of its recording: its writer process
  outlives it, finishes the file completely and exits; with the writer killed too, the file is cut and recovered.
  SIGINT and SIGTERM leave a complete file holding every sample received.
* A disk that stops taking data (a FIFO nobody reads) does not stall the plant: it runs to ``node.stop_time`` in
  fast mode while the logger's queue is full, /diagnostics counts the dropped messages, and the file, read once
  the FIFO drains, is complete with the sequence numbers of the dropped rows skipped (each message keeps its
  sample's number).
"""

from __future__ import annotations

import os
import random
import signal
import threading

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer
from ros_util import CONFIG, params, start_node, wait_until
from rosgraph_msgs.msg import Clock
from std_srvs.srv import SetBool

import procs
from thermal_attitude.io.cdr import serialize
from thermal_attitude.io.mcap_process import McapWriterProcess
from thermal_attitude.io.mcap_reader import McapReader
from thermal_attitude.io.mcap_writer import LIBRARY, McapLogger
from thermal_attitude.io.ros_types import message_definition, ros_type_name, type_hash
from thermal_attitude.io.rosbag2 import default_qos, qos_yaml
from thermal_attitude.ros.qos import qos
from thermal_attitude.topics import planar as M

pytest_plugins = ["ros_util"]


def _stream(seed: int) -> list[tuple]:
    """Rows of three fixed-size topics, single messages of variable size between them: [(topics, stamp, msgs)]."""
    rng = random.Random(seed)
    outputs = dict(theta=0.01, theta_dot=1e-4, T_TID=2e-3, tip=-1e-3, dT=3.5, M_T=0.25, H=0.0, S=1367.0, u=0.0)
    row_topics = ("imu", "attitude", "theta")
    out = []
    for k in range(3000):
        stamp = 10_000_000 * k
        sample = M.to_messages(dict(outputs, theta=rng.uniform(-1, 1)), stamp, "body")
        out.append((row_topics, stamp, [sample[topic] for topic in row_topics]))
        if rng.random() < 0.05:  # an input or diagnostics-like message of another size, between rows
            out.append((("note",), stamp, [M.to_messages(outputs, stamp, "x" * rng.randrange(1, 40))["attitude"]]))
    return out


def _reference(path, stream, chunk_size: int) -> None:
    """The stream as the logger wrote it before: ``Writer.add_message`` per message, channels on first use."""
    with open(path, "wb") as f:
        w = Writer(f, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        w.start(profile="ros2", library=LIBRARY)
        schemas, channels, seq = {}, {}, {}
        for topics, stamp, msgs in stream:
            for topic, msg in zip(topics, msgs, strict=True):
                name = "/" + topic
                if name not in channels:
                    type_name = ros_type_name(type(msg))
                    if type_name not in schemas:
                        schemas[type_name] = w.register_schema(type_name, "ros2msg",
                                                               message_definition(type_name).encode())
                    channels[name] = w.register_channel(name, "cdr", schemas[type_name], {
                        "offered_qos_profiles": qos_yaml([default_qos(name)]),
                        "topic_type_hash": type_hash(type_name)})
                    seq[name] = 0
                w.add_message(channels[name], stamp, serialize(msg), stamp, seq[name])
                seq[name] += 1
        w.flush()  # the logger finished its last chunk before the rosbag2 metadata
        w.add_metadata("rosbag2", {"serialized_metadata": _bag_yaml(path.with_suffix(".new.mcap"))})
        w.finish()


def _bag_yaml(path) -> str:
    """The rosbag2 metadata record of the logger's file (checked by test_mcap_format, not here)."""
    with open(path, "rb") as f:
        return next(m for m in make_reader(f).iter_metadata() if m.name == "rosbag2").metadata["serialized_metadata"]


def _packed(payloads: list[bytes]) -> tuple[tuple, list, int]:
    """A row as the plant hands it over: (a 5-byte head, the rest) of one buffer with every payload 8-aligned and
    zero padding between (as :class:`~thermal_attitude.ros.wire.SampleWire` lays them out); its spans; its size."""
    spans, chunks, at = [], [], 0
    for data in payloads:
        spans.append((at, at + len(data)))
        chunks.append(data + bytes(-len(data) % 8))
        at += len(chunks[-1])
    buf = b"".join(chunks)
    return (buf[:5], buf[5:]), spans, len(buf)


def _record_stream(log, stream, packed: bool, topics=None) -> None:
    """The stream through ``log``: rows with ``rows`` or ``packed`` (one recorder per topic tuple), singles with
    ``write``."""
    recorders = {}
    for row_topics, stamp, msgs in stream:
        if len(row_topics) == 1:
            log.write(row_topics[0], msgs[0], stamp)
            continue
        payloads = [serialize(m) for m in msgs]
        parts, spans, size = _packed(payloads)
        if row_topics not in recorders:
            listed = [(t, type(m)) for t, m in zip(row_topics, msgs, strict=True)]
            recorders[row_topics] = log.packed(listed, spans, size) if packed else log.rows(listed)
        assert recorders[row_topics](stamp, stamp, parts if packed else payloads)


@pytest.mark.parametrize("background", ["logger", pytest.param("logger thread", marks=pytest.mark.slow), "process",
                                        "process, packed", pytest.param("logger, packed", marks=pytest.mark.slow)])
def test_logger_writes_the_file_mcap_writer_writes(tmp_path, background):
    """Every way of recording the same messages (each logger, rows handed over as payloads or packed in one
    buffer) writes the file that one ``Writer.add_message`` per message writes."""
    stream = _stream(7)
    new, ref = tmp_path / "run.new.mcap", tmp_path / "run.mcap"
    chunk_size = 3000  # a few rows per chunk: chunks finished inside rows too
    options = dict(chunk_size=chunk_size, chunk_span=1e9, flush_interval=None)
    opened = (McapWriterProcess(new, **options) if background.startswith("process")
              else McapLogger(new, **options, background=background == "logger thread"))
    with opened as log:
        _record_stream(log, stream, packed=background.endswith("packed"))
    _reference(ref, stream, chunk_size)
    with open(ref, "rb") as f:
        summary = make_reader(f).get_summary()
        assert summary.statistics.chunk_count > 100 and summary.statistics.message_count > 9000
    assert _records(new) == _records(ref)  # what a reader sees, then every byte
    assert new.read_bytes() == ref.read_bytes()


def test_packed_rows_keep_the_topic_filter(tmp_path):
    """A topic filter leaves a packed row's filtered topics out, as it does for rows of payloads."""
    stream = _stream(3)[:400]
    options = dict(chunk_size=3000, chunk_span=1e9, flush_interval=None, topics=["imu", "theta", "note"])
    packed, rows = tmp_path / "packed" / "run.mcap", tmp_path / "rows" / "run.mcap"  # one name: the bag metadata
    for path, log_class, how in ((packed, McapWriterProcess, True), (rows, McapLogger, False)):
        path.parent.mkdir()
        with log_class(path, **options) as log:
            _record_stream(log, stream, packed=how)
    assert {r[0] for r in _records(packed)} == {"/imu", "/theta", "/note"}
    assert packed.read_bytes() == rows.read_bytes()


def test_packed_recorder_checks_its_spans_and_a_short_row_stops_the_recording_in_one_line(tmp_path):
    """Spans outside the row are refused at once; a row shorter than declared is dropped and ends the recording
    with one line (OSError at close); the rows before it are in the file, which is complete."""
    msg = M.to_messages(dict(theta=0.0, theta_dot=0.0, T_TID=0.0, tip=0.0, dT=0.0, M_T=0.0, H=0.0, S=0.0, u=0.0),
                        0, "body")["theta"]
    parts, spans, size = _packed([serialize(msg)])
    log = McapWriterProcess(tmp_path / "short.mcap", flush_interval=None)
    with pytest.raises(ValueError, match="spans"):
        log.packed([("theta", type(msg))], [(0, size + 1)], size)
    rec = log.packed([("theta", type(msg))], spans, size)
    assert rec(0, 0, parts)
    assert rec(1, 1, (b"short",))
    with pytest.raises(OSError) as err:
        log.close()
    assert "a packed row of 5 bytes" in str(err.value) and "\n" not in str(err.value)
    with open(tmp_path / "short.mcap", "rb") as f:
        assert [m.log_time for _, _, m in make_reader(f).iter_messages()] == [0]


def _records(path) -> list[tuple]:
    """Every message with its channel, times and sequence number, in file order."""
    with open(path, "rb") as f:
        return [(c.topic, c.metadata, s.name, s.data, m.log_time, m.publish_time, m.sequence, m.data)
                for s, c, m in make_reader(f).iter_messages(log_time_order=False)]


# --- between real processes ------------------------------------------------------------------------------------------

RATE, STOP = 10.0, 10.0
N = round(RATE * STOP) + 1


class _Bytes(list):
    """Messages as CDR bytes, with their raw subscription."""

    subscription = None


def _record_raw(probe, topic: str, cls, profile) -> _Bytes:
    """A raw subscription (the CDR bytes as they arrive), waited for by ``probe.wait_recording``."""
    box = _Bytes()
    probe.received[topic] = box
    box.subscription = probe.node.create_subscription(cls, topic, box.append, profile, raw=True)
    return box


def _by_topic(path) -> dict[str, list[tuple]]:
    out: dict[str, list[tuple]] = {}
    with open(path, "rb") as f:
        for _, c, m in make_reader(f).iter_messages(log_time_order=False):
            out.setdefault(c.topic, []).append((m.log_time, m.publish_time, m.sequence, m.data))
    return out


@pytest.mark.ros
def test_live_recording_holds_the_bytes_the_plant_published(probe, tmp_path):
    path, ref = tmp_path / "plant.mcap", tmp_path / "received.mcap"
    depth = 4 * N
    plant = start_node("plant_node", *params(
        node__autostart=False, node__real_time_factor=0.0, node__publish_rate=RATE, node__stop_time=STOP,
        node__telemetry_reliability="reliable", node__telemetry_depth=depth, log__mcap_path=str(path),
    ), params_file=CONFIG / "boom.yaml")
    reliable = qos(M.TELEMETRY, "reliable", depth)
    boxes = {"/" + name: _record_raw(probe, name, M.TOPICS[name][0], reliable) for name in M.OUTPUT_TOPICS}
    boxes["/clock"] = _record_raw(probe, "/clock", Clock, reliable)
    probe.wait_recording(plant)
    assert probe.call(SetBool, "/plant/run", SetBool.Request(data=True), plant).success
    wait_until(lambda: all(len(box) >= N for box in boxes.values()), 60, "every sample on every topic", plant)
    assert procs.stop(plant) == 0, procs.output(plant)
    stamps = [round(k / RATE * 1e9) for k in range(N)]
    with open(ref, "wb") as f:  # what was received, written as the logger wrote it before
        w = Writer(f, compression=CompressionType.ZSTD)
        w.start(profile="ros2", library=LIBRARY)
        ids = {topic: w.register_channel(topic, "cdr", w.register_schema(topic, "ros2msg", b"")) for topic in boxes}
        for k, stamp in enumerate(stamps):
            for topic, box in boxes.items():
                w.add_message(ids[topic], stamp, bytes(box[k]), stamp, k)
        w.finish()
    recorded, received = _by_topic(path), _by_topic(ref)
    assert set(received) <= set(recorded)
    for topic in received:
        assert recorded[topic] == received[topic], topic  # log time, publish time, sequence number, payload


def _ns(clock: Clock) -> int:
    return clock.clock.sec * 1_000_000_000 + clock.clock.nanosec


def _writer_child(plant):
    """The plant's MCAP writer process (psutil), found by its module."""
    import psutil

    for child in psutil.Process(plant.pid).children(recursive=True):
        if "thermal_attitude.io.mcap_child" in " ".join(child.cmdline()):
            return child
    raise AssertionError("the plant has no MCAP writer process")


@pytest.mark.ros
@pytest.mark.parametrize("sig", [signal.SIGKILL, "SIGKILL both", signal.SIGTERM, signal.SIGINT])
def test_plant_at_real_time_signalled_keeps_its_recording(probe, tmp_path, sig):
    """SIGKILL: at most the last half second lost (the writer process finishes the file; killed too, the file is
    cut and recovered); SIGINT, SIGTERM: a complete file with every sample received.  The writer process never
    outlives its input."""
    path = tmp_path / "plant.mcap"
    plant = start_node("plant_node", *params(
        node__real_time_factor=1.0, node__publish_rate=100.0, sim__dt=0.01, node__publish_clock="always",
        log__mcap_path=str(path)), params_file=CONFIG / "boom.yaml")
    ticks = probe.record("/clock", Clock, qos(M.TELEMETRY, "reliable", 100))
    probe.wait_recording(plant)
    wait_until(lambda: ticks and _ns(ticks[-1]) >= 3_000_000_000, 60, "3 s of /clock", plant)
    writer = _writer_child(plant)
    if sig == "SIGKILL both":
        writer.kill()
    os.killpg(plant.pid, signal.SIGKILL if sig == "SIGKILL both" else sig)
    code = plant.wait(timeout=30)
    writer.wait(timeout=30)  # it ends when its input closes (or was killed): no orphan left running
    last_received = _ns(ticks[-1])
    reader = McapReader(path)
    clock = [m for m in reader.messages() if m.topic == "/clock"]
    assert [m.sequence for m in clock] == list(range(len(clock)))  # a prefix, none missing
    if sig == signal.SIGKILL:  # the writer outlived the plant and finished the file
        assert not reader.recovered and not reader.truncated
        lost = last_received - clock[-1].log_time
        assert lost <= 500_000_000, f"lost {lost / 1e9:.3f} s of the recording"
    elif sig == "SIGKILL both":
        assert reader.recovered
        lost = last_received - clock[-1].log_time
        assert lost <= 500_000_000, f"lost {lost / 1e9:.3f} s of the recording"
    else:
        assert code == 0, procs.output(plant)
        assert not reader.recovered and not reader.truncated  # summary and footer: complete
        assert clock[-1].log_time >= last_received
    counts = {t.count for name, t in reader.topics.items() if name.lstrip("/") in M.OUTPUT_TOPICS}
    assert counts <= {len(clock), len(clock) - 1}  # a row of /clock and telemetry, cut at most once by a chunk


def _diagnostics(probe, key: str):
    """The newest /diagnostics timing values that carry ``key`` (None before one arrives)."""
    box = probe.record("/diagnostics", DiagnosticArray, qos(M.COMMAND))

    def timing():
        for array in reversed(box):
            for status in array.status:
                values = {kv.key: kv.value for kv in status.values}
                if key in values:
                    return values
        return None

    return timing


@pytest.mark.ros
def test_a_disk_that_stops_taking_data_never_stalls_the_plant(probe, tmp_path):
    fifo = tmp_path / "stuck.mcap"
    os.mkfifo(fifo)
    fd = os.open(fifo, os.O_RDONLY | os.O_NONBLOCK)  # a reader that reads nothing (yet): the writes block
    stop = 400.0  # sim s: 40 001 samples at 100 Hz, more than the logger's queue holds
    plant = start_node("plant_node", *params(
        node__real_time_factor=0.0, node__publish_rate=100.0, sim__dt=0.01, node__stop_time=stop,
        node__diagnostics_period=0.5, log__mcap_path=str(fifo)), params_file=CONFIG / "boom.yaml")
    timing = _diagnostics(probe, "mcap_dropped_messages")
    probe.wait_recording(plant)
    held = wait_until(lambda: (v := timing()) and v["state"] == "held at stop_time" and v, 180,
                      "the plant at stop_time with the disk stuck", plant)
    assert int(held["mcap_dropped_messages"]) > 0 and float(held["sim_time_s"]) == pytest.approx(stop)
    data = bytearray()

    def read_all():
        while chunk := os.read(fd, 1 << 16):
            data.extend(chunk)

    os.set_blocking(fd, True)
    drain = threading.Thread(target=read_all, daemon=True)
    drain.start()
    assert procs.stop(plant, grace=30) == 0, procs.output(plant)
    drain.join(30)
    os.close(fd)
    out = tmp_path / "drained.mcap"
    out.write_bytes(bytes(data))
    reader = McapReader(out)
    assert not reader.recovered and not reader.truncated
    messages = [m for m in reader.messages() if m.topic == "/theta"]
    theta = [m.sequence for m in messages]
    samples = round(stop * 100) + 1
    assert theta == sorted(set(theta)) and theta[0] == 0 and theta[-1] <= samples - 1
    # every message keeps the sequence number of its sample (log time k * 10 ms): the dropped rows' are skipped
    assert [round(m.log_time / 1e7) for m in messages] == theta
    missing = samples - len(theta)  # rows of /clock and the telemetry: a gap in the sequence numbers
    assert 0 < missing, "rows were dropped while the disk was stuck"
    assert missing * (len(M.OUTPUT_TOPICS) + 1) <= int(held["mcap_dropped_messages"])


@pytest.mark.ros
def test_a_stalled_viewer_never_stalls_the_plant(probe, tmp_path):
    """The mirror streams to a viewer that is stopped (SIGSTOP): the plant runs to stop_time in fast mode all the
    same, and /diagnostics reports the mirror's rows (sent or dropped, never blocking the plant)."""
    from thermal_attitude.viz import servers

    port = servers.free_port("127.0.0.1")
    viewer = procs.spawn([servers.rerun_executable(), "--bind", "127.0.0.1", "--port", str(port), "--headless",
                          "--expect-data-soon"], procs.ros_env())
    servers.wait_listening("127.0.0.1", port, 60.0, viewer)
    os.killpg(viewer.pid, signal.SIGSTOP)
    try:
        stop = 200.0
        plant = start_node("plant_node", *params(
            node__real_time_factor=0.0, node__publish_rate=100.0, sim__dt=0.01, node__stop_time=stop,
            node__diagnostics_period=0.5, rerun__mode="connect", rerun__url=servers.grpc_url("127.0.0.1", port)),
            params_file=CONFIG / "boom.yaml")
        timing = _diagnostics(probe, "rerun_sent_rows")
        probe.wait_recording(plant)
        values = wait_until(lambda: (v := timing()) and v["state"] == "held at stop_time" and v, 180,
                            "the plant at stop_time with the viewer stopped", plant)
        assert float(values["sim_time_s"]) == pytest.approx(stop)
        assert int(values["rerun_sent_rows"]) + int(values["rerun_dropped_rows"]) <= round(stop * 100) + 1
    finally:
        os.killpg(viewer.pid, signal.SIGCONT)
    assert procs.stop(plant, grace=30) == 0, procs.output(plant)
    procs.stop(viewer)


@pytest.mark.parametrize("data", [b"", b"O\x05\x00\x00\x00{bad}", b"X" * 64])
def test_bad_input_to_the_writer_process_is_one_line(tmp_path, data):
    """Input that is not the parent's frames: exit status 1 (0 for an empty input) and at most one line, no
    traceback (the status lines go to stdout here)."""
    import subprocess
    import sys

    path = tmp_path / "bad.mcap"
    with open(path, "wb") as f:
        proc = subprocess.run([sys.executable, "-m", "thermal_attitude.io.mcap_child", str(f.fileno()), "1"],
                              input=data, capture_output=True, pass_fds=(f.fileno(),), timeout=60)
    err = proc.stderr.decode()
    assert proc.returncode == (0 if not data else 1), err
    assert "Traceback" not in err and len(err.splitlines()) == (0 if not data else 1), err
