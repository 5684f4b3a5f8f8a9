"""What the Rerun recording of the planar plant holds and how it is laid out: entities, styles, the blueprint.

Entities (SI units, except θ and θ_qs in degrees for readability):
``attitude/theta``, ``attitude/theta_qs`` (θ_qs = g M_T / I_sc, the
quasistatic pointing error), ``torque/T_TID`` (disturbance torque, Eq 10),
``tip/v_L`` (tip deflection v(L)), ``delta_T/dT`` (ΔT),
``thermal_moment/M_T``, ``sun/S`` (flux); on every plot the eclipse markers
``<plot>/eclipse_entry`` and ``<plot>/eclipse_exit`` at the plotted value;
the text log ``events``; the drawing ``spacecraft/*``
(:mod:`thermal_attitude.viz.drawing`).

The blueprint: the drawing and the event log on top, six plots below in two
tabs: "Whole run" (open; each plot on its own time axis over the whole run)
and "Linked zoom" (one shared time axis: zooming one zooms all; Rerun 0.41
opens linked plots on a window around the time cursor, not the whole run).
For a recorded run the y ranges are fitted to the data (:func:`fit`); no plot
has a legend (the titles name the series); lines are aggregated MinMax, so a zoomed-out plot keeps every
peak.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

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
    """One time-series view: its title and the series keys it shows."""

    title: str
    keys: tuple[str, ...]

    @property
    def group(self) -> str:
        """The entity folder of the plot (its markers live there)."""
        return BY_KEY[self.keys[0]].entity.split("/")[0]

    @property
    def markers(self) -> tuple[str, str]:
        """Entities of the eclipse entry and exit markers drawn on this plot."""
        return f"{self.group}/eclipse_entry", f"{self.group}/eclipse_exit"


PLOTS = (
    Plot("Attitude θ (red), quasistatic θ_qs (blue), deg", ("theta", "theta_qs")),
    Plot("Disturbance torque T_TID (N m)", ("T_TID",)),
    Plot("Sun flux S (W/m²)", ("S",)),
    Plot("Tip deflection v(L) (m)", ("tip",)),
    Plot("Temperature difference ΔT (K)", ("dT",)),
    Plot("Thermal moment M_T (N m)", ("M_T",)),
)
"""The plots in grid order.  They have no legend, which would cover the data of a plot this size: the title names
each series (and its colour where there are two); the event log's title the eclipse markers."""
FLUX_PLOT = PLOTS[2]
ECLIPSE_ENTRY, ECLIPSE_EXIT = FLUX_PLOT.markers
EVENTS = "events"
EVENTS_TITLE = "Eclipse entry ▼ / exit ▲"
"""The event log's title: it also names the markers on every plot."""
HUB, APPENDAGE, REFERENCE, NEEDLE = "spacecraft/hub", "spacecraft/appendage", "spacecraft/reference", \
    "spacecraft/needle"
SUN, SUN_LABEL, SCALE_BAR, OVERLAY = "spacecraft/sun", "spacecraft/sun_label", "spacecraft/scale_bar", \
    "spacecraft/overlay"
HUB_COLOR, APPENDAGE_COLOR, SUN_COLOR = (90, 90, 200), (0, 170, 120), (200, 160, 0)
NEEDLE_COLOR, TEXT_COLOR = (200, 60, 160), (60, 60, 60)
FLUX_HEADROOM = 1.05
"""The flux plot's y axis runs from 0 to FLUX_HEADROOM × S0."""


MARGIN = 0.1
"""A fitted plot's y range extends this fraction of the data's span beyond the data (on a side that is not 0)."""


@dataclass(frozen=True)
class Fit:
    """A plot's y range, fitted to the data it will show."""

    range: tuple[float, float]


def fit(traces, *, floor: float | None = None) -> Fit | None:
    """The y range of a plot of ``traces`` [(t, values), ...] over the whole run.

    The range always holds 0 (a ΔT that settles reads as settled, not as noise zoomed in) and every sample,
    with a :data:`MARGIN` beyond the data; ``floor`` fixes the bottom.  None if there is no finite sample or
    every sample is 0 (the plot says nothing).
    """
    v = np.concatenate([np.asarray(v, dtype=float) for _, v in traces]) if traces else np.empty(0)
    v = v[np.isfinite(v)]
    if v.size == 0 or not np.any(v != 0.0):
        return None
    lo, hi = min(0.0, float(v.min())), max(0.0, float(v.max()))
    span = hi - lo
    lo, hi = lo - (MARGIN * span if lo < 0 else 0.0), hi + (MARGIN * span if hi > 0 else 0.0)
    return Fit((lo if floor is None else floor, hi))


LIVE_HEADROOM = 0.25
"""A live plot's fitted y range reaches this fraction beyond the largest value so far (and the smallest, if < 0)."""


class LiveFit:
    """The y ranges of live plots, fitted as their data grows: 0 to (1 + :data:`LIVE_HEADROOM`) × the largest value
    so far (and as far below 0 as the smallest, if negative).

    A live stream has no data to fit in advance and Rerun's blueprint has no "grow with the data, from 0" axis; the
    mirror sends the blueprint again with the new ranges.  :meth:`update` says when: when the data comes within
    :data:`MARGIN` of a range's end (the maximum grew by more than about 14 % since the last fit), so a ΔT rising to
    its steady state is refitted a few times, and never again once it has settled.

    ``plots`` maps a plot title to the series columns it shows.
    """

    def __init__(self, plots: dict[str, tuple[str, ...]]):
        self.plots = {title: tuple(cols) for title, cols in plots.items()}
        self.extremes = {title: (0.0, 0.0) for title in self.plots}
        self.ranges: dict[str, tuple[float, float]] = {}

    def update(self, series: dict) -> bool:
        """Take a batch's series {column: (t, values)}; True if a range changed (the blueprint must be resent)."""
        changed = False
        for title, cols in self.plots.items():
            chunks = [np.asarray(series[c][1], dtype=float) for c in cols if c in series]
            v = np.concatenate(chunks) if chunks else np.empty(0)
            v = v[np.isfinite(v)]
            if not v.size:
                continue
            lo, hi = self.extremes[title]
            lo, hi = min(lo, float(v.min())), max(hi, float(v.max()))
            self.extremes[title] = lo, hi
            if lo == hi == 0.0:
                continue
            r = self.ranges.get(title)
            if r is None or hi > r[1] / (1.0 + MARGIN) or lo < r[0] / (1.0 + MARGIN):
                self.ranges[title] = ((1.0 + LIVE_HEADROOM) * lo, (1.0 + LIVE_HEADROOM) * hi)
                changed = True
        return changed

    def fits(self) -> dict[str, Fit]:
        """{plot title: Fit} of the plots with data so far."""
        return {title: Fit(r) for title, r in self.ranges.items()}


LIVE_FITTED = ("Temperature difference ΔT (K)", "Thermal moment M_T (N m)")
"""The planar plots whose y range a live run fits as the data grows (:class:`LiveFit`): ΔT and M_T, which settle at
a steady value that Rerun's own fit would zoom into; the others follow their data (the flux: 0 to 1.05 S0)."""


def fits_for(series: dict, S0: float) -> dict[str, Fit]:
    """{plot title: Fit} of the planar plots from a whole run's series {key: (t_ns, values in SI)}."""
    out = {}
    for p in PLOTS:
        traces = [(series[k][0], np.asarray(series[k][1], dtype=float) * BY_KEY[k].factor)
                  for k in p.keys if k in series]
        f = fit(traces, floor=0.0) if p is FLUX_PLOT else fit(traces)
        if f is not None:
            out[p.title] = f
    return out


def whole_run_axis():
    """An independent time axis over the whole run (−∞ … +∞): the plot opens on every sample."""
    import rerun.blueprint as rrb

    return rrb.TimeAxis(link=rrb.components.LinkAxis.Independent, view_range=rrb.TimeRange(
        start=rrb.TimeRangeBoundary.infinite(), end=rrb.TimeRangeBoundary.infinite()))


def linked_axis():
    """The time axis shared by all linked plots: zooming or panning one moves all (Rerun's ``LinkToGlobal``)."""
    import rerun.blueprint as rrb

    return rrb.TimeAxis(link=rrb.components.LinkAxis.LinkToGlobal)


OVERVIEW_TAB, DETAIL_TAB = "Whole run", "Linked zoom"
"""The two tabs of plots: each plot over the whole run (independent axes), and the same plots on one shared axis."""


def rows(views: list, columns: int, name: str):
    """The views in rows of ``columns`` (a Vertical of Horizontals): a short last row is widened, no cell is empty."""
    import rerun.blueprint as rrb

    return rrb.Vertical(*[rrb.Horizontal(*views[i:i + columns]) for i in range(0, len(views), columns)], name=name)


def plot_tabs(make_plot, titles, columns: int):
    """Tabs of the plots: :data:`OVERVIEW_TAB` (open) and :data:`DETAIL_TAB`; ``make_plot(title, axis_x)``."""
    import rerun.blueprint as rrb

    return rrb.Tabs(rows([make_plot(t, whole_run_axis()) for t in titles], columns, OVERVIEW_TAB),
                    rows([make_plot(t, linked_axis()) for t in titles], columns, DETAIL_TAB), active_tab=0)


def event_columns():
    """The event log shows its text only: each line starts with its time (Rerun's time column clipped it)."""
    import rerun.blueprint as rrb
    from rerun.blueprint.encodings import TimelineColumn

    return rrb.TextLogColumns(timeline_columns=[TimelineColumn(TIMELINE, visible=False)], text_log_columns=["Body"])


def blueprint(drawing: Drawing, S0: float, fits: dict[str, Fit] | None = None):
    """The default layout: the spacecraft drawing and the eclipse log on top, the plots below in two tabs.

    Parameters
    ----------
    drawing : Drawing
        Sizes the drawing's view and titles it with the exaggeration factors.
    S0 : float
        Solar constant, W/m²: the flux plot spans 0 to 1.05 S0.
    fits : dict, optional
        {plot title: :class:`Fit`} from the run's data (:func:`fits_for`): the y ranges.
        Without (a live run), the flux plot spans 0 to 1.05 S0 and the others follow their data.
    """
    import rerun.blueprint as rrb

    fits = fits or {}
    x_range, y_range = drawing.bounds()
    by_title = {p.title: p for p in PLOTS}

    def plot(title, axis_x):
        p = by_title[title]
        contents = [f"/{BY_KEY[k].entity}" for k in p.keys] + [f"/{m}" for m in p.markers]
        f = fits.get(title)
        y = f.range if f else ((0.0, FLUX_HEADROOM * S0) if p is FLUX_PLOT else None)
        return rrb.TimeSeriesView(origin="/", contents=contents, name=title,
                                  axis_x=axis_x, axis_y=None if y is None else rrb.ScalarAxis(range=y),
                                  plot_legend=rrb.PlotLegend(visible=False))

    return rrb.Blueprint(
        rrb.Vertical(
            rrb.Horizontal(
                rrb.Spatial2DView(origin="/spacecraft", name=drawing.title(),
                                  visual_bounds=rrb.VisualBounds2D(x_range=x_range, y_range=y_range)),
                rrb.TextLogView(origin=f"/{EVENTS}", name=EVENTS_TITLE,
                                columns=event_columns()),
                column_shares=[5, 2],
            ),
            plot_tabs(plot, [p.title for p in PLOTS], columns=3),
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
