"""Thin-walled boom tube around the circumference: finite differences, σT⁴ outside (``boom_tube_fd``).

The section of Fig 2: a circular wall of radius R and thickness h ≪ R, conducting around the
circumference only (the paper's thermal model of the boom).  Sunlight arrives from the angle φ_s (φ is
measured from the upper side facing the sun, φ_s = 0 in the planar model).  With N nodes at φ_j = j Δφ,
Δφ = 2π/N, each standing for an arc RΔφ of wall, per unit length of boom:

    ρch RΔφ dT_j/dt = (kh/(RΔφ)) (−T_{j−2} + 16T_{j−1} − 30T_j + 16T_{j+1} − T_{j+2})/12
                      + αS max(0, cos(φ_j − φ_s)) RΔφ − εσT_j⁴ RΔφ − RΔφ q_in,j

Conduction uses the fourth-order central difference: it is symmetric with rows summing to zero (so it
conserves energy, as the second-order one does), and the first Fourier mode, which bends the boom,
decays at (kh/R²)(1 − Δφ⁴/90 + …) instead of (1 − Δφ²/12 + …): 32 nodes do what 500 would at second
order.  The absorbed flux is sampled at the nodes: for even N its first Fourier coefficient is then
exactly the continuum's αS/2 (max(0, cos) has no odd harmonics above the first to alias onto it).

The inner surface is adiabatic (q_in = 0) by default; with an inner emissivity ε_i > 0 it radiates to
itself: for the gray diffuse enclosure of the tube's inside, q_in = (I − F)(I − (1 − ε_i)F)⁻¹ ε_i σT⁴,
with the view factors F between the nodes' arcs from Hottel's crossed strings (exact for arcs of a
circle).  The Newton matrix is cyclic pentadiagonal (dense with inner radiation).

The output is the first cosine coefficient of T(φ), as the top-to-bottom difference of that mode:
ΔT = 2 a_1 with a_1 = (2/N) Σ T_j cos φ_j (exact for a sampled cosine).  Eq 3 over the thin wall with
T − T̄ = a_1 cos φ gives M_T = ½πEα_cte h R² ΔT, the c_M of Eq 25.  Linearising σT⁴ about the mean
temperature of the lit tube reduces the cosine mode to Eq 23–24; without radiation it is Eq 23 with the
conduction τ of Eq 2 (L_char = R).
"""

from __future__ import annotations

import numpy as np

from .fd import FDThermal
from .lag import S0_DEFAULT, SIGMA_SB, BoomTubeThermal

N_CELLS_DEFAULT = 32
"""Nodes around the circumference when none are given (ΔT changes by < 1e-4 when they are doubled)."""


def inner_view_factors(n: int) -> np.ndarray:
    """View factors between equal arcs of the inside of a circle (Hottel's crossed strings).

    Parameters
    ----------
    n : int
        Number of arcs.

    Returns
    -------
    numpy.ndarray
        (n, n) F_jk, rows summing to 1.
    """
    edges = 2.0 * np.pi * np.arange(n + 1) / n
    a1, a2 = edges[:-1, None], edges[1:, None]
    b1, b2 = edges[None, :-1], edges[None, 1:]

    def chord(x, y):  # over the radius
        return 2.0 * np.abs(np.sin(0.5 * (x - y)))

    arc = 2.0 * np.pi / n
    F = 0.5 * (chord(a1, b1) + chord(a2, b2) - chord(a1, b2) - chord(a2, b1)) / arc  # crossed − uncrossed strings
    np.fill_diagonal(F, 0.0)
    np.fill_diagonal(F, 1.0 - F.sum(axis=1))  # an arc sees itself: 1 − chord/arc
    return F


class BoomTubeFD(FDThermal):
    """Finite-volume thin-walled boom tube (see the module docstring).

    Parameters
    ----------
    R_tube, h_wall : float
        Tube radius and wall thickness, m.
    rho, k, c : float
        Wall density (kg/m³), conductivity (W/(m K)) and specific heat (J/(kg K)).
    absorptivity, emissivity : float
        Solar absorptivity and outer emissivity (0 switches outer radiation off).
    alpha_cte, EI : float
        Thermal expansion (1/K) and bending stiffness (N m²) for c_M of Eq 25 (E = EI/(πR³h)).
    emissivity_inner : float
        Inner-surface emissivity; 0 (the default) is an adiabatic inside.
    tau_model : str
        Which τ the lag model would use, ``"eq2"`` or ``"tube"`` (Eq 24): the nominal τ of this model.
    n_cells : int
        Nodes around the circumference (even, at least 6).
    S0 : float
        Full-sun flux, W/m².
    T_init : float
        Uniform initial temperature, K.
    """

    def __init__(self, *, R_tube: float, h_wall: float, rho: float, k: float, c: float, absorptivity: float,
                 emissivity: float, alpha_cte: float, EI: float, emissivity_inner: float = 0.0,
                 tau_model: str = "eq2", n_cells: int = N_CELLS_DEFAULT, S0: float = S0_DEFAULT,
                 T_init: float = 200.0):
        if int(n_cells) != n_cells or n_cells < 6 or n_cells % 2:
            raise ValueError(f"thermal.fd_cells: the boom needs an even number of nodes >= 6, got {n_cells!r}")
        if not 0.0 <= emissivity_inner <= 1.0:
            raise ValueError(f"thermal.emissivity_inner must be in [0, 1], got {emissivity_inner!r}")
        self.lag = BoomTubeThermal(R_tube=R_tube, h_wall=h_wall, rho=rho, k=k, c=c, absorptivity=absorptivity,
                                   emissivity=emissivity, alpha_cte=alpha_cte, EI=EI,
                                   tau_model=tau_model, S0=S0)
        self.R_tube, self.h_wall, self.rho, self.k, self.c = R_tube, h_wall, rho, k, c
        self.absorptivity, self.emissivity, self.emissivity_inner = absorptivity, emissivity, emissivity_inner
        self.S0, self.T_init, self.n_cells = S0, float(T_init), int(n_cells)
        n = self.n_cells
        dphi = 2.0 * np.pi / n
        self.phi = np.arange(n) * dphi
        self.dphi = dphi
        self.capacity = np.full(n, rho * c * h_wall * R_tube * dphi)
        G = k * h_wall / (R_tube * dphi)
        stencil = {0: 30.0, 1: -16.0, -1: -16.0, 2: 1.0, -2: 1.0}  # −(fourth-order second difference) × 12
        self.K = G / 12.0 * sum(w * np.roll(np.eye(n), shift, axis=1) for shift, w in stencil.items())
        self.absorbed_per_flux = self.absorption_profile(0.0)
        self.emission = np.full(n, emissivity * R_tube * dphi)
        self.weights = 4.0 / n * np.cos(self.phi)
        self.weights_sin = 4.0 / n * np.sin(self.phi)
        if emissivity_inner > 0.0:
            F = inner_view_factors(n)
            e = emissivity_inner
            self.Q_inner = R_tube * dphi * (np.eye(n) - F) @ np.linalg.solve(np.eye(n) - (1.0 - e) * F, e * np.eye(n))
        else:
            self.Q_inner = None
        self._finish()

    def absorption_profile(self, phi_sun: float) -> np.ndarray:
        """Absorbed power per node per unit flux for sunlight from an angle in the section.

        Parameters
        ----------
        phi_sun : float
            Angle φ_s of the sun's direction in the section, from the node φ = 0, rad.

        Returns
        -------
        numpy.ndarray
            (n,) W per m of boom per W/m² of flux: α R Δφ max(0, cos(φ_j − φ_s)).
        """
        return self.absorptivity * self.R_tube * self.dphi * np.maximum(0.0, np.cos(self.phi - phi_sun))

    def _emission_terms(self, T: np.ndarray) -> np.ndarray:
        """Outer emission plus the net inner exchange, W/m."""
        e = super()._emission_terms(T)
        return e if self.Q_inner is None else e + self.Q_inner @ (SIGMA_SB * T**4)

    def jacobian(self, T: np.ndarray, g: float) -> np.ndarray:
        """J = g C + K + ∂e/∂T, with the inner exchange's dense part.

        Parameters
        ----------
        T : numpy.ndarray
            (n,) node temperatures, K.
        g : float
            Capacity factor, 1/s.

        Returns
        -------
        numpy.ndarray
            (n, n) W/(m K).
        """
        J = super().jacobian(T, g)
        return J if self.Q_inner is None else J + self.Q_inner * (4.0 * SIGMA_SB * T**3)

    def delta_T_sin(self, T: np.ndarray) -> np.ndarray:
        """The sine companion of ΔT: 2 b_1 with b_1 = (2/N) Σ T_j sin φ_j.

        Parameters
        ----------
        T : numpy.ndarray
            (..., n) node temperatures, K.

        Returns
        -------
        numpy.ndarray
            (...,) K: the gradient's component along φ = π/2.
        """
        return np.asarray(T) @ self.weights_sin
