"""Telemetry serialised once: the skeleton bytes are the encoder's, and rclpy reads back the same messages."""

from __future__ import annotations

import random

import numpy as np
from geometry_msgs.msg import Vector3Stamped
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock

from procs import REPO_ROOT
from thermal_attitude.io.cdr import serialize
from thermal_attitude.model import params as P
from thermal_attitude.model.planar.plant import Plant
from thermal_attitude.ros.plant_node import _derived
from thermal_attitude.ros.wire import MessageWire, SampleWire, clock_bytes
from thermal_attitude.topics import planar as M

FRAMES = ("body", "inertial")


def boom_outputs() -> dict:
    _, values = P.load_yaml(REPO_ROOT / "config" / "boom.yaml")
    plant = Plant(values)
    plant.set_flux(1367.0)
    plant.step(250)
    out = plant.outputs()
    out["t_S"] = 0.0
    return out


def random_samples(keys, n: int, seed: int = 1):
    rng = random.Random(seed)
    for _ in range(n):
        out = {k: rng.choice([0.0, -0.0, 1.0]) if rng.random() < 0.1 else rng.uniform(-1e3, 1e3) for k in keys}
        yield out, rng.randrange(0, 2**31) * 10**9 + rng.randrange(10**9)


def build(out: dict, stamp: int) -> dict:
    return M.to_messages(out, stamp, *FRAMES)


def as_dict(msg) -> dict:
    """Every field of a message, recursively (arrays as lists), for comparing what two paths produce."""
    out = {}
    for name in msg.get_fields_and_field_types():
        v = getattr(msg, name)
        out[name] = as_dict(v) if hasattr(v, "get_fields_and_field_types") else np.asarray(v).tolist()
    return out


def test_every_planar_topic_has_a_skeleton_that_gives_the_encoders_bytes():
    out = boom_outputs()
    wire = SampleWire(build, out, _derived)
    assert wire.fallback == () and wire.topics == M.OUTPUT_TOPICS
    for sample, stamp in [(out, 0), *random_samples(out, 200)]:
        got = wire.encode(sample, stamp)
        expected = {topic: serialize(msg) for topic, msg in build(sample, stamp).items()}
        assert got == expected


def test_the_packed_buffer_holds_every_topic_at_its_span_and_zero_padding_between():
    """What the MCAP writer process is handed: the encoder's bytes of each topic at its span, 8-aligned."""
    out = boom_outputs()
    wire = SampleWire(build, out, _derived)
    spans = wire.spans
    assert list(spans) == list(M.OUTPUT_TOPICS) and all(a % 8 == 0 for a, _ in spans.values())
    for sample, stamp in [(out, 0), *random_samples(out, 50, seed=5)]:
        blob, data = wire.encode_packed(sample, stamp)
        expected = {topic: serialize(msg) for topic, msg in build(sample, stamp).items()}
        assert {topic: blob[a:b] for topic, (a, b) in spans.items()} == expected == data
        ends = sorted(spans.values())
        gaps = [blob[b:a] for (_, b), (a, _) in zip(ends[:-1], ends[1:], strict=True)]
        assert all(set(gap) <= {0} for gap in gaps) and max(map(len, gaps)) < 8


def test_every_output_is_at_its_offset_in_the_packed_buffer():
    """What the Rerun mirror process reads: each output (and the derived quaternion) as the float64 at its
    offset, those no topic carries (theta_qs) after the topics."""
    out = boom_outputs()
    wire = SampleWire(build, out, _derived)
    offsets = wire.offsets
    assert set(offsets) == {*out, "quaternion.z", "quaternion.w"}
    last = max(b for _, b in wire.spans.values())
    assert offsets["theta_qs"] >= last and offsets["theta"] < last
    for sample, stamp in [(out, 0), *random_samples(out, 50, seed=7)]:
        blob, _ = wire.encode_packed(sample, stamp)
        expected = {**sample, **_derived(sample)}
        got = {name: np.frombuffer(blob, "<f8", 1, at)[0] for name, at in offsets.items()}
        assert got == expected


def test_rclpy_reads_the_skeleton_bytes_back_as_the_messages():
    out = boom_outputs()
    wire = SampleWire(build, out, _derived)
    for sample, stamp in [(out, 123_456_789_012), *random_samples(out, 20, seed=2)]:
        msgs = build(sample, stamp)
        for topic, data in wire.encode(sample, stamp).items():
            cls = wire.types[topic]
            assert len(data) == len(serialize_message(msgs[topic]))
            assert as_dict(deserialize_message(data, cls)) == as_dict(msgs[topic]), topic


def test_a_field_computed_otherwise_falls_back_to_the_encoder():
    def doubled(out: dict, stamp: int) -> dict:
        msg = Vector3Stamped(header=M.header(stamp, "body"))
        msg.vector.x, msg.vector.y = out["a"], 2.0 * out["b"]
        return {"plain": Vector3Stamped(header=M.header(stamp, "body")), "doubled": msg}

    wire = SampleWire(doubled, {"a": 0.0, "b": 0.0})
    assert wire.fallback == ("doubled",) and wire.spans is None and wire.offsets is None  # rows of payloads
    for sample, stamp in random_samples(["a", "b"], 20, seed=3):
        assert wire.encode(sample, stamp) == {k: serialize(m) for k, m in doubled(sample, stamp).items()}
        assert wire.encode_packed(sample, stamp)[0] is None  # the plant then records rows of payloads


def test_clock_bytes_are_rclpys():
    for stamp in (0, 1, 999_999_999, 1_000_000_000, 123_456_789_012_345):
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(stamp, 1_000_000_000)
        assert clock_bytes(stamp) == serialize_message(msg)


def test_array_outputs_map_element_by_element_and_unprobeable_outputs_fall_back():
    def three_axis(out: dict, stamp: int) -> dict:
        att = M.header(stamp, "inertial")
        msg = Vector3Stamped(header=att)
        msg.vector.x, msg.vector.y, msg.vector.z = (float(v) for v in out["w"])
        return {"rate": msg}

    example = {"w": np.zeros(3), "t": 0.0}
    wire = SampleWire(three_axis, example)
    assert wire.fallback == ()
    rng = np.random.default_rng(4)
    for stamp in (0, 7, 123_456_789_012):
        sample = {"w": rng.normal(size=3), "t": 1.0}
        assert wire.encode(sample, stamp) == {"rate": serialize(three_axis(sample, stamp)["rate"])}

    def named(out: dict, stamp: int) -> dict:
        return {"plain": Vector3Stamped(header=M.header(stamp, out["frame"]))}

    plain = MessageWire(named, {"frame": "body"})
    assert plain.fallback == ("plain",)
    assert plain.encode({"frame": "body"}, 5) == {"plain": serialize(named({"frame": "body"}, 5)["plain"])}
    assert plain.spans is None and plain.encode_packed({"frame": "body"}, 5)[0] is None
