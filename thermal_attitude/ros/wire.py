"""Telemetry serialised once per sample: message skeletons whose numeric fields are filled in place.

:class:`SampleWire` turns one sample of the plant's outputs into the CDR
bytes of every telemetry message, the bytes that
:func:`thermal_attitude.io.cdr.serialize` gives for the messages of
:func:`~thermal_attitude.topics.planar.to_messages` (and that rclpy publishes
with ``Publisher.publish(bytes)`` and the MCAP logger records as they are).

The skeletons are found, not written down: the wire builds the messages of
a probe sample whose every output (and stamp) has a distinct random value,
serialises them once as templates, and locates each numeric field that
carries an output (:func:`~thermal_attitude.io.cdr.leaf_offset`).  Fields
that carry no output (covariances, frame ids, variance) stay as in the
template.  Fields computed from outputs rather than copied (the quaternion
of θ) come from ``derived(outputs)``, extra named values the wire treats
like outputs.  A second random probe then checks every topic byte for byte
against the encoder; a topic that differs (a field computed some other way)
is serialised from its message instead, so the bytes are always the
encoder's.  An array-valued output is probed element by element.  Outputs
the probe cannot imitate at all (the reference mapping fails on random
floats) go to :class:`MessageWire`, which serialises every message.

Per sample, every float64 field of every topic is written by one numpy
assignment into one buffer that holds all templates (each starts 8-aligned,
so CDR's doubles, aligned relative to the 4-byte encapsulation header, share
one float64 view), the stamps by another, and each topic's bytes are a slice.
The buffer itself (:meth:`SampleWire.encode_packed`, with the topics at
:attr:`SampleWire.spans`) is what the MCAP writer process and the Rerun mirror
process are handed: one object per sample, not one per topic.  After the
topics it holds, each in a float64 slot, the outputs no topic carries, so that
every output is at one of :attr:`SampleWire.offsets`.
"""

from __future__ import annotations

import random
import struct
from collections.abc import Callable

import numpy as np
from rosidl_parser import definition as D

from ..io.cdr import leaf_offset, serialize
from ..io.ros_types import fields, nested_class

SEC, NANOSEC = "<stamp.sec>", "<stamp.nanosec>"
"""Names of the stamp's two parts among the values a field may carry."""
_CLOCK = struct.Struct("<4siI")
_ENCAPSULATION = b"\x00\x01\x00\x00"  # CDR, little endian


def clock_bytes(stamp_ns: int) -> bytes:
    """CDR of rosgraph_msgs/Clock at ``stamp_ns`` (its only field is the time)."""
    return _CLOCK.pack(_ENCAPSULATION, *divmod(int(stamp_ns), 1_000_000_000))


def _leaves(cls, prefix: str = ""):
    """Dotted paths of the numeric primitive fields of a message class (arrays, sequences and strings excluded)."""
    for name, t in fields(cls):
        if isinstance(t, D.BasicType) and t.typename in ("double", "int32", "uint32"):
            yield prefix + name
        elif isinstance(t, D.NamespacedType):
            yield from _leaves(nested_class(t), f"{prefix}{name}.")


def _get(msg, path: str):
    for part in path.split("."):
        msg = getattr(msg, part)
    return msg


class SampleWire:
    """CDR bytes of every telemetry topic for one sample (see the module docstring).

    Parameters
    ----------
    build
        ``build(outputs, stamp_ns) -> {topic: message}``, the reference mapping (frame ids bound).
    example
        One sample's outputs: their names, and their shapes (a float, or an array whose elements
        fields may carry).
    derived
        ``derived(outputs) -> {name: float}``: values computed from the outputs that fields carry.
    """

    def __init__(self, build: Callable[[dict, int], dict], example: dict,
                 derived: Callable[[dict], dict] | None = None):
        self._build, self._derived = build, derived or (lambda _out: {})
        self.keys = tuple(example)
        self._shapes = {k: np.shape(v) for k, v in example.items()}
        rng = random.Random(0x5EED)
        probe, stamp = self._probe(rng)
        msgs = build(probe, stamp)
        self.topics = tuple(msgs)
        self.types = {topic: type(msg) for topic, msg in msgs.items()}
        self._layout(msgs, self._values(probe, stamp))
        probe, stamp = self._probe(rng)
        expected = {topic: serialize(msg) for topic, msg in build(probe, stamp).items()}
        got = self.encode(probe, stamp)
        self.fallback = tuple(topic for topic in self.topics if got[topic] != expected[topic])
        """Topics serialised from their message (no skeleton reproduces the encoder's bytes)."""

    def _probe(self, rng: random.Random) -> tuple[dict, int]:
        """Outputs with distinct random values (of each output's shape), and a random stamp."""
        def value(shape):
            return rng.uniform(1.0, 2.0) if shape == () else np.array(
                [rng.uniform(1.0, 2.0) for _ in range(int(np.prod(shape)))]).reshape(shape)

        probe = {k: value(shape) for k, shape in self._shapes.items()}
        return probe, rng.randrange(1, 2**31) * 10**9 + rng.randrange(10**9)

    def _flat(self, outputs: dict) -> list:
        """The outputs' values in order, arrays element by element."""
        values = []
        for k, shape in self._shapes.items():
            if shape == ():
                values.append(outputs[k])
            else:
                values.extend(np.ravel(outputs[k]).tolist())
        return values

    def _values(self, outputs: dict, stamp_ns: int) -> dict:
        names = [k if shape == () else f"{k}[{i}]" for k, shape in self._shapes.items()
                 for i in range(1 if shape == () else int(np.prod(shape)))]
        values = dict(zip(names, self._flat(outputs), strict=True))
        values.update(self._derived(outputs))
        values[SEC], values[NANOSEC] = divmod(int(stamp_ns), 1_000_000_000)
        return values

    def _layout(self, msgs: dict, values: dict) -> None:
        """Templates in one buffer; the float64 slot of each field that carries a value, and of each stamp."""
        seen: dict = {}
        for name, v in values.items():
            seen.setdefault((type(v) is int, v), []).append(name)
        by_value = {v: names[0] for v, names in seen.items() if len(names) == 1}  # ambiguous values map nowhere
        self._names = [k for k in values if k not in (SEC, NANOSEC)]
        position = {name: i for i, name in enumerate(self._names)}
        chunks, spans, f_slot, f_src, stamp_slot = [], {}, [], [], []
        start = 0
        for topic, msg in msgs.items():
            template = serialize(msg)
            spans[topic] = (start, start + len(template))
            for path in _leaves(type(msg)):
                value = _get(msg, path)
                name = by_value.get((isinstance(value, int), value))
                if name is None or name == NANOSEC:
                    continue  # a constant of the template, or the second half of a stamp
                offset, dtype = leaf_offset(msg, path)
                at = start + offset
                if at % 8 != 4:
                    continue  # not in a slot: the check below sends the topic to the fallback
                if name == SEC and dtype.itemsize == 4:
                    stamp_slot.append((at - 4) // 8)  # (sec, nanosec): two uint32 = one 8-byte slot
                elif dtype == np.float64 and name in position:
                    f_slot.append((at - 4) // 8)
                    f_src.append(position[name])
            padded = len(template) + (-len(template) % 8)
            chunks.append(template + bytes(padded - len(template)))
            start += padded
        carried = set(f_src)
        extra = [i for i in range(len(self._names)) if i not in carried]  # after the topics, in slots of their own
        f_slot += range(start // 8, start // 8 + len(extra))
        f_src += extra
        self._buf = bytearray(b"".join(chunks) + bytes(8 * len(extra) + 8))
        slots = memoryview(self._buf)[4:4 + 8 * ((len(self._buf) - 4) // 8)]
        self._f64, self._u64 = np.frombuffer(slots, dtype="<f8"), np.frombuffer(slots, dtype="<u8")
        self._f_slot, self._f_src = np.array(f_slot, dtype=np.intp), np.array(f_src, dtype=np.intp)
        self._stamp_slot = np.array(stamp_slot, dtype=np.intp)
        self._spans = list(spans.items())
        self._offsets = {}
        for slot, src in zip(f_slot, f_src, strict=True):
            self._offsets.setdefault(self._names[src], 4 + 8 * slot)
        self.fallback = ()

    @property
    def spans(self) -> dict[str, tuple[int, int]] | None:
        """{topic: (start, end)} of each topic's bytes in the buffer :meth:`encode_packed` returns, in
        :attr:`topics` order; None when some topic is serialised from its message (:attr:`fallback`)."""
        return None if self.fallback else dict(self._spans)

    @property
    def offsets(self) -> dict[str, int] | None:
        """{name: byte offset} of the float64 that carries each output (an array's elements as ``name[i]``) and
        each derived value in the buffer :meth:`encode_packed` returns: in a topic's bytes, or after the topics
        for those no topic carries; None when there is no buffer (:attr:`spans`)."""
        return None if self.fallback else dict(self._offsets)

    def encode_packed(self, outputs: dict, stamp_ns: int) -> tuple[bytes | None, dict[str, bytes]]:
        """The buffer of every topic's bytes at its :attr:`spans` (8-aligned, zero padding between), and
        {topic: CDR bytes}, the slices of it (or, for a :attr:`fallback` topic, its message serialised).  With a
        fallback topic no buffer holds them all: None, as :attr:`spans` is."""
        values = self._flat(outputs)
        values += self._derived(outputs).values()
        self._f64[self._f_slot] = np.array(values, dtype=float)[self._f_src]
        sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
        self._u64[self._stamp_slot] = sec | nanosec << 32
        data = bytes(self._buf)
        out = {topic: data[a:b] for topic, (a, b) in self._spans}
        if self.fallback:
            msgs = self._build(outputs, stamp_ns)
            out.update({topic: serialize(msgs[topic]) for topic in self.fallback})
            return None, out
        return data, out

    def encode(self, outputs: dict, stamp_ns: int) -> dict[str, bytes]:
        """{topic: CDR bytes} of the sample ``outputs`` stamped ``stamp_ns`` (ns), in :attr:`topics` order."""
        return self.encode_packed(outputs, stamp_ns)[1]


class MessageWire:
    """The same interface as :class:`SampleWire`, every topic serialised from its message (outputs it cannot probe)."""

    def __init__(self, build: Callable[[dict, int], dict], example: dict):
        self._build = build
        self.keys = tuple(example)
        msgs = build(example, 0)
        self.topics = tuple(msgs)
        self.types = {topic: type(msg) for topic, msg in msgs.items()}
        self.fallback = self.topics

    spans = offsets = None
    """No buffer holds the topics (see :attr:`SampleWire.spans`)."""

    def encode_packed(self, outputs: dict, stamp_ns: int) -> tuple[None, dict[str, bytes]]:
        """(None, :meth:`encode`): no buffer holds the topics."""
        return None, self.encode(outputs, stamp_ns)

    def encode(self, outputs: dict, stamp_ns: int) -> dict[str, bytes]:
        """{topic: CDR bytes} of the sample, each from :func:`~thermal_attitude.io.cdr.serialize`."""
        return {topic: serialize(msg) for topic, msg in self._build(outputs, stamp_ns).items()}
