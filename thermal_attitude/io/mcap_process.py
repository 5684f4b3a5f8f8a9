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
with C-level loops only and write them with ``os.writev`` (the kernel gathers the rows' buffers; the GIL is
released), never waiting: what the pipe has no room for waits for the next pass, and the queue meanwhile.  The
thread that queues the rows makes the passes itself, calling :meth:`McapWriterProcess.poll` (a pass every
:data:`FLUSH_ROWS` rows or :data:`PASS_PERIOD`; no thread woken, so no hand-over of the GIL); a pump thread
wakes every :data:`PUMP_PERIOD` for rows nobody passed on (no ``poll``, a paused plant), and makes the last
pass, which waits for the child, at :meth:`close`.  The child cuts runs of rows into columns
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
  at most :data:`PASS_PERIOD` of them while rows come, :data:`PUMP_PERIOD` after the last, are lost).  It never
  outlives its input;
* the child reports its written message count and any error on its stdout (one line each); an error is one
  line on stderr too, never a traceback.
"""

from __future__ import annotations

import collections
import fcntl
import json
import os
import select
import struct
import subprocess
import sys
import threading
import time
from array import array
from itertools import chain, groupby
from operator import attrgetter, itemgetter
from pathlib import Path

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

PASS_PERIOD = 0.02
"""s after a pass when :meth:`McapWriterProcess.poll` makes the next (or at the :data:`FLUSH_ROWS`-th row)."""
FLUSH_ROWS = 256
"""Rows queued at which :meth:`McapWriterProcess.poll` makes a pass (in fast mode, every few ms)."""
PUMP_PERIOD = 0.1
"""s between the pump thread's wake-ups: it makes a pass only if none was made for :data:`PASS_PERIOD` (rows
queued and then no more, a paused plant).  Rare on purpose: each wake-up takes the GIL from the stepping
thread, and each hand-over of the GIL stalls it."""
START_TIMEOUT = 60.0
"""s the constructor waits for the child to say it is ready."""
PIPE_SIZE = 1 << 20
"""Bytes asked for the pipe to the child (Linux F_SETPIPE_SZ; the default 64 KiB is 40 rows of the plant)."""
_U32 = struct.Struct("<I")
_SKIP = struct.Struct("<cII")


_first, _times, _payloads = itemgetter(0), itemgetter(1, 2), itemgetter(3)
_rid = attrgetter("rid")
_BLOCK = struct.Struct("<cIII")
_PACKED = struct.Struct("<cIII")
_TIME_LIMIT = 2**64
_monotonic = time.monotonic
_IOV_MAX = os.sysconf("SC_IOV_MAX") if "SC_IOV_MAX" in os.sysconf_names else 16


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


class McapWriterProcess(RowRecording):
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
        self.max_queue = max_queue
        self._qos = {normalize_topic(k): [qos_dict(p) for p in (v if isinstance(v, (list, tuple)) else [v])]
                     for k, v in (qos or {}).items()}
        self._channels: dict[str, tuple[int, type]] = {}
        self._singles: dict[str, tuple[type, _Recorder]] = {}
        self._recorders: list[_Recorder] = []
        self._queue: collections.deque = collections.deque()
        self._names = threading.Lock()
        self._written = 0
        self.error: str | None = None
        self.closed = False
        self._open = True  # neither closed nor failed: the test a packed row makes
        options = dict(path=str(self.path), compression=compression, chunk_size=chunk_size, chunk_span=chunk_span,
                       flush_interval=flush_interval, metadata=metadata or {})
        with open(self.path, "wb") as stream:  # opened here: a bad path fails now, in this process
            self._proc = subprocess.Popen(
                [sys.executable, "-m", f"{__package__}.mcap_child", str(stream.fileno())], stdin=subprocess.PIPE,
                stdout=subprocess.PIPE, pass_fds=(stream.fileno(),), start_new_session=True)
        self._fd = self._proc.stdin.fileno()
        self._status = self._proc.stdout.fileno()
        try:
            fcntl.fcntl(self._fd, fcntl.F_SETPIPE_SZ, PIPE_SIZE)
        except OSError:  # a smaller pipe only means more, smaller writes
            pass
        self._send(_frame(b"O", options))
        self._status_buf = b""
        line = self._first_line()
        if line != "ready":
            self._proc.stdin.close()
            self._proc.wait()
            raise OSError(line.removeprefix("error ") or f"the MCAP writer process exited ({self._proc.returncode})")
        os.set_blocking(self._status, False)
        os.set_blocking(self._fd, False)  # passes never wait for the child; the last one, at close, does
        self._passing = threading.Lock()  # one pass at a time: the pump's or a recording thread's (FLUSH_ROWS)
        self._unsent: list = []  # buffers of a pass the pipe had no room for: they go first, nothing else meanwhile
        self._due = 0.0  # time.monotonic() from which poll() makes a pass
        self._stop = threading.Event()
        self._pump_thread = threading.Thread(target=self._pump, name="mcap-pump", daemon=True)
        self._pump_thread.start()

    def _first_line(self) -> str:
        deadline = time.monotonic() + START_TIMEOUT
        while b"\n" not in self._status_buf:
            left = deadline - time.monotonic()
            if left <= 0 or not select.select([self._status], [], [], left)[0]:
                return "error the MCAP writer process did not start"
            chunk = os.read(self._status, 4096)
            if not chunk:
                return "error the MCAP writer process exited"
            self._status_buf += chunk
        line, self._status_buf = self._status_buf.split(b"\n", 1)
        return line.decode(errors="replace")

    # -- channels and recorders
    def channel(self, topic: str, msg_type: type) -> int:
        """The channel id of ``topic`` (registered now if new); ValueError on a type clash."""
        topic = normalize_topic(topic)
        with self._names:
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
        with self._names:
            rec = _Recorder(self, len(self._recorders), cids, picked)  # it joins self._recorders
            self._queue.append(struct.pack(f"<cII{len(cids)}I", b"D", rec.rid, len(cids), *cids))
        return rec

    def packed(self, topics_types, spans, size: int) -> _Packed | Rows:
        """A packed recorder (:meth:`RowRecording.packed`) whose rows the child cuts: a row costs the caller one
        tuple appended to the queue."""
        spans = check_spans(spans, size, len(topics_types))
        picked, cids = self._channels_of(topics_types)
        cut = tuple(x for j in picked for x in spans[j])
        with self._names:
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

    def _read_status(self, final: bool = False) -> None:
        try:
            while chunk := os.read(self._status, 1 << 16):
                self._status_buf += chunk
        except BlockingIOError:
            pass
        *lines, self._status_buf = self._status_buf.split(b"\n")
        if final and self._status_buf:
            lines.append(self._status_buf)
        for line in lines:
            kind, _, value = line.decode(errors="replace").partition(" ")
            if kind == "w":
                self._written = int(value)
            elif kind == "error":
                self.error, self._open = value, False

    # -- the pump thread
    def _send(self, data) -> None:
        view = memoryview(data)
        while view:  # a write cut short (a signal): go on from where it stopped
            view = view[os.write(self._fd, view):]

    def _write(self, buffers: list) -> list:
        """Write the buffers, in order, with ``os.writev`` (IOV_MAX at a time: the kernel gathers them, the GIL
        released) until the pipe is full; returns the rest, the first one cut where the write stopped."""
        at = 0
        while at < len(buffers):
            chunk = buffers[at:at + _IOV_MAX]
            try:
                done = os.writev(self._fd, chunk)
            except BlockingIOError:
                return buffers[at:]
            if done == sum(map(len, chunk)):
                at += len(chunk)
                continue
            for buf in chunk:  # cut short: skip what went out
                if done < len(buf):
                    rest = buffers[at:]
                    rest[0] = memoryview(buf)[done:]
                    return rest
                done -= len(buf)
                at += 1
        return []

    def _pass(self) -> None:
        """Pass the queue on to the child without waiting (``_passing`` held): what the pipe had no room for
        last time first, and the queue only once that has gone."""
        self._due = _monotonic() + PASS_PERIOD
        if not self._unsent:
            self._unsent = self._take()
        if self._unsent:
            self._unsent = self._write(self._unsent)

    def _pass_now(self) -> None:
        """A pass from the recording thread itself (:meth:`poll`): no other thread woken for it, so no hand-over
        of the GIL; skipped if the pump is in a pass."""
        if self._passing.acquire(blocking=False):
            try:
                self._pass()
            except OSError as exc:
                self._failed(exc)
            finally:
                self._passing.release()

    def _failed(self, exc: OSError) -> None:
        """The child is gone: its own error line, if it gave one."""
        self._read_status(final=True)
        self.error = self.error or f"the MCAP writer process stopped ({type(exc).__name__}: {exc})"
        self._open = False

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

    def _pump(self) -> None:
        while not self._stop.wait(PUMP_PERIOD):
            self._read_status()
            if _monotonic() < self._due:
                continue
            with self._passing:
                try:
                    self._pass()
                except OSError as exc:
                    self._failed(exc)
                    return
        with self._passing:  # the last pass (close): everything, waiting for the child as long as it takes
            try:
                os.set_blocking(self._fd, True)
                rest = self._unsent + self._take()
                self._unsent = []
                for buf in rest:
                    self._send(buf)
            except OSError as exc:
                self._failed(exc)

    def flush(self) -> None:
        """Nothing to do here: the child finishes a chunk within the flush interval by itself."""

    def poll(self) -> None:
        """A pass from the caller's thread if one is due (:data:`FLUSH_ROWS` queued, or :data:`PASS_PERIOD` since
        the last): the plant calls it after a sample's sends, so that a pass never delays them, and no other
        thread is woken for it."""
        if len(self._queue) >= FLUSH_ROWS or _monotonic() >= self._due:
            self._pass_now()

    def close(self) -> None:
        """Pipe what is queued, close the child's input and wait until it has finished the file.  Idempotent."""
        with self._names:
            if self.closed:
                return
            self.closed, self._open = True, False
        self._stop.set()
        self._pump_thread.join()
        try:
            self._proc.stdin.close()
        except OSError:
            pass
        code = self._proc.wait()
        os.set_blocking(self._status, True)
        self._read_status(final=True)
        self._proc.stdout.close()
        if code != 0 and self.error is None:
            self.error = f"the MCAP writer process exited with status {code}"
        if self.error is not None:
            raise OSError(self.error)
