"""Fixed-base cantilever with tip mass: frequencies, mode shapes, modal integrals.

A Bernoulli–Euler beam of length L, mass per length ρA and stiffness EI is
clamped at x = 0 and carries a point mass m_tip (no rotatory inertia) at
x = L.  Free vibration (Eq 11–12 with θ = 0, M_T = 0) gives, with λ = βL and
μ = m_tip/(ρA L), the frequency equation

    1 + cos λ cosh λ + μ λ (cos λ sinh λ − sin λ cosh λ) = 0,

solved here divided by cosh λ so that it stays O(1) for any mode number.  The
shapes are

    φ(x) = cosh βx − cos βx − σ (sinh βx − sin βx),
    σ = (cosh λ + cos λ)/(sinh λ + sin λ)           (φ''(L) = 0),

evaluated in a form with no growing exponentials (see :func:`_shape_terms`),
so that N = 50 modes are as accurate as N = 1.  Shapes are normalised to
∫φ² dx = L.  Modal integrals are taken by Gauss–Legendre quadrature with
enough nodes to be exact to rounding for every retained mode.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.optimize import brentq


def frequency_function(lam: float, mu: float) -> float:
    """Frequency equation of the cantilever with tip mass, divided by cosh λ (zero at the eigenvalues λ_n).

    Parameters
    ----------
    lam : float
        λ = βL.
    mu : float
        Tip-mass ratio μ = m_tip / (ρA L).

    Returns
    -------
    float
        1/cosh λ + cos λ + μλ (cos λ tanh λ − sin λ).
    """
    return 1.0 / math.cosh(lam) + math.cos(lam) + mu * lam * (math.cos(lam) * math.tanh(lam) - math.sin(lam))


def eigenvalues(mu: float, N: int) -> np.ndarray:
    """First N roots λ_n = β_n L of the frequency equation.

    Parameters
    ----------
    mu : float
        Tip-mass ratio μ = m_tip / (ρA L), finite and ≥ 0.
    N : int
        Number of roots, ≥ 1.

    Returns
    -------
    numpy.ndarray
        (N,) λ_1 < … < λ_N.
    """
    if N < 1:
        raise ValueError(f"N must be >= 1, got {N}")
    if not (math.isfinite(mu) and mu >= 0.0):
        raise ValueError(f"tip-mass ratio mu must be finite and >= 0, got {mu}")
    roots: list[float] = []
    step = math.pi / 64.0
    a = 1e-9
    fa = frequency_function(a, mu)
    while len(roots) < N:
        b = a + step
        fb = frequency_function(b, mu)
        if fa == 0.0:
            roots.append(a)
        elif fa * fb < 0.0:
            roots.append(brentq(frequency_function, a, b, args=(mu,), xtol=1e-15, rtol=1e-15))
        a, fa = b, fb
    return np.array(roots[:N])


@lru_cache(maxsize=32)
def _gauss_legendre(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss–Legendre nodes and weights on [−1, 1] (cached: they depend on n only)."""
    return np.polynomial.legendre.leggauss(n)


def _shape_terms(lam: float, xi: np.ndarray):
    """Stable pieces of φ and its derivatives at ξ = x/L ∈ [0, 1].

    With s = λξ, cosh s − σ sinh s = E1 + E2 where E1 = ½(1−σ)eˢ and
    E2 = ½(1+σ)e⁻ˢ.  1 − σ = (sin λ − cos λ − e^{−λ})/(sinh λ + sin λ), so
    E1 = (sin λ − cos λ − e^{−λ}) e^{s−λ} / (1 − e^{−2λ} + 2 sin λ e^{−λ}),
    which never overflows.  Returns (E1, E2, cos s, sin s, σ).
    """
    em = math.exp(-lam)
    denom = 1.0 - em * em + 2.0 * math.sin(lam) * em
    sigma = (1.0 + em * em + 2.0 * math.cos(lam) * em) / denom
    s = lam * xi
    E1 = (math.sin(lam) - math.cos(lam) - em) * np.exp(s - lam) / denom
    E2 = 0.5 * (1.0 + sigma) * np.exp(-s)
    return E1, E2, np.cos(s), np.sin(s), sigma


def shape_derivatives(lam: float, xi: np.ndarray):
    """Unnormalised φ, φ'/β, φ''/β², φ'''/β³ of one mode.

    Parameters
    ----------
    lam : float
        The mode's λ_n.
    xi : array_like
        Stations ξ = x/L in [0, 1].

    Returns
    -------
    tuple of numpy.ndarray
        The four derivatives, each shaped as ``xi``.
    """
    E1, E2, co, si, sigma = _shape_terms(lam, np.asarray(xi, dtype=float))
    return (
        E1 + E2 - co + sigma * si,
        E1 - E2 + si + sigma * co,
        E1 + E2 + co - sigma * si,
        E1 - E2 - si - sigma * co,
    )


@dataclass(frozen=True)
class CantileverModes:
    """Fixed-base modes of a cantilever with tip mass.

    Attributes: ``lam`` (λ_n), ``beta`` (1/m), ``omega`` (rad/s), ``scale``
    (normalisation factors so that ∫φ_n² dx = L), and the quadrature nodes
    ``x`` (m) and weights ``w`` (m) on [0, L].
    """

    L: float
    rhoA: float
    EI: float
    m_tip: float
    N: int
    lam: np.ndarray
    omega: np.ndarray
    scale: np.ndarray
    x: np.ndarray
    w: np.ndarray

    @classmethod
    def solve(cls, L: float, rhoA: float, EI: float, m_tip: float, N: int) -> CantileverModes:
        """Solve the eigenproblem for the first N modes.

        Parameters
        ----------
        L, rhoA, EI, m_tip : float
            Length (m), mass per length ρA (kg/m), bending stiffness (N m²) and tip mass (kg).
        N : int
            Number of modes.

        Returns
        -------
        CantileverModes
        """
        lam = eigenvalues(m_tip / (rhoA * L), N)
        omega = lam**2 * math.sqrt(EI / (rhoA * L**4))
        n_quad = 64 + 4 * int(math.ceil(lam[-1]))
        g, gw = _gauss_legendre(n_quad)
        x = 0.5 * L * (g + 1.0)
        w = 0.5 * L * gw
        raw = np.array([shape_derivatives(lk, x / L)[0] for lk in lam])
        scale = np.sqrt(L / (raw**2 @ w))
        return cls(L, rhoA, EI, m_tip, N, lam, omega, scale, x, w)

    @property
    def beta(self) -> np.ndarray:
        """Wavenumbers β_n = λ_n / L, 1/m."""
        return self.lam / self.L

    def phi(self, x, derivative: int = 0) -> np.ndarray:
        """d^k φ_n/dx^k of every mode.

        Parameters
        ----------
        x : array_like
            Positions along the beam, m.
        derivative : int
            k, 0 to 3.

        Returns
        -------
        numpy.ndarray
            (N, len(x)), in m^−k.
        """
        xi = np.atleast_1d(np.asarray(x, dtype=float)) / self.L
        out = np.empty((self.N, xi.size))
        for n, lk in enumerate(self.lam):
            out[n] = shape_derivatives(lk, xi)[derivative] * self.scale[n] * self.beta[n] ** derivative
        return out

    def integral(self, f_x: np.ndarray, derivative: int = 0) -> np.ndarray:
        """∫_0^L f(x) φ_n^(k)(x) dx by the Gauss–Legendre rule.

        Parameters
        ----------
        f_x : numpy.ndarray
            f sampled at the quadrature nodes ``x``.
        derivative : int
            k, 0 to 3.

        Returns
        -------
        numpy.ndarray
            (N,).
        """
        return self.phi(self.x, derivative) @ (self.w * f_x)

    def gram(self, derivative: int = 0) -> np.ndarray:
        """∫_0^L φ_n^(k) φ_m^(k) dx.

        Parameters
        ----------
        derivative : int
            k, 0 to 3.

        Returns
        -------
        numpy.ndarray
            (N, N).
        """
        P = self.phi(self.x, derivative)
        return (P * self.w) @ P.T

    @property
    def phi_tip(self) -> np.ndarray:
        """φ_n(L); shape (N,)."""
        return self.phi([self.L])[:, 0]
