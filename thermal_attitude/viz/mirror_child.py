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

import pickle
import struct
import sys
import time

import numpy as np

from ..io.child_feed import Refused, report, serve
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
        self.planar = True  # whether that model is the planar plant's
        self.sun = False  # whether the frames carry the sun in N
        self.reported: tuple = ()
        self.due = 0.0  # time.monotonic() of the next report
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
        self.planar = not hasattr(model, "appendages")
        if not self.planar:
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
        sampler, planar = self.sampler, self.planar
        if sampler is None:
            raise ValueError("a drawing frame before its model")
        for t_i, length in zip(t, lengths, strict=True):
            values = np.frombuffer(buf, "<f8", length // 8, p)
            p += length
            z, sun = (values[:-3], values[-3:]) if self.sun else (values, None)
            self.frames[t_i] = (sampler.x, sampler(z), None) if planar else (None, sampler(z), sun)

    def finish(self) -> None:
        """The input ended: close the mirror (it sends what it holds), then the last counts."""
        self.mirror.close()
        self.due = 0.0
        self.tick()

    def tick(self) -> None:
        """Report the sent and dropped rows when they changed (at most every STATUS_PERIOD), and the mirror's
        error once."""
        if time.monotonic() < self.due:
            return
        self.due = time.monotonic() + STATUS_PERIOD
        mirror = self.mirror
        counts = (mirror.sent_rows, mirror.dropped)
        if counts != self.reported:
            self.reported = counts
            report(self.status, f"s {counts[0]} {counts[1]}")
        if mirror.error is not None and not self.error_sent:
            self.error_sent = True
            report(self.status, f"e {mirror.error}")


def _start(body: bytes, status: int) -> _Child:
    """The child of the options frame; the mirror's refusal of its options is the parent's error."""
    try:
        return _Child(pickle.loads(body), status)
    except (TypeError, ValueError, OSError) as exc:
        raise Refused(str(exc)) from None


if __name__ == "__main__":
    status = int(sys.argv[1])
    sys.exit(serve("rerun mirror", status, lambda body: _start(body, status), STATUS_PERIOD))
