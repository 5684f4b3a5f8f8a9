"""What thermal_attitude.io.mcap_writer writes: rosbag2's MCAP layout, rclpy's CDR bytes, bounded chunks.

Every check reads the file back with the ``mcap`` library's own reader (not
our reader) and compares with values computed independently: the ``.msg``
files on disk, the ``.json`` type hashes, ``rclpy.serialization``, and the
simulation arrays.
"""

from __future__ import annotations

import importlib
import json
import random
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from geometry_msgs.msg import QuaternionStamped, WrenchStamped
from mcap.reader import make_reader
from rclpy.qos import qos_profile_sensor_data
from rclpy.serialization import deserialize_message, serialize_message
from rosidl_parser import definition as D
from sensor_msgs.msg import Temperature
from std_msgs.msg import Float64

import procs
from thermal_attitude.io.cdr import encoder, serialize
from thermal_attitude.io.mcap_writer import McapLogger, log_simulation
from thermal_attitude.io.ros_types import fields, message_definition, nested_class, share_prefixes, type_hash
from thermal_attitude.io.telemetry import flux_since, stamps_ns, telemetry_rows
from thermal_attitude.model import params as P
from thermal_attitude.model.planar.presets import BOOM
from thermal_attitude.model.planar.simulate import simulate
from thermal_attitude.topics import planar as M

SHARE = Path(sys.prefix) / "share"


def installed_message_classes() -> list[type]:
    """Every message type with a .msg file in the venv (common_interfaces and friends)."""
    out = []
    for f in sorted(SHARE.glob("*/msg/*.msg")):
        out.append(getattr(importlib.import_module(f"{f.parent.parent.name}.msg"), f.stem))
    return out


def random_value(t, rng: random.Random):
    """A random valid value for a rosidl field type."""
    if isinstance(t, D.BasicType):
        n = t.typename
        ranges = {"int8": 7, "int16": 15, "int32": 31, "int64": 63}
        if n == "boolean":
            return rng.random() < 0.5
        if n == "octet":
            return bytes([rng.randrange(256)])
        if n in ranges:
            return rng.randrange(-(2 ** ranges[n]), 2 ** ranges[n])
        if n in ("char", "uint8", "uint16", "uint32", "uint64"):
            return rng.randrange(2 ** {"char": 8, "uint8": 8, "uint16": 16, "uint32": 32, "uint64": 64}[n])
        if n == "float":
            return float(np.float32(rng.uniform(-1e3, 1e3)))
        return rng.uniform(-1e6, 1e6)
    if isinstance(t, D.AbstractString):
        return "".join(rng.choice("abcxyz_/") for _ in range(rng.randrange(0, 10)))
    if isinstance(t, D.NamespacedType):
        return random_message(nested_class(t), rng)
    if isinstance(t, D.Array):
        return [random_value(t.value_type, rng) for _ in range(t.size)]
    n = rng.randrange(0, 4)
    if isinstance(t, D.BoundedSequence):
        n = min(n, t.maximum_size)
    return [random_value(t.value_type, rng) for _ in range(n)]


def random_message(cls, rng: random.Random):
    msg = cls()
    for name, t in fields(cls):
        setattr(msg, name, random_value(t, rng))
    return msg


def assert_same_cdr(msg) -> None:
    """Our bytes = rclpy's, except bytes rclpy leaves unwritten, which carry no data.

    Those are the alignment padding (0 in ours) and the tail past the last member that Fast DDS adds
    to some lengths (rounded up to 4 bytes, or its size estimate); ours ends after the last member.
    """
    theirs, ours = serialize_message(msg), serialize(msg)
    assert deserialize_message(ours, type(msg)) == msg
    assert len(ours) <= len(theirs), type(msg)
    assert deserialize_message(theirs[:len(ours)], type(msg)) == msg  # rclpy's tail carries no data
    for i in np.flatnonzero(np.frombuffer(ours, np.uint8) != np.frombuffer(theirs[:len(ours)], np.uint8)):
        assert ours[i] == 0, (type(msg), i)
        patched = bytearray(ours)
        patched[i] = theirs[i]
        assert deserialize_message(bytes(patched), type(msg)) == msg, (type(msg), i)  # byte i carries no data
    return len(theirs) - len(ours)


@pytest.mark.slow
def test_encoder_matches_rclpy_for_every_installed_message_type():
    classes = installed_message_classes()
    assert len(classes) > 100  # common_interfaces are installed
    rng = random.Random(20240607)
    tails = []
    for cls in classes:
        tails.append(assert_same_cdr(cls()))
        for _ in range(8):
            tails.append(assert_same_cdr(random_message(cls, rng)))
    assert 0 < max(tails) and tails.count(0) > len(tails) / 2  # most lengths agree; some of rclpy's are longer


def test_padding_is_zero_so_payloads_are_deterministic():
    msg = Temperature(temperature=1.5, variance=0.25)
    msg.header.frame_id = "ab"  # 3 bytes with the NUL: 1 pad byte before the float64
    data = serialize(msg)
    assert data[4 + 15] == 0 and data == serialize(msg)
    assert data[4 + 16:4 + 24] == np.float64(1.5).tobytes()


def expected_definition(root: str, order: list[str]) -> str:
    """The rosbag2 full text built by hand from the .msg files for a known dependency order."""
    def text(name):
        pkg, ns, typ = name.split("/") if name.count("/") == 2 else (name.split("/")[0], "msg", name.split("/")[1])
        return (SHARE / pkg / ns / f"{typ}.msg").read_text()
    out = text(root)
    for dep in order:
        out += "\n" + "=" * 80 + "\n" + f"MSG: {dep}\n" + text(dep)
    return out


def test_schema_text_is_the_full_concatenated_definition():
    # WrenchStamped: fields Header (std_msgs/Header) and Wrench (same package); sorted, depth first.
    order = ["geometry_msgs/Wrench", "geometry_msgs/Vector3", "std_msgs/Header", "builtin_interfaces/Time"]
    assert message_definition("geometry_msgs/msg/WrenchStamped") == expected_definition(
        "geometry_msgs/msg/WrenchStamped", order)
    imu = message_definition("sensor_msgs/msg/Imu")
    assert [line for line in imu.splitlines() if line.startswith("MSG: ")] == [
        "MSG: geometry_msgs/Quaternion", "MSG: geometry_msgs/Vector3", "MSG: std_msgs/Header",
        "MSG: builtin_interfaces/Time"]
    # both independent parsers accept the text
    from mcap.records import Schema
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.typesys import get_types_from_msg

    types = get_types_from_msg(imu, "sensor_msgs/msg/Imu")
    assert {"sensor_msgs/msg/Imu", "geometry_msgs/msg/Quaternion", "std_msgs/msg/Header"} <= set(types)
    decode = DecoderFactory().decoder_for("cdr", Schema(id=1, name="sensor_msgs/msg/Imu", encoding="ros2msg",
                                                        data=imu.encode()))
    assert decode(serialize(M.to_messages(sample_outputs(), 5, "b")["imu"])).linear_acceleration_covariance[0] == -1


def test_definitions_are_found_through_ament_prefix_path(monkeypatch, tmp_path):
    pkg = tmp_path / "share" / "geometry_msgs" / "msg"
    pkg.mkdir(parents=True)
    (pkg / "Point.msg").write_text("# from the prefix\nfloat64 x\nfloat64 y\nfloat64 z\n")
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(tmp_path))
    assert share_prefixes()[0] == tmp_path
    from thermal_attitude.io import ros_types

    ros_types._msg_text.cache_clear()
    ros_types.message_definition.cache_clear()
    try:
        assert message_definition("geometry_msgs/msg/Point").startswith("# from the prefix")
    finally:
        ros_types._msg_text.cache_clear()
        ros_types.message_definition.cache_clear()


def sample_outputs(theta=0.01) -> dict:
    return dict(theta=theta, theta_dot=1e-4, T_TID=2e-3, tip=-1e-3, dT=3.5, M_T=0.25, H=0.0, S=1367.0, u=0.0, t_S=0.0)


def write_sample_file(path, compression="zstd", **kw) -> list[tuple[str, int, int, bytes]]:
    """100 samples of every telemetry topic plus inputs, 100 Hz; returns (topic, log, publish, cdr) written."""
    written = []
    with McapLogger(path, compression, qos={"/attitude": qos_profile_sensor_data}, **kw) as log:
        for k in range(100):
            stamp = k * 10_000_000
            for name, msg in M.to_messages(sample_outputs(1e-3 * k), stamp, "body").items():
                log.write(name, msg, stamp, stamp + 12345)
                written.append(("/" + name, stamp, stamp + 12345, serialize(msg)))
    return written


def test_file_layout_is_rosbag2s(tmp_path):
    path = tmp_path / "layout.mcap"
    written = write_sample_file(path)
    with open(path, "rb") as f:
        reader = make_reader(f)
        header, summary = reader.get_header(), reader.get_summary()
        assert header.profile == "ros2"
        for schema in summary.schemas.values():
            assert schema.encoding == "ros2msg"
            pkg, ns, name = schema.name.split("/")
            assert ns == "msg" and schema.data.decode() == message_definition(schema.name)
            assert schema.data.decode().startswith((SHARE / pkg / "msg" / f"{name}.msg").read_text())
        by_topic = {c.topic: c for c in summary.channels.values()}
        assert set(by_topic) == {"/" + t for t in M.OUTPUT_TOPICS}
        for topic, ch in by_topic.items():
            assert ch.message_encoding == "cdr"
            schema = summary.schemas[ch.schema_id]
            cls = M.TOPICS[topic[1:]][0]
            assert schema.name == f"{cls.__module__.split('.')[0]}/msg/{cls.__name__}"
            pkg, _, name = schema.name.split("/")
            hashes = json.loads((SHARE / pkg / "msg" / f"{name}.json").read_text())["type_hashes"]
            assert ch.metadata["topic_type_hash"] == hashes[0]["hash_string"] == type_hash(schema.name)
            (qos,) = yaml.safe_load(ch.metadata["offered_qos_profiles"])
            assert qos["durability"] == "volatile" and qos["liveliness"] == "automatic"
            assert qos["deadline"] == {"sec": 9223372036, "nsec": 854775807}
        (att,) = yaml.safe_load(by_topic["/attitude"].metadata["offered_qos_profiles"])
        assert (att["reliability"], att["history"], att["depth"]) == ("best_effort", "keep_last", 5)
        st = summary.statistics
        assert st.message_count == len(written) == 1000
        assert (st.message_start_time, st.message_end_time) == (0, 990_000_000)
        assert all(st.channel_message_counts[c.id] == 100 for c in summary.channels.values())
        assert st.chunk_count == len(summary.chunk_indexes) >= 2
        assert {ci.compression for ci in summary.chunk_indexes} == {"zstd"}
        got = [(ch.topic, m.log_time, m.publish_time, m.data) for _, ch, m in reader.iter_messages()]
        assert got == written
        meta = [m for m in reader.iter_metadata() if m.name == "rosbag2"]
    assert len(meta) == 1
    bag = yaml.safe_load(meta[0].metadata["serialized_metadata"])
    assert bag["version"] == 9 and bag["storage_identifier"] == "mcap" and bag["message_count"] == 1000
    assert bag["duration"]["nanoseconds"] == 990_000_000
    counts = {t["topic_metadata"]["name"]: t["message_count"] for t in bag["topics_with_message_count"]}
    assert counts == {"/" + t: 100 for t in M.OUTPUT_TOPICS}
    att = next(t for t in bag["topics_with_message_count"] if t["topic_metadata"]["name"] == "/attitude")
    assert att["topic_metadata"]["offered_qos_profiles"][0]["reliability"] == "best_effort"


@pytest.mark.parametrize("compression, record", [("zstd", "zstd"), ("lz4", "lz4"), ("none", "")])
def test_compression_is_selectable(tmp_path, compression, record):
    path = tmp_path / f"{compression}.mcap"
    written = write_sample_file(path, compression)
    with open(path, "rb") as f:
        reader = make_reader(f)
        assert {ci.compression for ci in reader.get_summary().chunk_indexes} == {record}
        assert [m.data for _, _, m in reader.iter_messages()] == [w[3] for w in written]
    with pytest.raises(ValueError, match="compression must be one of"):
        McapLogger(tmp_path / "bad.mcap", "gzip")


def chunk_indexes(path):
    with open(path, "rb") as f:
        return make_reader(f).get_summary().chunk_indexes


def test_chunks_are_bounded_in_log_time_and_bytes(tmp_path):
    span = tmp_path / "span.mcap"
    with McapLogger(span, chunk_span=0.5, flush_interval=None) as log:
        for k in range(1000):  # 10 s at 100 Hz
            log.write("theta", Float64(data=float(k)), k * 10_000_000)
    spans = [ci.message_end_time - ci.message_start_time for ci in chunk_indexes(span)]
    assert max(spans) < 500_000_000 and len(spans) == 20  # 50 samples (0.49 s) per chunk

    small = tmp_path / "size.mcap"
    with McapLogger(small, chunk_size=4096, chunk_span=1e6, flush_interval=None) as log:
        for k in range(1000):
            log.write("attitude", M.to_messages(sample_outputs(), k, "body")["attitude"], k)
    record = 31 + len(serialize(M.to_messages(sample_outputs(), 0, "body")["attitude"]))
    sizes = [ci.uncompressed_size for ci in chunk_indexes(small)]
    # a chunk is finished by the record that takes it over 4096 bytes (the first one also holds the
    # Schema and Channel records)
    assert all(4096 < size <= 4096 + record for size in sizes[:-1]) and sizes[-1] <= 4096 + record
    assert max(sizes) == 46 * record and len(sizes) == 23


def test_open_chunk_reaches_the_disk_once_the_flush_interval_has_passed(tmp_path, monkeypatch):
    """The rule, on the logger's own clock (a fake monotonic clock here, no sleeps): a chunk open for less than
    flush_interval stays open, one open for flush_interval is written with the next message or by poll()."""
    from types import SimpleNamespace

    from thermal_attitude.io import mcap_file, mcap_writer
    from thermal_attitude.io.mcap_reader import McapReader

    now = [1000.0]
    clock = SimpleNamespace(monotonic=lambda: now[0])
    for module in (mcap_writer, mcap_file):  # the logger's rule and the file's chunk age read one clock
        monkeypatch.setattr(module, "time", clock)
    path = tmp_path / "wall.mcap"
    log = McapLogger(path, chunk_span=1e6, flush_interval=0.25)  # binary fractions: exact clock sums
    try:
        log.write("theta", Float64(data=1.0), 0)
        assert McapReader(path).message_count == 0  # still in the open chunk
        now[0] += 0.125
        log.poll()
        assert McapReader(path).message_count == 0  # half the interval: too young
        now[0] += 0.125
        log.write("theta", Float64(data=2.0), 1)  # the chunk is flush_interval old: written with this message
        assert McapReader(path).message_count == 2
        log.write("theta", Float64(data=3.0), 2)  # opens the next chunk
        now[0] += 0.125
        log.write("theta", Float64(data=4.0), 3)  # the chunk's age runs from its opening, not its newest message
        log.poll()  # too young: stays open
        assert McapReader(path).message_count == 2
        now[0] += 0.125
        log.poll()  # flush_interval after it opened, 0.125 s after its newest message: a timer's poll() writes it
        reader = McapReader(path)
        assert reader.recovered and [m.log_time for m in reader.messages()] == [0, 1, 2, 3]
    finally:
        log.close()


@pytest.mark.slow
def test_batch_path_writes_the_same_file_as_the_per_message_path(tmp_path):
    p = P.validate(BOOM)
    out = simulate(p, duration=20.0)
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    batch, single = tmp_path / "a" / "run.mcap", tmp_path / "b" / "run.mcap"
    info = log_simulation(out, batch, p, block=333)  # blocks not aligned with chunks
    data = {k: np.asarray(v, dtype=float) for k, v in out.items()}
    data["t_S"] = flux_since(data["t"], data["S"])
    stamps = stamps_ns(data["t"])
    meta = {"thermal_attitude": {"params": json.dumps(p, sort_keys=True, default=str), "source": "simulate"}}
    with McapLogger(single, flush_interval=None, metadata=meta) as log:
        for k, stamp in enumerate(stamps):
            row = {key: float(v[k]) for key, v in data.items()}
            for name, msg in M.to_messages(row, int(stamp), "body", "inertial").items():
                log.write(name, msg, int(stamp))
    assert info["messages"] == 10 * len(stamps) == 20010
    assert batch.read_bytes() == single.read_bytes()


def test_log_time_is_the_stamp_and_publish_time_is_set(tmp_path):
    p = P.validate(BOOM)
    out = simulate(p, duration=2.0, dt=0.05)
    path = tmp_path / "t.mcap"
    log_simulation(out, path, p, topics=["attitude", "/theta"])
    from mcap_ros2.decoder import DecoderFactory

    with open(path, "rb") as f:
        seen = []
        for _, ch, m, d in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            seen.append(ch.topic)
            assert m.publish_time == m.log_time
            if ch.topic == "/attitude":
                assert m.log_time == d.header.stamp.sec * 1_000_000_000 + d.header.stamp.nanosec
    assert seen.count("/attitude") == seen.count("/theta") == 41 and len(seen) == 82
    with open(path, "rb") as f:
        logs = [m.log_time for _, _, m in make_reader(f).iter_messages(topics=["/theta"])]
    assert logs == [round(k * 0.05 * 1e9) for k in range(41)]


def test_topic_filter_and_bad_writes(tmp_path):
    path = tmp_path / "f.mcap"
    with McapLogger(path, topics=["theta", "/attitude"]) as log:
        assert log.write("/theta", Float64(data=1.0), 5) is True
        assert log.write("imu", M.to_messages(sample_outputs(), 0, "b")["imu"], 5) is False
        with pytest.raises(ValueError, match="log_time_ns"):
            log.write("theta", Float64(data=1.0), -1)
        with pytest.raises(ValueError, match="log_time_ns"):
            log.write("theta", Float64(data=1.0), 1.5)
        with pytest.raises(ValueError, match="recorded as std_msgs/msg/Float64"):
            log.write("theta", Temperature(), 6)
        with pytest.raises(TypeError):
            log.write("theta", Float64(), 6, colour="red")
    with pytest.raises(ValueError, match="closed"):
        log.write("theta", Float64(data=2.0), 7)
    with open(path, "rb") as f:
        assert [(c.topic, m.log_time) for _, c, m in make_reader(f).iter_messages()] == [("/theta", 5)]


WRITER_SCRIPT = """
import sys
from rclpy.serialization import serialize_message
from geometry_msgs.msg import WrenchStamped
from thermal_attitude.model import params as P
from thermal_attitude.topics import planar as M
from thermal_attitude.io.mcap_writer import McapLogger
from thermal_attitude.model.planar.presets import SOLAR_PANEL
from thermal_attitude.model.planar.simulate import simulate
for n in range(int(sys.argv[2])):  # churn the heap differently in each run
    w = WrenchStamped(); w.header.frame_id = "x" * n; serialize_message(w)
p = P.validate(SOLAR_PANEL)
out = simulate(p, duration=3.0)
with McapLogger(sys.argv[1], flush_interval=None) as log:
    for k in range(len(out["t"])):
        row = {key: float(v[k]) for key, v in out.items()}
        stamp = round(out["t"][k] * 1e9)
        for name, msg in M.to_messages(row, stamp, "body").items():
            log.write(name, msg, stamp)
"""


@pytest.mark.slow
def test_same_inputs_give_byte_identical_payloads_across_runs(tmp_path):
    paths = [tmp_path / f"run{i}" / "same.mcap" for i in range(2)]
    writers = []
    for path, churn in zip(paths, (0, 37), strict=True):  # two fresh processes, run side by side
        path.parent.mkdir()
        writers.append(procs.spawn([procs.PYTHON, "-c", WRITER_SCRIPT, path, churn], procs.ros_env()))
    assert [w.wait(timeout=60) for w in writers] == [0, 0], [procs.output(w) for w in writers]
    runs = []
    for path in paths:
        with open(path, "rb") as f:
            runs.append([(c.topic, m.log_time, m.sequence, m.data) for _, c, m in make_reader(f).iter_messages()])
    assert len(runs[0]) == 3010 and runs[0] == runs[1]
    assert paths[0].read_bytes() == paths[1].read_bytes()


@pytest.mark.slow
def test_simulate_cli_records_the_selected_topics(tmp_path):
    path = tmp_path / "cli.mcap"
    base = [procs.PYTHON, "-m", "thermal_attitude.cli", "simulate", str(procs.REPO_ROOT / "config" / "boom.yaml"),
            "--duration", "1", "--mcap", str(path), "--set", "log.compression=lz4"]
    cmd = base + ["--topics", "theta", "tip_deflection"]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=60, env=procs.ros_env())
    assert done.returncode == 0, done.stderr
    assert "wrote 102 messages" in done.stdout  # 1 s at node.publish_rate = 50 Hz: 51 samples per topic
    with open(path, "rb") as f:
        reader = make_reader(f)
        s = reader.get_summary()
        assert sorted(c.topic for c in s.channels.values()) == ["/theta", "/tip_deflection"]
        assert {ci.compression for ci in s.chunk_indexes} == {"lz4"}
    bad = subprocess.run(base + ["--topics", "no_such_topic"], capture_output=True, text=True, timeout=60,
                         env=procs.ros_env())
    assert bad.returncode == 2 and "Traceback" not in bad.stderr
    assert bad.stderr.strip().count("\n") == 0 and "unknown telemetry topic(s) no_such_topic" in bad.stderr


def test_vectorized_rows_equal_to_messages_on_every_sample():
    p = P.validate(BOOM)
    out = {k: np.asarray(v, float) for k, v in simulate(p, duration=3.0, dt=0.01).items()}
    out["t_S"] = flux_since(out["t"], out["S"])
    stamps = stamps_ns(out["t"])
    rows = telemetry_rows(out, stamps, "body", "inertial", M.OUTPUT_TOPICS)
    assert [r[0] for r in rows] == list(M.OUTPUT_TOPICS)
    for k in range(len(stamps)):
        expected = M.to_messages({key: float(v[k]) for key, v in out.items()}, int(stamps[k]), "body", "inertial")
        for topic, _, payloads in rows:
            assert payloads[k].tobytes() == serialize(expected[topic]), (topic, k)
    assert encoder(QuaternionStamped) is encoder(QuaternionStamped)  # compiled once per type
    assert WrenchStamped in {r[1] for r in rows}


@pytest.mark.slow
def test_simulate_cli_records_at_the_nodes_publish_rate(tmp_path):
    """boom.yaml steps at 100 Hz and the node publishes every 2nd step (50 Hz): so does the recording,
    with the flux's t_S taken at step resolution, as the node tracks it (the sunrise at step 33 is
    reported at the 0.34 s sample as 0.33 s)."""
    path = tmp_path / "rate.mcap"
    cmd = [procs.PYTHON, "-m", "thermal_attitude.cli", "simulate", str(procs.REPO_ROOT / "config" / "boom.yaml"),
           "--duration", "1", "--mcap", str(path), "--set", "sun.sunrise_time=0.33"]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=60, env=procs.ros_env())
    assert done.returncode == 0, done.stderr
    p = P.validate(dict(BOOM, **{"sun.sunrise_time": 0.33}))
    full = simulate(p, duration=1.0)  # 101 physics steps at dt = 0.01 s
    from mcap_ros2.decoder import DecoderFactory

    got: dict[str, list] = {}
    with open(path, "rb") as f:
        for _, ch, m, d in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            got.setdefault(ch.topic, []).append((m.log_time, d))
    assert {len(v) for v in got.values()} == {51}
    assert [t for t, _ in got["/theta"]] == [round(k * 0.02 * 1e9) for k in range(51)]
    assert [d.data for _, d in got["/theta"]] == full["theta"][::2].tolist()
    since = {round(t * 1e-9, 9): d.vector.y for t, d in got["/sun_flux_applied"]}
    assert since[0.32] == 0.0 and since[0.34] == full["t"][33] == 0.33
    bad = subprocess.run(cmd[:-1] + ["node.publish_rate=30"], capture_output=True, text=True, timeout=60,
                         env=procs.ros_env())
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and "whole number" in bad.stderr


def test_default_qos_metadata_is_the_nodes_qos_without_rclpy():
    from rclpy.qos import QoSProfile

    from thermal_attitude.io.rosbag2 import default_qos, qos_dict
    from thermal_attitude.ros.qos import qos

    for name, (_, kind) in M.TOPICS.items():
        assert default_qos(name) == default_qos("/" + name) == qos_dict(qos(kind)), name
    assert default_qos(M.CLOCK_TOPIC) == qos_dict(qos(M.TELEMETRY, "reliable", 10))
    assert default_qos(M.DIAGNOSTICS_TOPIC) == qos_dict(qos(M.COMMAND))
    assert default_qos("/elsewhere") == qos_dict(QoSProfile(depth=10))
    probe = ("import sys, thermal_attitude.io.mcap_writer, thermal_attitude.io.mcap_reader, thermal_attitude.io.info\n"
             "loaded = [m for m in sys.modules if m == 'rclpy' or m.startswith(('rclpy.', 'thermal_attitude.ros'))]\n"
             "print(sorted(loaded))")
    done = subprocess.run([procs.PYTHON, "-c", probe], capture_output=True, text=True, timeout=60, env=procs.ros_env())
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[]"  # no rclpy, and no part of ros: io takes the topic tables from topics
