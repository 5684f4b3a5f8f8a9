"""The 3-axis spacecraft drawn in 3-D: geometry only (numpy), no Rerun calls.

The body frame B moves with the attitude quaternion q (B relative to N); in B
the hub is a box and appendage k runs from its root r_k along its axis a_k,
deflected by ``scale`` × w_k(x) (Eq 14 and 17 in each bending direction,
summed over the directions in B).  Rigid motion is drawn true; only the
deflections are exaggerated, and the factor is stated on the view.  A ghost
body triad shows the attitude relative to the start, its rotation magnified
by ``attitude_scale`` (:func:`exaggerated_attitude`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

DEFAULT_SCALE_3D = 10.0
"""Exaggeration of the appendage deflections in the 3-D view (a 0.2 m wing-tip deflection draws as 2 m on 7.5 m)."""
POINTS_3D = 17
"""Stations along each appendage at which the 3-D drawing samples its deflection."""


ARCSEC = 180.0 / math.pi * 3600.0
"""Arcseconds per radian."""
PANEL_WIDTH_FRACTION = 0.2
"""A panel whose width cannot be derived (:func:`panel_width_of`: a generic thermal model) is drawn as a surface
this fraction of its length wide (nominal)."""
FACE_DENSITY = 2700.0
"""Facesheet density (kg/m³) for the width of a honeycomb panel whose thermal model has none (the lag model): the
finite-difference panel's default ``thermal.rho_face``, 6061-T6 aluminium."""
DEFAULT_ATTITUDE_SCALE_3D = 50.0
"""Exaggeration of the rotation on the ghost body triad (the planar view's ×50 attitude needle, generalised)."""
FOV_Y = math.radians(55.0)
"""Rerun's default vertical field of view of a 3-D view's eye."""


@dataclass(frozen=True)
class Appendage3D:
    """One appendage as drawn: its name, kind, root r and axis a (B), length L, and the model's geometry.

    ``geo`` is the :class:`~thermal_attitude.model.spacecraft.geometry.AppendageGeometry` (bending directions,
    modes, EI) and ``c_M`` the thermal moment per unit ΔT of each bending direction (M_T = c_M ΔT).
    """

    name: str
    kind: str
    root: np.ndarray
    axis: np.ndarray
    L: float
    geo: object = None
    c_M: tuple[float, ...] = ()
    width: float | None = None
    """A panel's width, m, derived from its mass and layers (:func:`panel_width_of`); None: not known."""

    def stations(self, n: int = POINTS_3D) -> np.ndarray:
        """Stations x (m from the root) at which the drawing samples the appendage."""
        return np.linspace(0.0, self.L, n)

    @property
    def directions(self) -> np.ndarray:
        """Unit bending directions b_d (n_dir, 3) in B: a panel's normal; a boom's n and a × n."""
        return np.asarray(self.geo.directions, dtype=float)

    @property
    def suffixes(self) -> tuple[str, ...]:
        """Column suffix of each bending direction (``""``; a boom ``"_1"``, ``"_2"``)."""
        return ("",) if len(self.directions) == 1 else tuple(f"_{j + 1}" for j in range(len(self.directions)))

    @property
    def chord(self) -> np.ndarray:
        """A panel's in-plane direction across its width, a × n (B)."""
        return np.cross(self.axis, self.directions[0])


@dataclass(frozen=True)
class Scene3D:
    """The appendages, the hub box, the deflection factor and the attitude factor of the 3-D drawing."""

    appendages: tuple[Appendage3D, ...]
    hub_half_size: np.ndarray
    scale: float = DEFAULT_SCALE_3D
    attitude_scale: float = DEFAULT_ATTITUDE_SCALE_3D
    q_ref: tuple[float, float, float, float] | None = None
    """The attitude the pointing error is measured from (a controller's target, unit, scalar first); None: the
    run's first attitude q(0)."""

    @property
    def reference(self) -> str:
        """How the plots name the attitude the pointing error is measured from: ``q_ref`` or ``q(0)``."""
        return "q(0)" if self.q_ref is None else "q_ref"

    @property
    def names(self) -> tuple[str, ...]:
        """Appendage names, in output order."""
        return tuple(a.name for a in self.appendages)

    @property
    def extent(self) -> float:
        """The largest distance of an undeformed tip from the hub centre, m (sizes arrows and axes)."""
        tips = [np.linalg.norm(a.root + a.L * a.axis) for a in self.appendages]
        return float(max(tips, default=float(np.max(self.hub_half_size))))

    def polyline(self, i: int, x, w) -> np.ndarray:
        """Points (K, n, 3) in B of appendage i deflected by w (K, n, 3) at stations x (n,), exaggerated."""
        a = self.appendages[i]
        base = a.root + np.asarray(x, dtype=float)[:, None] * a.axis
        return base[None] + self.scale * np.asarray(w, dtype=float)

    def panel_width(self, i: int) -> float:
        """The drawn width of panel i, m: its own (:func:`panel_width_of`), else nominal
        (:data:`PANEL_WIDTH_FRACTION` of its length)."""
        a = self.appendages[i]
        return PANEL_WIDTH_FRACTION * a.L if a.width is None else a.width

    def panel_surface(self, i: int, x, w) -> np.ndarray:
        """Vertices (K, 2n, 3) in B of panel i as a strip of its drawn width along the deflected centreline.

        Vertex 2j is the centreline point j − half the width along the chord a × n, vertex 2j + 1 + half.
        """
        line = self.polyline(i, x, w)
        half = 0.5 * self.panel_width(i) * self.appendages[i].chord
        return np.stack((line - half, line + half), axis=2).reshape(line.shape[0], -1, 3)

    def drawn(self, i: int, w) -> np.ndarray:
        """Every point drawn for appendage i deflected by w (K, n, 3): its centreline and, a panel, its surface."""
        x = self.appendages[i].stations()
        line = self.polyline(i, x, w)
        return np.concatenate((line, self.panel_surface(i, x, w)), axis=1) if self.appendages[i].kind == "panel" \
            else line

    def radius(self, reach: float | None = None) -> float:
        """Radius about the hub centre of everything drawn: the appendages out to ``reach`` (default: deflected by
        5 % of L), the axes and the sun arrow (1.25 × :attr:`extent`)."""
        if reach is None:
            reach = max((np.linalg.norm(a.root + a.L * a.axis) + self.scale * 0.05 * a.L
                         + (0.5 * self.panel_width(i) if a.kind == "panel" else 0.0)
                         for i, a in enumerate(self.appendages)), default=0.0)
        return float(max(1.25 * self.extent, reach))

    def title(self) -> str:
        """View title that states the exaggerations."""
        return f"Spacecraft in N (grey axes): bending ×{self.scale:g}, ghost B rotation ×{self.attitude_scale:g}"


def eye_distance(radius: float, aspect: float, fov_y: float = FOV_Y) -> float:
    """Distance from which a sphere of ``radius`` fills a view of width/height ``aspect`` (vertical fov ``fov_y``)."""
    fov_x = 2.0 * math.atan(aspect * math.tan(0.5 * fov_y))
    return radius / math.sin(0.5 * min(fov_x, fov_y))


def panel_width_of(geo, thermal) -> float | None:
    """The width b of a honeycomb panel, m: its mass per unit length over its mass per unit area,
    b = ρA / (2 ρ_f t_f + ρ t_core) (two facesheets and the core).

    The physics uses no width (ρA, EI and c_M are the whole panel's), so this is for the drawing only.  ρ is the
    core density and t_core, t_face the thicknesses of the thermal model; ρ_f its facesheet density where it has
    one (the finite-difference panel), else :data:`FACE_DENSITY`.  None for a model without layers (generic) or a
    width that is not a positive number.  The two_wing wings: 1.77 / (2 · 2700 · 0.254e-3 + 36.8 · 9.525e-3) =
    1.03 m (the paper's panel is 7.5 m × 1.0 m).
    """
    t_core, t_face, rho = (getattr(thermal, k, None) for k in ("t_core", "t_face", "rho"))
    if t_core is None or t_face is None or rho is None:
        return None
    areal = 2.0 * float(getattr(thermal, "rho_face", FACE_DENSITY)) * t_face + rho * t_core
    b = float(geo.app.rhoA) / areal if areal > 0.0 else math.nan
    return b if math.isfinite(b) and b > 0.0 else None


def hub_half_size(roots) -> np.ndarray:
    """Half sizes of the hub box: per body axis the largest |root| component, at least a third of the largest."""
    r = np.abs(np.atleast_2d(np.asarray(roots, dtype=float)))
    half = r.max(axis=0) if r.size else np.ones(3)
    floor = max(float(half.max()), 1e-3) / 3.0
    return np.maximum(half, floor)


def scene_for(model, scale: float = DEFAULT_SCALE_3D, attitude_scale: float = DEFAULT_ATTITUDE_SCALE_3D,
              q_ref=None) -> Scene3D:
    """The scene of a :class:`~thermal_attitude.model.spacecraft.dynamics.SpacecraftModel`.

    ``q_ref`` (w, x, y, z): the target attitude of a controller (the pd_controller's ``q_ref``), from which the
    pointing error is measured; normalised by the plant's quaternion rule (ValueError beyond it).  None: from the
    first attitude of the run.
    """
    if q_ref is not None:
        from ..model.spacecraft.config import unit_quaternion

        q_ref = tuple(float(c) for c in unit_quaternion("q_ref", q_ref))
    for name, value in (("scale", scale), ("attitude_scale", attitude_scale)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    apps = tuple(Appendage3D(g.name, g.kind, np.asarray(g.root, dtype=float), np.asarray(g.axis, dtype=float),
                             float(g.app.L), g, tuple(float(c) for c in model.c_M[model.layout.dirs[i]]),
                             panel_width_of(g, model.thermals[i]) if g.kind == "panel" else None)
                 for i, g in enumerate(model.appendages))
    return Scene3D(apps, hub_half_size([a.root for a in apps]), float(scale), float(attitude_scale), q_ref)


def quat_multiply(p, q) -> np.ndarray:
    """Hamilton products p ⊗ q of quaternions (..., 4), scalar first."""
    p, q = np.asarray(p, dtype=float), np.asarray(q, dtype=float)
    pw, pv, qw, qv = p[..., :1], p[..., 1:], q[..., :1], q[..., 1:]
    return np.concatenate((pw * qw - np.sum(pv * qv, axis=-1, keepdims=True),
                           pw * qv + qw * pv + np.cross(pv, qv)), axis=-1)


def rotation_vector(q0, q) -> np.ndarray:
    """φ (K, 3), rad: the rotation of B at q (K, 4) relative to B at q0 (4,), in B at q0 (q = q0 ⊗ exp(φ/2)).

    φ = 2 atan2(|v|, w) v/|v| of q_e = q0ᴴ ⊗ q (the short way round), ≈ 2 vec(q_e) for small angles.
    """
    q0 = np.asarray(q0, dtype=float) * np.array([1.0, -1.0, -1.0, -1.0])
    qe = quat_multiply(q0, np.atleast_2d(q))
    qe = np.where(qe[:, :1] < 0.0, -qe, qe)
    v = qe[:, 1:]
    n = np.linalg.norm(v, axis=1, keepdims=True)
    angle = 2.0 * np.arctan2(n, qe[:, :1])
    return np.where(n > 0.0, angle * v / np.where(n > 0.0, n, 1.0), 2.0 * v)


def exaggerated_attitude(q0, phi, k: float) -> np.ndarray:
    """q0 ⊗ exp(k φ/2): the attitude rotated from q0 by k × the rotation φ (K, 3) (the ghost triad), (K, 4)."""
    phi = k * np.atleast_2d(np.asarray(phi, dtype=float))
    angle = np.linalg.norm(phi, axis=1, keepdims=True)
    axis = np.where(angle > 0.0, phi / np.where(angle > 0.0, angle, 1.0), 0.0)
    qe = np.hstack((np.cos(0.5 * angle), np.sin(0.5 * angle) * axis))
    return quat_multiply(np.asarray(q0, dtype=float), qe)


def shape_of(a: Appendage3D, x, bending: np.ndarray, dT: np.ndarray, x_st=None) -> np.ndarray:
    """Deflection w(x) (K, n, 3) in B: the model's quasistatic + modal shape (Eq 14, 17) in each bending direction.

    ``bending`` (K, n_dir, m) holds the deflections along each b_d at stations ``x_st`` (m,) (default: the tip
    alone) and ``dT`` (K, n_dir) the ΔT of each direction: w_d = −c_M ΔT_d x²/(2EI) + Σ q_n φ_n(x), the modal
    amplitudes fitted to the stations (:func:`~thermal_attitude.viz.drawing.shape_from_stations`; exact for as
    many modes as stations).
    """
    from .drawing import shape_from_stations

    x_st = np.array([a.L]) if x_st is None else np.asarray(x_st, dtype=float)
    bending, dT = np.asarray(bending, dtype=float), np.asarray(dT, dtype=float)
    w = np.zeros((bending.shape[0], np.size(x), 3))
    for d, b in enumerate(a.directions):
        w_d = shape_from_stations(x_st, bending[:, d, :], x, model=a.geo, M_T=a.c_M[d] * dT[:, d])
        w += w_d[:, :, None] * b
    return w


class ShapeSampler3D:
    """Deflections of every appendage at fixed stations as one matrix product with the state z.

    Uses the model's linear deflection maps (:meth:`SpacecraftModel.deflection_map`), built once.
    """

    def __init__(self, model, n: int = POINTS_3D):
        self.model = model
        self.x = {g.name: np.linspace(0.0, g.app.L, n) for g in model.appendages}
        self._maps = [model.deflection_map(i, self.x[g.name]).reshape(-1, model.n_state).T
                      for i, g in enumerate(model.appendages)]
        self._n = n

    def __call__(self, z) -> dict[str, np.ndarray]:
        """{name: w (n, 3)} in B, m, for state z."""
        z = np.asarray(z, dtype=float)
        return {g.name: (z @ Y).reshape(self._n, 3) for g, Y in zip(self.model.appendages, self._maps, strict=True)}
