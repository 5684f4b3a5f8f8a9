"""The child of :class:`~thermal_attitude.viz.mirror_process.MirrorProcess`:
``python -m thermal_attitude.viz.mirror_child STATUS_FD``.

It reads the parent's frames (:mod:`~thermal_attitude.viz.mirror_process` describes them) from stdin and logs
them to a :class:`~thermal_attitude.viz.mirror.RerunMirror` built from the options frame.  A run of rows becomes
one (rows, outputs) array with numpy: the float64 at each output's offset.  It ignores SIGINT and SIGTERM and
closes the mirror (which sends what it holds) when its input closes.  On the status pipe STATUS_FD it says
``ready`` (or ``error TEXT``: the mirror refused its options), then its sent and dropped rows (``s SENT
DROPPED``) and the mirror's error (``e TEXT``); an error of its own is one line there and on stderr, never a
traceback.
"""

from __future__ import annotations

import os
import pickle
import select
import signal
import struct
import sys
import time

import numpy as np

from ..io.child_feed import PIPE_SIZE, report
from .mirror_process import _HEAD, SHAPE_POINTS

STATUS_PERIOD = 0.2
"""s between the child's reports of its sent and dropped rows."""
_U32 = struct.Struct("<I")


class _Child:
    """The mirror and the frames' state: the rows' layout and the drawing frames waiting for their rows."""

    def __init__(self, options: dict, status: int):
        from .mirror import RerunMirror

        self.status = status
        self.mirror = RerunMirror(options.pop("mode"), **options)
        self.columns: list[tuple[int, int]] = []  # (column in the mirror's keys, byte offset) of each carried output
        self.size = 0
        self.frames: dict[float, tuple] = {}  # sim time -> (shape_x, shape_v, sun) of the row still to come
        self.sampler = None  # the shape sampler of the drawing frames' model
        self.sun = False  # whether the frames carry the sun in N
        self.reported: tuple = ()
        self.error_sent = False

    def feed(self, buf: bytes) -> int:
        """Handle the complete frames of ``buf``; returns the bytes used."""
        at, n = 0, len(buf)
        while n - at >= 9:
            kind = buf[at:at + 1]
            if kind in (b"R", b"F"):
                _, count, size = _HEAD.unpack_from(buf, at)
                head = 9 + 8 * count + (4 * count if kind == b"F" else 0)
                if n - at < head + size:
                    break
                (self.rows if kind == b"R" else self.add_frames)(buf, at + 9, count, at + head)
                at += head + size
            elif kind in (b"K", b"M"):
                size = _U32.unpack_from(buf, at + 1)[0]
                if n - at < 5 + size:
                    break
                data = pickle.loads(buf[at + 5:at + 5 + size])
                (self.set_layout if kind == b"K" else self.set_model)(*data)
                at += 5 + size
            else:
                raise ValueError(f"bad frame kind {kind!r} at byte {at} of a pass")
        return at

    def set_layout(self, offsets: dict, size: int) -> None:
        self.columns = [(j, offsets[k]) for j, k in enumerate(self.mirror.keys) if k in offsets]
        self.size = size

    def rows(self, buf: bytes, at: int, count: int, p: int) -> None:
        """A run of rows: their outputs as one array (NaN for an output the rows do not carry), then one
        :meth:`~thermal_attitude.viz.mirror.RerunMirror.log_values` each, with the frame of its sim time."""
        t = np.frombuffer(buf, "<f8", count, at)
        rows = np.frombuffer(buf, np.uint8, count * self.size, p).reshape(count, self.size)
        values = np.full((count, len(self.mirror.keys)), np.nan)
        for j, offset in self.columns:
            values[:, j] = rows[:, offset:offset + 8].copy().view("<f8")[:, 0]
        log, frames = self.mirror.log_values, self.frames
        times = t.tolist()
        for t_i, row in zip(times, values, strict=True):
            frame = frames.pop(t_i, None) if frames else None
            if frame is None:
                log(t_i, row)
            else:
                log(t_i, row, *frame)
        for old in [k for k in frames if k <= times[-1]] if frames and times else ():  # their rows were dropped
            del frames[old]

    def set_model(self, model, sun: bool) -> None:
        """The model of the frames that follow: the plant's shape sampler for it (layouts.layout_for's test)."""
        if hasattr(model, "appendages"):
            from .spacecraft3d import ShapeSampler3D

            self.sampler = ShapeSampler3D(model)
        else:
            from .drawing import ShapeSampler

            self.sampler = ShapeSampler(model, np.linspace(0.0, model.app.L, SHAPE_POINTS))
        self.sun = sun

    def add_frames(self, buf: bytes, at: int, count: int, p: int) -> None:
        """A run of drawing frames: each one's shape, sampled from its state, kept for the row of its sim time."""
        t = np.frombuffer(buf, "<f8", count, at).tolist()
        lengths = np.frombuffer(buf, np.uint32, count, at + 8 * count).tolist()
        sampler = self.sampler
        planar = sampler is not None and not hasattr(sampler.model, "appendages")
        for t_i, length in zip(t, lengths, strict=True):
            values = np.frombuffer(buf, "<f8", length // 8, p)
            p += length
            if sampler is None:
                raise ValueError("a drawing frame before its model")
            z, sun = (values[:-3], values[-3:]) if self.sun else (values, None)
            self.frames[t_i] = (sampler.x, sampler(z), None) if planar else (None, sampler(z), sun)

    def tick(self) -> None:
        """Report the sent and dropped rows when they changed, and the mirror's error once."""
        mirror = self.mirror
        counts = (mirror.sent_rows, mirror.dropped)
        if counts != self.reported:
            self.reported = counts
            report(self.status, f"s {counts[0]} {counts[1]}")
        if mirror.error is not None and not self.error_sent:
            self.error_sent = True
            report(self.status, f"e {mirror.error}")


def _options(stdin: int) -> tuple[dict | None, bytes]:
    """The options frame, and what followed it in the input (None: the input ended first)."""
    buf = b""
    while len(buf) < 5 or len(buf) < 5 + _U32.unpack_from(buf, 1)[0]:
        chunk = os.read(stdin, 1 << 16)
        if not chunk:
            return None, b""
        buf += chunk
        if buf[:1] != b"O":
            raise ValueError("the first frame is not the options")
    size = _U32.unpack_from(buf, 1)[0]
    return pickle.loads(buf[5:5 + size]), buf[5 + size:]


def _child(status_text: str) -> int:
    for sig in (signal.SIGINT, signal.SIGTERM):  # the parent decides when the mirror ends: its input closes
        signal.signal(sig, signal.SIG_IGN)
    status, stdin = int(status_text), 0
    child = None
    try:
        options, buf = _options(stdin)
        if options is None:
            return 0
        try:
            child = _Child(options, status)
        except (TypeError, ValueError, OSError) as exc:  # the mirror's refusal of its options: the parent's error
            report(status, f"error {' '.join(str(exc).split())}")
            return 1
        os.set_blocking(status, False)
        report(status, "ready")
        due = time.monotonic() + STATUS_PERIOD
        while True:
            if select.select([stdin], [], [], STATUS_PERIOD)[0]:
                chunk = os.read(stdin, PIPE_SIZE)
                if not chunk:
                    break
                buf = buf + chunk if buf else chunk
                buf = buf[child.feed(buf):]
            if time.monotonic() >= due:
                due = time.monotonic() + STATUS_PERIOD
                child.tick()
        if buf:
            raise ValueError(f"the input ended inside a frame ({len(buf)} bytes left)")
    except Exception as exc:  # noqa: BLE001 - one line to the parent and to stderr, never a traceback
        text = " ".join(f"{type(exc).__name__}: {exc}".split())
        report(status, f"error {text}")
        print(f"rerun mirror: error: {text}", file=sys.stderr)
        if child is not None:
            _finish(child)
        return 1
    _finish(child)
    return 0


def _finish(child: _Child) -> None:
    """Close the mirror (it sends what it holds), then the last counts."""
    child.mirror.close()
    child.tick()


if __name__ == "__main__":
    sys.exit(_child(*sys.argv[1:2]))
