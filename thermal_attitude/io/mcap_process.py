"""An MCAP logger whose writer is a child process: the recording process only queues bytes and pipes them on.

:class:`McapWriterProcess` has the recording interface of a background
:class:`~thermal_attitude.io.mcap_writer.McapLogger` (``rows``, ``packed``, ``write``, ``write_serialized``,
``wants``, ``message_count``, ``queued``, ``dropped``, ``error``, ``close``), but the records, chunks,
compression and file writes happen in a child process (:mod:`thermal_attitude.io.mcap_child`), which runs a plain
``McapLogger`` on the file the parent opened (its descriptor is passed on, so an unwritable path fails in the
parent's constructor, as before).  The file is the one ``McapLogger`` writes, byte for byte, for the same calls.

In the parent, a row costs one tuple appended to a bounded deque.  A packed row (:meth:`McapWriterProcess.packed`,
the plant's telemetry) is one buffer holding every topic at fixed spans, the buffer the plant's topics were
sliced from, so the queue holds one object per sample, not one per topic.  Passes turn the queue into frames
with C-level loops only; the pipe, the passes (:meth:`~.child_feed.ChildFeed.poll`), the pump thread and the
last pass at :meth:`close` are :class:`~.child_feed.ChildFeed`'s.  The child cuts runs of rows into columns
with numpy and writes each run with one ``McapLogger`` call.

Frames (little-endian): ``C`` u32 length + JSON {topic, type, qos} registers the next channel (ids from 1);
``D`` u32 recorder id, u32 m, m u32 channel ids defines a recorder of rows; ``B`` u32 rows n, u32 payloads p,
u32 bytes, then n u32 recorder ids, 2n u64 log and publish times, p u32 payload lengths and the payloads: a run
of rows, in order; ``L`` u32 recorder id, u32 m, u32 row size, m u32 channel ids, 2m u32 spans defines a
packed recorder; ``P`` u32 recorder id, u32 rows n, u32 bytes (n x the row size), then 2n u64 times and the
rows: a run of one packed recorder's rows; ``S`` u32 recorder id, u32 rows: rows dropped (their sequence numbers
are skipped); the first frame ``O`` u32 length + JSON holds the logger's options.

Bounds and endings:

* the deque holds at most ``max_queue`` rows; a row beyond it is dropped and counted (:attr:`dropped`), and the
  child skips its sequence numbers; the parent never waits for the child or the disk;
* the child runs in a session of its own, ignores SIGINT and SIGTERM, and finishes the file completely when its
  stdin closes: at :meth:`close`, or when the parent dies, even by SIGKILL (then only the rows not yet piped,
  at most :data:`~.child_feed.PASS_PERIOD` of them while rows come, :data:`~.child_feed.PUMP_PERIOD` after the
  last, are lost).  It never outlives its input;
* the child reports its written message count and any error on its status pipe (one line each); an error is one
  line on stderr too, never a traceback.
"""

from __future__ import annotations

import json
import struct
from array import array
from itertools import chain, groupby
from operator import attrgetter, itemgetter
from pathlib import Path

from .child_feed import ChildFeed
from .mcap_writer import (
    COMPRESSIONS,
    DEFAULT_CHUNK_SIZE,
    DEFAULT_FLUSH_INTERVAL,
    MAX_QUEUE_ROWS,
    RowRecording,
    Rows,
    _check_time,
    check_spans,
    normalize_topic,
)
from .ros_types import ros_type_name

_U32 = struct.Struct("<I")
_SKIP = struct.Struct("<cII")


_first, _times, _payloads = itemgetter(0), itemgetter(1, 2), itemgetter(3)
_rid = attrgetter("rid")
_BLOCK = struct.Struct("<cIII")
_PACKED = struct.Struct("<cIII")
_TIME_LIMIT = 2**64


def _block(items: list) -> bytes:
    """The ``B`` frame of queued rows: every per-row step a C loop (map, chain, array, join), none in Python.
    (One joined buffer: ``os.writev`` of the payloads themselves cost the process more in the kernel.)"""
    payloads = list(chain.from_iterable(map(_payloads, items)))
    blob = b"".join(payloads)
    return b"".join((_BLOCK.pack(b"B", len(items), len(payloads), len(blob)),
                     array("I", map(_rid, map(_first, items))), array("Q", chain.from_iterable(map(_times, items))),
                     array("I", map(len, payloads)), blob))


def _packed_block(rec: _Packed, items: list) -> list:
    """The ``P`` frame of rows of one packed recorder, as buffers to write in order: the header and the rows'
    times, then every row's parts as they are (no copy here: ``os.writev`` gathers them)."""
    head = _PACKED.pack(b"P", rec.rid, len(items), len(items) * rec.size)
    return [head + array("Q", chain.from_iterable(map(_times, items))).tobytes(),
            *chain.from_iterable(map(_payloads, items))]


def _frame(kind: bytes, data: dict) -> bytes:
    body = json.dumps(data).encode()
    return kind + _U32.pack(len(body)) + body


class _Recorder(Rows):
    """Rows of a fixed list of channels (:meth:`McapWriterProcess.rows`), their channel ids in ``channels``, and
    the recorder's id in the child, ``rid``."""

    def __init__(self, owner: McapWriterProcess, rid: int, cids: tuple, picked):
        super().__init__(owner, cids, picked)
        self.rid = rid


class _Packed(_Recorder):
    """A recorder of rows handed over as one buffer (:meth:`McapWriterProcess.packed`): a call appends one
    tuple to the queue, and the child cuts the row at ``spans``."""

    def __init__(self, owner: McapWriterProcess, rid: int, cids: tuple, spans: tuple, size: int):
        super().__init__(owner, rid, cids, None)
        self.spans, self.size = spans, size

    def __call__(self, log_time_ns: int, publish_time_ns: int, parts) -> bool:
        owner = self._logger
        if (owner._open and type(log_time_ns) is int and type(publish_time_ns) is int
                and 0 <= log_time_ns < _TIME_LIMIT and 0 <= publish_time_ns < _TIME_LIMIT
                and len(owner._queue) < owner.max_queue):
            owner._queue.append((self, log_time_ns, publish_time_ns, parts))
            return True
        return owner._put(self, _check_time("log_time_ns", log_time_ns),
                          _check_time("publish_time_ns", publish_time_ns), parts)


class McapWriterProcess(ChildFeed, RowRecording):
    """A background MCAP logger writing through a child process (see the module docstring).

    ``McapWriterProcess(path, compression='zstd', chunk_size=1 MiB, topics=None, *, chunk_span=None,
    flush_interval=0.5, qos=None, metadata=None, max_queue=MAX_QUEUE_ROWS)``, the options of
    :class:`~thermal_attitude.io.mcap_writer.McapLogger`; OSError or ValueError if the file cannot be opened or
    the child does not start.
    """

    def __init__(self, path, compression: str = "zstd", chunk_size: int = DEFAULT_CHUNK_SIZE, topics=None, *,
                 chunk_span: float | None = None, flush_interval: float | None = DEFAULT_FLUSH_INTERVAL,
                 qos: dict | None = None, metadata: dict[str, dict[str, str]] | None = None,
                 max_queue: int = MAX_QUEUE_ROWS):
        if compression not in COMPRESSIONS:
            raise ValueError(f"compression must be one of {', '.join(COMPRESSIONS)}, got {compression!r}")
        if isinstance(max_queue, bool) or not isinstance(max_queue, int) or max_queue < 1:
            raise ValueError(f"max_queue must be an int >= 1, got {max_queue!r}")
        from .rosbag2 import qos_dict

        self.path = Path(path)
        self.topics = None if topics is None else {normalize_topic(t) for t in topics}
        self._qos = {normalize_topic(k): [qos_dict(p) for p in (v if isinstance(v, (list, tuple)) else [v])]
                     for k, v in (qos or {}).items()}
        self._channels: dict[str, tuple[int, type]] = {}
        self._singles: dict[str, tuple[type, _Recorder]] = {}
        self._recorders: list[_Recorder] = []
        self._written = 0
        options = dict(path=str(self.path), compression=compression, chunk_size=chunk_size, chunk_span=chunk_span,
                       flush_interval=flush_interval, metadata=metadata or {})
        with open(self.path, "wb") as stream:  # opened here: a bad path fails now, in this process
            super().__init__(f"{__package__}.mcap_child", (str(stream.fileno()),), _frame(b"O", options),
                             what="the MCAP writer process", max_queue=max_queue, pass_fds=(stream.fileno(),))

    # -- channels and recorders
    def channel(self, topic: str, msg_type: type) -> int:
        """The channel id of ``topic`` (registered now if new); ValueError on a type clash."""
        topic = normalize_topic(topic)
        with self._state:
            if self.closed:
                raise ValueError(f"MCAP file {self.path} is closed")
            known = self._channels.get(topic)
            if known is not None:
                if known[1] is not msg_type:
                    raise ValueError(f"topic {topic} is recorded as {ros_type_name(known[1])}, got a "
                                     f"{ros_type_name(msg_type)}")
                return known[0]
            cid = len(self._channels) + 1
            self._channels[topic] = (cid, msg_type)
            self._queue.append(_frame(b"C", dict(topic=topic, type=ros_type_name(msg_type),
                                                  qos=self._qos.get(topic))))
        return cid

    def _recorder(self, cids: tuple, picked) -> _Recorder:
        with self._state:
            rec = _Recorder(self, len(self._recorders), cids, picked)  # it joins self._recorders
            self._queue.append(struct.pack(f"<cII{len(cids)}I", b"D", rec.rid, len(cids), *cids))
        return rec

    def packed(self, topics_types, spans, size: int) -> _Packed | Rows:
        """A packed recorder (:meth:`RowRecording.packed`) whose rows the child cuts: a row costs the caller one
        tuple appended to the queue."""
        spans = check_spans(spans, size, len(topics_types))
        picked, cids = self._channels_of(topics_types)
        cut = tuple(x for j in picked for x in spans[j])
        with self._state:
            rec = _Packed(self, len(self._recorders), cids, tuple(spans[j] for j in picked), int(size))
            self._queue.append(struct.pack(f"<cIII{len(cids)}I{len(cut)}I", b"L", rec.rid, len(cids), rec.size,
                                           *cids, *cut))
        return rec

    def _put(self, rec: _Recorder, log_time: int, publish_time: int, payloads) -> bool:
        if self.closed:
            raise ValueError(f"MCAP file {self.path} is closed")
        if self.error is not None:
            raise OSError(self.error)
        if len(self._queue) >= self.max_queue:
            rec.dropped += 1
            return False
        self._queue.append((rec, log_time, publish_time, payloads))
        return True

    # -- what the child reports
    @property
    def message_count(self) -> int:
        """Messages the child has written (the last count it reported)."""
        return self._written

    def _status_line(self, kind: str, value: str) -> None:
        if kind == "w":
            self._written = int(value)

    # -- the passes
    def _take(self) -> list:
        """Everything queued, as buffers to write in order."""
        queue = self._queue
        items = [queue.popleft() for _ in range(len(queue))]
        parts = []
        for key, group in groupby(items, _first):  # runs of one recorder's rows, and the frames between, in order
            if type(key) is int:  # channels and recorders (bytes: the key is their first byte)
                parts.extend(group)
            elif type(key) is _Packed:
                rows = list(group)
                if sum(map(len, chain.from_iterable(map(_payloads, rows)))) != len(rows) * key.size:
                    rows = self._whole_rows(key, rows)
                parts += _packed_block(key, rows)
            else:
                parts.append(_block(list(group)))
        for rec in self._recorders:  # rows dropped while the queue was full come after everything it held
            gap = rec.dropped - rec.skipped
            if gap:
                rec.skipped += gap
                parts.append(_SKIP.pack(b"S", rec.rid, gap))
        return parts

    def _whole_rows(self, rec: _Packed, rows: list) -> list:
        """The rows of ``rows`` of the recorder's size; the others are dropped (their sequence numbers
        skipped), and the recording ends with one line saying so (a caller's error, never a cut file)."""
        sizes = [sum(map(len, row[3])) for row in rows]
        whole = [row for row, n in zip(rows, sizes, strict=True) if n == rec.size]
        bad = next(n for n in sizes if n != rec.size)
        rec.dropped += len(rows) - len(whole)
        self.error = self.error or (f"a packed row of {bad} bytes was handed to a recorder of {rec.size}-byte rows; "
                                    f"recording stopped")
        self._open = False
        return whole

    def flush(self) -> None:
        """Nothing to do here: the child finishes a chunk within the flush interval by itself."""
