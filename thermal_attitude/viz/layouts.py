"""What the mirror sends for each engine: the planar plant (2-D drawing) or the 3-axis spacecraft (3-D view).

A layout owns the output keys a row carries, the blueprint, the static
styles, how queued rows become a batch and how a batch is sent.
:func:`layout_for` picks it from the model: a
:class:`~thermal_attitude.model.spacecraft.dynamics.SpacecraftModel` (it has
``appendages``) gets the 3-D one, anything else the planar one.
"""

from __future__ import annotations

import math

import numpy as np

from . import blueprint as B
from . import blueprint3d as B3
from .drawing import DEFAULT_SCALE, DEFAULT_THETA_SCALE, drawing_for
from .record import Batch, EclipseDetector, Frames, send_batch, to_ns
from .record3d import Derived, rows_batch, send_batch3d
from .spacecraft3d import DEFAULT_ATTITUDE_SCALE_3D, DEFAULT_SCALE_3D, scene_for


def number(value) -> float:
    """An output value as float; non-numeric → NaN (a gap in the plot)."""
    try:
        return float(value)
    except (TypeError, ValueError):
        return math.nan


def _values(rows: list) -> np.ndarray:
    try:
        return np.array([r[1] for r in rows], dtype=float)
    except (TypeError, ValueError):
        return np.array([[number(v) for v in r[1]] for r in rows], dtype=float)


class PlanarLayout:
    """The planar plant: six plots and the 2-D drawing (:mod:`.blueprint`, :mod:`.drawing`)."""

    keys = B.OUTPUT_KEYS

    def __init__(self, model=None, scale=None, theta_scale=DEFAULT_THETA_SCALE, S0: float = 1367.0, fits=None):
        self.drawing = drawing_for(model, scale=DEFAULT_SCALE if scale is None else scale, theta_scale=theta_scale)
        self.S0 = S0
        self.fits = fits
        self.live = None if fits is not None else B.LiveFit({p.title: p.keys for p in B.PLOTS
                                                             if p.title in B.LIVE_FITTED})
        self.eclipses = EclipseDetector()

    @staticmethod
    def shape(shape_x, shape_v):
        """The queued form of one drawing frame: (stations, v(x))."""
        return shape_x, np.array(shape_v, dtype=float)

    def blueprint(self):
        return B.blueprint(self.drawing, self.S0, self.fits if self.live is None else self.live.fits())

    def refit(self, batch) -> bool:
        """A live run: take a sent batch's data; True if the fitted ranges grew (send the blueprint again)."""
        return self.live is not None and self.live.update(batch.series)

    def send_static(self, rec) -> None:
        B.send_static(rec, self.drawing)

    def rows_to_batch(self, rows: list) -> Batch:
        """Queued rows (t, values, (x, v) or None, sun) → one :class:`~.record.Batch`."""
        t_ns = to_ns([r[0] for r in rows])
        values = _values(rows)
        series = {k: (t_ns, values[:, i]) for i, k in enumerate(self.keys)}
        shaped = [i for i, r in enumerate(rows) if r[2] is not None]
        if not shaped:
            return Batch(series)
        x0 = rows[shaped[0]][2][0]  # callers pass one stations array throughout: identity first, then values
        x = np.asarray(x0, dtype=float)
        shaped = [i for i in shaped if rows[i][2][1].shape == x.shape
                  and (rows[i][2][0] is x0 or np.array_equal(rows[i][2][0], x))]
        if not shaped:
            return Batch(series)
        v = np.array([rows[i][2][1] for i in shaped])
        col = self.keys.index
        return Batch(series, Frames(t_ns[shaped], values[shaped, col("theta")], x, v, values[shaped, col("S")],
                                    values[shaped, col("T_TID")]))

    def send(self, rec, batch) -> int:
        return send_batch(rec, batch, self.drawing, self.eclipses)


class SpacecraftLayout:
    """The 3-axis spacecraft: the 3-D view and the plots per quantity, all appendages together (:mod:`.blueprint3d`).

    ``fits`` (a :class:`~.blueprint3d.Fits3D` of a recorded run) fits the y ranges and the camera and drops
    all-zero plots.
    """

    def __init__(self, model, scale=None, attitude_scale=None, fits=None, q_ref=None):
        from ..model.spacecraft.batch import STATE_COLUMNS, appendage_columns

        self.scene = scene_for(model, DEFAULT_SCALE_3D if scale is None else scale,
                               DEFAULT_ATTITUDE_SCALE_3D if attitude_scale is None else attitude_scale, q_ref)
        # S, the flux in use (ν S0), is in the live plant's outputs: the sun's ν for the flux plot, the arrow, eclipses
        self.keys = (*(c for c in (*STATE_COLUMNS, *appendage_columns(model)) if c != "t"), "S")
        self.fits = fits
        self.derived = Derived(self.scene)
        self.eclipses = EclipseDetector()
        columns = (*self.keys, *self.derived_columns, "S0_nu")
        self.series = B3.series_for(self.scene, columns)
        self.plots = B3.plots_for(self.scene, columns)
        self._columns = columns
        self.live = None if fits is not None else B.LiveFit(B3.live_fitted(self.scene, columns))

    @property
    def derived_columns(self) -> tuple[str, ...]:
        """The columns :class:`~.record3d.Derived` adds to a row."""
        bending = tuple(f"{a.name}.w{s}" for a in self.scene.appendages for s in a.suffixes)
        return ("phi_x", "phi_y", "phi_z", "H_drift", *bending)

    @staticmethod
    def shape(shape_x, shape_v):
        """The queued form of one drawing frame: {name: w (n, 3)} (the stations are the scene's)."""
        return {name: np.array(w, dtype=float) for name, w in shape_v.items()}

    def blueprint(self):
        fits = self.fits if self.live is None else B3.Fits3D(self.live.fits())
        return B3.blueprint3d(self.scene, self._columns, fits)

    def refit(self, batch) -> bool:
        """A live run: take a sent batch's data; True if the fitted ranges grew (send the blueprint again)."""
        return self.live is not None and self.live.update(batch.series)

    def send_static(self, rec) -> None:
        B3.send_static3d(rec, self.scene, self.series, self.plots)

    def rows_to_batch(self, rows: list):
        """Queued rows → one :class:`~.record3d.Batch3D`."""
        return rows_batch(rows, _values(rows), self.keys, self.scene, self.derived)

    def send(self, rec, batch) -> int:
        return send_batch3d(rec, batch, self.scene, self.series, self.plots, self.eclipses)


def layout_for(model=None, *, scale=None, theta_scale=DEFAULT_THETA_SCALE, S0: float = 1367.0, fits=None,
               q_ref=None):
    """The layout of ``model``'s engine (None: the planar plant with a generic drawing).

    ``theta_scale`` magnifies the attitude on the planar needle and on the 3-axis ghost triad; ``fits`` are the
    plots' y ranges fitted to a recorded run (:func:`.blueprint.fits_for`,
    :func:`.blueprint3d.fits3d`); ``q_ref`` (3-axis) the attitude the pointing error is measured from.
    """
    if model is not None and hasattr(model, "appendages"):
        return SpacecraftLayout(model, scale, theta_scale, fits, q_ref)
    return PlanarLayout(model, scale, theta_scale, S0, fits)
