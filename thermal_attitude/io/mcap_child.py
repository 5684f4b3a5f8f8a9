"""The MCAP writer child of :class:`~thermal_attitude.io.mcap_process.McapWriterProcess`:
``python -m thermal_attitude.io.mcap_child FD STATUS_FD``.

It reads the parent's frames (:mod:`~thermal_attitude.io.mcap_process` describes them) from stdin and writes
them with a plain :class:`~thermal_attitude.io.mcap_writer.McapLogger` on the inherited file descriptor FD.
Runs of rows become numpy views of the frames, never a loop over the rows.  It ignores SIGINT and SIGTERM and
finishes the file when its input closes; it reports its written message count (``w N``) and any error
(``error TEXT``) on the status pipe STATUS_FD, one line each, and an error as one line on stderr, never a traceback.
"""

from __future__ import annotations

import json
import struct
import sys

import numpy as np

from .child_feed import PUMP_PERIOD, report, serve
from .mcap_process import _BLOCK, _PACKED, _U32
from .mcap_writer import WRITER_PERIOD, McapLogger, Rows
from .ros_types import message_class


class _Child:
    """The writer: frames from stdin to a plain McapLogger on the inherited file descriptor."""

    def __init__(self, fd: int, options: dict, status: int):
        self.status = status  # the status pipe
        self.logger = McapLogger(options["path"], options["compression"], options["chunk_size"],
                                 chunk_span=options["chunk_span"], flush_interval=options["flush_interval"],
                                 metadata=options["metadata"], fd=fd)
        self.age = options["flush_interval"] and options["flush_interval"] - 2 * WRITER_PERIOD - PUMP_PERIOD
        self.recorders: dict[int, tuple] = {}  # id -> (Rows, m) of a D recorder, (Rows, row size, spans) of an L
        self.channels: list = []
        self.items: list = []
        self.reported = -1

    def feed(self, buf: bytes) -> int:
        """Handle the complete frames of ``buf``; returns the bytes used."""
        view, at, n = memoryview(buf), 0, len(buf)
        recorders = self.recorders
        while at < n:
            kind = buf[at]
            if kind == 0x50:  # P: a block of rows of one packed recorder
                if n - at < 13:
                    break
                _, rid, rows_n, size = _PACKED.unpack_from(buf, at)
                p = at + 13 + 16 * rows_n
                if n - p < size:
                    break
                self.add_packed(buf, rid, rows_n, at + 13, p, size)
                at = p + size
                continue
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
                self.recorders[rid] = (self.rows_of(cids), m)
            elif kind == 0x4C:  # L: a packed recorder
                rid, m, size = struct.unpack_from("<III", buf, at + 1)
                if n - at < 13 + 12 * m:
                    break
                cids = struct.unpack_from(f"<{m}I", buf, at + 13)
                cut = struct.unpack_from(f"<{2 * m}I", buf, at + 13 + 4 * m)
                at += 13 + 12 * m
                self.recorders[rid] = (self.rows_of(cids), size, tuple(zip(cut[::2], cut[1::2], strict=True)))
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

    def rows_of(self, cids) -> Rows:
        """A recorder of rows of these channel ids (from 1)."""
        return Rows(self.logger, tuple(self.channels[c - 1] for c in cids), None)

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

    def add_packed(self, buf: bytes, rid: int, n: int, at: int, p: int, size: int) -> None:
        """The rows of a ``P`` frame (times at ``at``, rows at ``p``): one (n, size) view cut at the spans."""
        rows, row_size, spans = self.recorders[rid]
        if size != n * row_size:
            raise ValueError(f"a block of {n} rows of {row_size} bytes holds {size} bytes")
        if n == 0 or not spans:
            return
        times = np.frombuffer(buf, np.uint64, 2 * n, at).reshape(n, 2)
        flat = np.frombuffer(buf, np.uint8, size, p).reshape(n, row_size)
        self.items.append((rows.channels, times[:, 0].copy(), times[:, 1].copy(), [flat[:, a:b] for a, b in spans]))

    def add_channel(self, data: dict) -> None:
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

    def finish(self) -> None:
        """The input ended: the rows held to the file, the file closed, the last count to the parent."""
        try:
            self.write_items()
        finally:
            try:
                self.logger.close()
            except Exception as exc:  # noqa: BLE001
                print(f"mcap writer: error: closing the file: {' '.join(str(exc).split())}", file=sys.stderr)
        report(self.status, f"w {self.logger.message_count}")

    def tick(self) -> None:
        """After a pass: the rows to the file, the chunk if it is old enough, the count to the parent."""
        self.write_items()
        with self.logger._lock:
            self.logger._poll_locked(self.age)
            self.logger._stream.flush()
        count = self.logger.message_count
        if count != self.reported:
            self.reported = count
            report(self.status, f"w {count}")


def _child(fd_text: str, status_text: str) -> int:
    status = int(status_text)
    return serve("mcap writer", status, lambda body: _Child(int(fd_text), json.loads(body), status), WRITER_PERIOD)


if __name__ == "__main__":
    sys.exit(_child(*sys.argv[1:3]))
