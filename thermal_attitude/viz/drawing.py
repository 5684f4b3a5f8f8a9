"""The planar spacecraft drawing: geometry only (numpy), no Rerun calls.

One exaggeration factor, ``scale``, magnifies every displacement of the
spacecraft alike: the hub rotation θ and the bending v(x, t) (Eq 17).  The
picture is then the true deformed shape magnified, so the appendage rises
above the inertial axis N1 only where it really does (near the root, where
the hub rotation (R_sc + x) θ outweighs the bending, which grows as x²).
The hub rotation is too small to see at that factor, so a separate attitude
needle along −B1 shows θ magnified by ``theta_scale``.  Both factors are
written on the drawing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

DEFAULT_SCALE = 5.0
"""Exaggeration of all displacements of the spacecraft (boom: 0.3 m tip deflection draws as 1.5 m on 7.5 m)."""
DEFAULT_THETA_SCALE = 50.0
"""Exaggeration of θ on the attitude needle (boom: θ_ss = 0.16 deg draws as 8 deg)."""
SHAPE_POINTS = 21
"""Stations along the appendage at which the drawing samples v(x) when the shape is reconstructed."""


def nice_length(x: float) -> float:
    """The largest of 1, 2, 5 × 10^k not above x (the length of a scale bar)."""
    k = math.floor(math.log10(x))
    return max(m * 10.0**k for m in (1.0, 2.0, 5.0) if m * 10.0**k <= x)


@dataclass(frozen=True)
class Drawing:
    """The planar spacecraft drawn in the inertial frame N: hub square, deflected appendage, needle, labels.

    Body frame B (REP-103): B1 along the undeformed appendage, rotation θ about
    B3.  The hub (a square of half-width R_sc) and the appendage rotate by
    ``scale`` × θ; the appendage point at x (0 ≤ x ≤ L from the root) sits
    at (R_sc + x, ``scale`` × v(x)) in B.  The needle along −B1 rotates by
    ``theta_scale`` × θ.  Rerun's 2-D view has y down, so N2 is drawn upward
    by negating y.
    """

    R_sc: float
    L: float
    scale: float = DEFAULT_SCALE
    theta_scale: float = DEFAULT_THETA_SCALE

    @property
    def span(self) -> float:
        """Hub centre to appendage tip, m."""
        return self.R_sc + self.L

    @staticmethod
    def _to_view(phi: np.ndarray, bx: np.ndarray, by: np.ndarray) -> np.ndarray:
        """Body points (K, n) rotated by phi (K,) → view coordinates (K, n, 2)."""
        phi = np.asarray(phi, dtype=float)[:, None]
        c, s = np.cos(phi), np.sin(phi)
        return np.stack((c * bx - s * by, -(s * bx + c * by)), axis=-1)

    def hub(self, theta) -> np.ndarray:
        """Closed outline of the hub for each θ: (K, 5, 2)."""
        R = self.R_sc
        K = np.size(theta)
        bx = np.broadcast_to(np.array([[R, -R, -R, R, R]]), (K, 5))
        by = np.broadcast_to(np.array([[R, R, -R, -R, R]]), (K, 5))
        return self._to_view(self.scale * np.atleast_1d(theta), bx, by)

    def appendage(self, theta, x, v) -> np.ndarray:
        """Deflected appendage for each θ and row of v(x): (K, n, 2)."""
        v = np.atleast_2d(np.asarray(v, dtype=float))
        bx = np.broadcast_to(self.R_sc + np.asarray(x, dtype=float), v.shape)
        return self._to_view(self.scale * np.atleast_1d(theta), bx, self.scale * v)

    def needle(self, theta) -> np.ndarray:
        """The attitude needle from the hub edge along −B1, rotated by theta_scale·θ: (K, 2, 2)."""
        K = np.size(theta)
        bx = np.broadcast_to(np.array([[-self.R_sc, -self.R_sc - self.needle_length]]), (K, 2))
        return self._to_view(self.theta_scale * np.atleast_1d(theta), bx, np.zeros((K, 2)))

    @property
    def needle_length(self) -> float:
        """Length of the attitude needle, m (drawing units)."""
        return 0.3 * self.span

    def reference(self) -> np.ndarray:
        """The inertial N1 axis through the hub centre, from the needle's end to the tip: (2, 2)."""
        return np.array([[-self.R_sc - self.needle_length, 0.0], [self.span, 0.0]])

    def sun_arrow(self) -> tuple[np.ndarray, np.ndarray]:
        """Origin and vector of the sunlight arrow (from +N2 onto the appendage), view coordinates."""
        return np.array([self.R_sc + 0.5 * self.L, -0.36 * self.span]), np.array([0.0, 0.2 * self.span])

    def sun_label(self) -> np.ndarray:
        """Where the "sunlight" label sits: beside the arrow's tail, clear of the shaft."""
        origin, _ = self.sun_arrow()
        return origin + np.array([0.12 * self.span, 0.04 * self.span])

    def scale_bar(self) -> tuple[np.ndarray, float]:
        """The scale bar (2, 2) below the needle, clear of the deflected tip, and its length in m (true)."""
        length = nice_length(0.25 * self.L)
        x0, y = -self.R_sc - self.needle_length, 0.1 * self.span
        return np.array([[x0, y], [x0 + length, y]]), length

    def scale_label(self) -> str:
        """The scale bar's label: its true length, and the deflection it stands for at ``scale``."""
        length = self.scale_bar()[1]
        return f"{length:g} m (a deflection of {length / self.scale:.3g} m draws this long)"

    def overlay_position(self) -> np.ndarray:
        """Where the per-frame text (t, θ, v(L), T_TID) sits: top left, above the needle."""
        return np.array([-self.R_sc - 0.8 * self.needle_length, -0.28 * self.span])

    def bounds(self) -> tuple[list[float], list[float]]:
        """x and y ranges that frame the spacecraft, the needle, the sun arrow and the labels."""
        return ([-self.R_sc - 1.05 * self.needle_length, 1.04 * self.span], [-0.37 * self.span, 0.2 * self.span])

    def title(self) -> str:
        """View title that states the exaggeration."""
        return f"Spacecraft: displacements ×{self.scale:g}, attitude needle θ ×{self.theta_scale:g}"


def overlay_text(t_ns, theta, tip, T_TID) -> list[str]:
    """The drawing's per-frame text: t (s), θ (deg), v(L) (m), T_TID (N m)."""
    return [f"t = {t * 1e-9:.2f} s\nθ = {math.degrees(th):+.4f} deg\nv(L) = {v:+.4f} m\nT_TID = {T:+.4f} N m"
            for t, th, v, T in zip(np.asarray(t_ns).tolist(), np.asarray(theta, dtype=float).tolist(),
                                   np.asarray(tip, dtype=float).tolist(), np.asarray(T_TID, dtype=float).tolist(),
                                   strict=True)]


def drawing_for(model=None, L=None, *, scale=DEFAULT_SCALE, theta_scale=DEFAULT_THETA_SCALE) -> Drawing:
    """Drawing from a :class:`~thermal_attitude.model.planar.coupled.CoupledModel` (R_sc, L), or from L alone."""
    for name, value in (("scale", scale), ("theta_scale", theta_scale)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    if model is not None:
        return Drawing(model.hub.R_sc, model.app.L, float(scale), float(theta_scale))
    L = 1.0 if L is None else float(L)
    return Drawing(L / 7.5, L, float(scale), float(theta_scale))


class ShapeSampler:
    """v(x) at fixed stations x as one matrix product with the state: v = z A (Eq 17 is linear in z).

    A is the model's own linear shape map (:meth:`CoupledModel.shape_map`),
    built once, so a call is a small matrix-vector product instead of
    re-evaluating the mode shapes.
    """

    def __init__(self, model, x):
        self.model = model
        self.x = np.asarray(x, dtype=float)
        self.A = model.shape_map(self.x).T

    def __call__(self, z) -> np.ndarray:
        """v(x) for state z (n_state,), m."""
        return np.asarray(z, dtype=float) @ self.A


def shape_from_stations(x_st, v_st, x_out, *, model=None, M_T=None) -> np.ndarray:
    """Deflected shape v(x_out) (K, n_out) from deflections v_st (K, m) at stations x_st (m,) > 0.

    With the model and M_T (K,): v = v_qs + Σ q_n φ_n (Eq 17), q fitted by
    least squares on the first min(N, m) fixed-base modes (exact whenever
    the shape lies in them).  Without: a cubic spline through (0, 0) and the
    stations, clamped at the root (v = v' = 0) and free at the tip (v'' = 0).
    """
    x_st = np.asarray(x_st, dtype=float)
    v_st = np.atleast_2d(np.asarray(v_st, dtype=float))
    x_out = np.asarray(x_out, dtype=float)
    if model is not None and M_T is not None:
        M_T = np.asarray(M_T, dtype=float)[:, None]
        qs = lambda x: -M_T * x**2 / (2.0 * model.app.EI)  # noqa: E731 (Eq 17, quasistatic part)
        n = min(model.modes.N, x_st.size)
        phi_st = model.modes.phi(x_st)[:n]  # (n, m)
        q = np.linalg.lstsq(phi_st.T, (v_st - qs(x_st)).T, rcond=None)[0]  # (n, K)
        return qs(x_out) + q.T @ model.modes.phi(x_out)[:n]
    from scipy.interpolate import CubicSpline

    zero = np.zeros(len(v_st))
    spline = CubicSpline(np.concatenate(([0.0], x_st)), np.hstack((zero[:, None], v_st)), axis=1,
                         bc_type=((1, zero), (2, zero)))
    return spline(x_out)
