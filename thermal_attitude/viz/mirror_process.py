"""The live Rerun mirror in a child process: the plant hands over each sample's packed buffer and nothing else.

:class:`MirrorProcess` runs a :class:`~thermal_attitude.viz.mirror.RerunMirror` (every mode: ``spawn``,
``connect``, ``serve``, ``save``) in a child process (:mod:`.mirror_child`), so that turning rows into columns
and sending them, the mirror's work, runs on another core and never holds the plant's GIL.  The plant's cost of
a row is one tuple appended to a bounded deque: the row is the buffer the plant's telemetry was sliced from
(:meth:`thermal_attitude.ros.wire.SampleWire.encode_packed`), whose float64 at :meth:`MirrorProcess.rows`'s
offsets are the outputs.  A drawing frame, every ``shape_period`` of sim time, is queued before its row as the
float64 bytes of the plant's state z (and of the sun in N, for a 3-axis plant that draws it): the child samples
the deflected shape from it with the model's own shape map, the model going once, and again when the plant
rebuilds it.
The pipe, its passes and the pump thread are :class:`~thermal_attitude.io.child_feed.ChildFeed`'s.

Frames (little-endian): the first, ``O`` u32 length + pickle, holds the mirror's options; ``K`` u32 length +
pickle ({name: byte offset}, row size) sets the layout of the rows that follow; ``R`` u32 rows n, u32 bytes
(n × the row size), then n f64 sim times and the rows; ``M`` u32 length + pickle (model, sun drawn) sets the model
of the drawing frames that follow; ``F`` u32 frames n, u32 bytes, then n f64 sim times, n u32 lengths and the
frames, each the float64 of z (then of the sun), of the row of its sim time, which follows it.

Bounds and endings: the deque of rows (and that of frames) holds at most ``max_queue`` items, more are dropped
and counted (:attr:`MirrorProcess.dropped`, with the child's own drops); a stalled viewer fills the child's queue,
never the plant's.  The child reports its sent and dropped rows (``s SENT DROPPED``, every 0.2 s) and the mirror's error
(``e TEXT``) on its status pipe; its stdout and stderr are the plant's (the ``serve`` mode's web viewer URL is
printed there).  It finishes the mirror when its input closes: at :meth:`MirrorProcess.close`, or when the plant
dies, even by SIGKILL.
"""

from __future__ import annotations

import collections
import math
import pickle
import struct
from array import array
from itertools import groupby
from operator import itemgetter

import numpy as np

from ..io.child_feed import ChildFeed
from .mirror import SHAPE_PERIOD

SHAPE_POINTS = 33
"""Stations of the planar plant's deflected shape in a drawing frame."""
MAX_QUEUE = 200_000
"""Items the parent holds while the child is behind (a row or a drawing frame each): 10 s of the boom in fast
mode."""
ROW, FRAME = b"R", b"F"
_HEAD = struct.Struct("<cII")
_kind, _times, _data = itemgetter(0), itemgetter(1), itemgetter(2)


_F8 = np.dtype("<f8")


def _f8(a) -> np.ndarray:
    """``a`` as a little-endian float64 array (itself when it is one: the plant's state)."""
    return a if type(a) is np.ndarray and a.dtype == _F8 else np.asarray(a, dtype=_F8)


def pickled(kind: bytes, data) -> bytes:
    """A frame of one pickled object: ``kind``, u32 length, the pickle."""
    body = pickle.dumps(data, protocol=pickle.HIGHEST_PROTOCOL)
    return kind + struct.pack("<I", len(body)) + body


class MirrorProcess(ChildFeed):
    """A :class:`~thermal_attitude.viz.mirror.RerunMirror` in a child process (see the module docstring).

    Parameters
    ----------
    mode
        The mirror's mode (``spawn``, ``connect``, ``serve``, ``save``).
    max_queue
        The most rows and frames held here while the child is behind.
    **options
        The mirror's other options (``path``, ``url``, ``model``, ...), which must pickle.

    Raises
    ------
    OSError
        The child did not start, or the mirror refused its options (the mirror's own message).
    ValueError
        An option does not pickle.
    """

    def __init__(self, mode: str, *, max_queue: int = MAX_QUEUE, **options):
        self.shape_period = float(options.get("shape_period", SHAPE_PERIOD))
        self.sent_rows = 0
        self.rerun_error: str | None = None
        self._lost = self._child_dropped = 0
        self._next_shape_t = -math.inf
        self._size: int | None = None
        self._drawn: collections.deque = collections.deque()  # the drawing frames and their models, apart from the rows
        try:
            first = pickled(b"O", dict(options, mode=mode))
        except (pickle.PicklingError, TypeError, AttributeError) as exc:
            raise ValueError(f"the mirror's options cannot be sent to its process: {exc}") from None
        super().__init__(f"{__package__}.mirror_child", (), first,
                         what="the Rerun mirror process", max_queue=max_queue)

    # -- the plant's side: cheap, never raises
    def rows(self, offsets: dict[str, int], size: int) -> None:
        """The rows that follow are ``size`` bytes, each output the float64 at its byte offset in ``offsets``."""
        self._queue.append(pickled(b"K", (dict(offsets), int(size))))

    def log(self, t: float, row: bytes) -> bool:
        """Queue one sample's row (sim time t, s); False if it is dropped (the queue full, the mirror closed or
        failed: counted in :attr:`dropped`)."""
        if self._open and len(self._queue) < self.max_queue and type(row) is bytes:
            self._queue.append((ROW, t, row))
            return True
        self._lost += 1
        return False

    def wants_shape(self, t: float) -> bool:
        """True if a sample at sim time t carries a drawing frame (one every ``shape_period``)."""
        return t >= self._next_shape_t - 1e-9  # 1 ns slack: k dt sums are not exact in binary

    def model(self, model, sun: bool = False) -> None:
        """The model whose state the drawing frames that follow carry (pickled to the child, which samples the
        shape with :class:`~thermal_attitude.viz.drawing.ShapeSampler` at :data:`SHAPE_POINTS` stations, or
        :class:`~thermal_attitude.viz.spacecraft3d.ShapeSampler3D`); ``sun``: the frames carry the sun in N."""
        self._drawn.append(pickled(b"M", (model, bool(sun))))

    def log_frame(self, t: float, z, sun=None) -> None:
        """Queue the drawing frame of the sample at sim time t, before its row: the state ``z`` of the model set
        (and the unit sun vector in N, when the model was set with ``sun``)."""
        self._next_shape_t = t + self.shape_period
        if self._open and len(self._drawn) < self.max_queue:
            data = _f8(z).tobytes()
            self._drawn.append((FRAME, t, data if sun is None else data + _f8(sun).tobytes()))

    @property
    def dropped(self) -> int:
        """Rows not delivered to Rerun: dropped here, or by the child's mirror."""
        return self._lost + self._child_dropped

    @property
    def queued(self) -> int:
        """Rows and frames held here, not yet passed to the child."""
        return len(self._queue) + len(self._drawn)

    # -- what the child reports
    def _status_line(self, kind: str, value: str) -> None:
        if kind == "s":
            sent, dropped = value.split()
            self.sent_rows, self._child_dropped = int(sent), int(dropped)
        elif kind == "e":
            self.rerun_error = value

    # -- the passes
    def _take(self) -> list:
        """Everything queued as frames: the drawing frames first (their models between them), in one ``F`` frame
        per run, then the runs of rows (cut only where a ``K`` frame sets another layout).  A frame precedes its
        row: it was queued first, and a pass takes the frames before the rows."""
        drawn = self._drawn
        frames = [drawn.popleft() for _ in range(len(drawn))]
        queue = self._queue
        items = [queue.popleft() for _ in range(len(queue))]
        parts = []
        for kind, group in groupby(frames, _kind):
            if type(kind) is int:  # M frames (bytes: the key is their first byte)
                parts += group
            else:
                group = list(group)
                data = list(map(_data, group))
                parts += [_HEAD.pack(FRAME, len(group), sum(map(len, data)))
                          + array("d", map(_times, group)).tobytes() + array("I", map(len, data)).tobytes(), *data]
        for kind, group in groupby(items, _kind):
            if type(kind) is int:  # K frames
                for frame in group:
                    self._size = pickle.loads(frame[5:])[1]
                    parts.append(frame)
            else:
                parts += self._row_block(list(group))
        return parts

    def _row_block(self, rows: list) -> list:
        """The ``R`` frame of a run of rows, as buffers to write in order; rows not of the size set are dropped."""
        size = self._size
        if size is None or sum(map(len, map(_data, rows))) != len(rows) * size:
            whole = [r for r in rows if len(r[2]) == size]
            self._lost += len(rows) - len(whole)
            rows = whole
        if not rows:
            return []
        return [_HEAD.pack(ROW, len(rows), len(rows) * size) + array("d", map(_times, rows)).tobytes(),
                *map(_data, rows)]

