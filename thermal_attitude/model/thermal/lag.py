"""Thermal models of the appendage: ΔT(t), M_T(t) and the time constant τ.

Johnston & Thornton model the temperature difference across the appendage
section as a first-order response (Eq 1) and the thermal moment as the same
response scaled (Eq 4).  Here that response is driven by an arbitrary sun-flux
history S(t):

    τ dΔT/dt = ΔT_ss(S(t)) − ΔT,        M_T = c_M ΔT

which reduces to Eq 1/4 for a step S = 0 → S0 at t = 0.  ΔT_ss(S) is the
steady temperature difference for a flux held at S, and c_M = dM_T/dΔT.

Three appendage models are provided:

* :class:`GenericThermal`   Eq 1–4 (ΔT_ss, M_Tss at S0 given, τ from Eq 2);
* :class:`BoomTubeThermal`  thin-walled tube, Eq 23–25, τ from Eq 2 or Eq 24;
* :class:`HoneycombPanelThermal` honeycomb panel, Eq 26–28 (root finder).

All quantities are SI.  S0 defaults to 1367 W/m², the conventional solar
constant; the paper does not state the value it used.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from scipy.optimize import brentq

SIGMA_SB = 5.670374419e-8
"""Stefan–Boltzmann constant, W/m²/K⁴ (CODATA 2018)."""

S0_DEFAULT = 1367.0
"""Default solar flux, W/m²."""


def tau_conduction(L_char: float, k: float, rho: float, c: float) -> float:
    """Thermal time constant of Eq 2.

    Parameters
    ----------
    L_char : float
        Characteristic length, m.
    k, rho, c : float
        Conductivity (W/(m K)), density (kg/m³), specific heat (J/(kg K)).

    Returns
    -------
    float
        τ = L_char² / κ with κ = k/(ρc), s.
    """
    return L_char**2 * rho * c / k


def check_flux(S: float) -> float:
    """The sun flux as a float, checked.

    Parameters
    ----------
    S : float
        Sun flux, W/m².

    Returns
    -------
    float
        S; ValueError unless finite and ≥ 0.
    """
    S = float(S)
    if not math.isfinite(S) or S < 0.0:
        raise ValueError(f"sun flux S must be finite and >= 0 W/m^2, got {S!r}")
    return S


@dataclass(frozen=True)
class GenericThermal:
    """Generic appendage, Eq 1–4.

    ``dT_ss`` (K) and ``M_Tss`` (N m) are the steady values at flux ``S0``;
    both scale linearly with the flux.  τ comes from Eq 2.
    """

    dT_ss: float
    M_Tss: float
    L_char: float
    k: float
    rho: float
    c: float
    S0: float = S0_DEFAULT

    @property
    def tau(self) -> float:
        """Time constant τ of Eq 1 and 4 (Eq 2), s."""
        return tau_conduction(self.L_char, self.k, self.rho, self.c)

    @property
    def c_M(self) -> float:
        """dM_T/dΔT, N m/K."""
        return self.M_Tss / self.dT_ss

    def dT_steady(self, S: float) -> float:
        """Steady ΔT for a flux held constant.

        Parameters
        ----------
        S : float
            Sun flux, W/m² (finite, ≥ 0).

        Returns
        -------
        float
            K, linear in S.
        """
        return self.dT_ss * check_flux(S) / self.S0


@dataclass(frozen=True)
class BoomTubeThermal:
    """Thin-walled circular boom tube heated from one side, Eq 23–25.

    ``tau_model`` selects the time constant: ``"eq2"`` uses τ = R²ρc/k
    (Eq 2 with L_char = R), ``"tube"`` uses τ_tube of Eq 24.  The selected τ
    appears both in ΔT_ss = αSτ/(ρch) (Eq 23) and as the time constant.
    τ_tube linearises radiation about the equilibrium at ``S0``; it is kept
    at that value when the flux changes.
    """

    R_tube: float
    h_wall: float
    rho: float
    k: float
    c: float
    absorptivity: float
    emissivity: float
    alpha_cte: float
    EI: float
    tau_model: str = "eq2"
    S0: float = S0_DEFAULT

    def __post_init__(self):
        if self.tau_model not in ("eq2", "tube"):
            raise ValueError(f"thermal.tau_model must be 'eq2' or 'tube', got {self.tau_model!r}")

    @property
    def tau_eq2(self) -> float:
        """Eq 2 with L_char = R_tube, s."""
        return tau_conduction(self.R_tube, self.k, self.rho, self.c)

    @property
    def tau_tube(self) -> float:
        """Eq 24: conduction around the circumference plus linearised radiation, s."""
        conduction = self.k / (self.rho * self.c * self.R_tube**2)
        T_eq_cubed = (self.absorptivity * self.S0 / (math.pi * SIGMA_SB * self.emissivity)) ** 0.75
        radiation = 4.0 * SIGMA_SB * self.emissivity / (self.rho * self.c * self.h_wall) * T_eq_cubed
        return 1.0 / (conduction + radiation)

    @property
    def tau(self) -> float:
        """The selected time constant, s."""
        return self.tau_eq2 if self.tau_model == "eq2" else self.tau_tube

    @property
    def E(self) -> float:
        """Elastic modulus implied by EI and the thin-wall I = πR³h, Pa."""
        return self.EI / (math.pi * self.R_tube**3 * self.h_wall)

    @property
    def c_M(self) -> float:
        """dM_T/dΔT = ½πEα_cte h R² (Eq 25), N m/K."""
        return 0.5 * math.pi * self.E * self.alpha_cte * self.h_wall * self.R_tube**2

    def dT_steady(self, S: float) -> float:
        """Eq 23's steady value.

        Parameters
        ----------
        S : float
            Sun flux, W/m² (finite, ≥ 0).

        Returns
        -------
        float
            αSτ/(ρch) with the selected τ, K.
        """
        return self.absorptivity * check_flux(S) * self.tau / (self.rho * self.c * self.h_wall)


@dataclass(frozen=True)
class HoneycombPanelThermal:
    """Honeycomb sandwich solar panel, Eq 26–28.

    The steady facesheet temperatures solve Eq 26 (absorbed = emitted by both
    faces) and Eq 27 (conduction through the core = emission of the lower
    face).  Eliminating T_upper with Eq 27 leaves one monotonic equation in
    T_lower, solved by Brent's method to machine precision.  τ is Eq 2 with
    L_char = t_core, and M_T = EI α_cte ΔT / h with h = t_core + t_face, the
    distance between facesheet centroids (Eq 28).
    """

    t_core: float
    t_face: float
    rho: float
    k: float
    c: float
    absorptivity: float
    emissivity: float
    emissivity_lower: float
    alpha_cte: float
    EI: float
    S0: float = S0_DEFAULT
    _cache: dict = field(default_factory=dict, compare=False, repr=False)

    @property
    def tau(self) -> float:
        """Eq 2 with L_char = t_core, s."""
        return tau_conduction(self.t_core, self.k, self.rho, self.c)

    @property
    def h(self) -> float:
        """Distance between facesheet centroids, m."""
        return self.t_core + self.t_face

    @property
    def c_M(self) -> float:
        """dM_T/dΔT = EI α_cte / h (Eq 28), N m/K."""
        return self.EI * self.alpha_cte / self.h

    def face_temperatures(self, S: float) -> tuple[float, float]:
        """Steady facesheet temperatures from Eq 26–27.

        Parameters
        ----------
        S : float
            Sun flux, W/m² (finite, ≥ 0).

        Returns
        -------
        tuple[float, float]
            (T_upper, T_lower), K.
        """
        S = check_flux(S)
        if S == 0.0:
            return 0.0, 0.0
        cond = self.k / self.t_core
        eu, el = SIGMA_SB * self.emissivity, SIGMA_SB * self.emissivity_lower
        absorbed = self.absorptivity * S

        def T_upper(T_l):
            return T_l + el * T_l**4 / cond

        def residual(T_l):
            return eu * T_upper(T_l) ** 4 + el * T_l**4 - absorbed

        T_max = (absorbed / el) ** 0.25
        T_l = brentq(residual, 0.0, T_max, xtol=1e-13, rtol=1e-15, maxiter=200)
        return T_upper(T_l), T_l

    def dT_steady(self, S: float) -> float:
        """Steady ΔT = T_upper − T_lower.

        Parameters
        ----------
        S : float
            Sun flux, W/m² (finite, ≥ 0).

        Returns
        -------
        float
            K (cached per flux value).
        """
        S = check_flux(S)
        if S not in self._cache:
            if len(self._cache) > 4096:
                self._cache.clear()
            T_u, T_l = self.face_temperatures(S)
            self._cache[S] = T_u - T_l
        return self._cache[S]

