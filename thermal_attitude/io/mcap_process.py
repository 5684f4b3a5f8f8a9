"""An MCAP logger whose writer is a child process: the recording process only queues bytes and pipes them on.

:class:`McapWriterProcess` has the recording interface of a background
:class:`~thermal_attitude.io.mcap_writer.McapLogger` (``rows``, ``write``, ``write_serialized``, ``wants``,
``message_count``, ``queued``, ``dropped``, ``error``, ``close``), but the records, chunks, compression and file
writes happen in a child process (``python -m thermal_attitude.io.mcap_process``), which runs a plain
``McapLogger`` on the file the parent opened (its descriptor is passed on, so an unwritable path fails in the
parent's constructor, as before).  The file is the one ``McapLogger`` writes, byte for byte, for the same calls.

In the parent, a row costs one tuple appended to a bounded deque (the payloads are the bytes already sent to
DDS); a pump thread passes over the deque every :data:`PUMP_PERIOD`, turns each run of rows into one ``B`` frame
with C-level loops only (:func:`_block`), and writes everything to the child's stdin in one ``os.write`` (which
releases the GIL).  None of the records' Python or numpy work runs in the parent, so it no longer takes the GIL
from the thread that queues the rows.  The child cuts each ``B`` frame into runs of rows of one recorder with
equal payload sizes with numpy (no loop over the rows) and writes each run with one ``McapLogger`` call.

Frames (little-endian): ``C`` u32 length + JSON {topic, type, qos} registers the next channel (ids from 1);
``D`` u32 recorder id, u32 m, m u32 channel ids defines a recorder of rows; ``B`` u32 rows n, u32 payloads p,
u32 bytes, then n u32 recorder ids, 2n u64 log and publish times, p u32 payload lengths and the payloads: a run
of rows, in order; ``S`` u32 recorder id, u32 rows: rows dropped
(their sequence numbers are skipped); the first frame ``O`` u32 length + JSON holds the logger's options.

Bounds and endings:

* the deque holds at most ``max_queue`` rows; a row beyond it is dropped and counted (:attr:`dropped`), and the
  child skips its sequence numbers; the parent never waits for the child or the disk;
* the child runs in a session of its own, ignores SIGINT and SIGTERM, and finishes the file completely when its
  stdin closes: at :meth:`close`, or when the parent dies, even by SIGKILL (then only the rows not yet piped,
  at most :data:`PUMP_PERIOD` of them, are lost).  It never outlives its input;
* the child reports its written message count and any error on its stdout (one line each); an error is one
  line on stderr too, never a traceback.
"""

from __future__ import annotations

import collections
import fcntl
import json
import os
import select
import signal
import struct
import subprocess
import sys
import threading
import time
from array import array
from itertools import chain
from operator import attrgetter, itemgetter
from pathlib import Path

import numpy as np

from .mcap_writer import (
    COMPRESSIONS,
    DEFAULT_CHUNK_SIZE,
    DEFAULT_FLUSH_INTERVAL,
    MAX_QUEUE_ROWS,
    WRITER_PERIOD,
    RowRecording,
    Rows,
    normalize_topic,
)
from .ros_types import ros_type_name

PUMP_PERIOD = 0.02
"""s between the parent's passes over its queue (each one ``os.write`` of everything queued to the child)."""
START_TIMEOUT = 60.0
"""s the constructor waits for the child to say it is ready."""
PIPE_SIZE = 1 << 20
"""Bytes asked for the pipe to the child (Linux F_SETPIPE_SZ; the default 64 KiB is 40 rows of the plant)."""
_U32 = struct.Struct("<I")
_SKIP = struct.Struct("<cII")


_first, _times, _payloads = itemgetter(0), itemgetter(1, 2), itemgetter(3)
_rid = attrgetter("rid")
_BLOCK = struct.Struct("<cIII")


def _block(items: list) -> bytes:
    """The ``B`` frame of queued rows: every per-row step a C loop (map, chain, array, join), none in Python.
    (One joined buffer: ``os.writev`` of the payloads themselves cost the process more in the kernel.)"""
    payloads = list(chain.from_iterable(map(_payloads, items)))
    blob = b"".join(payloads)
    return b"".join((_BLOCK.pack(b"B", len(items), len(payloads), len(blob)),
                     array("I", map(_rid, map(_first, items))), array("Q", chain.from_iterable(map(_times, items))),
                     array("I", map(len, payloads)), blob))


def _frame(kind: bytes, data: dict) -> bytes:
    body = json.dumps(data).encode()
    return kind + _U32.pack(len(body)) + body


class _Recorder(Rows):
    """Rows of a fixed list of channels (:meth:`McapWriterProcess.rows`), their channel ids in ``channels``, and
    the recorder's id in the child, ``rid``."""

    def __init__(self, owner: McapWriterProcess, rid: int, cids: tuple, picked):
        super().__init__(owner, cids, picked)
        self.rid = rid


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
        options = dict(path=str(self.path), compression=compression, chunk_size=chunk_size, chunk_span=chunk_span,
                       flush_interval=flush_interval, metadata=metadata or {})
        with open(self.path, "wb") as stream:  # opened here: a bad path fails now, in this process
            self._proc = subprocess.Popen(
                [sys.executable, "-m", __name__, str(stream.fileno())], stdin=subprocess.PIPE,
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
                self.error = value

    # -- the pump thread
    def _send(self, data) -> None:
        view = memoryview(data)
        while view:  # a write cut short (a signal): go on from where it stopped
            view = view[os.write(self._fd, view):]

    def _take(self) -> bytes:
        queue = self._queue
        items = [queue.popleft() for _ in range(len(queue))]
        parts, start = [], 0
        for k in [k for k, item in enumerate(items) if type(item) is bytes]:  # channels and recorders, in order
            if k > start:
                parts.append(_block(items[start:k]))
            parts.append(items[k])
            start = k + 1
        if start < len(items):
            parts.append(_block(items[start:]))
        for rec in self._recorders:  # rows dropped while the queue was full come after everything it held
            gap = rec.dropped - rec.skipped
            if gap:
                rec.skipped += gap
                parts.append(_SKIP.pack(b"S", rec.rid, gap))
        return b"".join(parts) if len(parts) != 1 else parts[0]

    def _pump(self) -> None:
        while True:
            stopping = self._stop.wait(PUMP_PERIOD)
            self._read_status()
            try:
                data = self._take()
                if data:
                    self._send(data)
            except OSError as exc:  # the child is gone: its own error line, if it gave one
                self._read_status(final=True)
                self.error = self.error or f"the MCAP writer process stopped ({type(exc).__name__}: {exc})"
                return
            if stopping:
                return

    def flush(self) -> None:
        """Nothing to do here: the child finishes a chunk within the flush interval by itself."""

    def poll(self) -> None:
        """As :meth:`flush`."""

    def close(self) -> None:
        """Pipe what is queued, close the child's input and wait until it has finished the file.  Idempotent."""
        with self._names:
            if self.closed:
                return
            self.closed = True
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


# --- the child --------------------------------------------------------------------------------------------------------


def _report(line: str) -> None:
    try:
        os.write(1, (line + "\n").encode())
    except BlockingIOError:  # the parent is not reading: it only misses a count
        pass
    except OSError:  # the parent is gone; the file is finished all the same
        pass


class _Child:
    """The writer: frames from stdin to a plain McapLogger on the inherited file descriptor."""

    def __init__(self, fd: int, options: dict):
        from .mcap_writer import McapLogger

        self.logger = McapLogger(options["path"], options["compression"], options["chunk_size"],
                                 chunk_span=options["chunk_span"], flush_interval=options["flush_interval"],
                                 metadata=options["metadata"], fd=fd)
        self.age = options["flush_interval"] and options["flush_interval"] - 2 * WRITER_PERIOD - PUMP_PERIOD
        self.recorders: dict[int, tuple] = {}  # id -> (Rows, m)
        self.channels: list = []
        self.items: list = []
        self.reported = -1

    def feed(self, buf: bytes) -> int:
        """Handle the complete frames of ``buf``; returns the bytes used."""
        view, at, n = memoryview(buf), 0, len(buf)
        recorders = self.recorders
        while at < n:
            kind = buf[at]
            if kind == 0x42:  # B: a block of rows
                if n - at < 13:
                    break
                _, rows_n, k, size = _BLOCK.unpack_from(buf, at)
                p = at + 13 + 20 * rows_n + 4 * k
                if n - p < size:
                    break
                self.add_block(buf, at + 13, rows_n, k, p)
                at = p + size
                continue
            if n - at < 9:
                break
            if kind in (0x43, 0x4F):  # C, O: JSON
                size = _U32.unpack_from(buf, at + 1)[0]
                if n - at < 5 + size:
                    break
                data = json.loads(bytes(view[at + 5:at + 5 + size]))
                at += 5 + size
                self.write_items()
                self.add_channel(data)
            elif kind == 0x44:  # D
                rid, m = struct.unpack_from("<II", buf, at + 1)
                if n - at < 9 + 4 * m:
                    break
                cids = struct.unpack_from(f"<{m}I", buf, at + 9)
                at += 9 + 4 * m
                from .mcap_writer import Rows

                rows = Rows(self.logger, tuple(self.channels[c - 1] for c in cids), None)
                self.recorders[rid] = (rows, m)
            elif kind == 0x53:  # S
                rid, gap = struct.unpack_from("<II", buf, at + 1)
                at += 9
                self.write_items()
                rows = recorders[rid][0]
                rows.dropped += gap
                with self.logger._lock:
                    self.logger._drain()
            else:
                raise ValueError(f"bad frame kind {kind} at byte {at} of a pass")
        return at

    def add_block(self, buf: bytes, at: int, n: int, k: int, p: int) -> None:
        """The rows of a ``B`` frame (its row table at ``at``, its payloads at ``p``), as runs of rows of one
        recorder with equal payload sizes, each an ``(rows, bytes)`` view of ``buf`` cut into channels: the
        runs ``McapLogger._write_rows`` makes of the same rows, with numpy instead of a loop over the rows."""
        if n == 0:
            return
        rids = np.frombuffer(buf, np.uint32, n, at)
        times = np.frombuffer(buf, np.uint64, 2 * n, at + 4 * n).reshape(n, 2)
        lengths = np.frombuffer(buf, np.uint32, k, at + 20 * n)
        cuts = (np.flatnonzero(rids[1:] != rids[:-1]) + 1).tolist()
        j = 0
        for a, b in zip([0, *cuts], [*cuts, n], strict=True):
            rows, m = self.recorders[int(rids[a])]
            sizes = lengths[j:j + (b - a) * m].reshape(b - a, m)
            j += (b - a) * m
            if m == 0:  # a recorder of no channels: nothing to write
                continue
            subs = (np.flatnonzero((sizes[1:] != sizes[:-1]).any(axis=1)) + a + 1).tolist()
            for c, d in zip([a, *subs], [*subs, b], strict=True):
                bounds = np.concatenate(([0], np.cumsum(sizes[c - a], dtype=np.int64))).tolist()
                flat = np.frombuffer(buf, np.uint8, (d - c) * bounds[-1], p).reshape(d - c, bounds[-1])
                p += (d - c) * bounds[-1]
                self.items.append((rows.channels, times[c:d, 0].copy(), times[c:d, 1].copy(),
                                   [flat[:, bounds[i]:bounds[i + 1]] for i in range(m)]))

    def add_channel(self, data: dict) -> None:
        from .ros_types import message_class

        logger = self.logger
        if data["qos"] is not None:  # JSON made the (sec, nsec) durations lists
            logger._qos_override[data["topic"]] = [{k: tuple(v) if isinstance(v, list) else v for k, v in q.items()}
                                                   for q in data["qos"]]
        self.channels.append(logger.channel(data["topic"], message_class(data["type"])))

    def write_items(self) -> None:
        if self.items:
            runs = self.items[:]
            self.items.clear()
            with self.logger._lock:
                for run in runs:
                    self.logger._add(*run)

    def tick(self) -> None:
        """After a pass: the rows to the file, the chunk if it is old enough, the count to the parent."""
        self.write_items()
        with self.logger._lock:
            self.logger._poll_locked(self.age)
            self.logger._stream.flush()
        count = self.logger.message_count
        if count != self.reported:
            self.reported = count
            _report(f"w {count}")


def _child(fd_text: str) -> int:
    for sig in (signal.SIGINT, signal.SIGTERM):  # the parent decides when the file ends: its input closes
        signal.signal(sig, signal.SIG_IGN)
    stdin = 0
    buf = b""
    child = None
    try:
        while child is None:  # the options frame
            chunk = os.read(stdin, 1 << 16)
            if not chunk:
                return 0
            buf += chunk
            if buf[:1] != b"O":
                raise ValueError("the first frame is not the options")
            if len(buf) >= 5 and len(buf) >= 5 + _U32.unpack_from(buf, 1)[0]:
                size = _U32.unpack_from(buf, 1)[0]
                child = _Child(int(fd_text), json.loads(buf[5:5 + size]))
                buf = buf[5 + size:]
        os.set_blocking(1, False)
        _report("ready")
        while True:
            if select.select([stdin], [], [], WRITER_PERIOD)[0]:
                chunk = os.read(stdin, PIPE_SIZE)
                if not chunk:
                    break
                buf = buf + chunk if buf else chunk
                used = child.feed(buf)
                buf = buf[used:]
            child.tick()
        if buf:
            raise ValueError(f"the input ended inside a frame ({len(buf)} bytes left)")
    except Exception as exc:  # noqa: BLE001 - one line to the parent and to stderr, never a traceback
        text = " ".join(f"{type(exc).__name__}: {exc}".split())
        _report(f"error {text}")
        print(f"mcap writer: error: {text}", file=sys.stderr)
        if child is not None:
            _finish(child)
        return 1
    _finish(child)
    return 0


def _finish(child: _Child) -> None:
    try:
        child.write_items()
    finally:
        try:
            child.logger.close()
        except Exception as exc:  # noqa: BLE001
            print(f"mcap writer: error: closing the file: {' '.join(str(exc).split())}", file=sys.stderr)
    _report(f"w {child.logger.message_count}")


if __name__ == "__main__":
    sys.exit(_child(*sys.argv[1:2]))
