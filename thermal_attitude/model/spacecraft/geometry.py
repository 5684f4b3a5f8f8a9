"""Appendage geometry in the body frame and its 3-vector coupling coefficients.

An appendage k is a cantilever of length L rooted at r (m, in B) along the
unit axis a.  A bending direction is a unit vector b ⟂ a: a panel has one
(its normal n), an axisymmetric boom two (b_1 and b_2 = a × b_1), with the
same fixed-base modes in each (:class:`~thermal_attitude.model.beam.CantileverModes`).
The deflection along b is Eq 17, w(x) = v_qs(x) + Σ q_n φ_n(x) with
v_qs = −M_T x²/(2EI) (Eq 14), so a material point sits at r + x a + w(x) b.

To first order in the deflection its angular momentum about the hub centre
is that of the rigid appendage plus ∫ dm (r + x a) × b ẇ (Eq 5 generalised):

    h = J_k ω + Σ_n D_n q̇_n − G Ṁ_T,
    D_n = ρA∫(r + x a) × b φ_n dx + m_tip (r + L a) × b φ_n(L),
    G   = [(r × b)(ρA L³/3 + m_tip L²) + (a × b)(ρA L⁴/4 + m_tip L³)]/(2EI).

For the paper's geometry (r = R_sc B1, a = B1, b = B2) D_n = b_n B3 and
G = g B3, the coefficients of Eq 18 and of θ_qs (Eq 16).  The modal mass,
stiffness and damping of a direction are the planar ones (Eq 19 under the
appendage's damping reading, :func:`thermal_attitude.model.beam.modal_matrices`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..beam import CantileverModes, ModalMatrices, modal_matrices
from ..planar.coupled import Appendage


@dataclass(frozen=True)
class AppendageGeometry:
    """One appendage placed in B: structure, modes, root r, axis a and its bending directions.

    Parameters
    ----------
    name : str
        Identifier used in output names (``<name>.tip_x`` …).
    kind : str
        ``"panel"`` (one bending direction, the normal n) or ``"boom"`` (two).
    app : Appendage
        L, ρA, EI, m_tip, ζ, N of the planar model.
    root, axis : np.ndarray
        r (m) and the unit axis a, in B.
    directions : np.ndarray
        (n_dir, 3) unit bending directions, each ⟂ a.
    """

    name: str
    kind: str
    app: Appendage
    modes: CantileverModes
    root: np.ndarray
    axis: np.ndarray
    directions: np.ndarray

    @classmethod
    def place(cls, name: str, kind: str, app: Appendage, root, axis, normal) -> AppendageGeometry:
        """Solve the modes and set the directions: (n,) for a panel, (b_1 = n, b_2 = a × n) for a boom."""
        a = np.asarray(axis, dtype=float)
        n = np.asarray(normal, dtype=float)
        dirs = np.array([n]) if kind == "panel" else np.array([n, np.cross(a, n)])
        modes = CantileverModes.solve(app.L, app.rhoA, app.EI, app.m_tip, app.N)
        return cls(name, kind, app, modes, np.asarray(root, dtype=float), a, dirs)

    @property
    def n_dir(self) -> int:
        """Number of bending directions (1 for a panel, 2 for a boom)."""
        return self.directions.shape[0]

    @property
    def tip_position(self) -> np.ndarray:
        """Undeformed tip r + L a, m (B)."""
        return self.root + self.app.L * self.axis

    def inertia(self) -> np.ndarray:
        """J_k: inertia of the undeformed appendage and tip mass about the hub centre, kg m² (B).

        ∫ dm (|ρ|² I − ρ ρᵀ) with ρ = r + x a, integrated in closed form.
        """
        app, r, a = self.app, self.root, self.axis
        L, m = app.L, app.m_tip
        outer = app.rhoA * (L * np.outer(r, r) + 0.5 * L**2 * (np.outer(r, a) + np.outer(a, r))
                            + L**3 / 3.0 * np.outer(a, a))
        tip = self.tip_position
        outer += m * np.outer(tip, tip)
        return np.trace(outer) * np.eye(3) - outer

    def coupling(self) -> np.ndarray:
        """D_n of every direction: (n_dir, N, 3), N s (per unit q̇_n, the modal momentum about the hub centre)."""
        app, modes = self.app, self.modes
        mass = app.rhoA * modes.integral(np.ones_like(modes.x)) + app.m_tip * modes.phi_tip
        moment = app.rhoA * modes.integral(modes.x) + app.m_tip * app.L * modes.phi_tip
        out = np.empty((self.n_dir, app.N, 3))
        for i, b in enumerate(self.directions):
            out[i] = np.outer(mass, np.cross(self.root, b)) + np.outer(moment, np.cross(self.axis, b))
        return out

    def qs_coupling(self) -> np.ndarray:
        """G of every direction: (n_dir, 3), with h_qs = −G Ṁ_T (Eq 14 in Eq 5), s² (kg m²/(N m))."""
        app = self.app
        L, m = app.L, app.m_tip
        c_r = (app.rhoA * L**3 / 3.0 + m * L**2) / (2.0 * app.EI)
        c_a = (app.rhoA * L**4 / 4.0 + m * L**3) / (2.0 * app.EI)
        return np.array([c_r * np.cross(self.root, b) + c_a * np.cross(self.axis, b) for b in self.directions])

    def direction_model(self) -> ModalMatrices:
        """The planar modal matrices of each direction (Eq 19 under the appendage's damping reading)."""
        return modal_matrices(self.modes, self.app.zeta_n, self.app.damping)
