"""An MCAP file written a block of rows at a time: the records of many messages built by numpy at once.

:class:`McapFile` writes what :class:`mcap.writer.Writer` writes, byte for byte (the same records in the same
order: magic, Header, Metadata, chunks holding each Schema and Channel just before its first message, a Message
Index per channel after each chunk, DataEnd, the summary with Schemas, Channels, Statistics, Chunk and Metadata
Indexes, Summary Offsets, Footer, magic; test/test_recording_offpath.py).  Every record but Message, Message
Index and Chunk (whose data it does not copy twice) is framed by ``mcap.records`` and
``mcap.data_stream.RecordBuilder``.  What it does differently is the hot path: ``add_rows`` takes ``n`` rows of
``m`` messages (one per channel, the payloads an ``(n, L_j)`` byte array per channel) and builds their ``n m``
Message records with one structured numpy array and their Message Index entries with a few array operations,
finishing chunks where ``Writer`` would (after the message that takes a chunk past ``chunk_size`` bytes, which
may be inside a row), and also before a row that would make a chunk span ``chunk_span_ns`` of log time.
``Writer.add_message`` costs about 10 us per message in Python; this, about a seventh of that
(bench/bench_recording.py), and zstd, lz4, crc32 and the file write release the GIL.

Offsets are counted, not asked of the stream, so the file may be a pipe.  Not thread safe: the caller
(:class:`~thermal_attitude.io.mcap_writer.McapLogger`) serialises the calls.
"""

from __future__ import annotations

import struct
import time
import zlib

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

MAGIC = b"\x89MCAP0\r\n"
_HEAD = np.dtype([("op", "u1"), ("len", "<u8"), ("cid", "<u2"), ("seq", "<u4"), ("log", "<u8"), ("pub", "<u8")])
"""A Message record without its data (31 bytes, packed)."""
_ENTRY = np.dtype([("log", "<u8"), ("offset", "<u8")])
_INDEX_HEAD = struct.Struct("<BQHI")
_CHUNK_HEAD = struct.Struct("<BQQQQII")


def _compressor(compression: str):
    if compression == "zstd":
        import zstandard

        return zstandard.compress
    if compression == "lz4":
        import lz4.frame

        return lz4.frame.compress
    return None


class _Layout:
    """The record layout of a row of messages on channels ``cids`` with payload lengths ``lengths``."""

    def __init__(self, cids: tuple, lengths: tuple):
        self.dtype = np.dtype([(f"h{j}", _HEAD) if even else (f"d{j}", "u1", (n,))
                               for j, n in enumerate(lengths) for even in (True, False)])
        self.template = np.zeros(1, self.dtype)
        for j, (cid, n) in enumerate(zip(cids, lengths, strict=True)):
            head = self.template[f"h{j}"]
            head["op"], head["len"], head["cid"] = Opcode.MESSAGE, 22 + n, cid
        sizes = np.array([31 + n for n in lengths], dtype=np.int64)
        self.size = int(sizes.sum())
        self.starts = np.concatenate(([0], np.cumsum(sizes)[:-1]))  # of each record in a row
        self.ends = self.starts + sizes


class McapFile:
    """Write an MCAP file to ``stream`` (see the module docstring); ``compression`` is zstd, lz4 or none;
    ``chunk_span_ns`` None: chunks bounded by size only."""

    def __init__(self, stream, compression: str, chunk_size: int, chunk_span_ns: int | None, *, profile: str,
                 library: str):
        self._stream, self.chunk_size, self.chunk_span_ns = stream, chunk_size, chunk_span_ns
        self.compression = "" if compression == "none" else compression
        self._compress = _compressor(compression)
        self._schemas: dict[int, Schema] = {}
        self._channels: dict[int, Channel] = {}
        self._pending: dict[int, list] = {}  # channel id -> its records (and its schema's), for its first chunk
        self._claimed: set[int] = set()  # schema ids whose record is written, or pending with a channel
        self._counts: dict[int, int] = {}  # channel id -> messages
        self._sequence: dict[int, int] = {}  # channel id -> next sequence number
        self._chunk_indexes: list[ChunkIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._layouts: dict[tuple, _Layout] = {}
        self._times: tuple[int, int] | None = None
        self._pos = 0
        self._reset_chunk()
        self._write(MAGIC)
        self._write_records([Header(profile=profile, library=library)])

    # -- the data section
    def _write(self, data) -> None:
        self._stream.write(data)
        self._pos += len(data)

    def _write_records(self, records) -> int:
        """Write records outside chunks; returns the offset of the first."""
        builder = RecordBuilder()
        for r in records:
            r.write(builder)
        at = self._pos
        self._write(builder.end())
        return at

    def add_schema(self, schema_id: int, name: str, encoding: str, data: bytes) -> None:
        """Register a schema; its record goes into the chunk of the first message of a channel using it."""
        self._schemas[schema_id] = Schema(id=schema_id, name=name, encoding=encoding, data=data)

    def add_channel(self, cid: int, topic: str, encoding: str, schema_id: int, metadata: dict) -> None:
        """Register a channel (ids from 1); its record goes into the chunk of its first message."""
        self._channels[cid] = c = Channel(id=cid, topic=topic, message_encoding=encoding, schema_id=schema_id,
                                          metadata=metadata)
        self._pending[cid] = [c] if schema_id in self._claimed else [self._schemas[schema_id], c]
        self._claimed.add(schema_id)
        self._counts[cid] = 0
        self._sequence[cid] = 0

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        """A Metadata record now (the open chunk is finished first), with its index."""
        self.finish_chunk()
        at = self._write_records([Metadata(name=name, metadata=data)])
        self._metadata_indexes.append(MetadataIndex(offset=at, length=self._pos - at, name=name))
        self._stream.flush()

    def skip(self, cid: int, count: int) -> None:
        """Count ``count`` messages of channel ``cid`` as lost: the sequence numbers go on after the gap."""
        self._sequence[cid] = (self._sequence[cid] + count) & 0xFFFFFFFF

    @property
    def message_count(self) -> int:
        return sum(self._counts.values())

    @property
    def chunk_open_since(self) -> float | None:
        """Monotonic time the open chunk got its first message (None: empty)."""
        return self._opened if self._chunk_messages else None

    @property
    def time_range(self) -> tuple[int, int] | None:
        return self._times

    def add_rows(self, cids: tuple, log_times: np.ndarray, publish_times: np.ndarray, payloads: list,
                 flush_interval: float | None = None) -> None:
        """``n`` rows: row k is one message per channel of ``cids`` (in that order) at ``log_times[k]``;
        ``payloads[j]`` is the ``(n, L_j)`` uint8 array of channel j's messages.  Chunks are finished at the
        bounds of the module docstring, and after the rows if the open chunk is ``flush_interval`` s old."""
        n = len(log_times)
        if n and len(cids) > 1 and any(cid in self._pending for cid in cids):  # row 0 message by message
            for j, cid in enumerate(cids):
                self.add_rows((cid,), log_times[:1], publish_times[:1], [payloads[j][:1]])
            n, log_times, publish_times, payloads = n - 1, log_times[1:], publish_times[1:], [p[1:] for p in payloads]
        if n == 0:
            self._maybe_flush(flush_interval)
            return
        key = (cids, tuple(p.shape[1] for p in payloads))
        layout = self._layouts.get(key)
        if layout is None:
            layout = self._layouts[key] = _Layout(*key)
        rec = np.repeat(layout.template, n)
        for j, (cid, p) in enumerate(zip(cids, payloads, strict=True)):
            head = rec[f"h{j}"]
            head["seq"] = (self._sequence[cid] + np.arange(n, dtype=np.uint64)) & 0xFFFFFFFF
            head["log"], head["pub"] = log_times, publish_times
            rec[f"d{j}"] = p
            self._sequence[cid] = (self._sequence[cid] + n) & 0xFFFFFFFF
            self._counts[cid] += n
        lo, hi = int(log_times.min()), int(log_times.max())
        self._times = (lo, hi) if self._times is None else (min(self._times[0], lo), max(self._times[1], hi))
        self._place(memoryview(rec.view(np.uint8)), layout, cids, np.asarray(log_times, dtype=np.uint64), n)
        self._maybe_flush(flush_interval)

    def _maybe_flush(self, flush_interval: float | None) -> None:
        if flush_interval is not None and self._chunk_messages and time.monotonic() - self._opened >= flush_interval:
            self.finish_chunk()

    def _place(self, data: memoryview, layout: _Layout, cids: tuple, log_times: np.ndarray, n: int) -> None:
        """Cut the rows' records into chunks and add them with their index entries: before a row that would make
        the open chunk span ``chunk_span_ns``, and after the message that takes it past ``chunk_size`` bytes (which
        may be inside a row)."""
        m, size = len(cids), layout.size
        cid_of = np.asarray(cids, dtype=np.uint16)
        ordered = n == 1 or bool(np.all(log_times[1:] >= log_times[:-1]))
        k = msg = 0  # the first message not placed: row k, message msg of it
        while k < n:
            lo, hi = self._span if self._chunk_messages else (int(log_times[k]),) * 2
            rest = log_times[k:]
            if self.chunk_span_ns is None:  # no log-time bound
                rows_in = n - k
            elif ordered and rest[0] >= lo:  # the open chunk spans less than chunk_span: the first row at lo + span
                rows_in = int(np.searchsorted(rest, lo + self.chunk_span_ns, side="left"))
            else:
                width = np.maximum(np.maximum.accumulate(rest), hi) - np.minimum(np.minimum.accumulate(rest), lo)
                over = width >= self.chunk_span_ns
                rows_in = int(np.argmax(over)) if over[-1] else n - k  # rows k .. k + rows_in - 1 fit the span
            if rows_in == 0:
                self.finish_chunk()
                continue
            self._open_chunk(cids)
            first, last = k * m + msg, (k + rows_in) * m  # flat message numbers that may go into this chunk
            row, col = np.divmod(np.arange(first, last), m)
            a = k * size + int(layout.starts[msg])
            base = self._chunk_len - a  # chunk offset of the rows' byte 0
            crossing = np.flatnonzero(base + row * size + layout.ends[col] > self.chunk_size)
            cut = last if crossing.size == 0 else first + int(crossing[0]) + 1
            row, col = row[:cut - first], col[:cut - first]
            b = (cut // m) * size + int(layout.starts[cut % m])
            self._chunk_parts.append(data[a:b])
            self._chunk_len += b - a
            self._chunk_messages += cut - first
            t = log_times[row]
            self._index_parts.append((cid_of[col], t, (base + row * size + layout.starts[col]).astype(np.uint64)))
            t_lo, t_hi = int(t.min()), int(t.max())
            self._span = (min(lo, t_lo), max(hi, t_hi))
            k, msg = divmod(cut, m)
            if self._chunk_len > self.chunk_size:
                self.finish_chunk()

    # -- chunks
    def _reset_chunk(self) -> None:
        self._chunk_parts: list = []
        self._index_parts: list = []
        self._chunk_len = 0
        self._chunk_messages = 0
        self._span: tuple[int, int] | None = None
        self._opened = 0.0

    def _open_chunk(self, cids: tuple) -> None:
        """Before messages of ``cids`` go into the chunk: their channels' records if new, and the chunk's clock."""
        if self._chunk_messages == 0:
            self._opened = time.monotonic()
        records = [r for cid in cids for r in self._pending.pop(cid, ())]
        if records:
            builder = RecordBuilder()
            for r in records:
                r.write(builder)
            data = builder.end()
            self._chunk_parts.append(data)
            self._chunk_len += len(data)

    def finish_chunk(self) -> None:
        """Write the open chunk (if it holds a message) and its message indexes."""
        if self._chunk_messages == 0:
            return
        data = b"".join(self._chunk_parts)
        cids = np.concatenate([p[0] for p in self._index_parts])
        times = np.concatenate([p[1] for p in self._index_parts])
        offsets = np.concatenate([p[2] for p in self._index_parts])
        lo, hi = self._span
        compressed = data if self._compress is None else self._compress(data)
        name = self.compression.encode()
        start = self._pos  # the Chunk record (mcap.records.Chunk's layout), its data not copied again
        length = 8 + 8 + 8 + 4 + 4 + len(name) + 8 + len(compressed)
        head = _CHUNK_HEAD.pack(Opcode.CHUNK, length, lo, hi, len(data), zlib.crc32(data), len(name))
        self._write(head + name + struct.pack("<Q", len(compressed)))
        self._write(compressed)
        index_start = self._pos
        by_channel = np.argsort(cids, kind="stable")
        entries = np.empty(len(cids), _ENTRY)
        entries["log"], entries["offset"] = times[by_channel], offsets[by_channel]
        ids, first, counts = np.unique(cids, return_index=True, return_counts=True)
        bounds = np.concatenate(([0], np.cumsum(counts)))
        offsets_of: dict[int, int] = {}
        parts = []
        at = index_start
        for i in np.argsort(first).tolist():  # channels in order of their first message
            body = entries[bounds[i]:bounds[i + 1]].tobytes()
            head = _INDEX_HEAD.pack(Opcode.MESSAGE_INDEX, 6 + len(body), int(ids[i]), len(body))
            offsets_of[int(ids[i])] = at
            parts += (head, body)
            at += len(head) + len(body)
        self._write(b"".join(parts))
        self._chunk_indexes.append(ChunkIndex(
            message_start_time=lo, message_end_time=hi, chunk_start_offset=start, chunk_length=index_start - start,
            message_index_offsets=offsets_of, message_index_length=self._pos - index_start,
            compression=self.compression, compressed_size=len(compressed), uncompressed_size=len(data)))
        self._reset_chunk()
        self._stream.flush()

    # -- the end
    def finish(self) -> None:
        """Last chunk, DataEnd, summary, summary offsets, footer, magic (as ``mcap.writer.Writer.finish``)."""
        self.finish_chunk()
        self._write_records([DataEnd(data_section_crc=0)])
        summary_start = self._pos
        builder = RecordBuilder()
        offsets = []
        start, end = self._times or (0, 0)
        stats = Statistics(
            message_count=self.message_count, schema_count=len(self._schemas), channel_count=len(self._channels),
            attachment_count=0, metadata_count=len(self._metadata_indexes), chunk_count=len(self._chunk_indexes),
            message_start_time=start, message_end_time=end,
            channel_message_counts={cid: n for cid, n in self._counts.items() if n})
        for opcode, group in ((Opcode.SCHEMA, self._schemas.values()), (Opcode.CHANNEL, self._channels.values()),
                              (Opcode.STATISTICS, [stats]), (Opcode.CHUNK_INDEX, self._chunk_indexes),
                              (Opcode.ATTACHMENT_INDEX, []), (Opcode.METADATA_INDEX, self._metadata_indexes)):
            group_start = builder.count
            for r in group:
                r.write(builder)
            offsets.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + group_start,
                                         group_length=builder.count - group_start))
        offset_start = summary_start + builder.count
        for o in offsets:
            o.write(builder)
        summary = builder.end()
        crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 20, summary_start, offset_start), zlib.crc32(summary))
        self._write(summary)
        self._write_records([Footer(summary_start=summary_start, summary_offset_start=offset_start, summary_crc=crc)])
        self._write(MAGIC)
