"""What the Rerun recording of the planar plant holds and how it is laid out: entities, styles, the blueprint.

Entities (SI units, except θ and θ_qs in degrees for readability):
``attitude/theta``, ``attitude/theta_qs`` (θ_qs = g M_T / I_sc, the
quasistatic pointing error), ``torque/T_TID`` (disturbance torque, Eq 10),
``tip/v_L`` (tip deflection v(L)), ``delta_T/dT`` (ΔT),
``thermal_moment/M_T``, ``sun/S`` (flux); on every plot the eclipse markers
``<plot>/eclipse_entry`` and ``<plot>/eclipse_exit`` at the plotted value;
the text log ``events``; the drawing ``spacecraft/*``
(:mod:`thermal_attitude.viz.drawing`).

The blueprint: the drawing and the event log on top, six plots below.  All
plots share one time axis (zooming one zooms all; Rerun then ignores the
per-plot range, which asks for the whole run); lines are aggregated MinMax,
so a zoomed-out plot keeps every peak.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .drawing import Drawing

APPLICATION_ID = "thermal_attitude"
TIMELINE = "sim_time"
AGGREGATION = "MinMax"
"""Aggregation of the time series when a pixel holds many samples: its min and max, so no peak is drawn low."""


@dataclass(frozen=True)
class Series:
    """One plotted output: the key in the outputs dict, its entity, legend name, colour and unit factor."""

    key: str
    entity: str
    name: str
    color: tuple[int, int, int]
    factor: float = 1.0


SERIES = (
    Series("theta", "attitude/theta", "θ (deg)", (230, 25, 75), 180.0 / math.pi),
    Series("theta_qs", "attitude/theta_qs", "θ_qs (deg)", (0, 130, 200), 180.0 / math.pi),
    Series("T_TID", "torque/T_TID", "T_TID (N m)", (245, 130, 48)),
    Series("tip", "tip/v_L", "v(L) (m)", (60, 180, 75)),
    Series("dT", "delta_T/dT", "ΔT (K)", (145, 30, 180)),
    Series("M_T", "thermal_moment/M_T", "M_T (N m)", (128, 0, 0)),
    Series("S", "sun/S", "S (W/m²)", (200, 160, 0)),
)
"""The time series, in the order of :data:`OUTPUT_KEYS`."""
OUTPUT_KEYS = tuple(s.key for s in SERIES)
BY_KEY = {s.key: s for s in SERIES}


@dataclass(frozen=True)
class Plot:
    """One time-series view: its title, the series keys it shows, and the corner of its legend."""

    title: str
    keys: tuple[str, ...]
    corner: str

    @property
    def group(self) -> str:
        """The entity folder of the plot (its markers live there)."""
        return BY_KEY[self.keys[0]].entity.split("/")[0]

    @property
    def markers(self) -> tuple[str, str]:
        """Entities of the eclipse entry and exit markers drawn on this plot."""
        return f"{self.group}/eclipse_entry", f"{self.group}/eclipse_exit"


PLOTS = (
    Plot("Attitude θ and quasistatic θ_qs (deg)", ("theta", "theta_qs"), "RightBottom"),
    Plot("Disturbance torque T_TID (N m)", ("T_TID",), "RightTop"),
    Plot("Sun flux S (W/m²)", ("S",), "RightBottom"),
    Plot("Tip deflection v(L) (m)", ("tip",), "RightTop"),
    Plot("Temperature difference ΔT (K)", ("dT",), "RightBottom"),
    Plot("Thermal moment M_T (N m)", ("M_T",), "RightBottom"),
)
"""The plots in grid order; the legends sit where the typical sunrise response leaves room."""
FLUX_PLOT = PLOTS[2]
ECLIPSE_ENTRY, ECLIPSE_EXIT = FLUX_PLOT.markers
EVENTS = "events"
HUB, APPENDAGE, REFERENCE, NEEDLE = "spacecraft/hub", "spacecraft/appendage", "spacecraft/reference", \
    "spacecraft/needle"
SUN, SUN_LABEL, SCALE_BAR, OVERLAY = "spacecraft/sun", "spacecraft/sun_label", "spacecraft/scale_bar", \
    "spacecraft/overlay"
HUB_COLOR, APPENDAGE_COLOR, SUN_COLOR = (90, 90, 200), (0, 170, 120), (200, 160, 0)
NEEDLE_COLOR, TEXT_COLOR = (200, 60, 160), (60, 60, 60)
FLUX_HEADROOM = 1.05
"""The flux plot's y axis runs from 0 to FLUX_HEADROOM × S0."""


def blueprint(drawing: Drawing, S0: float):
    """The default layout: the spacecraft drawing and the eclipse log on top, six linked time-series views below.

    Parameters
    ----------
    drawing : Drawing
        Sizes the drawing's view and titles it with the exaggeration factors.
    S0 : float
        Solar constant, W/m²: the flux plot spans 0 to 1.05 S0.
    """
    import rerun.blueprint as rrb

    x_range, y_range = drawing.bounds()
    whole_run = rrb.TimeAxis(link=rrb.components.LinkAxis.LinkToGlobal, view_range=rrb.TimeRange(
        start=rrb.TimeRangeBoundary.infinite(), end=rrb.TimeRangeBoundary.infinite()))

    def plot(p: Plot):
        contents = [f"/{BY_KEY[k].entity}" for k in p.keys] + [f"/{m}" for m in p.markers]
        axis_y = rrb.ScalarAxis(range=(0.0, FLUX_HEADROOM * S0)) if p is FLUX_PLOT else None
        return rrb.TimeSeriesView(origin="/", contents=contents, name=f"{p.title}; eclipse entry ▼ exit ▲",
                                  axis_x=whole_run, axis_y=axis_y, plot_legend=rrb.PlotLegend(corner=p.corner))

    return rrb.Blueprint(
        rrb.Vertical(
            rrb.Horizontal(
                rrb.Spatial2DView(origin="/spacecraft", name=drawing.title(),
                                  visual_bounds=rrb.VisualBounds2D(x_range=x_range, y_range=y_range)),
                rrb.TextLogView(origin=f"/{EVENTS}", name="Eclipse entry / exit",
                                columns=rrb.TextLogColumns(timeline_columns=[TIMELINE], text_log_columns=["Body"])),
                column_shares=[3, 1],
            ),
            rrb.Grid(*[plot(p) for p in PLOTS], grid_columns=3),
            row_shares=[2, 3],
        ),
        rrb.TimePanel(timeline=TIMELINE, state="collapsed"),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
    )


def send_static(rec, drawing: Drawing) -> None:
    """Series styles, markers, drawing colours and labels, the inertial reference line (static, sent once)."""
    import rerun as rr

    for s in SERIES:
        rec.log(s.entity, rr.SeriesLines(colors=[s.color], names=[s.name], widths=[1.5],
                                         aggregation_policy=AGGREGATION), static=True)
    for p in PLOTS:
        entry, exit_ = p.markers
        rec.log(entry, rr.SeriesPoints(colors=[(40, 40, 40)], names=["eclipse entry"], markers=["down"],
                                       marker_sizes=[6.0]), static=True)
        rec.log(exit_, rr.SeriesPoints(colors=[(230, 170, 0)], names=["eclipse exit"], markers=["up"],
                                       marker_sizes=[6.0]), static=True)
    span = drawing.span
    for entity, color in ((HUB, HUB_COLOR), (APPENDAGE, APPENDAGE_COLOR)):
        rec.log(entity, rr.LineStrips2D.from_fields(colors=[color], radii=[0.005 * span]), static=True)
    rec.log(NEEDLE, rr.LineStrips2D.from_fields(colors=[NEEDLE_COLOR], radii=[0.003 * span],
                                                labels=[f"B1 attitude θ ×{drawing.theta_scale:g}"],
                                                show_labels=True), static=True)
    rec.log(SUN, rr.Arrows2D.from_fields(colors=[SUN_COLOR], radii=[0.004 * span]), static=True)
    rec.log(SUN_LABEL, rr.Points2D.from_fields(colors=[SUN_COLOR], radii=[0.0], labels=["sunlight"],
                                               show_labels=True), static=True)
    rec.log(REFERENCE, rr.LineStrips2D([drawing.reference()], colors=[(150, 150, 150)], radii=[0.002 * span],
                                       labels=["N1 (inertial)"]), static=True)
    bar, _ = drawing.scale_bar()
    rec.log(SCALE_BAR, rr.LineStrips2D([bar], colors=[TEXT_COLOR], radii=[0.004 * span],
                                       labels=[drawing.scale_label()], show_labels=True), static=True)
    rec.log(OVERLAY, rr.Points2D.from_fields(colors=[TEXT_COLOR], radii=[0.0], show_labels=True), static=True)
