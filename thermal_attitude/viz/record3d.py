"""Columns of the 3-axis spacecraft sent to Rerun with ``send_columns``: the time series and the 3-D frames.

A run's output columns (simulate's dict, a CSV/Parquet table, or the live
rows) become a :class:`Batch3D`; the drawing frames carry the attitude, the
deflection of every appendage at its stations (in B) and the sun vector
(in N; None while the sun's direction is unknown).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import blueprint3d as B3
from .record import time_column, to_ns
from .spacecraft3d import Scene3D, shape_from_tip


@dataclass
class Frames3D:
    """Drawing frames: times (ns), quaternions (K, 4; scalar first, B in N), {name: w (K, n, 3)}, sun (K, 3) in N."""

    t_ns: np.ndarray
    quaternion: np.ndarray
    deflection: dict
    sun: np.ndarray | None


@dataclass
class Batch3D:
    """Columns ready to send: {column: (t_ns, values)} and the drawing frames."""

    series: dict
    frames: Frames3D | None = None

    @property
    def rows(self) -> int:
        """The longest series' length."""
        return max((len(t) for t, _ in self.series.values()), default=0)


def columns_batch(out: dict, scene: Scene3D, *, shape_period: float, sun_N=None) -> Batch3D:
    """A :class:`Batch3D` from the output columns of a 3-axis run (simulate's dict or a table).

    Frames every ``shape_period`` s of sim time; each appendage's shape is the
    clamped-free static shape through its logged tip deflection
    (:func:`~thermal_attitude.viz.spacecraft3d.shape_from_tip`).  ``sun_N`` is
    the unit sun vector in N, (3,) or per sample (K, 3), if known.
    """
    t = np.asarray(out["t"], dtype=float)
    t_ns = to_ns(t)
    series = {s.column: (t_ns, np.asarray(out[s.column], dtype=float)) for s in B3.series_for(scene, out)}
    if not {"qw", "qx", "qy", "qz"} <= out.keys():
        return Batch3D(series)
    step = max(1, int(round(shape_period / (t[1] - t[0])))) if t.size > 1 else 1
    idx = np.arange(0, t.size, step)
    quat = np.column_stack([np.asarray(out[c], dtype=float)[idx] for c in ("qw", "qx", "qy", "qz")])
    deflection = {}
    for a in scene.appendages:
        cols = [f"{a.name}.tip_{c}" for c in "xyz"]
        if all(c in out for c in cols):
            tip = np.column_stack([np.asarray(out[c], dtype=float)[idx] for c in cols])
            deflection[a.name] = shape_from_tip(tip, a.stations(), a.L)
    sun = None if sun_N is None else np.broadcast_to(np.asarray(sun_N, dtype=float), (t.size, 3))[idx]
    return Batch3D(series, Frames3D(t_ns[idx], quat, deflection, sun))


def rows_batch(rows: list, values: np.ndarray, columns: tuple[str, ...], scene: Scene3D) -> Batch3D:
    """A :class:`Batch3D` from the live mirror's queued rows (t, _, {name: w (n, 3)} or None, sun or None).

    ``values`` (len(rows), len(columns)) holds the rows' outputs as floats.
    """
    t_ns = to_ns([r[0] for r in rows])
    keep = {s.column for s in B3.series_for(scene, columns)}
    series = {c: (t_ns, values[:, i]) for i, c in enumerate(columns) if c in keep}
    shaped = [i for i, r in enumerate(rows) if isinstance(r[2], dict) and set(r[2]) == set(scene.names)]
    if not shaped:
        return Batch3D(series)
    col = columns.index
    quat = values[np.ix_(shaped, [col("qw"), col("qx"), col("qy"), col("qz")])]
    deflection = {n: np.array([rows[i][2][n] for i in shaped]) for n in scene.names}
    suns = [rows[i][3] for i in shaped]
    sun = np.array(suns, dtype=float) if all(s is not None for s in suns) else None
    return Batch3D(series, Frames3D(t_ns[shaped], quat, deflection, sun))


def send_batch3d(rec, batch: Batch3D, scene: Scene3D, series) -> int:
    """Send one batch with ``send_columns``; returns rows sent."""
    import rerun as rr

    by_column = {s.column: s for s in series}
    for column, (t_ns, values) in batch.series.items():
        rec.send_columns(by_column[column].entity, indexes=time_column(t_ns),
                         columns=rr.Scalars.columns(scalars=values))
    if batch.frames is not None:
        _send_frames3d(rec, batch.frames, scene)
    return batch.rows


def _send_frames3d(rec, f: Frames3D, scene: Scene3D) -> None:
    import rerun as rr

    index = time_column(f.t_ns)
    xyzw = np.asarray(f.quaternion, dtype=float)[:, [1, 2, 3, 0]]  # Rerun stores quaternions as (x, y, z, w)
    rec.send_columns(B3.BODY, indexes=index, columns=rr.Transform3D.columns(quaternion=xyzw))
    for i, a in enumerate(scene.appendages):
        if a.name in f.deflection:
            strips = scene.polyline(i, a.stations(), f.deflection[a.name])
            rec.send_columns(B3.appendage_entity(a.name), indexes=index,
                             columns=rr.LineStrips3D.columns(strips=strips))
    if f.sun is not None:
        E = scene.extent
        s = np.asarray(f.sun, dtype=float)
        rec.send_columns(B3.SUN3D, indexes=index,
                         columns=rr.Arrows3D.columns(origins=1.25 * E * s, vectors=-0.45 * E * s))
