"""Read ROS 2 MCAP files, complete or truncated, and decode them with the file's own schemas.

:class:`McapReader` opens a file, or a rosbag2 directory holding one .mcap
file, and checks it: a missing path, a directory without exactly one .mcap,
an empty file, one without the MCAP magic or without a Header record after
it raise :class:`McapReadError` (a ValueError with a one-line message).  A
complete file (footer and summary intact) is read through its indexes in
log-time order with the ``mcap`` library; a corrupt chunk met on the way is
a McapReadError too.  A file without a usable summary -- a recording whose
process was killed -- is recovered: mcap's StreamReader walks it record by
record and each chunk is decompressed and CRC-checked; the walk stops cleanly
at the first record that is cut off or corrupt, and everything before it is
returned (``reader.recovered``, ``reader.truncated``, ``reader.valid_bytes``
say what happened).

Decoding uses the Schema records in the file (``ros2msg`` text, via
``mcap_ros2``), so any ROS 2 MCAP can be read, not only this project's.
"""

from __future__ import annotations

import os
import struct
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import zstandard
from mcap.exceptions import EndOfFile, McapError
from mcap.opcode import Opcode
from mcap.reader import SeekingReader
from mcap.records import Channel, Chunk, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from rosidl_parser import definition as D

from .ros_types import fields, nested_class

MAGIC = b"\x89MCAP0\r\n"
_FOOTER_SIZE = 9 + 20  # footer record, before the closing magic
_CORRUPT = (McapError, ValueError, struct.error, RuntimeError, zstandard.ZstdError)
"""What mcap, zstandard and lz4 raise on damaged data (lz4 raises RuntimeError)."""


class McapReadError(ValueError):
    """An MCAP file that cannot be read at all (missing, not MCAP, unreadable); message is one line."""


@dataclass(frozen=True)
class RecordedMessage:
    """One message as stored: raw CDR ``data`` plus its channel and times (ns)."""

    topic: str
    type_name: str
    channel_id: int
    sequence: int
    log_time: int
    publish_time: int
    data: bytes


@dataclass
class TopicInfo:
    """A channel of the file with its schema, offered QoS and message statistics."""

    channel_id: int
    topic: str
    type_name: str
    schema_encoding: str
    schema_text: str
    message_encoding: str
    metadata: dict[str, str]
    count: int = 0
    first_time: int | None = None
    last_time: int | None = None

    @property
    def rate(self) -> float | None:
        """Mean message rate in Hz over the topic's own span, None with fewer than two messages."""
        if self.count < 2 or self.last_time is None or self.last_time <= self.first_time:
            return None
        return (self.count - 1) / ((self.last_time - self.first_time) * 1e-9)


@dataclass
class _Scan:
    """What a record-by-record scan found."""

    header: Header | None = None
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    metadata: list[Metadata] = field(default_factory=list)
    valid_bytes: int = 0
    truncated: bool = False
    problem: str = ""
    complete: bool = False
    compressions: set[str] = field(default_factory=set)


def resolve_bag(path) -> Path:
    """The .mcap file ``path`` names: the file itself, or the one .mcap of a rosbag2 directory.

    McapReadError (one line) if the path is missing, or a directory without exactly one .mcap file.
    """
    p = Path(path)
    if not p.exists():
        raise McapReadError(f"{p}: no such file")
    if not p.is_dir():
        return p
    files = sorted(f for f in p.glob("*.mcap") if f.is_file())
    if len(files) != 1:
        found = "no .mcap file" if not files else f"{len(files)} .mcap files ({', '.join(f.name for f in files)})"
        raise McapReadError(f"{p}: is a directory with {found}; expected a rosbag2 directory with one .mcap file")
    return files[0]


def _check_path(path) -> Path:
    p = resolve_bag(path)
    if not os.access(p, os.R_OK):
        raise McapReadError(f"{p}: permission denied")
    with open(p, "rb") as f:
        head = f.read(len(MAGIC))
    if not head:
        raise McapReadError(f"{p}: empty file, not an MCAP file")
    if head != MAGIC:
        raise McapReadError(f"{p}: not an MCAP file (bad magic {head[:8]!r})")
    return p


class _Exact:
    """A binary file whose short reads raise EndOfFile, so that a cut-off record is never taken as whole."""

    def __init__(self, f):
        self._f = f

    def read(self, n: int) -> bytes:
        data = self._f.read(n)
        if len(data) < n:
            raise EndOfFile(f"{n - len(data)} bytes missing")
        return data


def _one_line(exc: Exception) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


def _contents(record) -> list:
    """The records a top-level record holds: a Chunk's Schema, Channel and Message records
    (decompressed, CRC-checked); any other record itself."""
    if not isinstance(record, Chunk):
        return [record]
    if record.compression not in ("", "zstd", "lz4"):
        raise McapError(f"unsupported chunk compression {record.compression!r}")
    return breakup_chunk(record, validate_crc=True)


def iter_records(path, result: _Scan) -> Iterator[list]:
    """Walk the file with mcap's StreamReader, yielding the records each top-level record holds.

    Schemas, channels, header and metadata are also collected in ``result``.  The walk ends at the
    footer and closing magic (``result.complete``), or at the first record that is cut off or does not
    parse or check: then ``result.truncated`` is set, ``result.problem`` says why, and
    ``result.valid_bytes`` is the end of the last good record.  McapReadError if the first record
    is not a Header: that is no recording at all.
    """
    with open(path, "rb") as f:
        records = StreamReader(_Exact(f), emit_chunks=True, validate_crcs=True,
                               record_size_limit=os.fstat(f.fileno()).st_size).records
        result.valid_bytes = pos = len(MAGIC)
        while True:
            try:
                record = next(records)
                items = _contents(record)
            except StopIteration:
                result.complete, result.valid_bytes = True, f.tell()
                return
            except _CORRUPT as exc:
                if result.header is None:
                    raise McapReadError(f"{path}: not an MCAP file: no valid Header record after the magic "
                                        f"({_one_line(exc)})") from None
                result.truncated = True
                cut = isinstance(exc, EndOfFile)
                result.problem = ("file ends without a footer" if cut and f.tell() == pos else
                                  f"record at byte {pos} is cut off" if cut else
                                  f"record at byte {pos} is corrupt: {_one_line(exc)}")
                return
            if result.header is None and not isinstance(record, Header):
                raise McapReadError(f"{path}: not an MCAP file: its first record is a {type(record).__name__}, "
                                    "not a Header")
            for rec in items:
                if isinstance(rec, Schema):
                    result.schemas[rec.id] = rec
                elif isinstance(rec, Channel):
                    result.channels[rec.id] = rec
                elif isinstance(rec, Header):
                    result.header = rec
                elif isinstance(rec, Metadata):
                    result.metadata.append(rec)
            if isinstance(record, Chunk):
                result.compressions.add(record.compression or "none")
            result.valid_bytes = pos = f.tell()
            yield items


def scan(path) -> tuple[_Scan, dict[int, list[int]]]:
    """Scan the whole file; returns the scan result and per channel [count, first, last log time]."""
    result = _Scan()
    stats: dict[int, list[int]] = {}
    for items in iter_records(path, result):
        for msg in items:
            if not isinstance(msg, Message):
                continue
            s = stats.get(msg.channel_id)
            if s is None:
                stats[msg.channel_id] = [1, msg.log_time, msg.log_time]
            else:
                s[0] += 1
                s[1] = min(s[1], msg.log_time)
                s[2] = max(s[2], msg.log_time)
    return result, stats


class McapReader:
    """A ROS 2 MCAP file opened for reading (see the module docstring).

    ``topics`` maps topic name -> :class:`TopicInfo`; ``message_count``, ``start_time`` and
    ``end_time`` (ns) describe the readable messages.
    """

    def __init__(self, path):
        self.path = _check_path(path)
        self.recovered = False
        self.truncated = False
        self.problem = ""
        self.valid_bytes = self.path.stat().st_size
        self.profile = ""
        self.library = ""
        self.metadata: dict[str, list[dict[str, str]]] = {}
        self._compressions: set[str] = set()
        self._summary = self._read_summary()
        if self._summary is not None:
            self._load_indexed()
        else:
            self._load_scanned()

    # -- opening
    def _read_summary(self):
        """The summary of a complete file via its footer, or None if it is missing or unusable."""
        size = self.path.stat().st_size
        if size < len(MAGIC) * 2 + _FOOTER_SIZE:
            return None
        with open(self.path, "rb") as f:
            f.seek(size - len(MAGIC) - _FOOTER_SIZE)
            tail = f.read()
            if tail[-len(MAGIC):] != MAGIC or tail[0] != Opcode.FOOTER:
                return None
            f.seek(0)
            try:
                summary = SeekingReader(f).get_summary()
            except (*_CORRUPT, EOFError):
                return None
        if summary is None or summary.statistics is None:
            return None
        return summary

    def _topic(self, channel: Channel, schemas: dict[int, Schema]) -> TopicInfo:
        schema = schemas.get(channel.schema_id)
        return TopicInfo(
            channel_id=channel.id, topic=channel.topic, type_name=schema.name if schema else "",
            schema_encoding=schema.encoding if schema else "",
            schema_text=schema.data.decode("utf-8", "replace") if schema else "",
            message_encoding=channel.message_encoding, metadata=dict(channel.metadata))

    def _load_indexed(self) -> None:
        s = self._summary
        with open(self.path, "rb") as f:
            reader = SeekingReader(f)
            header = reader.get_header()
            self.profile, self.library = header.profile, header.library
            for m in reader.iter_metadata():
                self.metadata.setdefault(m.name, []).append(dict(m.metadata))
            self._schemas = dict(s.schemas)
            self._channels = dict(s.channels)
            self.topics = {ch.topic: self._topic(ch, s.schemas) for ch in s.channels.values()}
            by_id = {t.channel_id: t for t in self.topics.values()}
            for cid, n in s.statistics.channel_message_counts.items():
                if cid in by_id:
                    by_id[cid].count = n
            for cid, (lo, hi) in _channel_time_ranges(f, s.chunk_indexes).items():
                if cid in by_id:
                    by_id[cid].first_time, by_id[cid].last_time = lo, hi
        self._compressions = {ci.compression or "none" for ci in s.chunk_indexes}
        st = s.statistics
        self.message_count = st.message_count
        self.start_time = st.message_start_time if st.message_count else None
        self.end_time = st.message_end_time if st.message_count else None

    def _load_scanned(self) -> None:
        result, stats = scan(self.path)
        self.recovered = True
        self.truncated = result.truncated
        self.problem = result.problem
        self.valid_bytes = result.valid_bytes
        if result.header is not None:
            self.profile, self.library = result.header.profile, result.header.library
        for m in result.metadata:
            self.metadata.setdefault(m.name, []).append(dict(m.metadata))
        self._schemas, self._channels = result.schemas, result.channels
        self._compressions = result.compressions
        self.topics = {ch.topic: self._topic(ch, result.schemas) for ch in result.channels.values()}
        for t in self.topics.values():
            if t.channel_id in stats:
                t.count, t.first_time, t.last_time = stats[t.channel_id]
        self.message_count = sum(s[0] for s in stats.values())
        self.start_time = min((s[1] for s in stats.values()), default=None)
        self.end_time = max((s[2] for s in stats.values()), default=None)

    def compression(self) -> list[str]:
        """Chunk compressions used in the file, sorted."""
        return sorted(self._compressions)

    # -- messages
    @property
    def duration(self) -> float:
        """Seconds from the first to the last message (0 if fewer than two)."""
        if self.start_time is None:
            return 0.0
        return (self.end_time - self.start_time) * 1e-9

    def _selected(self, topics) -> set[int]:
        if topics is None:
            return set(self._channels)
        wanted = {t if t.startswith("/") else "/" + t for t in topics}
        return {cid for cid, ch in self._channels.items() if ch.topic in wanted}

    def messages(self, topics=None, start_time: int | None = None, end_time: int | None = None
                 ) -> Iterator[RecordedMessage]:
        """Messages on ``topics`` (all if None) with ``start_time <= log_time < end_time``.

        Complete files are read in log-time order through their indexes; recovered files in file
        order (log-time order within each chunk).
        """
        selected = self._selected(topics)
        lo = 0 if start_time is None else start_time
        hi = 2**64 if end_time is None else end_time

        def make(msg: Message) -> RecordedMessage:
            ch = self._channels[msg.channel_id]
            schema = self._schemas.get(ch.schema_id)
            return RecordedMessage(ch.topic, schema.name if schema else "", msg.channel_id, msg.sequence,
                                   msg.log_time, msg.publish_time, msg.data)

        if self._summary is not None:
            names = [self._channels[c].topic for c in selected]
            if not names:
                return
            with open(self.path, "rb") as f:
                reader = SeekingReader(f, validate_crcs=True)
                try:
                    for _, _, msg in reader.iter_messages(topics=names, starting_at=lo, ending_before=hi,
                                                          log_time_order=True):
                        yield make(msg)
                except (*_CORRUPT, EOFError) as exc:
                    raise McapReadError(f"{self.path}: corrupt data in an indexed chunk: {_one_line(exc)}") from None
            return
        yield from self._recovered_messages(selected, lo, hi, make)

    def _recovered_messages(self, selected, lo, hi, make) -> Iterator[RecordedMessage]:
        """Scan again, yielding each chunk's messages sorted by log time."""
        for items in iter_records(self.path, _Scan()):
            batch = [m for m in items if isinstance(m, Message) and m.channel_id in selected and lo <= m.log_time < hi]
            for msg in sorted(batch, key=lambda m: m.log_time):
                yield make(msg)

    def decoder(self, topic: str):
        """A function CDR bytes -> decoded message object for ``topic``, built from the file's schema."""
        from mcap_ros2.decoder import DecoderFactory

        info = self.topics.get(topic if topic.startswith("/") else "/" + topic)
        if info is None:
            raise McapReadError(f"{self.path}: no topic {topic}")
        schema = self._schemas.get(self._channels[info.channel_id].schema_id)
        if schema is None:
            raise McapReadError(f"{self.path}: topic {info.topic} has no schema")
        decode = DecoderFactory().decoder_for(info.message_encoding, schema)
        if decode is None:
            raise McapReadError(f"{self.path}: cannot decode {info.message_encoding}/{schema.encoding} "
                                f"messages of {info.topic}")
        return decode

    def decoded(self, topics=None, **kwargs) -> Iterator[tuple[RecordedMessage, object]]:
        """(message, decoded object) pairs; decoding from the file's own schemas."""
        decoders = {}
        for m in self.messages(topics, **kwargs):
            dec = decoders.get(m.topic)
            if dec is None:
                dec = decoders[m.topic] = self.decoder(m.topic)
            yield m, dec(m.data)


def _channel_time_ranges(f, chunk_indexes) -> dict[int, tuple[int, int]]:
    """Per channel (first, last) log time from the chunks' MessageIndex records.

    The entries are read with numpy: mcap's ``MessageIndex.read`` builds a tuple per entry, 3.5x slower
    on the shipped boom bag, which would make ``info`` of an hour-long recording take seconds.
    """
    ranges: dict[int, tuple[int, int]] = {}
    for ci in chunk_indexes:
        for cid, offset in ci.message_index_offsets.items():
            f.seek(offset)
            head = f.read(15)
            if len(head) < 15:
                continue
            opcode, _, _, nbytes = struct.unpack("<BQHI", head)
            if opcode != Opcode.MESSAGE_INDEX or nbytes == 0:
                continue
            raw = f.read(nbytes)
            times = np.frombuffer(raw[:len(raw) // 16 * 16], dtype="<u8").reshape(-1, 2)[:, 0]
            times = times[(times >= ci.message_start_time) & (times <= ci.message_end_time)]  # damaged entries out
            if not len(times):
                continue
            lo, hi = int(times.min()), int(times.max())
            if cid in ranges:
                lo, hi = min(lo, ranges[cid][0]), max(hi, ranges[cid][1])
            ranges[cid] = (lo, hi)
    return ranges


def to_message(decoded, cls):
    """An rclpy message of class ``cls`` filled, field by field, from a schema-decoded object.

    Fields are matched by name, so a recording made with a slightly different definition of the type
    (another ROS distribution) still converts; fields the recording lacks keep their defaults.
    """
    msg = cls()
    for name, t in fields(cls):
        if hasattr(decoded, name):
            setattr(msg, name, _convert(getattr(decoded, name), t))
    return msg


def _convert(value, t):
    if isinstance(t, D.NamespacedType):
        return to_message(value, nested_class(t))
    if isinstance(t, D.AbstractNestedType):
        vt = t.value_type
        if isinstance(vt, D.BasicType) and vt.typename == "octet":
            return [bytes([b]) if isinstance(b, int) else bytes(b) for b in value]
        if isinstance(vt, D.BasicType) and vt.typename in ("uint8", "char") and isinstance(value, (bytes, bytearray)):
            return list(value)
        return [_convert(v, vt) for v in value]
    if isinstance(t, D.BasicType) and t.typename == "octet" and isinstance(value, int):
        return bytes([value])
    if isinstance(t, D.BasicType) and t.typename in ("float", "double"):
        return float(value)
    return value


def offered_qos(info: TopicInfo) -> list[dict]:
    """The channel's ``offered_qos_profiles`` as a list of dicts (rosbag2 v8 integers or v9 strings); [] if absent."""
    import yaml

    text = info.metadata.get("offered_qos_profiles", "")
    if not text.strip():
        return []
    try:
        items = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise McapReadError(f"{info.topic}: offered_qos_profiles is not YAML: {' '.join(str(exc).split())}") from None
    if not isinstance(items, list) or not all(isinstance(i, dict) for i in items):
        raise McapReadError(f"{info.topic}: offered_qos_profiles is not a list of profiles")
    return items
