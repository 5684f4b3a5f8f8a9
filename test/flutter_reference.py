"""Independent reference for thermal flutter: a hub + Hermite-cubic FE beam with slope-dependent lagged heating.

This module shares no code with :mod:`thermal_attitude.model` (nor with :mod:`fe_reference`).  It models the
planar problem in the body-frame displacement v(x, t) of a cantilever rooted at R_sc on a hub of inertia I_hub,
rotating by θ about B3, bending along B2 (no modal split, no quasistatic part):

* DOFs Y = (θ, v_1, v_1', …, v_n, v_n') at the element end nodes (node 0 clamped);
* mass and stiffness from T = ½∫ρA (ẋ-terms) and U = ∫ ½EI v''² + M_T v'' dx, so that a thermal moment
  distribution M_T(x) loads DOF i with −∫M_T N_i'' dx;
* the sun s fixed in B at θ0 from the root→tip axis a = B1 towards b = B2 (s = cos θ0 a + sin θ0 b).  To first order
  in the slope the local axis is a + v' b, so the flux across the section is S (sin θ0 − v' cos θ0): the
  temperature difference that the slope adds lags with τ at every Gauss point,

      τ ∂δT/∂t = −κ v'(x, t) − δT,     κ = cos θ0 · dΔT_ss/dS · S,     δM_T = c_M δT;

* the uniform part of the heating is constant (full sun, sun fixed in B), so the perturbation about the
  equilibrium is the homogeneous system above.  Its eigenvalues give the growth rates; :meth:`FlutterFE.propagate`
  steps it exactly (matrix exponential) for the time-domain checks.

For one mode with frequency ω, damping ζ and the lag, the characteristic equation is the cubic of
:func:`cubic_roots`, with the gain g = c_M κ φ'(L)²/(2ω²) of the mass-normalised fixed-base mode
(:meth:`FlutterFE.single_mode_gain`; ∫φ''φ' dx = φ'(L)²/2).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import eig, eigh, expm

_XI, _W = np.polynomial.legendre.leggauss(5)
_XI = 0.5 * (_XI + 1.0)
_W = 0.5 * _W


def _hermite(xi: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cubic Hermite N, N', N'' (each (4, len(xi))) on an element of length h, x-derivatives."""
    N = np.array([1 - 3 * xi**2 + 2 * xi**3, h * (xi - 2 * xi**2 + xi**3), 3 * xi**2 - 2 * xi**3, h * (xi**3 - xi**2)])
    d1 = np.array([(-6 * xi + 6 * xi**2) / h, 1 - 4 * xi + 3 * xi**2, (6 * xi - 6 * xi**2) / h, 3 * xi**2 - 2 * xi])
    d2 = np.array([(-6 + 12 * xi) / h**2, (-4 + 6 * xi) / h, (6 - 12 * xi) / h**2, (6 * xi - 2) / h])
    return N, d1, d2


def tube_constants(*, R_tube, h_wall, rho, c, k, absorptivity, alpha_cte, EI):
    """(c_M, dΔT_ss/dS, τ) of the thin-walled boom tube from the paper's Eq 2, 23 and 25, written out here."""
    tau = R_tube**2 * rho * c / k
    dTdS = absorptivity * tau / (rho * c * h_wall)
    c_M = 0.5 * EI * alpha_cte / R_tube  # ½πEα h R² with E = EI/(πR³h)
    return c_M, dTdS, tau


@dataclass(frozen=True)
class FlutterFE:
    """The hub + FE beam with slope-lagged heating.  Build with :meth:`build`."""

    M: np.ndarray
    K: np.ndarray
    C: np.ndarray
    F_T: np.ndarray
    """(n_dof, n_g): the load of δT at each Gauss point, −c_M w_g N_i''(x_g)."""
    S_g: np.ndarray
    """(n_g, n_dof): v'(x_g) = S_g Y."""
    kappa: float
    tau: float
    tip_slope_dof: int
    m_tip: float = 0.0

    @classmethod
    def build(cls, *, I_hub, R_sc, L, rhoA, EI, m_tip, c_M, tau, kappa, zeta=0.0, damping="modal", n_el=40):
        """Assemble, with ζ on the beam's fixed-base modes (mass-normalised shapes Φ of the clamped beam):

        * ``modal``: each mode rings down at ratio ζ, C = M_b Φ diag(2ζω) Φᵀ M_b;
        * ``distributed``: c = 2ζω_n ρA on the beam only (not the tip mass), the diagonal of Φᵀ C Φ kept:
          C = M_b Φ diag(2ζω_n Φ_nᵀ M_beam Φ_n) Φᵀ M_b, so mode n rings down at ζ times the beam's share of its
          modal mass.
        """
        if damping not in ("modal", "distributed"):
            raise ValueError(f"damping must be modal or distributed, got {damping!r}")
        h = L / n_el
        nd = 1 + 2 * n_el
        M, K = np.zeros((nd, nd)), np.zeros((nd, nd))
        F_T, S_g = np.zeros((nd, n_el * _XI.size)), np.zeros((n_el * _XI.size, nd))
        M[0, 0] = I_hub
        N, d1, d2 = _hermite(_XI, h)
        for e in range(n_el):
            dofs = np.array([2 * e - 1, 2 * e, 2 * e + 1, 2 * e + 2])  # v_e, v_e', v_{e+1}, v_{e+1}'
            keep = dofs >= 1
            x = R_sc + (e + _XI) * h  # distance from the hub centre
            Me = rhoA * h * (N * _W) @ N.T
            Ke = EI * h * (d2 * _W) @ d2.T
            mth = rhoA * h * (N * _W) @ x  # θ–v coupling ∫ρA (R+x) N
            Ith = rhoA * h * np.sum(_W * x**2)
            d = dofs[keep]
            M[np.ix_(d, d)] += Me[np.ix_(keep, keep)]
            K[np.ix_(d, d)] += Ke[np.ix_(keep, keep)]
            M[0, d] += mth[keep]
            M[d, 0] += mth[keep]
            M[0, 0] += Ith
            g = slice(e * _XI.size, (e + 1) * _XI.size)
            F_T[d, g] = -c_M * h * (d2 * _W)[keep]
            S_g[g, d] = d1[keep].T
        tip = nd - 2
        M_beam = M[1:, 1:].copy()
        M[tip, tip] += m_tip
        M[0, tip] += m_tip * (R_sc + L)
        M[tip, 0] += m_tip * (R_sc + L)
        M[0, 0] += m_tip * (R_sc + L) ** 2
        Mb, Kb = M[1:, 1:], K[1:, 1:]
        w2, Phi = eigh(Kb, Mb)
        share = np.ones_like(w2) if damping == "modal" else np.einsum("in,ij,jn->n", Phi, M_beam, Phi)
        C = np.zeros_like(M)
        C[1:, 1:] = Mb @ Phi @ np.diag(2.0 * zeta * np.sqrt(w2) * share) @ Phi.T @ Mb
        return cls(M, K, C, F_T, S_g, float(kappa), float(tau), nd - 1, float(m_tip))

    @property
    def n_dof(self) -> int:
        return self.M.shape[0]

    def fixed_base_modes(self) -> tuple[np.ndarray, np.ndarray]:
        """(ω (rad/s), mass-normalised shapes (n_dof − 1, n)) of the clamped beam."""
        w2, Phi = eigh(self.K[1:, 1:], self.M[1:, 1:])
        return np.sqrt(w2), Phi

    def beam_share(self) -> np.ndarray:
        """The beam's share of each fixed-base mode's modal mass, 1 − m_tip φ_n(L)² (mass-normalised shapes)."""
        _, Phi = self.fixed_base_modes()
        return 1.0 - self.m_tip * Phi[self.tip_slope_dof - 2] ** 2

    def single_mode_gain(self, n: int = 0) -> tuple[float, float]:
        """(ω_n, g_n = c_M κ φ_n'(L)²/(2ω_n²)) of fixed-base mode n, from its FE shape (c_M from F_T)."""
        w, Phi = self.fixed_base_modes()
        slope_tip = Phi[self.tip_slope_dof - 1, n]
        # c_M from the load of a uniform δT = 1: Σ_g F_T[:, g] on the tip rotation is −c_M
        c_M = -self.F_T[self.tip_slope_dof].sum()
        return w[n], c_M * self.kappa * slope_tip**2 / (2.0 * w[n] ** 2)

    def system(self) -> np.ndarray:
        """A of ẋ = A x, x = (Y, Ẏ, δT_g)."""
        nd, ng = self.n_dof, self.S_g.shape[0]
        Minv = np.linalg.inv(self.M)
        A = np.zeros((2 * nd + ng, 2 * nd + ng))
        A[:nd, nd : 2 * nd] = np.eye(nd)
        A[nd : 2 * nd, :nd] = -Minv @ self.K
        A[nd : 2 * nd, nd : 2 * nd] = -Minv @ self.C
        A[nd : 2 * nd, 2 * nd :] = Minv @ self.F_T
        A[2 * nd :, :nd] = -self.kappa * self.S_g / self.tau
        A[2 * nd :, 2 * nd :] = -np.eye(ng) / self.tau
        return A

    def eigenvalues(self) -> np.ndarray:
        return eig(self.system(), right=False)

    def oscillatory(self) -> np.ndarray:
        """Eigenvalues with Im > 0, by increasing frequency."""
        lam = self.eigenvalues()
        lam = lam[lam.imag > 1e-3]  # the lag cluster at −1/τ is real (round-off gives it ~1e-6 imaginary parts)
        return lam[np.argsort(lam.imag)]

    def mode_state(self, n: int = 0, amplitude: float = 1e-3) -> np.ndarray:
        """An initial state: fixed-base mode n with tip deflection ``amplitude`` (m), at rest, δT = 0."""
        _, Phi = self.fixed_base_modes()
        x = np.zeros(self.system().shape[0])
        shape = Phi[:, n] / Phi[self.tip_slope_dof - 2, n]
        x[1 : self.n_dof] = amplitude * shape
        return x

    def propagate(self, x0: np.ndarray, dt: float, n_steps: int) -> np.ndarray:
        """States at k dt, k = 0 … n_steps (exact: matrix exponential of the linear system)."""
        Phi = expm(self.system() * dt)
        out = np.empty((n_steps + 1, x0.size))
        out[0] = x0
        for k in range(n_steps):
            out[k + 1] = Phi @ out[k]
        return out

    def tip(self, X: np.ndarray) -> np.ndarray:
        """Tip deflection (m, B2) of states X (…, n_state)."""
        return X[..., self.tip_slope_dof - 1]

    def thermal_power(self, X: np.ndarray) -> np.ndarray:
        """Power of the slope-dependent thermal load on the beam, W: Ẏᵀ F_T δT."""
        nd = self.n_dof
        return np.einsum("ki,ij,kj->k", X[:, nd : 2 * nd], self.F_T, X[:, 2 * nd :])


def cubic_roots(omega: float, zeta: float, tau: float, g: float) -> np.ndarray:
    """Roots of τs³ + (1 + 2ζωτ)s² + (2ζω + ω²τ)s + ω²(1 − g) = 0 (one mode, lagged slope feedback)."""
    return np.roots([tau, 1.0 + 2.0 * zeta * omega * tau, 2.0 * zeta * omega + omega**2 * tau, omega**2 * (1.0 - g)])


def cubic_stable(omega: float, zeta: float, tau: float, g: float) -> bool:
    """Routh–Hurwitz of the cubic: g < 1 and 2ζ(1 + 2ζB + B²) + B g > 0, B = ωτ."""
    B = omega * tau
    return g < 1.0 and 2.0 * zeta * (1.0 + 2.0 * zeta * B + B**2) + B * g > 0.0


def envelope_rate(t: np.ndarray, y: np.ndarray) -> float:
    """Growth rate (1/s) of an oscillation's envelope: a straight-line fit of log|peak| against peak time.

    Peaks are the local maxima of |y| refined by a parabola through the three samples around each.
    """
    a = np.abs(y)
    i = np.where((a[1:-1] > a[:-2]) & (a[1:-1] >= a[2:]))[0] + 1
    y0, y1, y2 = a[i - 1], a[i], a[i + 1]
    den = y0 - 2 * y1 + y2
    off = np.where(den != 0, 0.5 * (y0 - y2) / den, 0.0)
    peak = y1 - 0.25 * (y0 - y2) * off
    tp = t[i] + off * (t[1] - t[0])
    return float(np.polyfit(tp, np.log(peak), 1)[0])


def critical_zeta(make, n: int = 0, zeta_max: float = 0.1) -> float:
    """The damping ζ at which the n-th oscillatory eigenvalue of ``make(ζ)`` (a :class:`FlutterFE`) has Re λ = 0.

    0 when it is stable undamped; found by Brent's method on Re λ(ζ) in [0, zeta_max].
    """
    from scipy.optimize import brentq

    def growth(zeta):
        return make(zeta).oscillatory()[n].real

    if growth(0.0) <= 0.0:
        return 0.0
    return float(brentq(growth, 0.0, zeta_max, xtol=1e-12, rtol=1e-10))
