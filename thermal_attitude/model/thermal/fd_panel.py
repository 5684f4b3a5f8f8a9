"""Honeycomb sandwich panel through the thickness: finite volumes, σT⁴ at both faces (``honeycomb_panel_fd``).

The section of Fig 7: an upper facesheet, the honeycomb core (the effective properties of Table 1) and a
lower facesheet.  As the paper assumes, each facesheet has one temperature (it is thin and metallic) and
the temperature varies through the core only.  With n_core cells of thickness Δy = t_core/n_core, the
n_core + 1 nodes sit at y_i = i Δy; the two face nodes carry their facesheet plus half a core cell.
Per unit area:

    (ρ_f c_f t_f + ρcΔy/2) dT_0/dt = α S − ε_u σ T_0⁴ + (k/Δy)(T_1 − T_0)              upper face
    ρcΔy dT_i/dt = (k/Δy)(T_{i−1} − 2T_i + T_{i+1})                                     core
    (ρ_f c_f t_f + ρcΔy/2) dT_n/dt = (k/Δy)(T_{n−1} − T_n) − ε_l σ T_n⁴                lower face

The core carries no source, so its steady profile is linear and the steady state is Eq 26–27 exactly, at
any n_core.  The output is ΔT = T_upper − T_lower and M_T = EI α_cte ΔT / h (Eq 28).
"""

from __future__ import annotations

import numpy as np

from .fd import FDThermal
from .lag import S0_DEFAULT, HoneycombPanelThermal, check_flux

N_CORE_DEFAULT = 16
"""Core cells when none are given (ΔT changes by < 1e-4 of ΔT_ss when they are doubled)."""


class HoneycombPanelFD(FDThermal):
    """Finite-volume honeycomb panel (see the module docstring).

    Parameters
    ----------
    t_core, t_face : float
        Core and facesheet thicknesses, m.
    rho, k, c : float
        Core density (kg/m³), conductivity (W/(m K)) and specific heat (J/(kg K)).
    absorptivity, emissivity, emissivity_lower : float
        Solar absorptivity of the upper face, emissivities of the upper and lower faces (0 switches
        that face's radiation off).
    alpha_cte, EI : float
        Thermal expansion (1/K) and bending stiffness (N m²) for c_M of Eq 28.
    rho_face, c_face : float
        Facesheet density (kg/m³) and specific heat (J/(kg K)); 6061-T6 aluminium by default.
    n_core : int
        Number of core cells.
    S0 : float
        Full-sun flux, W/m².
    T_init : float
        Uniform initial temperature, K.
    """

    def __init__(self, *, t_core: float, t_face: float, rho: float, k: float, c: float, absorptivity: float,
                 emissivity: float, emissivity_lower: float, alpha_cte: float, EI: float, rho_face: float = 2700.0,
                 c_face: float = 896.0, n_core: int = N_CORE_DEFAULT, S0: float = S0_DEFAULT,
                 T_init: float = 200.0):
        if int(n_core) != n_core or n_core < 1:
            raise ValueError(f"thermal.fd_cells: the panel needs at least 1 core cell, got {n_core!r}")
        self.lag = HoneycombPanelThermal(t_core=t_core, t_face=t_face, rho=rho, k=k, c=c,
                                         absorptivity=absorptivity, emissivity=emissivity,
                                         emissivity_lower=emissivity_lower, alpha_cte=alpha_cte, EI=EI, S0=S0)
        self.t_core, self.t_face, self.rho, self.k, self.c = t_core, t_face, rho, k, c
        self.rho_face, self.c_face, self.n_core = rho_face, c_face, int(n_core)
        self.absorptivity, self.emissivity, self.emissivity_lower = absorptivity, emissivity, emissivity_lower
        self.S0, self.T_init = S0, float(T_init)
        n = self.n_core + 1
        dy = t_core / self.n_core
        self.capacity = np.full(n, rho * c * dy)
        self.capacity[[0, -1]] = self.face_capacity + 0.5 * rho * c * dy
        G = k / dy
        self.K = G * (2.0 * np.eye(n) - np.eye(n, k=1) - np.eye(n, k=-1))
        self.K[0, 0] = self.K[-1, -1] = G
        self.absorbed_per_flux = np.zeros(n)
        self.absorbed_per_flux[0] = absorptivity
        self.emission = np.zeros(n)
        self.emission[0], self.emission[-1] = emissivity, emissivity_lower
        self.weights = np.zeros(n)
        self.weights[0], self.weights[-1] = 1.0, -1.0
        self.y = np.arange(n) * dy
        self._finish()

    @property
    def face_capacity(self) -> float:
        """Heat capacity of one facesheet ρ_f c_f t_f, J/(m² K)."""
        return self.rho_face * self.c_face * self.t_face

    def face_temperatures(self, S: float) -> tuple[float, float]:
        """Steady facesheet temperatures.

        Parameters
        ----------
        S : float
            Sun flux, W/m².

        Returns
        -------
        tuple[float, float]
            (T_upper, T_lower), K: the Eq 26–27 solution.
        """
        T = self.steady_state(check_flux(S))
        return float(T[0]), float(T[-1])
