"""What the Rerun recording of the 3-axis spacecraft holds and how it is laid out.

Time series, one entity per output column (SI units; :func:`entity_of`):
``attitude/qw..qz`` (q, B relative to N, scalar first), ``rate/wx..wz`` (ω, B),
``torque/Tx..Tz`` (T = J_sc ω̇ + ω × J_sc ω − u, B), ``momentum/Hx..Hz`` (H, N),
``control/ux..uz`` (u, B); per appendage ``appendages/<name>/tip_x..tip_z``
(B), ``delta_T/<name>`` (a boom's two components ``<name>_1``, ``<name>_2``)
and ``flux/<name>`` (incident flux S).

The 3-D drawing under ``world`` (frame N): ``world/N`` (inertial axes),
``world/sun`` (the sunlight arrow, pointing from the sun at the spacecraft),
and ``world/body``, whose transform is the attitude q, holding the hub box
``world/body/hub``, the body axes ``world/body/axes`` and the deflected
appendages ``world/body/<name>`` (:mod:`thermal_attitude.viz.spacecraft3d`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .blueprint import AGGREGATION, TIMELINE
from .spacecraft3d import Scene3D

STATE_GROUPS = (
    ("attitude", "Attitude quaternion q (B in N)", ("qw", "qx", "qy", "qz")),
    ("rate", "Body rate ω (rad/s, B)", ("wx", "wy", "wz")),
    ("torque", "Disturbance torque T (N m, B)", ("Tx", "Ty", "Tz")),
    ("momentum", "Angular momentum H (N m s, N)", ("Hx", "Hy", "Hz")),
    ("control", "Control torque u (N m, B)", ("ux", "uy", "uz")),
)
"""The spacecraft's plots: entity folder, title, columns."""
AXIS_COLORS = {"w": (120, 120, 120), "x": (220, 50, 50), "y": (40, 160, 60), "z": (40, 90, 220)}
APPENDAGE_COLORS = ((0, 170, 120), (230, 120, 20), (140, 60, 200), (0, 140, 200), (200, 60, 120), (120, 120, 0))
WORLD, BODY, SUN3D, N_AXES = "world", "world/body", "world/sun", "world/N"
HUB3D, B_AXES = "world/body/hub", "world/body/axes"
HUB3D_COLOR, SUN3D_COLOR = (90, 90, 200), (230, 180, 0)


def appendage_entity(name: str) -> str:
    """Entity of appendage ``name`` in the 3-D drawing."""
    return f"{BODY}/{name}"


def appendage_color(i: int) -> tuple[int, int, int]:
    """Colour of appendage i (drawing and its series)."""
    return APPENDAGE_COLORS[i % len(APPENDAGE_COLORS)]


@dataclass(frozen=True)
class Series3:
    """One plotted column: its column name, entity, legend name and colour."""

    column: str
    entity: str
    name: str
    color: tuple[int, int, int]


def series_for(scene: Scene3D, columns) -> tuple[Series3, ...]:
    """The plotted series among ``columns`` (the output columns of a 3-axis run), in plot order."""
    have, out = set(columns), []
    for group, _, cols in STATE_GROUPS:
        out += [Series3(c, f"{group}/{c}", c, AXIS_COLORS[c[-1]]) for c in cols if c in have]
    for i, n in enumerate(scene.names):
        out += [Series3(f"{n}.tip_{a}", f"appendages/{n}/tip_{a}", f"{n} tip {a} (m)", AXIS_COLORS[a])
                for a in "xyz" if f"{n}.tip_{a}" in have]
        out += [Series3(c, f"delta_T/{n}{c[len(n) + 3:]}", f"{n} ΔT{c[len(n) + 3:]} (K)", appendage_color(i))
                for c in (f"{n}.dT", f"{n}.dT_1", f"{n}.dT_2") if c in have]
        out += [Series3(f"{n}.S", f"flux/{n}", f"{n} S (W/m²)", appendage_color(i))] if f"{n}.S" in have else []
    return tuple(out)


def plots_for(scene: Scene3D) -> list[tuple[str, list[str]]]:
    """(title, entity queries) of every time-series view: per axis group, per appendage, ΔT and S of all."""
    plots = [(title, [f"/{group}/**"]) for group, title, _ in STATE_GROUPS]
    plots += [(f"Tip deflection of {n} (m, B)", [f"/appendages/{n}/**"]) for n in scene.names]
    plots += [("Temperature difference ΔT per appendage (K)", ["/delta_T/**"]),
              ("Incident flux S per appendage (W/m²)", ["/flux/**"])]
    return plots


EYE_DIRECTION = np.array([1.0, -0.35, 0.3]) / np.linalg.norm([1.0, -0.35, 0.3])
EYE_DISTANCE = 2.6
"""The camera looks at the hub centre from EYE_DISTANCE × the spacecraft's extent along EYE_DIRECTION (in N)."""


def eye_position(scene: Scene3D) -> list[float]:
    """The default camera position in N, m."""
    return (EYE_DISTANCE * scene.extent * EYE_DIRECTION).tolist()


def blueprint3d(scene: Scene3D):
    """The 3-D view of the spacecraft left, the linked time series right (3 columns)."""
    import rerun.blueprint as rrb

    axis = rrb.TimeAxis(link=rrb.components.LinkAxis.LinkToGlobal)
    views = [rrb.TimeSeriesView(origin="/", contents=contents, name=title, axis_x=axis,
                                plot_legend=rrb.PlotLegend(corner="RightBottom"))
             for title, contents in plots_for(scene)]
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(origin=f"/{WORLD}", name=scene.title(), eye_controls=rrb.EyeControls3D(
                position=eye_position(scene), look_target=[0.0, 0.0, 0.0], eye_up=[0.0, 0.0, 1.0])),
            rrb.Grid(*views, grid_columns=3),
            column_shares=[2, 3],
        ),
        rrb.TimePanel(timeline=TIMELINE, state="collapsed"),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
    )


def send_static3d(rec, scene: Scene3D, series) -> None:
    """Series styles, the hub box, body and inertial axes, appendage colours (static, sent once)."""
    import rerun as rr

    for s in series:
        rec.log(s.entity, rr.SeriesLines(colors=[s.color], names=[s.name], widths=[1.5],
                                         aggregation_policy=AGGREGATION), static=True)
    E = scene.extent
    rec.log(WORLD, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    rec.log(HUB3D, rr.Boxes3D(half_sizes=[scene.hub_half_size], colors=[HUB3D_COLOR], labels=["hub"]), static=True)
    axes = 0.6 * E * np.eye(3)
    rec.log(B_AXES, rr.Arrows3D(vectors=axes, colors=[AXIS_COLORS[a] for a in "xyz"], labels=["B1", "B2", "B3"]),
            static=True)
    rec.log(N_AXES, rr.Arrows3D(vectors=0.9 * E * np.eye(3), colors=[(170, 170, 170)] * 3,
                                labels=["N1", "N2", "N3"]), static=True)
    for i, a in enumerate(scene.appendages):
        rec.log(appendage_entity(a.name), rr.LineStrips3D.from_fields(colors=[appendage_color(i)],
                                                                       radii=[0.006 * E], labels=[a.name],
                                                                       show_labels=True), static=True)
    rec.log(SUN3D, rr.Arrows3D.from_fields(colors=[SUN3D_COLOR], labels=["sunlight"], show_labels=True),
            static=True)

