"""The 3-axis spacecraft drawn in 3-D: geometry only (numpy), no Rerun calls.

The body frame B moves with the attitude quaternion q (B relative to N); in B
the hub is a box and appendage k runs from its root r_k along its axis a_k,
deflected by ``scale`` × w_k(x) (Eq 14 and 17 in each bending direction,
summed over the directions in B).  Rigid motion is drawn true; only the
deflections are exaggerated, and the factor is stated on the view.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

DEFAULT_SCALE_3D = 10.0
"""Exaggeration of the appendage deflections in the 3-D view (a 0.2 m wing-tip deflection draws as 2 m on 7.5 m)."""
POINTS_3D = 17
"""Stations along each appendage at which the 3-D drawing samples its deflection."""


@dataclass(frozen=True)
class Appendage3D:
    """One appendage as drawn: its name, kind, root r and axis a (B) and length L."""

    name: str
    kind: str
    root: np.ndarray
    axis: np.ndarray
    L: float

    def stations(self, n: int = POINTS_3D) -> np.ndarray:
        """Stations x (m from the root) at which the drawing samples the appendage."""
        return np.linspace(0.0, self.L, n)


@dataclass(frozen=True)
class Scene3D:
    """The appendages, the hub box and the deflection factor of the 3-D drawing."""

    appendages: tuple[Appendage3D, ...]
    hub_half_size: np.ndarray
    scale: float = DEFAULT_SCALE_3D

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

    def title(self) -> str:
        """View title that states the exaggeration."""
        return f"Spacecraft in N: deflections ×{self.scale:g}, rigid motion true; body axes B1 B2 B3, sun vector"


def hub_half_size(roots) -> np.ndarray:
    """Half sizes of the hub box: per body axis the largest |root| component, at least a third of the largest."""
    r = np.abs(np.atleast_2d(np.asarray(roots, dtype=float)))
    half = r.max(axis=0) if r.size else np.ones(3)
    floor = max(float(half.max()), 1e-3) / 3.0
    return np.maximum(half, floor)


def scene_for(model, scale: float = DEFAULT_SCALE_3D) -> Scene3D:
    """The scene of a :class:`~thermal_attitude.model.spacecraft.dynamics.SpacecraftModel`."""
    if not (isinstance(scale, (int, float)) and math.isfinite(scale) and scale > 0):
        raise ValueError(f"scale must be a finite number > 0, got {scale!r}")
    apps = tuple(Appendage3D(g.name, g.kind, np.asarray(g.root, dtype=float), np.asarray(g.axis, dtype=float),
                             float(g.app.L)) for g in model.appendages)
    return Scene3D(apps, hub_half_size([a.root for a in apps]), float(scale))


def shape_from_tip(tip, x, L: float) -> np.ndarray:
    """Deflection w(x) (K, n, 3) from the tip deflection (K, 3): the clamped-free static shape x²(3L − x)/(2L³).

    The logs carry the tip only; this is the shape of a tip-loaded cantilever (root clamped, tip free),
    exact at the root and the tip.
    """
    x = np.asarray(x, dtype=float)
    f = x**2 * (3.0 * L - x) / (2.0 * L**3)
    return f[None, :, None] * np.atleast_2d(np.asarray(tip, dtype=float))[:, None, :]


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
