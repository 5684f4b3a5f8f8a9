"""Columns of the planar plant sent to a Rerun recording with ``send_columns``, and read back from an .rrd.

Sim time goes on the duration timeline ``sim_time`` (nanoseconds, t rounded
to the nearest ns).  An eclipse *entry* is the first sample with S = 0 after
light, an *exit* the first sample with S > 0 after darkness; the plant starts
dark (at rest, ΔT = 0), so a lit first sample is an exit (the paper's sunrise).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import blueprint as B
from .drawing import Drawing, overlay_text


def to_ns(t) -> np.ndarray:
    """Seconds → integer nanoseconds, rounded to nearest (Rerun's own float path truncates)."""
    return np.rint(np.asarray(t, dtype=float) * 1e9).astype(np.int64)


@dataclass
class Frames:
    """Drawing frames: times (ns), θ (rad), stations x (n,), shapes v (K, n), flux S and T_TID at those times."""

    t_ns: np.ndarray
    theta: np.ndarray
    x: np.ndarray
    v: np.ndarray
    S: np.ndarray
    T_TID: np.ndarray


@dataclass
class Batch:
    """Columns ready to send: per-output key (t_ns, values) and the drawing frames."""

    series: dict
    frames: Frames | None = None

    @property
    def rows(self) -> int:
        """The longest series' length."""
        return max((len(t) for t, _ in self.series.values()), default=0)


class EclipseDetector:
    """Eclipse entry (S reaches 0) and exit (S leaves 0) across successive batches; starts dark."""

    def __init__(self):
        self.lit = False

    def update(self, t_ns: np.ndarray, S: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Indices of entries and of exits in this batch."""
        lit = np.asarray(S, dtype=float) > 0.0
        if lit.size == 0:
            return np.empty(0, int), np.empty(0, int)
        prev = np.concatenate(([self.lit], lit[:-1]))
        self.lit = bool(lit[-1])
        return np.flatnonzero(prev & ~lit), np.flatnonzero(~prev & lit)


def time_column(t_ns):
    """The ``sim_time`` index column for ``send_columns``."""
    import rerun as rr

    return [rr.TimeColumn(B.TIMELINE, duration=np.asarray(t_ns, dtype=np.int64).astype("timedelta64[ns]"))]


def send_batch(rec, batch: Batch, drawing: Drawing, eclipses: EclipseDetector) -> int:
    """Send one batch with ``send_columns`` (one call per series, drawing entity and marker); returns rows sent."""
    import rerun as rr

    for key, (t_ns, values) in batch.series.items():
        s = B.BY_KEY[key]
        rec.send_columns(s.entity, indexes=time_column(t_ns),
                         columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=float) * s.factor))
    if "S" in batch.series:
        _send_events(rec, batch.series, eclipses)
    if batch.frames is not None:
        _send_frames(rec, drawing, batch.frames)
    return batch.rows


def send_eclipse_events(rec, t_S: np.ndarray, S: np.ndarray, eclipses: EclipseDetector, flux_name: str,
                        mark) -> None:
    """The eclipse entries and exits in the flux (t_S ns, S W/m²) since the last call: ``mark(which, idx, t_ev)``
    puts the markers on the plots (which: 0 entry, 1 exit; idx into t_S), and the event log gets one line each."""
    import rerun as rr

    entries, exits = eclipses.update(t_S, S)
    for which, idx, text in ((0, entries, "eclipse entry"), (1, exits, "eclipse exit")):
        if not idx.size:
            continue
        t_ev = t_S[idx]
        mark(which, idx, t_ev)
        labels = [f"t = {t * 1e-9:.2f} s: {text}, {flux_name} = {s:.0f} W/m²"
                  for t, s in zip(t_ev.tolist(), S[idx].tolist(), strict=True)]
        rec.send_columns(B.EVENTS, indexes=time_column(t_ev),
                         columns=rr.TextLog.columns(text=labels, level=["INFO"] * idx.size))


def _send_events(rec, series: dict, eclipses: EclipseDetector) -> None:
    """Eclipse markers on every plot (at the plotted series' value) and one text line per event."""
    import rerun as rr

    t_S, S = series["S"]

    def mark(which, idx, t_ev):
        for p in B.PLOTS:
            key = p.keys[0]
            if key not in series:
                continue
            t_k, v_k = series[key]
            value = v_k[idx] if t_k is t_S else np.interp(t_ev, t_k, v_k)
            rec.send_columns(p.markers[which], indexes=time_column(t_ev),
                             columns=rr.Scalars.columns(scalars=np.asarray(value, dtype=float) * B.BY_KEY[key].factor))

    send_eclipse_events(rec, t_S, S, eclipses, "S", mark)


def _send_frames(rec, drawing: Drawing, f: Frames) -> None:
    import rerun as rr

    index = time_column(f.t_ns)
    K = len(f.t_ns)
    rec.send_columns(B.HUB, indexes=index, columns=rr.LineStrips2D.columns(strips=drawing.hub(f.theta)))
    rec.send_columns(B.APPENDAGE, indexes=index,
                     columns=rr.LineStrips2D.columns(strips=drawing.appendage(f.theta, f.x, f.v)))
    rec.send_columns(B.NEEDLE, indexes=index, columns=rr.LineStrips2D.columns(strips=drawing.needle(f.theta)))
    rec.send_columns(B.OVERLAY, indexes=index, columns=rr.Points2D.columns(
        positions=np.tile(drawing.overlay_position(), (K, 1)),
        labels=overlay_text(f.t_ns, f.theta, f.v[:, -1], f.T_TID)))
    lit = (np.asarray(f.S) > 0.0).astype(np.int32)
    n_lit = int(lit.sum())
    origin, vector = drawing.sun_arrow()
    arrows = rr.Arrows2D.columns(origins=np.tile(origin, (n_lit, 1)), vectors=np.tile(vector, (n_lit, 1)))
    rec.send_columns(B.SUN, indexes=index, columns=arrows.partition(lit))
    label = rr.Points2D.columns(positions=np.tile(drawing.sun_label(), (n_lit, 1)))
    rec.send_columns(B.SUN_LABEL, indexes=index, columns=label.partition(lit))


def read_series(path, entity: str) -> tuple[np.ndarray, np.ndarray]:
    """(sim_time ns, values) of one scalar entity of an .rrd, in time order (read with rerun.chunk.RrdReader).

    Values are as logged (θ and θ_qs in degrees).  Works on files still
    being written or cut off (no footer).
    """
    import warnings

    import pyarrow as pa
    import pyarrow.compute as pc
    from rerun.chunk import RrdReader

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "no footer" on a file still being streamed
        store = RrdReader(path).stream().collect()
    table = store.reader(index=B.TIMELINE, contents=f"/{entity}").to_arrow_table()
    column = f"/{entity}:Scalars:scalars"
    if column not in table.column_names:
        return np.empty(0, np.int64), np.empty(0)
    table = table.filter(pc.is_valid(table[column])).sort_by(B.TIMELINE)
    t_ns = table[B.TIMELINE].cast(pa.int64()).to_numpy()
    values = pc.list_flatten(table[column]).to_numpy(zero_copy_only=False)
    if values.size != t_ns.size:
        raise ValueError(f"{path}: {entity} has {values.size} values for {t_ns.size} times")
    return t_ns, values
