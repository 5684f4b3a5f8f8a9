"""Record ROS 2 messages to rosbag2-compatible MCAP files (no rosbag2 needed).

The file layout follows rosbag2's MCAP storage plugin (Jazzy):

* header profile ``ros2``;
* one Schema per message type: name ``pkg/msg/Type``, encoding ``ros2msg``,
  data = the full concatenated ``.msg`` text with every dependency, exactly as
  rosbag2's ``LocalMessageDefinitionSource`` builds it;
* one Channel per topic: message encoding ``cdr``, metadata
  ``offered_qos_profiles`` (rosbag2 v9 YAML) and ``topic_type_hash`` (RIHS01);
* Message records with ``log_time`` = the sim-time stamp and ``publish_time``
  (the wall clock of the publication for a live node, the stamp for batch runs);
* zstd- or lz4-compressed chunks with message indexes, a ``rosbag2``
  Metadata record (``serialized_metadata``), and the summary: Schemas,
  Channels, Statistics, chunk and metadata indexes, summary offsets, footer.

CDR payloads come from :func:`encoder`, a per-type generated serializer whose
output equals ``rclpy.serialization.serialize_message`` byte for byte, length
included, except that alignment padding is zero.  rclpy leaves padding bytes
uninitialised (heap garbage: serialize a ``sensor_msgs/Temperature`` with
``frame_id='ab'`` and the pad byte after the string varies with what the
process did before), so zeroing them is what makes the payloads deterministic.

Data reaches the kernel one chunk at a time.  A chunk is closed when it holds
``chunk_size`` bytes, spans ``chunk_span`` seconds of log time, or has been
open ``flush_interval`` seconds of wall time; a killed process therefore loses
at most the open chunk (<= 0.5 s of data by default), and
:mod:`thermal_attitude.io.mcap_reader` recovers everything before it.
"""

from __future__ import annotations

import array
import importlib
import json
import os
import re
import signal
import struct
import sys
import threading
import time
import zlib
from functools import cache
from pathlib import Path

import numpy as np
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)
from rosidl_parser import definition as D

MAGIC = b"\x89MCAP0\r\n"
LIBRARY = "thermal_attitude.io.mcap_writer"
COMPRESSIONS = ("zstd", "lz4", "none")
ROS_DISTRO = "jazzy"
BAG_VERSION = 9  # rosbag2 metadata version of Jazzy (QoS policies as strings)

# --------------------------------------------------------------------------------------------------
# Message types and their definitions
# --------------------------------------------------------------------------------------------------


def ros_type_name(msg_or_class) -> str:
    """``pkg/msg/Type`` of an rclpy message instance or class."""
    cls = msg_or_class if isinstance(msg_or_class, type) else type(msg_or_class)
    if not hasattr(cls, "SLOT_TYPES") or not hasattr(cls, "get_fields_and_field_types"):
        raise TypeError(f"not a ROS 2 message: {cls!r}")
    parts = cls.__module__.split(".")
    return f"{parts[0]}/{parts[1]}/{cls.__name__}"


def split_type_name(type_name: str) -> tuple[str, str, str]:
    """``pkg/msg/Type`` or ``pkg/Type`` -> (pkg, namespace, Type); ValueError otherwise."""
    parts = type_name.split("/")
    if len(parts) == 2:
        parts.insert(1, "msg")
    if len(parts) != 3 or not all(re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*", p) for p in parts):
        raise ValueError(f"not a ROS 2 type name: {type_name!r}")
    return parts[0], parts[1], parts[2]


def message_class(type_name: str) -> type:
    """The installed rclpy class of ``pkg/msg/Type``; ValueError if the package or type is missing."""
    pkg, ns, name = split_type_name(type_name)
    try:
        cls = getattr(importlib.import_module(f"{pkg}.{ns}"), name)
    except (ImportError, AttributeError):
        raise ValueError(f"message type {type_name} is not installed") from None
    return cls


def share_prefixes() -> list[Path]:
    """Install prefixes searched for ``share/<pkg>``: AMENT_PREFIX_PATH, then this interpreter's prefix.

    rosbag2 asks the ament index; the PyPI wheels install message packages into the venv
    (``sys.prefix/share``), which is also found when AMENT_PREFIX_PATH is unset.
    """
    prefixes = [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    return prefixes + [Path(sys.prefix)]


def interface_file(pkg: str, ns: str, name: str, ext: str) -> Path:
    """Path of ``<prefix>/share/<pkg>/<ns>/<name>.<ext>``; ValueError naming the searched prefixes."""
    for prefix in share_prefixes():
        path = prefix / "share" / pkg / ns / f"{name}.{ext}"
        if path.is_file():
            return path
    searched = ", ".join(str(p) for p in share_prefixes())
    raise ValueError(f"no {pkg}/{ns}/{name}.{ext} under share/ of {searched}")


_MSG_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_PRIMITIVES = frozenset(
    "bool byte char float32 float64 int8 uint8 int16 uint16 int32 uint32 int64 uint64 string".split()
)
_DELIMITER = "=" * 80 + "\n"


def _msg_dependencies(text: str, package: str) -> list[str]:
    """Field types of a .msg text that are messages, as ``pkg/Type``, sorted (rosbag2's std::set)."""
    deps = set()
    for match in _MSG_FIELD_TYPE.finditer(text):
        name = match.group(1)
        if name in _PRIMITIVES:
            continue
        deps.add(name if "/" in name else f"{package}/{name}")
    return sorted(deps)


@cache
def _msg_text(type_name: str) -> str:
    pkg, ns, name = split_type_name(type_name)
    return interface_file(pkg, ns, name, "msg").read_text()


@cache
def message_definition(type_name: str) -> str:
    """The ``ros2msg`` full text of ``pkg/msg/Type`` as rosbag2 stores it in a Schema record.

    The root .msg text first, then each dependency not yet seen, depth first in sorted order, each
    after a line of 80 ``=`` and a line ``MSG: pkg/Type``.
    """
    seen: set[str] = set()

    def recurse(name: str, depth: int) -> str:
        if depth <= 0:
            raise ValueError(f"message definition of {type_name} nests too deep")
        text = _msg_text(name)
        out = text
        for dep in _msg_dependencies(text, split_type_name(name)[0]):
            if dep not in seen:
                seen.add(dep)
                out += "\n" + _DELIMITER + f"MSG: {dep}\n" + recurse(dep, depth - 1)
        return out

    return recurse(type_name, 50)


@cache
def type_hash(type_name: str) -> str:
    """The type's RIHS01 hash from its ``.json`` type description (what Jazzy puts in topic_type_hash)."""
    pkg, ns, name = split_type_name(type_name)
    try:
        doc = json.loads(interface_file(pkg, ns, name, "json").read_text())
    except ValueError:
        return ""
    for entry in doc.get("type_hashes", []):
        if entry.get("type_name") == f"{pkg}/{ns}/{name}":
            return entry.get("hash_string", "")
    return ""


# --------------------------------------------------------------------------------------------------
# QoS, in rosbag2's metadata format (version 9: policies as strings)
# --------------------------------------------------------------------------------------------------

_INFINITE = (9223372036, 854775807)  # RMW_DURATION_INFINITE as {sec, nsec}


def _duration(d) -> tuple[int, int]:
    """An rclpy Duration as rosbag2's {sec, nsec}; 0 (= "default") is what Fast DDS applies: infinite."""
    ns = d.nanoseconds
    return _INFINITE if ns == 0 else divmod(ns, 1_000_000_000)


def qos_dict(profile) -> dict:
    """An rclpy QoSProfile as one entry of rosbag2's ``offered_qos_profiles``."""
    from rclpy.qos import LivelinessPolicy

    liveliness = profile.liveliness
    if liveliness == LivelinessPolicy.SYSTEM_DEFAULT:
        liveliness = LivelinessPolicy.AUTOMATIC
    return {
        "history": profile.history.name.lower(),
        "depth": int(profile.depth),
        "reliability": profile.reliability.name.lower(),
        "durability": profile.durability.name.lower(),
        "deadline": _duration(profile.deadline),
        "lifespan": _duration(profile.lifespan),
        "liveliness": liveliness.name.lower(),
        "liveliness_lease_duration": _duration(profile.liveliness_lease_duration),
        "avoid_ros_namespace_conventions": bool(profile.avoid_ros_namespace_conventions),
    }


def _yaml_qos_entry(q: dict) -> list[str]:
    lines = []
    for key, value in q.items():
        if isinstance(value, tuple):
            lines += [f"{key}:", f"  sec: {value[0]}", f"  nsec: {value[1]}"]
        elif isinstance(value, bool):
            lines.append(f"{key}: {'true' if value else 'false'}")
        else:
            lines.append(f"{key}: {value}")
    return [("- " if i == 0 else "  ") + line for i, line in enumerate(lines)]


def qos_yaml(profiles) -> str:
    """rosbag2's ``offered_qos_profiles`` channel metadata (yaml-cpp block style) for rclpy profiles."""
    lines = []
    for profile in profiles:
        lines += _yaml_qos_entry(qos_dict(profile))
    return "\n".join(lines)


def default_qos(topic: str):
    """The QoS the plant offers on ``topic`` by default (thermal_attitude.ros.qos), else rclpy's default.

    Telemetry: sensor-data profile (best effort, keep last 5); commands and /diagnostics: reliable,
    keep last 10; /clock: reliable, keep last 10.  Pass ``qos=`` to McapLogger when the node is
    configured otherwise.
    """
    from rclpy.qos import QoSProfile

    from ..ros import messages as M
    from ..ros.qos import qos

    name = topic.lstrip("/")
    if name in M.TOPICS:
        return qos(M.TOPICS[name][1])
    if topic == M.CLOCK_TOPIC:
        return qos(M.TELEMETRY, "reliable", 10)
    if topic == M.DIAGNOSTICS_TOPIC:
        return qos(M.COMMAND)
    return QoSProfile(depth=10)


# --------------------------------------------------------------------------------------------------
# CDR encoding (XCDR1 little endian, as rmw_fastrtps serializes)
# --------------------------------------------------------------------------------------------------

_BASIC = {  # rosidl typename -> (struct code, size)
    "boolean": ("?", 1), "octet": ("c", 1), "char": ("B", 1), "uint8": ("B", 1), "int8": ("b", 1),
    "int16": ("h", 2), "uint16": ("H", 2), "int32": ("i", 4), "uint32": ("I", 4), "float": ("f", 4),
    "int64": ("q", 8), "uint64": ("Q", 8), "double": ("d", 8),
}
_ONE_BYTE = ("", D.BasicType("uint8"))  # rosidl gives an empty structure one uint8 member


class UnsupportedFieldType(TypeError):
    """A field type the generated encoder does not handle (wstring, wchar, long double: none installed here)."""


def _nested_class(t: D.NamespacedType) -> type:
    return getattr(importlib.import_module(".".join(t.namespaces)), t.name)


def _fields(cls) -> list[tuple[str, object]]:
    return list(zip(cls.get_fields_and_field_types(), cls.SLOT_TYPES, strict=True))


def _basic(t) -> tuple[str, int]:
    if isinstance(t, D.BasicType) and t.typename in _BASIC:
        return _BASIC[t.typename]
    raise UnsupportedFieldType(f"CDR encoder: unsupported field type {type(t).__name__} {getattr(t, 'typename', '')}")


class _Codegen:
    """Generates the source of a function appending one message's CDR to ``buf``.

    Consecutive fixed-size primitives are packed by one ``struct.Struct``; its padding depends only on
    the offset modulo 8, so each run gets eight precompiled structs.  When ``estimate`` is set, the
    code also tracks ``e``, Fast DDS's serialized-size estimate, which aligns empty primitive
    sequences that the serializer itself leaves unaligned (rmw_serialize reports that length).
    """

    def __init__(self, estimate: bool):
        self.estimate = estimate
        self.lines: list[str] = []
        self.consts: dict[str, object] = {}
        self.run: list[tuple[int, str, int, str]] = []  # (alignment, struct code, count, expression)
        self.nvar = 0

    def var(self, stem: str) -> str:
        self.nvar += 1
        return f"_{stem}{self.nvar}"

    def const(self, value) -> str:
        name = f"_K{len(self.consts)}"
        self.consts[name] = value
        return name

    def emit(self, indent: int, line: str) -> None:
        self.lines.append("    " * indent + line)

    def flush(self, indent: int) -> None:
        """Emit the pending run of fixed-size primitives as one pack call."""
        if not self.run:
            return
        structs = []
        for residue in range(8):
            fmt, off = "<", residue
            for align, code, count, _ in self.run:
                pad = -off % align
                fmt += "x" * pad + (f"{count}{code}" if count != 1 else code)
                off += pad + align * count
            structs.append(struct.Struct(fmt))
        args = ", ".join(f"*{e}" if n != 1 else e for _, _, n, e in self.run)
        self.emit(indent, f"buf += {self.const(tuple(structs))}[(len(buf) - 4) & 7].pack({args})")
        if self.estimate:
            self.emit(indent, f"e += {self.const(tuple(s.size for s in structs))}[e & 7]")
        self.run = []

    def align(self, indent: int, size: int) -> None:
        self.emit(indent, f"buf += _ZEROS[-(len(buf) - 4) % {size}]")
        if self.estimate:
            self.emit(indent, f"e += -e % {size}")

    def message(self, cls, expr: str, indent: int) -> None:
        fields = _fields(cls)
        if not fields:
            self.run.append((1, "B", 1, "0"))
        for name, t in fields:
            self.member(t, f"{expr}.{name}", indent)

    def member(self, t, expr: str, indent: int) -> None:
        if isinstance(t, D.BasicType):
            code, size = _basic(t)
            self.run.append((size, code, 1, expr))
        elif isinstance(t, D.AbstractString):
            self.flush(indent)
            s = self.var("s")
            self.emit(indent, f"{s} = {expr}.encode()")
            self.align(indent, 4)
            self.emit(indent, f"buf += _U32(len({s}) + 1)")
            self.emit(indent, f"buf += {s}")
            self.emit(indent, "buf += b'\\x00'")
            if self.estimate:
                self.emit(indent, f"e += len({s}) + 5")
        elif isinstance(t, D.NamespacedType):
            self.flush(indent)
            v = self.var("m")
            self.emit(indent, f"{v} = {expr}")
            self.message(_nested_class(t), v, indent)
        elif isinstance(t, D.Array) and isinstance(t.value_type, D.BasicType):
            code, size = _basic(t.value_type)
            self.run.append((size, code, t.size, expr))
        elif isinstance(t, D.Array):
            self.loop(t.value_type, expr, indent)
        elif isinstance(t, D.AbstractSequence):
            self.sequence(t, expr, indent)
        else:
            raise UnsupportedFieldType(f"CDR encoder: unsupported field type {type(t).__name__}")

    def loop(self, value_type, expr: str, indent: int) -> None:
        self.flush(indent)
        x = self.var("x")
        self.emit(indent, f"for {x} in {expr}:")
        self.member(value_type, x, indent + 1)
        self.flush(indent + 1)
        self.emit(indent + 1, "pass")

    def sequence(self, t, expr: str, indent: int) -> None:
        self.flush(indent)
        v = self.var("v")
        self.emit(indent, f"{v} = {expr}")
        self.align(indent, 4)
        self.emit(indent, f"buf += _U32(len({v}))")
        if self.estimate:
            self.emit(indent, "e += 4")
        if not isinstance(t.value_type, D.BasicType):
            self.loop(t.value_type, v, indent)
            return
        code, size = _basic(t.value_type)
        self.emit(indent, f"if {v}:")
        self.emit(indent + 1, f"buf += _ZEROS[-(len(buf) - 4) % {size}]")
        self.emit(indent + 1, f"buf += _pack('<%d{code}' % len({v}), *{v})")
        if self.estimate:
            self.emit(indent, f"e += -e % {size} + {size} * len({v})")


def _cpp_member(t) -> tuple[int, int]:
    """(sizeof, alignof) of a fixed-size member in the C++ struct rosidl generates."""
    if isinstance(t, D.BasicType):
        _, size = _basic(t)
        return size, size
    if isinstance(t, D.Array):
        size, al = _cpp_member(t.value_type)
        return size * t.size, al
    off, maxal = 0, 1
    for _, ft in _fields(_nested_class(t)) or [_ONE_BYTE]:
        size, al = _cpp_member(ft)
        off += -off % al + size
        maxal = max(maxal, al)
    return off + (-off % maxal), maxal


def _plain(cls, alignment: int = 0) -> tuple[bool, int]:
    """rosidl_typesupport_fastrtps_cpp's ``is_plain`` and maximum CDR size of ``cls`` from ``alignment``.

    Plain = only fixed-size members and the C++ struct layout equals the CDR layout; Fast DDS then
    reports every sample's length as that maximum plus encapsulation, rounded up to 4 bytes.
    """
    start, plain, last = alignment, True, 0
    fields = _fields(cls) or [_ONE_BYTE]
    for _, t in fields:
        count, vt = (t.size, t.value_type) if isinstance(t, D.Array) else (1, t)
        if isinstance(t, D.AbstractSequence) or isinstance(vt, D.AbstractGenericString):
            return False, 0
        if isinstance(vt, D.BasicType):
            _, size = _basic(vt)
            alignment += -alignment % size
            last = count * size
            alignment += last
        else:
            last = 0
            for _ in range(count):
                inner_plain, inner = _plain(_nested_class(vt), alignment)
                plain &= inner_plain
                last += inner
                alignment += inner
    size = alignment - start
    if plain:
        off = 0
        for _, t in fields:
            member_size, al = _cpp_member(t)
            off += -off % al
            last_offset = off
            off += member_size
        plain = last_offset + last == size
    return plain, size


def _has_wide_sequence(cls) -> bool:
    """True if ``cls`` has, at any depth, a sequence of primitives wider than one byte."""
    for _, t in _fields(cls):
        vt = t.value_type if isinstance(t, D.AbstractNestedType) else t
        if isinstance(t, D.AbstractSequence) and isinstance(vt, D.BasicType) and _basic(vt)[1] > 1:
            return True
        if isinstance(vt, D.NamespacedType) and _has_wide_sequence(_nested_class(vt)):
            return True
    return False


@cache
def encoder(cls):
    """A compiled function ``msg -> bytes``: the CDR serialization of an rclpy message of class ``cls``.

    Equal to ``rclpy.serialization.serialize_message`` in length and in every data byte; alignment
    padding and the unwritten tail of Fast DDS's length estimate are zero instead of uninitialised.
    """
    ros_type_name(cls)  # TypeError if cls is not a message class
    estimate = _has_wide_sequence(cls)
    g = _Codegen(estimate)
    g.message(cls, "m", 1)
    g.flush(1)
    plain, _ = _plain(cls)
    head = "    buf = bytearray(b'\\x00\\x01\\x00\\x00')\n" + ("    e = 0\n" if estimate else "")
    if plain:
        tail = "    buf += _ZEROS[-len(buf) % 4]\n"
    elif estimate:
        tail = "    buf += bytes(4 + e - len(buf))\n"
    else:
        tail = ""
    src = "def encode(m):\n" + head + "\n".join(g.lines) + "\n" + tail + "    return bytes(buf)\n"
    ns = dict(g.consts, _ZEROS=tuple(bytes(i) for i in range(8)), _U32=struct.Struct("<I").pack, _pack=struct.pack)
    exec(compile(src, f"<CDR encoder of {ros_type_name(cls)}>", "exec"), ns)  # noqa: S102 - generated above
    fn = ns["encode"]
    fn.source = src
    return fn


def serialize(msg) -> bytes:
    """CDR bytes of an rclpy message (see :func:`encoder`); TypeError for a non-message or an unsupported field."""
    return encoder(type(msg))(msg)


# --------------------------------------------------------------------------------------------------
# The MCAP file writer
# --------------------------------------------------------------------------------------------------

_MSG_HEAD = struct.Struct("<BQHIQQ")  # opcode, record length, channel id, sequence, log time, publish time
_MSG_HEAD_SIZE = _MSG_HEAD.size  # 31
_MSG_HEAD_DTYPE = np.dtype([("op", "u1"), ("len", "<u8"), ("ch", "<u2"), ("seq", "<u4"), ("log", "<u8"),
                            ("pub", "<u8")])  # the same header, packed, for whole arrays of records
_INDEX_HEAD = struct.Struct("<BQHI")  # MessageIndex: opcode, length, channel id, records byte length


def _compressor(compression: str):
    """bytes -> (compression name, compressed bytes) for a chunk."""
    if compression == "zstd":
        import zstandard

        zc = zstandard.ZstdCompressor(level=3)
        return lambda data: ("zstd", zc.compress(data))
    if compression == "lz4":
        import lz4.frame

        return lambda data: ("lz4", lz4.frame.compress(data))
    if compression == "none":
        return lambda data: ("", data)
    raise ValueError(f"compression must be one of {', '.join(COMPRESSIONS)}, got {compression!r}")


class McapFile:
    """A chunked MCAP writer: records go to the file (unbuffered) one finished chunk at a time.

    Messages are appended to the open chunk; :meth:`maybe_close_chunk` closes it when a bound is
    reached.  :meth:`finish` writes the rest: last chunk, metadata, DataEnd, summary, footer.
    """

    def __init__(self, path, compression: str = "zstd", profile: str = "ros2"):
        self._compress = _compressor(compression)
        self.path = Path(path)
        self._f = open(self.path, "wb", buffering=0)  # noqa: SIM115 - closed in finish()
        self._offset = 0
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}
        self.channel_counts: dict[int, int] = {}
        self._chunk_indexes: list[ChunkIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self.message_count = 0
        self.message_start = 0
        self.message_end = 0
        self.metadata_count = 0
        self._new_chunk()
        self._write(MAGIC + self._record(Header(profile=profile, library=LIBRARY)))

    # -- low level
    def _write(self, data: bytes) -> None:
        self._f.write(data)
        self._offset += len(data)

    @staticmethod
    def _record(record) -> bytes:
        rb = RecordBuilder()
        record.write(rb)
        return rb.end()

    def _new_chunk(self) -> None:
        self.chunk = bytearray()
        self.chunk_index: dict[int, array.array] = {}
        self.chunk_start = 0
        self.chunk_end = 0
        self.chunk_messages = 0
        self.chunk_opened = time.monotonic()

    # -- registration (written outside chunks, straight to the file, so they precede their messages)
    def add_schema(self, name: str, encoding: str, data: bytes) -> int:
        sid = len(self.schemas) + 1
        self.schemas[sid] = Schema(id=sid, name=name, encoding=encoding, data=data)
        self._write(self._record(self.schemas[sid]))
        return sid

    def add_channel(self, topic: str, schema_id: int, encoding: str, metadata: dict[str, str]) -> int:
        cid = len(self.channels) + 1
        self.channels[cid] = Channel(id=cid, topic=topic, message_encoding=encoding, schema_id=schema_id,
                                     metadata=dict(metadata))
        self.channel_counts[cid] = 0
        self._write(self._record(self.channels[cid]))
        return cid

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        rec = self._record(Metadata(name=name, metadata=dict(data)))
        self._metadata_indexes.append(MetadataIndex(offset=self._offset, length=len(rec), name=name))
        self.metadata_count += 1
        self._write(rec)

    # -- messages
    def add_message(self, channel_id: int, sequence: int, log_time: int, publish_time: int, data: bytes) -> None:
        """Append one Message record to the open chunk."""
        chunk = self.chunk
        offset = len(chunk)
        chunk += _MSG_HEAD.pack(Opcode.MESSAGE, 22 + len(data), channel_id, sequence, log_time, publish_time)
        chunk += data
        index = self.chunk_index.get(channel_id)
        if index is None:
            index = self.chunk_index[channel_id] = array.array("Q")
        index.append(log_time)
        index.append(offset)
        self._count(channel_id, 1, log_time, log_time)

    def add_block(self, records: bytes, index: dict[int, np.ndarray], start: int, end: int) -> None:
        """Append pre-packed Message records; ``index`` maps channel id -> (n, 2) uint64 (log time, offset in block)."""
        base = len(self.chunk)
        self.chunk += records
        for cid, entries in index.items():
            entries = np.array(entries, dtype="<u8")
            entries[:, 1] += base
            store = self.chunk_index.get(cid)
            if store is None:
                store = self.chunk_index[cid] = array.array("Q")
            store.frombytes(entries.tobytes())
            self._count(cid, len(entries), start, end)

    def _count(self, channel_id: int, n: int, start: int, end: int) -> None:
        if self.chunk_messages == 0:
            self.chunk_start, self.chunk_end = start, end
            self.chunk_opened = time.monotonic()  # the wall-time bound runs from the chunk's first message
        else:
            self.chunk_start, self.chunk_end = min(self.chunk_start, start), max(self.chunk_end, end)
        if self.message_count == 0:
            self.message_start, self.message_end = start, end
        else:
            self.message_start, self.message_end = min(self.message_start, start), max(self.message_end, end)
        self.chunk_messages += n
        self.message_count += n
        self.channel_counts[channel_id] += n

    def close_chunk(self) -> None:
        """Compress the open chunk and write it with its message indexes (one write call)."""
        if self.chunk_messages == 0:
            return
        data = bytes(self.chunk)
        compression, compressed = self._compress(data)
        head = struct.pack("<BQQQQI", Opcode.CHUNK, 8 * 3 + 4 + 4 + len(compression) + 8 + len(compressed),
                           self.chunk_start, self.chunk_end, len(data), zlib.crc32(data))
        record = head + struct.pack("<I", len(compression)) + compression.encode() + struct.pack(
            "<Q", len(compressed)) + compressed
        chunk_start_offset = self._offset
        index_offsets, parts, pos = {}, [record], chunk_start_offset + len(record)
        for cid in sorted(self.chunk_index):
            entries = self.chunk_index[cid].tobytes()
            index_offsets[cid] = pos
            part = _INDEX_HEAD.pack(Opcode.MESSAGE_INDEX, 6 + len(entries), cid, len(entries)) + entries
            parts.append(part)
            pos += len(part)
        self._chunk_indexes.append(ChunkIndex(
            message_start_time=self.chunk_start, message_end_time=self.chunk_end,
            chunk_start_offset=chunk_start_offset, chunk_length=len(record),
            message_index_offsets=index_offsets, message_index_length=pos - chunk_start_offset - len(record),
            compression=compression, compressed_size=len(compressed), uncompressed_size=len(data)))
        self._write(b"".join(parts))
        self._new_chunk()

    def statistics(self) -> Statistics:
        return Statistics(
            message_count=self.message_count, schema_count=len(self.schemas), channel_count=len(self.channels),
            attachment_count=0, metadata_count=self.metadata_count, chunk_count=len(self._chunk_indexes),
            message_start_time=self.message_start, message_end_time=self.message_end,
            channel_message_counts=dict(self.channel_counts))

    def finish(self) -> None:
        """Write DataEnd, the summary section and the footer, then close the file."""
        self.close_chunk()
        self._write(self._record(DataEnd(data_section_crc=0)))
        summary_start = self._offset
        groups: list[tuple[int, list]] = [
            (Opcode.SCHEMA, list(self.schemas.values())),
            (Opcode.CHANNEL, list(self.channels.values())),
            (Opcode.STATISTICS, [self.statistics()]),
            (Opcode.CHUNK_INDEX, self._chunk_indexes),
            (Opcode.METADATA_INDEX, self._metadata_indexes),
        ]
        summary, offsets = bytearray(), []
        for opcode, records in groups:
            if not records:
                continue
            group = b"".join(self._record(r) for r in records)
            offsets.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + len(summary),
                                         group_length=len(group)))
            summary += group
        summary_offset_start = summary_start + len(summary)
        summary += b"".join(self._record(o) for o in offsets)
        footer_head = struct.pack("<BQQQ", Opcode.FOOTER, 20, summary_start, summary_offset_start)
        crc = zlib.crc32(footer_head, zlib.crc32(bytes(summary)))
        self._write(bytes(summary) + self._record(Footer(summary_start=summary_start,
                                                         summary_offset_start=summary_offset_start,
                                                         summary_crc=crc)) + MAGIC)
        try:
            os.fsync(self._f.fileno())
        except OSError:
            pass
        self._f.close()

    def abort(self) -> None:
        """Close the file descriptor without a summary (what a crash leaves, for tests of recovery)."""
        self._f.close()


# --------------------------------------------------------------------------------------------------
# rosbag2 metadata
# --------------------------------------------------------------------------------------------------


def _yaml_str(s: str) -> str:
    return json.dumps(s)  # a JSON string is a valid YAML double-quoted scalar


def bag_metadata_yaml(file: McapFile, qos: dict[int, list[dict]]) -> str:
    """rosbag2's BagMetadata (version 9) as YAML, as stored in the ``rosbag2`` Metadata record."""
    duration = max(0, file.message_end - file.message_start) if file.message_count else 0
    start = file.message_start if file.message_count else 0
    lines = [
        f"version: {BAG_VERSION}",
        "storage_identifier: mcap",
        "duration:",
        f"  nanoseconds: {duration}",
        "starting_time:",
        f"  nanoseconds_since_epoch: {start}",
        f"message_count: {file.message_count}",
        "topics_with_message_count:" + ("" if file.channels else " []"),
    ]
    for cid, ch in file.channels.items():
        lines += [
            "  - topic_metadata:",
            f"      name: {_yaml_str(ch.topic)}",
            f"      type: {file.schemas[ch.schema_id].name}",
            f"      serialization_format: {ch.message_encoding}",
            "      offered_qos_profiles:" + ("" if qos.get(cid) else " []"),
        ]
        for q in qos.get(cid, []):
            lines += ["        " + line for line in _yaml_qos_entry(q)]
        lines += [
            f"      type_description_hash: {_yaml_str(ch.metadata.get('topic_type_hash', ''))}",
            f"    message_count: {file.channel_counts[cid]}",
        ]
    name = file.path.name
    lines += [
        'compression_format: ""',
        'compression_mode: ""',
        "relative_file_paths:",
        f"  - {_yaml_str(name)}",
        "files:",
        f"  - path: {_yaml_str(name)}",
        "    starting_time:",
        f"      nanoseconds_since_epoch: {start}",
        "    duration:",
        f"      nanoseconds: {duration}",
        f"    message_count: {file.message_count}",
        "custom_data: ~",
        f"ros_distro: {ROS_DISTRO}",
    ]
    return "\n".join(lines)


# --------------------------------------------------------------------------------------------------
# McapLogger: the recording API of the plant node and of batch runs
# --------------------------------------------------------------------------------------------------

DEFAULT_CHUNK_SIZE = 1 << 20  # bytes of uncompressed records per chunk
DEFAULT_CHUNK_SPAN = 0.5  # s of log (sim) time per chunk
DEFAULT_FLUSH_INTERVAL = 0.5  # s of wall time a chunk may stay open


def normalize_topic(topic: str) -> str:
    """Fully qualified topic name (rosbag2 stores ``/name``); ValueError if empty."""
    if not isinstance(topic, str) or not topic.strip("/"):
        raise ValueError(f"invalid topic name {topic!r}")
    return topic if topic.startswith("/") else "/" + topic


class McapLogger:
    """Write ROS 2 messages to a rosbag2-compatible MCAP file.

    ``McapLogger(path, compression='zstd', chunk_size=1 MiB, topics=None)``; keyword options
    ``chunk_span`` (s of log time per chunk), ``flush_interval`` (s of wall time; None: never, for
    deterministic chunking), ``qos`` (topic -> rclpy QoSProfile or list of them) and ``metadata``
    (name -> {key: value}, extra MCAP Metadata records).  Channels are created on the first write of
    a topic, with that message's type.  ``topics`` limits recording to those names (relative or
    absolute); other writes return False.

    Thread safe; :func:`install_signal_close` closes the file from a signal handler.
    """

    def __init__(self, path, compression: str = "zstd", chunk_size: int = DEFAULT_CHUNK_SIZE, topics=None, *,
                 chunk_span: float = DEFAULT_CHUNK_SPAN, flush_interval: float | None = DEFAULT_FLUSH_INTERVAL,
                 qos: dict | None = None, metadata: dict[str, dict[str, str]] | None = None):
        if compression not in COMPRESSIONS:
            raise ValueError(f"compression must be one of {', '.join(COMPRESSIONS)}, got {compression!r}")
        if not (isinstance(chunk_size, int) and chunk_size > 0):
            raise ValueError(f"chunk_size must be a positive int (bytes), got {chunk_size!r}")
        if not chunk_span > 0:
            raise ValueError(f"chunk_span must be > 0 s, got {chunk_span!r}")
        if flush_interval is not None and not flush_interval > 0:
            raise ValueError(f"flush_interval must be > 0 s or None, got {flush_interval!r}")
        self.topics = None if topics is None else {normalize_topic(t) for t in topics}
        self.chunk_size = chunk_size
        self.chunk_span_ns = int(chunk_span * 1e9)
        self.flush_interval = flush_interval
        self._qos_override = {normalize_topic(k): v for k, v in (qos or {}).items()}
        self._lock = threading.Lock()
        self._owner: int | None = None  # thread holding _lock inside write()
        self._pending_signal: int | None = None
        self._channels: dict[str, tuple[int, type]] = {}
        self._qos: dict[int, list[dict]] = {}
        self._schema_ids: dict[str, int] = {}
        self._sequence: dict[int, int] = {}
        self.closed = False
        self.file = McapFile(path, compression)
        self.path = self.file.path
        for name, data in (metadata or {}).items():
            self.file.add_metadata(name, {str(k): str(v) for k, v in data.items()})

    # -- context manager
    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- channels
    def _qos_profiles(self, topic: str) -> list:
        q = self._qos_override.get(topic)
        if q is None:
            return [default_qos(topic)]
        return list(q) if isinstance(q, (list, tuple)) else [q]

    def channel(self, topic: str, msg_type: type) -> int:
        """Channel id of ``topic`` (created now if new, with schema and offered QoS); ValueError on a type clash."""
        topic = normalize_topic(topic)
        known = self._channels.get(topic)
        if known is not None:
            if known[1] is not msg_type:
                raise ValueError(f"topic {topic} is recorded as {ros_type_name(known[1])}, "
                                 f"got a {ros_type_name(msg_type)}")
            return known[0]
        type_name = ros_type_name(msg_type)
        sid = self._schema_ids.get(type_name)
        if sid is None:
            sid = self._schema_ids[type_name] = self.file.add_schema(
                type_name, "ros2msg", message_definition(type_name).encode())
        profiles = self._qos_profiles(topic)
        cid = self.file.add_channel(topic, sid, "cdr", {
            "offered_qos_profiles": qos_yaml(profiles), "topic_type_hash": type_hash(type_name)})
        self._qos[cid] = [qos_dict(p) for p in profiles]
        self._channels[topic] = (cid, msg_type)
        self._sequence[cid] = 0
        return cid

    def wants(self, topic: str) -> bool:
        """True if ``topic`` is recorded (no topic filter, or it is in the filter)."""
        return self.topics is None or normalize_topic(topic) in self.topics

    # -- writing
    def write(self, topic: str, msg, log_time_ns: int, publish_time_ns: int | None = None) -> bool:
        """Record ``msg`` on ``topic``; returns False if the topic is filtered out.

        ``log_time_ns`` is the message's sim-time stamp (ns >= 0); ``publish_time_ns`` defaults to it.
        """
        if not self.wants(topic):
            return False
        data = serialize(msg)
        return self._append(topic, type(msg), data, log_time_ns, publish_time_ns)

    def write_serialized(self, topic: str, msg_type: type, data: bytes, log_time_ns: int,
                         publish_time_ns: int | None = None) -> bool:
        """Record already-serialized CDR ``data`` of type ``msg_type`` (e.g. taken from a raw subscription)."""
        if not self.wants(topic):
            return False
        return self._append(topic, msg_type, bytes(data), log_time_ns, publish_time_ns)

    @staticmethod
    def _check_time(name: str, value) -> int:
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not 0 <= value < 2**64:
            raise ValueError(f"{name} must be an integer number of ns in [0, 2^64), got {value!r}")
        return int(value)

    def _append(self, topic, msg_type, data, log_time_ns, publish_time_ns) -> bool:
        log_time = self._check_time("log_time_ns", log_time_ns)
        publish_time = log_time if publish_time_ns is None else self._check_time("publish_time_ns", publish_time_ns)
        with self._lock:
            if self.closed:
                raise ValueError(f"MCAP file {self.path} is closed")
            self._owner = threading.get_ident()
            try:
                cid = self.channel(topic, msg_type)
                seq = self._sequence[cid]
                self._sequence[cid] = (seq + 1) & 0xFFFFFFFF
                self._close_chunk_before(log_time)
                self.file.add_message(cid, seq, log_time, publish_time, data)
                self._close_chunk_after()
            finally:
                self._owner = None
        self._deliver_pending_signal()
        return True

    def _close_chunk_before(self, log_time: int) -> None:
        """A chunk spans less than ``chunk_span`` of log time: close it before a message that would widen it."""
        f = self.file
        if f.chunk_messages and max(log_time, f.chunk_end) - min(log_time, f.chunk_start) >= self.chunk_span_ns:
            f.close_chunk()

    def _close_chunk_after(self) -> None:
        """Close the chunk once it holds ``chunk_size`` bytes or has been open ``flush_interval`` wall seconds."""
        f = self.file
        if len(f.chunk) >= self.chunk_size or (
                self.flush_interval is not None and time.monotonic() - f.chunk_opened >= self.flush_interval):
            f.close_chunk()

    def write_rows(self, columns, log_times, publish_times=None) -> int:
        """Record many samples at once: ``columns`` = [(topic, msg class, payloads (n, L) uint8 CDR)], one
        row per entry of ``log_times`` (ns, non-decreasing); row k's messages are written in column order.

        Equivalent to ``write_serialized`` row by row, topic by topic (same records, sequence numbers and
        chunk boundaries while the byte bound does not split a row), but vectorized.  Returns the number
        of messages written.
        """
        log_times = np.asarray(log_times, dtype=np.int64)
        pub = log_times if publish_times is None else np.asarray(publish_times, dtype=np.int64)
        n = len(log_times)
        if log_times.ndim != 1 or pub.shape != log_times.shape:
            raise ValueError("log_times and publish_times must be 1-D and of equal length")
        if n and (log_times.min() < 0 or pub.min() < 0 or np.any(np.diff(log_times) < 0)):
            raise ValueError("log_times must be >= 0 and non-decreasing; publish_times >= 0")
        selected = [(normalize_topic(t), cls, np.asarray(p)) for t, cls, p in columns if self.wants(t)]
        for topic, _, p in selected:
            if p.dtype != np.uint8 or p.ndim != 2 or p.shape[0] != n:
                raise ValueError(f"payloads of {topic} must be a ({n}, L) uint8 array, got {p.dtype} {p.shape}")
        if not selected or n == 0:
            return 0
        with self._lock:
            if self.closed:
                raise ValueError(f"MCAP file {self.path} is closed")
            self._owner = threading.get_ident()
            try:
                rows, offsets, cids = self._pack_rows(selected, log_times, pub)
                self._write_row_blocks(rows, offsets, cids, log_times)
            finally:
                self._owner = None
        self._deliver_pending_signal()
        return n * len(selected)

    def _pack_rows(self, selected, log_times, pub):
        """(n, B) uint8 matrix of Message records, one row per sample; column offset and channel per topic."""
        n = len(log_times)
        sizes = [_MSG_HEAD_SIZE + p.shape[1] for _, _, p in selected]
        rows = np.empty((n, sum(sizes)), dtype=np.uint8)
        offsets, cids, col = [], [], 0
        for (topic, cls, p), size in zip(selected, sizes, strict=True):
            cid = self.channel(topic, cls)
            head = np.empty(n, dtype=_MSG_HEAD_DTYPE)
            head["op"], head["len"], head["ch"] = Opcode.MESSAGE, size - 9, cid
            head["seq"] = (self._sequence[cid] + np.arange(n, dtype=np.int64)) & 0xFFFFFFFF
            head["log"], head["pub"] = log_times, pub
            self._sequence[cid] = int((self._sequence[cid] + n) & 0xFFFFFFFF)
            rows[:, col:col + _MSG_HEAD_SIZE] = head.view(np.uint8).reshape(n, _MSG_HEAD_SIZE)
            rows[:, col + _MSG_HEAD_SIZE:col + size] = p
            offsets.append(col)
            cids.append(cid)
            col += size
        return rows, offsets, cids

    def _write_row_blocks(self, rows, offsets, cids, log_times) -> None:
        """Append rows chunk by chunk, closing chunks by the same span and size rules as ``write``."""
        f, n, width = self.file, len(rows), rows.shape[1]
        a = 0
        while a < n:
            self._close_chunk_before(int(log_times[a]))
            start = f.chunk_start if f.chunk_messages else int(log_times[a])
            by_span = int(np.searchsorted(log_times, start + self.chunk_span_ns, side="left")) - a
            by_size = -(-(self.chunk_size - len(f.chunk)) // width)
            b = a + max(1, min(by_span, by_size))
            k = np.arange(b - a, dtype=np.uint64) * np.uint64(width)
            t = log_times[a:b].astype(np.uint64)
            index = {cid: np.column_stack((t, k + np.uint64(off))) for cid, off in zip(cids, offsets, strict=True)}
            f.add_block(rows[a:b].tobytes(), index, int(log_times[a]), int(log_times[b - 1]))
            self._close_chunk_after()
            a = b

    def flush(self) -> None:
        """Write the open chunk now (e.g. from a timer while no messages arrive)."""
        with self._lock:
            if not self.closed:
                self.file.close_chunk()

    def poll(self) -> None:
        """Close the open chunk if it is older than ``flush_interval``; call it from a timer."""
        with self._lock:
            if not self.closed and self.file.chunk_messages and self.flush_interval is not None \
                    and time.monotonic() - self.file.chunk_opened >= self.flush_interval:
                self.file.close_chunk()

    def close(self) -> None:
        """Finish the file: last chunk, rosbag2 metadata, summary, footer.  Idempotent."""
        with self._lock:
            self._close_locked()

    def _close_locked(self) -> None:
        if self.closed:
            return
        self.closed = True
        self.file.close_chunk()
        self.file.add_metadata("rosbag2", {"serialized_metadata": bag_metadata_yaml(self.file, self._qos)})
        self.file.finish()

    @property
    def message_count(self) -> int:
        return self.file.message_count

    # -- signals
    def _on_signal(self, signum: int) -> bool:
        """Close now, or after the write this thread is inside; returns True if closed now."""
        if self._owner == threading.get_ident():
            self._pending_signal = signum
            return False
        self.close()
        return True

    def _deliver_pending_signal(self) -> None:
        signum, self._pending_signal = self._pending_signal, None
        if signum is not None:
            self.close()
            _raise_for_signal(signum)


_SIGNAL_HANDLERS: dict[int, object] = {}


def _raise_for_signal(signum: int) -> None:
    """The usual effect of a signal whose handler closed the file: chain to the previous Python handler,
    else KeyboardInterrupt for SIGINT and SystemExit(128 + n) for the others."""
    previous = _SIGNAL_HANDLERS.get(signum)
    if callable(previous):
        previous(signum, None)
        return
    if previous == signal.SIG_IGN:
        return
    if signum == signal.SIGINT:
        raise KeyboardInterrupt
    raise SystemExit(128 + signum)


def install_signal_close(logger: McapLogger, signals=(signal.SIGINT, signal.SIGTERM)) -> None:
    """Close ``logger`` completely on SIGINT/SIGTERM, then let the signal act as before.

    Must be called from the main thread.  If the signal arrives while the main thread is inside
    ``logger.write``, the file is closed right after that write.  A previous Python handler (e.g.
    one installed before) is called afterwards; otherwise SIGINT raises KeyboardInterrupt and
    SIGTERM raises SystemExit(143), so the node's shutdown path runs (its close() is a no-op then).
    """
    for signum in signals:
        previous = signal.getsignal(signum)
        if getattr(previous, "_mcap_logger_close", False):
            previous = _SIGNAL_HANDLERS.get(signum)
        _SIGNAL_HANDLERS[signum] = previous

        def handler(num, frame, _logger=logger):
            if _logger._on_signal(num):
                _raise_for_signal(num)

        handler._mcap_logger_close = True
        signal.signal(signum, handler)


# --------------------------------------------------------------------------------------------------
# Batch runs: simulate() output arrays -> the plant's telemetry messages, vectorized
# --------------------------------------------------------------------------------------------------

_NUMPY_OF = {"double": "<f8", "float": "<f4", "int32": "<i4", "uint32": "<u4", "int64": "<i8", "uint64": "<u8",
             "int16": "<i2", "uint16": "<u2", "int8": "i1", "uint8": "u1", "boolean": "u1"}


def _leaf(msg, path: str):
    """(parent object, field name, rosidl type) of a dotted primitive field path."""
    *parents, name = path.split(".")
    obj = msg
    for p in parents:
        obj = getattr(obj, p)
    t = dict(_fields(type(obj))).get(name)
    if not isinstance(t, D.BasicType) or t.typename not in _NUMPY_OF:
        raise ValueError(f"{ros_type_name(msg)}: {path} is not a numeric primitive field")
    return obj, name, t


def leaf_offset(msg, path: str) -> tuple[int, np.dtype]:
    """Byte offset and numpy dtype of primitive field ``path`` in :func:`serialize` (msg) output.

    Found by encoding the message with two probe values whose bytes all differ, so the CDR layout
    knowledge stays in one place (the encoder).  The layout must not depend on the field's value,
    which holds for every fixed-size primitive.
    """
    obj, name, t = _leaf(msg, path)
    dtype = np.dtype(_NUMPY_OF[t.typename])
    saved = getattr(obj, name)
    probes = [np.frombuffer(bytes([b]) * dtype.itemsize, dtype=dtype)[0].item() for b in (0x11, 0x22)]
    if t.typename == "boolean":
        probes = [False, True]
    enc = encoder(type(msg))
    try:
        encoded = []
        for value in probes:
            setattr(obj, name, value)
            encoded.append(np.frombuffer(enc(msg), dtype=np.uint8))
    finally:
        setattr(obj, name, saved)
    if len(encoded[0]) != len(encoded[1]):
        raise ValueError(f"{ros_type_name(msg)}: the layout depends on {path}")
    diff = np.flatnonzero(encoded[0] != encoded[1])
    if t.typename == "boolean":
        return int(diff[0]), dtype
    if len(diff) != dtype.itemsize or diff[-1] - diff[0] != dtype.itemsize - 1:
        raise ValueError(f"{ros_type_name(msg)}: could not locate {path} in its CDR")
    return int(diff[0]), dtype


def encode_rows(template, columns: dict[str, np.ndarray]) -> np.ndarray:
    """(n, L) uint8: ``serialize(template)`` repeated, with each primitive field ``path`` set per row.

    ``columns`` maps dotted field paths to length-n arrays.  Values are cast to the field's type the way
    rclpy stores them (float64 fields keep every bit).
    """
    base = np.frombuffer(serialize(template), dtype=np.uint8)
    n = len(next(iter(columns.values()))) if columns else 1
    rows = np.tile(base, (n, 1))
    for path, values in columns.items():
        offset, dtype = leaf_offset(template, path)
        values = np.asarray(values)
        if values.shape != (n,):
            raise ValueError(f"column {path} has shape {values.shape}, expected ({n},)")
        rows[:, offset:offset + dtype.itemsize] = values.astype(dtype).view(np.uint8).reshape(n, dtype.itemsize)
    return rows


def _quaternion_columns(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """z and w of messages.quaternion_z(theta) per sample (the same function, so the same bits)."""
    from ..ros import messages as M

    q = np.array([M.quaternion_z(float(x)) for x in theta]).reshape(-1, 4)
    return q[:, 2], q[:, 3]


def telemetry_columns(out: dict[str, np.ndarray]) -> dict[str, dict[str, np.ndarray]]:
    """Per telemetry topic, the message fields that vary from sample to sample and their values.

    This is :func:`thermal_attitude.ros.messages.to_messages` for whole arrays; every other field (frames,
    covariances, constants) is taken from ``to_messages`` itself, and :func:`telemetry_rows` checks
    the result against ``to_messages`` on sample rows.
    """
    qz, qw = _quaternion_columns(out["theta"])
    return {
        "attitude": {"quaternion.z": qz, "quaternion.w": qw},
        "imu": {"orientation.z": qz, "orientation.w": qw, "angular_velocity.z": out["theta_dot"]},
        "theta": {"data": out["theta"]},
        "disturbance_torque": {"wrench.torque.z": out["T_TID"]},
        "tip_deflection": {"vector.y": out["tip"]},
        "delta_T": {"temperature": out["dT"]},
        "thermal_moment": {"wrench.torque.z": out["M_T"]},
        "angular_momentum": {"vector.z": out["H"]},
        "sun_flux_applied": {"vector.x": out["S"], "vector.y": out["t_S"]},
        "control_torque_applied": {"wrench.torque.z": out["u"]},
    }


def flux_since(t: np.ndarray, S: np.ndarray) -> np.ndarray:
    """Sim time at which the flux took its current value, per sample (the plant's ``t_S``)."""
    changed = np.flatnonzero(np.diff(S) != 0) + 1
    last = np.zeros(len(t), dtype=np.int64)
    last[changed] = changed
    return t[np.maximum.accumulate(last)]


def stamps_ns(t: np.ndarray) -> np.ndarray:
    """Header stamps (ns) of sim times t (s), rounded like the node (round(t * 1e9))."""
    t = np.asarray(t, dtype=float)
    if not np.all(np.isfinite(t)) or (len(t) and t.min() < 0):
        raise ValueError("sim times must be finite and >= 0 to be MCAP log times")
    return np.array([round(x * 1e9) for x in t], dtype=np.int64)


def _row(out: dict[str, np.ndarray], k: int) -> dict[str, float]:
    return {key: float(v[k]) for key, v in out.items()}


def telemetry_rows(out: dict[str, np.ndarray], stamps: np.ndarray, frame_id: str, reference_frame_id: str,
                   topics) -> list[tuple[str, type, np.ndarray]]:
    """[(topic, class, (n, L) payloads)] of the telemetry ``topics`` for every sample of ``out``.

    The template of each topic is ``to_messages`` of sample 0; the vectorized rows are compared with
    ``serialize(to_messages(...))`` at the first, middle and last sample (RuntimeError if any byte
    differs, which would mean the two conversions have drifted apart).
    """
    from ..ros import messages as M

    n = len(stamps)
    templates = M.to_messages(_row(out, 0), int(stamps[0]), frame_id, reference_frame_id)
    columns = telemetry_columns(out)
    result = []
    for topic in topics:
        template = templates[topic]
        cols = dict(columns[topic])
        if hasattr(template, "header"):
            sec, nsec = np.divmod(stamps, 1_000_000_000)
            cols["header.stamp.sec"], cols["header.stamp.nanosec"] = sec, nsec
        result.append((topic, type(template), encode_rows(template, cols)))
    for k in sorted({0, n // 2, n - 1}):
        expected = M.to_messages(_row(out, k), int(stamps[k]), frame_id, reference_frame_id)
        for topic, _, rows in result:
            if rows[k].tobytes() != serialize(expected[topic]):
                raise RuntimeError(f"vectorized {topic} sample {k} differs from messages.to_messages")
    return result


def log_simulation(out: dict, path, params: dict, topics=None, compression: str = "zstd", *,
                   chunk_size: int = DEFAULT_CHUNK_SIZE, chunk_span: float = DEFAULT_CHUNK_SPAN,
                   block: int = 4096) -> dict:
    """Write a batch run (:func:`~thermal_attitude.model.simulate.simulate` output) as the plant's telemetry.

    One message per telemetry topic per sample, stamped with the sample's sim time (log and publish
    time alike), in the order the node publishes them; frames from ``node.frame_id`` and
    ``node.reference_frame_id``; QoS as the node offers it by default.  ``topics`` selects topic names
    (default: all of messages.OUTPUT_TOPICS).  Chunks are bounded by size and log time only, so the
    same inputs give the same file, byte for byte.  The parameter set is stored as the Metadata record
    ``thermal_attitude`` (key ``params``, JSON).  Returns {"messages": n, "bytes": file size}.
    """
    from ..ros import messages as M

    names = list(M.OUTPUT_TOPICS) if topics is None else [t.lstrip("/") for t in topics]
    unknown = [t for t in names if t not in M.OUTPUT_TOPICS]
    if unknown:
        raise ValueError(f"unknown telemetry topic(s) {', '.join(unknown)}; choose from {', '.join(M.OUTPUT_TOPICS)}")
    names = [t for t in M.OUTPUT_TOPICS if t in names]  # publication order
    if "t" not in out or len(out["t"]) == 0:
        raise ValueError("simulation output has no samples (key 't')")
    data = {k: np.asarray(v, dtype=float) for k, v in out.items()}
    data.setdefault("t_S", flux_since(data["t"], data["S"]))
    stamps = stamps_ns(data["t"])
    frame = params.get("node.frame_id", "body")
    reference = params.get("node.reference_frame_id", "inertial")
    meta = {"thermal_attitude": {"params": json.dumps(params, sort_keys=True, default=str), "source": "simulate"}}
    n_written = 0
    with McapLogger(path, compression, chunk_size, chunk_span=chunk_span, flush_interval=None,
                    metadata=meta) as logger:
        for a in range(0, len(stamps), block):
            part = {k: v[a:a + block] for k, v in data.items()}
            rows = telemetry_rows(part, stamps[a:a + block], frame, reference, names)
            n_written += logger.write_rows(rows, stamps[a:a + block])
    return {"messages": n_written, "bytes": Path(path).stat().st_size}
