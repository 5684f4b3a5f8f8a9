"""Independent finite-element reference: rigid hub + Hermite-cubic Euler–Bernoulli beam.

This module shares no code with :mod:`thermal_attitude.model`.  It discretises
the same energies (Eq 5–6) directly, in the body-frame displacement v itself
(no quasistatic split, no fixed-base modes):

* DOFs Y = (θ, v_1, v_1', …, v_n, v_n') at the n element end nodes (node 0
  is clamped, Eq 12a–b);
* kinetic energy Eq 5 → mass matrix with M_θθ = I_sc (Eq 9, integrated
  element by element), M_θv = ∫ρA(R+x)N dx + m_tip(R+L)N(L), and the
  consistent beam mass ∫ρA N Nᵀ dx plus m_tip on the tip displacement;
* potential energy Eq 6 → K = ∫EI N''N''ᵀ dx, and ∫v''M_T dx = M_T v'(L),
  i.e. the thermal moment is the consistent nodal moment −M_T on the tip
  rotation DOF.

All element integrals use 4-point Gauss–Legendre quadrature, exact for every
integrand here (polynomials of degree ≤ 6).  The undamped response to
M_T(t) = M_Tss(1 − e^{−t/τ}) starting at rest is evaluated in closed form
by superposing the FE eigenmodes (:meth:`FEReference.step_response`), and
independently by exact time stepping of the first-order system with the
thermal moment as an extra state (:meth:`FEReference.integrate`, matrix
exponential).  Because the load is M_T itself (continuous
at t = 0) and not its second derivative, this model has no impulse at a flux
step: it checks the modal model's impulse handling from outside.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import eigh, expm

_GAUSS_XI, _GAUSS_W = np.polynomial.legendre.leggauss(4)
_GAUSS_XI = 0.5 * (_GAUSS_XI + 1.0)  # on [0, 1]
_GAUSS_W = 0.5 * _GAUSS_W


def hermite_shapes(xi: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Cubic Hermite shape functions N (4, n) and their second x-derivatives on an element of length h."""
    xi = np.asarray(xi, dtype=float)
    N = np.array([1 - 3 * xi**2 + 2 * xi**3, h * (xi - 2 * xi**2 + xi**3), 3 * xi**2 - 2 * xi**3, h * (xi**3 - xi**2)])
    d2 = np.array([-6 + 12 * xi, h * (-4 + 6 * xi), 6 - 12 * xi, h * (6 * xi - 2)]) / h**2
    return N, d2


@dataclass(frozen=True)
class FEReference:
    """Hub + beam FE model.  Build with :meth:`build`; matrices act on Y = (θ, v_1, v_1', …)."""

    M: np.ndarray
    K: np.ndarray
    f: np.ndarray
    L: float
    EI: float

    @classmethod
    def build(cls, *, I_hub: float, R_sc: float, L: float, rhoA: float, EI: float, m_tip: float,
              n_el: int) -> FEReference:
        """Assemble M, K and the unit thermal-moment load vector f (F = f M_T) for n_el equal elements."""
        h = L / n_el
        N, d2 = hermite_shapes(_GAUSS_XI, h)
        w = _GAUSS_W * h
        Me = rhoA * (N * w) @ N.T
        Ke = EI * (d2 * w) @ d2.T
        n_full = 1 + 2 * (n_el + 1)
        M = np.zeros((n_full, n_full))
        K = np.zeros((n_full, n_full))
        I_sc = I_hub + m_tip * (R_sc + L) ** 2
        for e in range(n_el):
            dofs = 1 + 2 * e + np.arange(4)
            x = (e + _GAUSS_XI) * h
            M[np.ix_(dofs, dofs)] += Me
            K[np.ix_(dofs, dofs)] += Ke
            coupling = rhoA * N @ (w * (R_sc + x))
            M[0, dofs] += coupling
            M[dofs, 0] += coupling
            I_sc += rhoA * np.sum(w * (R_sc + x) ** 2)
        M[0, 0] = I_sc
        tip_v, tip_slope = n_full - 2, n_full - 1
        M[tip_v, tip_v] += m_tip
        M[0, tip_v] += m_tip * (R_sc + L)
        M[tip_v, 0] += m_tip * (R_sc + L)
        f = np.zeros(n_full)
        f[tip_slope] = -1.0
        keep = np.r_[0, 3:n_full]  # drop the clamped root (v_0 = v_0' = 0)
        return cls(M[np.ix_(keep, keep)], K[np.ix_(keep, keep)], f[keep], L, EI)

    @property
    def tip(self) -> int:
        """Index of the tip displacement v(L) in Y."""
        return self.M.shape[0] - 2

    def fixed_base_frequencies(self) -> np.ndarray:
        """Cantilever frequencies with the hub held (θ ≡ 0), rad/s."""
        lam = eigh(self.K[1:, 1:], self.M[1:, 1:], eigvals_only=True)
        return np.sqrt(lam)

    def system_frequencies(self) -> np.ndarray:
        """Free hub + beam frequencies (rigid-body zero dropped), rad/s."""
        lam = eigh(self.K, self.M, eigvals_only=True)
        return np.sqrt(np.clip(lam[1:], 0.0, None))

    def modes(self) -> tuple[np.ndarray, np.ndarray]:
        """Free-free eigenpairs (ω², M-normalised Φ), low modes accurate to relative rounding.

        A plain ``eigh(K, M)`` has absolute eigenvalue errors ~ ε·ω_max², which for
        fine meshes is a relative error of 1e-7 in ω_1² (a visible phase drift over
        hundreds of periods).  Solving M φ = μ (K + sM) φ instead, with the shift s
        near ω_1², gives the low modes (large μ = 1/(ω² + s)) to relative rounding.
        """
        s = eigh(self.K, self.M, eigvals_only=True, subset_by_index=(1, 1))[0]
        mu, Phi = eigh(self.M, self.K + s * self.M)
        mu, Phi = mu[::-1], Phi[:, ::-1]
        lam = np.clip(1.0 / mu - s, 0.0, None)
        return lam, Phi / np.sqrt(mu)

    def static_tip(self, M_T: float) -> float:
        """Tip displacement of the clamped beam under a constant thermal moment, m."""
        return float(np.linalg.solve(self.K[1:, 1:], self.f[1:] * M_T)[self.tip - 1])

    def _outputs(self, Y: np.ndarray, Yd: np.ndarray, Ydd: np.ndarray) -> dict[str, np.ndarray]:
        """θ, θ̇, tip, H = ∂T/∂θ̇ and T_TID (Eq 10) from Y, Ẏ, Ÿ of shape (n_t, n_dof)."""
        return {
            "theta": Y[:, 0],
            "theta_dot": Yd[:, 0],
            "tip": Y[:, self.tip],
            "H": Yd @ self.M[0],
            "T_TID": -(Ydd[:, 1:] @ self.M[0, 1:]),
        }

    def step_response(self, t: np.ndarray, M_Tss: float, tau: float) -> dict[str, np.ndarray]:
        """Closed-form undamped response to M_T = M_Tss(1 − e^{−t/τ}) from rest, by FE mode superposition.

        Each M-normalised mode obeys η̈ + ω²η = f_k M_T(t), η(0) = η̇(0) = 0, so
        η = f_k M_Tss [(1 − cos ωt)/ω² − (e^{−at} − cos ωt + (a/ω) sin ωt)/(a² + ω²)], a = 1/τ,
        written with sinc so that the rigid-body mode (ω = 0) is exact too.
        """
        t = np.asarray(t, dtype=float)[:, None]
        lam, Phi = self.modes()
        om = np.sqrt(lam)[None, :]
        a = 1.0 / tau
        fk = (Phi.T @ self.f) * M_Tss
        s = t * np.sinc(om * t / np.pi)  # sin(ωt)/ω
        half = 0.5 * t * np.sinc(om * t / (2.0 * np.pi))  # sin(ωt/2)/ω
        one_minus_cos = 2.0 * half**2  # (1 − cos ωt)/ω²
        ex, co = np.exp(-a * t), np.cos(om * t)
        den = a * a + om * om
        eta = fk * (one_minus_cos - (ex - co + a * s) / den)
        eta_d = fk * (s - (-a * ex + om * om * s + a * co) / den)
        eta_dd = fk * (1.0 - ex) - om * om * eta
        return self._outputs(eta @ Phi.T, eta_d @ Phi.T, eta_dd @ Phi.T)

    def integrate(self, dt: float, n_steps: int, M_Tss: float, tau: float) -> dict[str, np.ndarray]:
        """The same response by time stepping: the exact matrix exponential of the augmented system.

        s = (Y, Ẏ, M_T, 1) obeys ṡ = A s with Ÿ = M⁻¹(f M_T − K Y) and τ Ṁ_T = M_Tss − M_T, so
        s_{k+1} = expm(A dt) s_k from s_0 = (0, 0, 0, 1); samples at t_k = k dt.
        """
        n = self.M.shape[0]
        Minv = np.linalg.inv(self.M)
        A = np.zeros((2 * n + 2, 2 * n + 2))
        A[:n, n : 2 * n] = np.eye(n)
        A[n : 2 * n, :n] = -Minv @ self.K
        A[n : 2 * n, 2 * n] = Minv @ self.f
        A[2 * n, 2 * n], A[2 * n, 2 * n + 1] = -1.0 / tau, M_Tss / tau
        Phi = expm(A * dt)
        S = np.empty((n_steps + 1, 2 * n + 2))
        S[0] = 0.0
        S[0, -1] = 1.0
        for k in range(n_steps):
            S[k + 1] = Phi @ S[k]
        Y, Yd, M_T = S[:, :n], S[:, n : 2 * n], S[:, 2 * n]
        Ydd = (np.multiply.outer(M_T, self.f) - Y @ self.K.T) @ Minv.T
        return self._outputs(Y, Yd, Ydd)
