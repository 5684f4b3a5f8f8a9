"""What the Rerun recording of the 3-axis spacecraft holds and how it is laid out.

Time series, one entity per column (SI units unless stated; :func:`series_for`):
``attitude/qw..qz`` (q, B relative to N, scalar first), ``rate/wx..wz`` (ω, B),
``torque/Tx..Tz`` (T = J_sc ω̇ + ω × J_sc ω − u, B), ``momentum/Hx..Hz`` (H, N),
``control/ux..uz`` (u, B); per appendage ``appendages/<name>/tip_x..tip_z``
(B), ``delta_T/<name>`` (a boom's two components ``<name>_1``, ``<name>_2``)
and ``flux/<name>`` (incident flux S).  Derived for the plots
(:mod:`.record3d`): ``pointing/phi_x..z`` (the rotation vector φ of B
relative to a controller's target attitude ``q_ref`` when the caller gives it,
else to its initial attitude, arcsec; the plot's title names which), ``momentum/H_drift``
(|H − H(0)|, N m s: zero with no external torque), ``deflection/<name>``
(the tip deflection along each bending direction, a boom's ``_1``, ``_2``)
and ``flux/S0_nu`` (the sun's flux ν S0, when known).  Eclipse markers
``<group>/eclipse_entry|exit`` on every plot, the text log ``events``, the
per-frame text ``overlay``.

The 3-D drawing under ``world`` (frame N): ``world/N`` (inertial axes),
``world/sun`` (the sunlight arrow, pointing from the sun at the spacecraft,
hidden in eclipse), ``world/ghost`` (a ghost body triad whose rotation from the
initial attitude is magnified by the attitude factor) and ``world/body``,
whose transform is the attitude q, holding the hub box ``world/body/hub``, the
body axes ``world/body/axes``, the deflected appendages ``world/body/<name>``
(panels also as surfaces ``world/body/<name>/surface`` and ``surface_back``, the
+n and −n faces, the sunlit one in the appendage's colour), their undeformed
ghosts ``world/body/<name>/undeformed``, their names ``world/body/<name>/label``
(beyond the tip); the scale bar ``world/scale_bar``
(:mod:`thermal_attitude.viz.spacecraft3d`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .blueprint import AGGREGATION, EVENTS, EVENTS_TITLE, TIMELINE, event_columns, fit, plot_tabs
from .spacecraft3d import FOV_Y, Scene3D, eye_distance

STATE_GROUPS = (
    ("attitude", ("qw", "qx", "qy", "qz")),
    ("rate", ("wx", "wy", "wz")),
    ("torque", ("Tx", "Ty", "Tz")),
    ("momentum", ("Hx", "Hy", "Hz")),
    ("control", ("ux", "uy", "uz")),
)
"""The spacecraft's logged columns: entity folder, columns."""
AXIS_COLORS = {"w": (120, 120, 120), "x": (220, 50, 50), "y": (40, 160, 60), "z": (40, 90, 220)}
APPENDAGE_COLORS = ((0, 170, 120), (230, 120, 20), (140, 60, 200), (0, 140, 200), (200, 60, 120), (120, 120, 0))
XYZ, AS_DRAWN = "x y z = R G B", "colours as in 3-D"
"""How the plot titles name the colours of a vector's components and of the appendages (as labelled in the 3-D
view; a boom's second direction darker).  The plots have no legend, which would cover their data at this size; a
title fits a plot at 1400 px (at most :data:`TITLE_CHARS` characters)."""
TITLE_CHARS = 48
WORLD, BODY, SUN3D, N_AXES = "world", "world/body", "world/sun", "world/N"
HUB3D, B_AXES, GHOST, GHOST_AXES = "world/body/hub", "world/body/axes", "world/ghost", "world/ghost/axes"
SCALE_BAR3D, OVERLAY3D = "world/scale_bar", "overlay"
HUB3D_COLOR, SUN3D_COLOR, GHOST_COLOR = (90, 90, 200), (230, 180, 0), (200, 60, 160)
NU_COLOR = (120, 120, 120)
VIEW_ASPECT = 0.9
"""Width/height of the 3-D view in the layout at 1400 × 900 px (the camera is fitted to it)."""
EYE_DIRECTION = np.array([1.0, -0.35, 0.5]) / np.linalg.norm([1.0, -0.35, 0.5])
"""From where the default camera looks at the hub centre (N): appendages along ±B2 spread left and right, seen
from above so that a panel's surface shows."""


def appendage_entity(name: str) -> str:
    """Entity of appendage ``name`` in the 3-D drawing."""
    return f"{BODY}/{name}"


FACE_GAP = 0.002
"""A panel's two faces are drawn this fraction of the extent apart along ±n."""


LABEL_REACH = 1.06
"""An appendage's name is drawn at this fraction of its length along its axis (beyond the undeformed tip)."""


def label_entity(name: str) -> str:
    """The point that carries appendage ``name``'s label, beyond its tip."""
    return f"{BODY}/{name}/label"


def panel_entity(name: str, side: int) -> str:
    """The surface of panel ``name`` on its +n (side 1) or −n (side −1) face."""
    return f"{BODY}/{name}/surface" if side > 0 else f"{BODY}/{name}/surface_back"


def unlit_color(i: int) -> tuple[int, int, int]:
    """The colour of panel i's face in shadow."""
    return tuple(int(0.3 * v + 40) for v in APPENDAGE_COLORS[i % len(APPENDAGE_COLORS)])


def appendage_color(i: int, shade: int = 0) -> tuple[int, int, int]:
    """Colour of appendage i (drawing and its series); ``shade`` 1 is a darker variant (a boom's 2nd direction)."""
    c = APPENDAGE_COLORS[i % len(APPENDAGE_COLORS)]
    return c if shade == 0 else tuple(int(0.55 * v) for v in c)


@dataclass(frozen=True)
class Series3:
    """One logged column: its column name, entity, legend name and colour."""

    column: str
    entity: str
    name: str
    color: tuple[int, int, int]


@dataclass(frozen=True)
class Plot3:
    """One time-series view: title, entity folder (its markers live there) and the columns it shows."""

    title: str
    group: str
    columns: tuple[str, ...]

    @property
    def markers(self) -> tuple[str, str]:
        return f"{self.group}/eclipse_entry", f"{self.group}/eclipse_exit"


def series_for(scene: Scene3D, columns) -> tuple[Series3, ...]:
    """The logged series among ``columns`` (a 3-axis run's columns and the derived ones), in plot order."""
    have, out = set(columns), []
    for group, cols in STATE_GROUPS:
        out += [Series3(c, f"{group}/{c}", c, AXIS_COLORS[c[-1]]) for c in cols if c in have]
    out += [Series3(f"phi_{a}", f"pointing/phi_{a}", f"φ{a} (arcsec)", AXIS_COLORS[a]) for a in "xyz"
            if f"phi_{a}" in have]
    out += [Series3("H_drift", "momentum/H_drift", "|H − H₀| (N m s)", AXIS_COLORS["w"])] if "H_drift" in have else []
    out += [Series3("S0_nu", "flux/S0_nu", "sun ν S0 (W/m²)", NU_COLOR)] if "S0_nu" in have else []
    for i, a in enumerate(scene.appendages):
        n = a.name
        out += [Series3(f"{n}.tip_{c}", f"appendages/{n}/tip_{c}", f"{n} tip {c} (m)", AXIS_COLORS[c])
                for c in "xyz" if f"{n}.tip_{c}" in have]
        out += [Series3(f"{n}.w{s}", f"deflection/{n}{s}", f"{n}{s} (m)", appendage_color(i, j))
                for j, s in enumerate(a.suffixes) if f"{n}.w{s}" in have]
        dT = (f"{n}.dT",) if len(a.suffixes) == 1 else tuple(f"{n}.dT{s}" for s in a.suffixes)
        out += [Series3(c, f"delta_T/{n}{c[len(n) + 3:]}", f"{n} ΔT{c[len(n) + 3:]} (K)", appendage_color(i, j))
                for j, c in enumerate(dT) if c in have]
        out += [Series3(f"{n}.S", f"flux/{n}", f"{n} S (W/m²)", appendage_color(i))] if f"{n}.S" in have else []
    return tuple(out)


def pointing_title(scene: Scene3D) -> str:
    """The pointing-error plot's title, naming the attitude it is measured from (``q_ref`` or ``q(0)``)."""
    return f"Pointing error vs {scene.reference} (arcsec): {XYZ}"


def plots_for(scene: Scene3D, columns) -> list[Plot3]:
    """The time-series views of a run with ``columns``: pointing, ω, T, deflections, ΔT, S, |H| drift, u."""
    have = set(columns)
    names = scene.names
    bending = [f"{a.name}.w{s}" for a in scene.appendages for s in a.suffixes]
    dT = [c for n in names for c in (f"{n}.dT", f"{n}.dT_1", f"{n}.dT_2")]
    plots = [Plot3(pointing_title(scene), "pointing", ("phi_x", "phi_y", "phi_z")),
             Plot3(f"Body rate ω (rad/s): {XYZ}", "rate", ("wx", "wy", "wz")),
             Plot3(f"Disturbance torque T (N m): {XYZ}", "torque", ("Tx", "Ty", "Tz")),
             Plot3(f"Tip deflection ⟂ axis (m), {AS_DRAWN}", "deflection", tuple(bending)),
             Plot3(f"ΔT (K), {AS_DRAWN}", "delta_T", tuple(dT)),
             Plot3(f"Flux S (W/m²), {AS_DRAWN}; ν S0 grey", "flux", ("S0_nu", *(f"{n}.S" for n in names))),
             Plot3("Momentum drift |H − H₀| (N m s)", "momentum", ("H_drift",)),
             Plot3(f"Control torque u (N m): {XYZ}", "control", ("ux", "uy", "uz"))]
    return [Plot3(p.title, p.group, tuple(c for c in p.columns if c in have)) for p in plots
            if any(c in have for c in p.columns)]


@dataclass(frozen=True)
class Fits3D:
    """What a recorded run tells the layout: each plot's y range (None: only zeros, left out) and the farthest
    drawn point from the hub centre, m (the camera is fitted to it)."""

    plots: dict
    reach: float | None = None


def live_fitted(scene: Scene3D, columns) -> dict[str, tuple[str, ...]]:
    """{title: columns} of the 3-axis plots a live run fits as the data grows (:class:`~.blueprint.LiveFit`): ΔT,
    which settles at a steady value that Rerun's own fit would zoom into."""
    return {p.title: p.columns for p in plots_for(scene, columns) if p.group == "delta_T"}


def fits3d(scene: Scene3D, batch) -> Fits3D:
    """The :class:`Fits3D` of a whole run's :class:`~.record3d.Batch3D`."""
    plots = {}
    for p in plots_for(scene, batch.series):
        traces = [batch.series[c] for c in p.columns]
        plots[p.title] = fit(traces, floor=0.0) if p.group == "flux" else fit(traces)
    reach = None
    if batch.frames is not None and batch.frames.deflection:
        reach = max(float(np.linalg.norm(scene.drawn(i, batch.frames.deflection[a.name]), axis=-1).max())
                    for i, a in enumerate(scene.appendages) if a.name in batch.frames.deflection)
    return Fits3D(plots, reach)


def eye_position(scene: Scene3D, reach: float | None = None) -> list[float]:
    """The default camera position in N, m: along :data:`EYE_DIRECTION`, at the distance that fits the drawing
    (everything within ``reach`` of the hub centre, default :meth:`Scene3D.radius`) into the view."""
    return (eye_distance(scene.radius(reach), VIEW_ASPECT, FOV_Y) * EYE_DIRECTION).tolist()


def blueprint3d(scene: Scene3D, columns, fits: Fits3D | None = None):
    """The 3-D view, the frame's text and the event log left; the plots right in two tabs of two columns.

    ``fits`` (from a recorded run, or a live run's ranges so far): y ranges and the camera's reach; a plot whose
    fit is None (only zeros, e.g. u of an open-loop run) is left out, one without a fit follows its data.
    """
    import rerun.blueprint as rrb

    eye = rrb.EyeControls3D(position=eye_position(scene, None if fits is None else fits.reach),
                            look_target=[0.0, 0.0, 0.0], eye_up=[0.0, 0.0, 1.0])
    plots = [p for p in plots_for(scene, columns)
             if fits is None or p.title not in fits.plots or fits.plots[p.title] is not None]
    by_title = {p.title: p for p in plots}
    by_column = {s.column: s for s in series_for(scene, columns)}

    def plot(title, axis_x):
        p = by_title[title]
        f = None if fits is None else fits.plots.get(title)
        contents = [f"/{by_column[c].entity}" for c in p.columns] + [f"/{m}" for m in p.markers]
        return rrb.TimeSeriesView(origin="/", contents=contents, name=title, axis_x=axis_x,
                                  axis_y=None if f is None else rrb.ScalarAxis(range=f.range),
                                  plot_legend=rrb.PlotLegend(visible=False))

    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial3DView(origin=f"/{WORLD}", name=scene.title(), eye_controls=eye),
                rrb.Horizontal(
                    rrb.TextDocumentView(origin=f"/{OVERLAY3D}", name="At the time cursor"),
                    rrb.TextLogView(origin=f"/{EVENTS}", name=EVENTS_TITLE, columns=event_columns()),
                ),
                row_shares=[3, 1.2],
            ),
            plot_tabs(plot, [p.title for p in plots], columns=2),
            column_shares=[2, 3],
        ),
        rrb.TimePanel(timeline=TIMELINE, state="collapsed"),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
    )


def send_static3d(rec, scene: Scene3D, series, plots) -> None:
    """Series styles, markers, the hub box, body, ghost and inertial axes, appendage styles (static, sent once)."""
    import rerun as rr

    from .drawing import nice_length

    for s in series:
        rec.log(s.entity, rr.SeriesLines(colors=[s.color], names=[s.name], widths=[1.5],
                                         aggregation_policy=AGGREGATION), static=True)
    for p in plots:
        entry, exit_ = p.markers
        rec.log(entry, rr.SeriesPoints(colors=[(40, 40, 40)], names=["eclipse entry"], markers=["down"],
                                       marker_sizes=[6.0]), static=True)
        rec.log(exit_, rr.SeriesPoints(colors=[(230, 170, 0)], names=["eclipse exit"], markers=["up"],
                                       marker_sizes=[6.0]), static=True)
    E = scene.extent
    rec.log(WORLD, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    rec.log(HUB3D, rr.Boxes3D(half_sizes=[scene.hub_half_size], colors=[HUB3D_COLOR]), static=True)
    axes = 0.6 * E * np.eye(3)
    rec.log(B_AXES, rr.Arrows3D(vectors=axes, colors=[AXIS_COLORS[a] for a in "xyz"], labels=["B1", "B2", "B3"]),
            static=True)
    k = scene.attitude_scale
    rec.log(GHOST_AXES, rr.Arrows3D(vectors=1.1 * E * np.eye(3), colors=[GHOST_COLOR] * 3, radii=[0.004 * E],
                                    labels=[f"ghost B1: rotation ×{k:g}", "", ""]), static=True)
    rec.log(N_AXES, rr.Arrows3D(vectors=0.9 * E * np.eye(3), colors=[(170, 170, 170)] * 3), static=True)  # title
    for i, a in enumerate(scene.appendages):
        entity = appendage_entity(a.name)
        rec.log(entity, rr.LineStrips3D.from_fields(colors=[appendage_color(i)], radii=[0.006 * E]), static=True)
        # the name beyond the tip: at mid-span (Rerun's place for a strip's label) a wing along ±B2 put its name on
        # the B2 axis label
        rec.log(label_entity(a.name), rr.Points3D([a.root + LABEL_REACH * a.L * a.axis], radii=[1e-4 * E],
                                                  colors=[appendage_color(i)], labels=[a.name], show_labels=True),
                static=True)
        x = a.stations()
        rec.log(f"{entity}/undeformed", rr.LineStrips3D([a.root + x[[0, -1], None] * a.axis],
                                                        colors=[(190, 190, 190, 150)], radii=[0.003 * E]), static=True)
        if a.kind == "panel":
            n = x.size
            tri = [(2 * j, 2 * j + 1, 2 * j + 2) for j in range(n - 1)] + \
                  [(2 * j + 1, 2 * j + 3, 2 * j + 2) for j in range(n - 1)]
            for side in (1, -1):
                rec.log(panel_entity(a.name, side), rr.Mesh3D.from_fields(triangle_indices=tri), static=True)
    length = nice_length(0.25 * E)
    start = np.array([0.0, -0.5 * E - length, -0.45 * E])  # in N, below and left of the hub, clear of the labels
    rec.log(SCALE_BAR3D, rr.LineStrips3D([[start, start + [0.0, length, 0.0]]], colors=[(60, 60, 60)],
                                         radii=[0.004 * E], labels=[f"{length:g} m (a deflection of "
                                                                    f"{length / scene.scale:.3g} m draws this long)"],
                                         show_labels=True), static=True)
    rec.log(SUN3D, rr.Arrows3D.from_fields(colors=[SUN3D_COLOR], labels=["sunlight"], show_labels=True),
            static=True)
