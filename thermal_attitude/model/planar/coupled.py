"""Coupled hub + appendage equations (Eq 8–20) reduced by v = v_qs + Σ q_n φ_n.

Generalised coordinates X = (θ, q_1 … q_N).  Substituting Eq 17 into Eq 8 and
Eq 11 gives Eq 18–20, M Ẍ + C Ẋ + K X = F(t), with

    M = [[I_sc, bᵀ], [b, M_qq]]         b_n  = ρA∫(R+x)φ_n + m_tip(R+L)φ_n(L)
                                          M_qq = ρA∫φ_nφ_m + m_tip φ_n(L)φ_m(L)
    K = diag(0, EI∫φ_n''φ_m'')          C = diag(0, C_qq)
    F = G M̈_T + D Ṁ_T + e_0 u

where G = (g, p_1 … p_N), g = [ρA(R L³/3 + L⁴/4) + m_tip(R L² + L³)]/(2EI)
(the bracket of Eq 16), p_n = [ρA∫x²φ_n + m_tip L²φ_n(L)]/(2EI),
D = (0, d_n), and u is an external (control) torque on the hub.

Damping reading (``Appendage.damping``, :func:`~thermal_attitude.model.beam.modal_matrices`):
``modal`` (default) makes ζ_n the damping ratio of fixed-base mode n, C_qq = diag(2ζ_nω_n m_n) with the
modal mass m_n, acting on the body-frame velocity including v̇_qs, so d_n = 2ζ_nω_n p_n;
``distributed`` is Eq 7 read literally, c_damp = 2ζω_nρA on the beam only, with the diagonal of Eq 19's
c∫φ_nφ_m kept (the paper states C is diagonal) and d_n = c_n∫x²φ_n/(2EI).

State-space form.  Ṁ_T jumps when the flux steps, so M̈_T carries an impulse.
It is removed exactly by the momentum-like variable P = M Ẋ − G Ṁ_T, which
is continuous.  Its first component is the total angular momentum

    H = I_sc θ̇ + ∫ρA(R+x) v̇ dx + m_tip(R+L) v̇(L)      (Eq 5, ∂T/∂θ̇)

so dH/dt = u.  The state is z = (X, P, ΔT) and the held inputs are
w = (ΔT_target, u), where ΔT_target = ΔT_ss(S) of the current flux.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike

from ..beam import DAMPING_READINGS, CantileverModes, modal_matrices


def _require(name: str, value, unit: str, positive: bool = True) -> None:
    """Raise ValueError naming the parameter unless value is finite and > 0 (or ≥ 0)."""
    ok = isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(value)
    if not ok or (value <= 0.0 if positive else value < 0.0):
        bound = "> 0" if positive else ">= 0"
        raise ValueError(f"parameter {name!r}: got {value!r}; must be finite and {bound} {unit}".rstrip())


@dataclass(frozen=True)
class Hub:
    """Rigid hub: mass moment of inertia I_hub (kg m²) and radius R_sc (m)."""

    I_hub: float
    R_sc: float

    def __post_init__(self):
        _require("hub.I_hub", self.I_hub, "kg m^2")
        _require("hub.R_sc", self.R_sc, "m", positive=False)


@dataclass(frozen=True)
class Appendage:
    """Cantilevered appendage: L (m), ρA (kg/m), EI (N m²), m_tip (kg), ζ, N modes, the damping reading.

    ``zeta`` is one ratio for every mode or a tuple of N per-mode ratios; ``damping`` is ``"modal"`` or
    ``"distributed"`` (:func:`~thermal_attitude.model.beam.modal_matrices`).
    """

    L: float
    rhoA: float
    EI: float
    m_tip: float
    zeta: float | tuple[float, ...]
    N: int
    damping: str = "modal"

    def __post_init__(self):
        _require("appendage.L", self.L, "m")
        _require("appendage.rhoA", self.rhoA, "kg/m")
        _require("appendage.EI", self.EI, "N m^2")
        _require("appendage.m_tip", self.m_tip, "kg", positive=False)
        if isinstance(self.N, bool) or not isinstance(self.N, numbers.Integral) or self.N < 1:
            raise ValueError(f"parameter 'appendage.N_modes': got {self.N!r}; must be an integer >= 1")
        if isinstance(self.zeta, tuple):
            if len(self.zeta) != self.N:
                raise ValueError(f"parameter 'appendage.zeta_modes': got {len(self.zeta)} values; must be "
                                 f"N_modes = {self.N} (or empty)")
            for z in self.zeta:
                _require("appendage.zeta_modes", z, "", positive=False)
        else:
            _require("appendage.zeta", self.zeta, "", positive=False)
        if self.damping not in DAMPING_READINGS:
            raise ValueError(f"parameter 'appendage.damping': got {self.damping!r}; allowed: one of "
                             + ", ".join(repr(d) for d in DAMPING_READINGS))

    @classmethod
    def from_params(cls, p: dict) -> Appendage:
        """The appendage of a validated planar-style parameter set (``appendage.*``).

        Parameters
        ----------
        p : dict
            ``appendage.L``, ``rhoA``, ``EI``, ``m_tip``, ``zeta``, ``zeta_modes`` (used when not empty),
            ``damping`` and ``N_modes``.

        Returns
        -------
        Appendage
        """
        return cls(L=p["appendage.L"], rhoA=p["appendage.rhoA"], EI=p["appendage.EI"], m_tip=p["appendage.m_tip"],
                   zeta=tuple(p["appendage.zeta_modes"]) or p["appendage.zeta"], N=p["appendage.N_modes"],
                   damping=p["appendage.damping"])

    @property
    def zeta_n(self) -> np.ndarray:
        """The damping ratio of each mode, (N,)."""
        return np.broadcast_to(np.asarray(self.zeta, dtype=float), (self.N,)).copy()


def composite_inertia(hub: Hub, app: Appendage) -> float:
    """Composite moment of inertia about B3, Eq 9.

    Parameters
    ----------
    hub : Hub
        The rigid hub (I_hub, R_sc).
    app : Appendage
        The undeformed appendage (L, ρA, m_tip).

    Returns
    -------
    float
        I_sc = I_hub + ρA((R+L)³ − R³)/3 + m_tip (R+L)², kg m².
    """
    R, L = hub.R_sc, app.L
    return hub.I_hub + app.rhoA * ((R + L) ** 3 - R**3) / 3.0 + app.m_tip * (R + L) ** 2


def appendage_inertia(hub: Hub, app: Appendage) -> tuple[float, float]:
    """The appendage's two inertia terms of Eq 9, about the hub centre (the inertia ratio of Fig 6).

    Parameters
    ----------
    hub : Hub
        The rigid hub (R_sc).
    app : Appendage
        The appendage (L, ρA, m_tip).

    Returns
    -------
    tuple of float
        (I_boom, I_tip) = (ρA((R+L)³ − R³)/3, m_tip (R+L)²), kg m².
    """
    R, L = hub.R_sc, app.L
    return app.rhoA * ((R + L) ** 3 - R**3) / 3.0, app.m_tip * (R + L) ** 2


def qs_coefficient(hub: Hub, app: Appendage) -> float:
    """g of θ_qs = g M_T / I_sc (Eq 15–16).

    Parameters
    ----------
    hub : Hub
        The rigid hub (R_sc).
    app : Appendage
        The appendage (L, ρA, EI, m_tip).

    Returns
    -------
    float
        g = [ρA(R L³/3 + L⁴/4) + m_tip(R L² + L³)]/(2EI), the bracket of Eq 16 over 2EI, kg m²/(N m).
    """
    R, L = hub.R_sc, app.L
    bracket = app.rhoA * (R * L**3 / 3.0 + L**4 / 4.0) + app.m_tip * (R * L**2 + L**3)
    return bracket / (2.0 * app.EI)


def boley_parameter(tau: float, f_fixed_base: float) -> float:
    """Boley parameter, Eq 21.

    Parameters
    ----------
    tau : float
        Thermal time constant t_T = τ, s.
    f_fixed_base : float
        Fixed-base fundamental frequency, Hz (t_s = 1/f is the structural period).

    Returns
    -------
    float
        B = √(t_T/t_s).
    """
    return math.sqrt(tau * f_fixed_base)


def dynamic_amplification(B: float) -> float:
    """Boley's dynamic amplification, Eq 22.

    Parameters
    ----------
    B : float
        Boley parameter (Eq 21).

    Returns
    -------
    float
        v_dynamic/v_static = 1 + 1/√(1+B²).
    """
    return 1.0 + 1.0 / math.sqrt(1.0 + B * B)


SCALAR_OUTPUTS = ("theta", "theta_dot", "theta_qs", "T_TID", "tip", "dT", "M_T", "H")
"""Names of the scalar outputs, in the row order of :attr:`CoupledModel.output_map`."""


@dataclass(frozen=True)
class CoupledModel:
    """The N+1 matrices of Eq 20 and the reconstruction of physical outputs.

    Build with :meth:`build`.  ``c_M`` (N m/K) and ``tau`` (s) come from the
    thermal model; they set M_T = c_M ΔT and τ dΔT/dt = ΔT_target − ΔT.

    Attributes
    ----------
    hub, app : Hub, Appendage
        The hub and the appendage the model was built from.
    modes : CantileverModes
        The N fixed-base modes φ_n of the cantilever with tip mass (Eq 17).
    tau : float
        Thermal time constant τ, s.
    c_M : float
        Thermal moment per unit ΔT, M_T = c_M ΔT, N m/K.
    I_sc : float
        Composite inertia, Eq 9, kg m².
    g : float
        Quasistatic coefficient of Eq 15–16 (:func:`qs_coefficient`).
    M, C, K : numpy.ndarray
        Mass, damping and stiffness matrices of Eq 20, (N+1, N+1).
    G, D : numpy.ndarray
        Forcing vectors of M̈_T and Ṁ_T, (N+1,).
    """

    hub: Hub
    app: Appendage
    modes: CantileverModes
    tau: float
    c_M: float
    I_sc: float
    g: float
    M: np.ndarray
    C: np.ndarray
    K: np.ndarray
    G: np.ndarray
    D: np.ndarray

    @classmethod
    def build(cls, hub: Hub, app: Appendage, tau: float, c_M: float) -> CoupledModel:
        """Assemble Eq 18–20 for the given hub, appendage and thermal constants.

        Parameters
        ----------
        hub : Hub
            The rigid hub.
        app : Appendage
            The appendage, with its number of modes N.
        tau : float
            Thermal time constant τ, s (> 0).
        c_M : float
            Thermal moment per unit ΔT, N m/K (≥ 0).

        Returns
        -------
        CoupledModel
            The model with M, C, K, G and D assembled.

        Raises
        ------
        ValueError
            If tau or c_M is not finite or out of range, naming it.
        """
        _require("tau", tau, "s")
        _require("c_M", c_M, "N m/K", positive=False)
        modes = CantileverModes.solve(app.L, app.rhoA, app.EI, app.m_tip, app.N)
        R, L, x = hub.R_sc, app.L, modes.x
        I_sc = composite_inertia(hub, app)
        g = qs_coefficient(hub, app)
        b = app.rhoA * modes.integral(R + x) + app.m_tip * (R + L) * modes.phi_tip
        mm = modal_matrices(modes, app.zeta_n, app.damping)
        n = app.N + 1
        M = np.empty((n, n))
        M[0, 0], M[0, 1:], M[1:, 0], M[1:, 1:] = I_sc, b, b, mm.M_qq
        C = np.zeros((n, n))
        C[1:, 1:] = mm.C_qq
        K = np.zeros((n, n))
        K[1:, 1:] = mm.K_qq
        G = np.concatenate(([g], mm.p))
        D = np.concatenate(([0.0], mm.d))
        return cls(hub, app, modes, tau, c_M, I_sc, g, M, C, K, G, D)

    @cached_property
    def M_inv(self) -> np.ndarray:
        """M⁻¹, (N+1, N+1) (M is symmetric positive definite)."""
        return np.linalg.inv(self.M)

    @property
    def n_dof(self) -> int:
        """Number of generalised coordinates X = (θ, q_1 … q_N): N + 1."""
        return self.app.N + 1

    @property
    def n_state(self) -> int:
        """Length of the state z = (X, P, ΔT): 2(N + 1) + 1."""
        return 2 * self.n_dof + 1

    def theta_ss(self, M_Tss: float) -> float:
        """Steady quasistatic attitude angle, Eq 16.

        Parameters
        ----------
        M_Tss : float
            Steady thermal moment, N m.

        Returns
        -------
        float
            θ_ss = g M_Tss / I_sc, rad.
        """
        return self.g * M_Tss / self.I_sc

    def tip_qs(self, M_T: float | np.ndarray) -> float | np.ndarray:
        """Quasistatic tip displacement, Eq 14 at x = L.

        Parameters
        ----------
        M_T : float or numpy.ndarray
            Thermal moment(s), N m.

        Returns
        -------
        float or numpy.ndarray
            v_qs(L) = −M_T L²/(2EI), m, of the same shape.
        """
        return -M_T * self.app.L**2 / (2.0 * self.app.EI)

    @property
    def f_fixed_base(self) -> float:
        """Fixed-base (cantilever with tip mass) fundamental frequency ω_1/2π, Hz."""
        return self.modes.omega[0] / (2.0 * math.pi)

    @property
    def system_frequencies(self) -> np.ndarray:
        """Unconstrained hub + appendage frequencies: the N flexible eigenvalues of (M, K), Hz, ascending."""
        lam = np.linalg.eigvals(np.linalg.solve(self.M, self.K)).real
        lam = np.sort(lam)[1:]  # drop the rigid-body zero
        return np.sqrt(lam) / (2.0 * math.pi)

    @property
    def f_system(self) -> float:
        """Fundamental unconstrained (coupled hub + appendage) frequency, Hz."""
        return float(self.system_frequencies[0])

    @property
    def boley(self) -> float:
        """Boley parameter B of Eq 21 with τ and the fixed-base period."""
        return boley_parameter(self.tau, self.f_fixed_base)

    # --- state-space -------------------------------------------------------

    def state_space(self) -> tuple[np.ndarray, np.ndarray]:
        """The continuous-time state equation ż = A z + Bw w.

        Returns
        -------
        A : numpy.ndarray
            (n_state, n_state) for z = (X, P, ΔT), with P = M Ẋ − G Ṁ_T.
        Bw : numpy.ndarray
            (n_state, 2) for the held inputs w = (ΔT_target, u): ΔT_target = ΔT_ss(S) (K) and the
            hub torque u (N m).
        """
        n = self.n_dof
        Minv = self.M_inv
        # Ṁ_T = (c_M/τ)(ΔT_target − ΔT)
        kappa = self.c_M / self.tau
        A = np.zeros((2 * n + 1, 2 * n + 1))
        Bw = np.zeros((2 * n + 1, 2))
        MG = Minv @ self.G
        # Ẋ = M⁻¹P + M⁻¹G Ṁ_T
        A[:n, n : 2 * n] = Minv
        A[:n, 2 * n] = -kappa * MG
        Bw[:n, 0] = kappa * MG
        # Ṗ = −C Ẋ − K X + D Ṁ_T + e0 u
        A[n : 2 * n, :n] = -self.K
        A[n : 2 * n, n : 2 * n] = -self.C @ Minv
        A[n : 2 * n, 2 * n] = kappa * (self.C @ MG - self.D)
        Bw[n : 2 * n, 0] = -kappa * (self.C @ MG - self.D)
        Bw[n, 1] = 1.0
        # τ ΔṪ = ΔT_target − ΔT
        A[2 * n, 2 * n] = -1.0 / self.tau
        Bw[2 * n, 0] = 1.0 / self.tau
        return A, Bw

    def velocity_jump(self, d_dT_target: float) -> np.ndarray:
        """The jump of Ẋ when the held ΔT_target jumps (the impulse of M̈_T at a flux step).

        Parameters
        ----------
        d_dT_target : float
            Jump of ΔT_target, K.

        Returns
        -------
        numpy.ndarray
            ΔẊ, (N+1,), from M ΔẊ = G ΔṀ_T with ΔṀ_T = (c_M/τ) d_dT_target (rad/s, then modal rates).
        """
        return np.linalg.solve(self.M, self.G) * (self.c_M / self.tau) * d_dT_target

    def outputs(self, z: ArrayLike, w: ArrayLike) -> dict[str, np.ndarray]:
        """Physical outputs for states and held inputs.

        Parameters
        ----------
        z : array_like
            States, (..., n_state).
        w : array_like
            Held inputs (ΔT_target, u), (..., 2).

        Returns
        -------
        dict of numpy.ndarray
            ``theta``, ``theta_dot`` (rad, rad/s), ``theta_qs`` (rad, Eq 15), ``T_TID`` (N m, Eq 10, the
            finite part between flux jumps), ``tip`` (m, v(L)), ``dT`` (K), ``M_T`` (N m), ``H`` (N m s,
            Eq 5), each of shape (...); ``q`` and ``q_dot``, (..., N).
        """
        z = np.asarray(z, dtype=float)
        w = np.asarray(w, dtype=float)
        n = self.n_dof
        X, P, dT = z[..., :n], z[..., n : 2 * n], z[..., 2 * n]
        dT_target, u = w[..., 0], w[..., 1]
        M_T = self.c_M * dT
        M_T_dot = self.c_M * (dT_target - dT) / self.tau
        M_T_ddot = -M_T_dot / self.tau
        Minv = self.M_inv
        Xd = (P + np.multiply.outer(M_T_dot, self.G)) @ Minv.T
        F = np.multiply.outer(M_T_ddot, self.G) + np.multiply.outer(M_T_dot, self.D)
        F[..., 0] += u
        Xdd = (F - Xd @ self.C.T - X @ self.K.T) @ Minv.T
        tip = self.tip_qs(M_T) + X[..., 1:] @ self.modes.phi_tip
        H = self.I_sc * Xd[..., 0] + Xd[..., 1:] @ self.M[0, 1:] - self.g * M_T_dot
        return {
            "theta": X[..., 0],
            "theta_dot": Xd[..., 0],
            "theta_qs": self.g * M_T / self.I_sc,
            "T_TID": self.I_sc * Xdd[..., 0] - u,
            "tip": tip,
            "dT": dT,
            "M_T": M_T,
            "H": H,
            "q": X[..., 1:],
            "q_dot": Xd[..., 1:],
        }

    @cached_property
    def output_map(self) -> np.ndarray:
        """Matrix Y, (len(SCALAR_OUTPUTS), n_state + 2), with the :data:`SCALAR_OUTPUTS` = Y @ (z, w).

        The outputs are linear in the state and the held inputs, so Y is :meth:`outputs` of the unit vectors.
        """
        n = self.n_state
        basis = np.eye(n + 2)
        out = self.outputs(basis[:, :n], basis[:, n:])
        return np.array([out[name] for name in SCALAR_OUTPUTS])

    def shape_map(self, x: ArrayLike) -> np.ndarray:
        """Matrix V with v(x) = V @ z (Eq 17, v = −M_T x²/(2EI) + Σ q_n φ_n(x), is linear in the state).

        Parameters
        ----------
        x : array_like
            Stations along the appendage from its root, m (scalar or 1-D).

        Returns
        -------
        numpy.ndarray
            V, (len(x), n_state).
        """
        x = np.atleast_1d(np.asarray(x, dtype=float))
        n = self.n_dof
        V = np.zeros((x.size, self.n_state))
        V[:, 1:n] = self.modes.phi(x).T
        V[:, 2 * n] = -self.c_M * x**2 / (2.0 * self.app.EI)
        return V

    def shape(self, z: ArrayLike, x: ArrayLike) -> np.ndarray:
        """Deflected shape v(x) = v_qs(x) + Σ q_n φ_n(x) (Eq 17) for one state.

        Parameters
        ----------
        z : array_like
            One state, (n_state,).
        x : array_like
            Stations from the root, m.

        Returns
        -------
        numpy.ndarray
            v at each station, m (along B2).
        """
        return self.shape_map(x) @ z
