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

:func:`modal_matrices` builds the modal rows of Eq 19 (mass, stiffness, damping under the ``modal`` or the
``distributed`` reading of ζ, and the quasistatic forcing) for both engines.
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


DAMPING_READINGS = ("modal", "distributed")
"""How ζ enters the modal equations (:func:`modal_matrices`)."""


@dataclass(frozen=True)
class ModalMatrices:
    """The modal rows of Eq 19 for one bending direction, in the coordinates q_n of :class:`CantileverModes`.

    ``M_qq``, ``K_qq``, ``C_qq`` (N × N); ``p`` the quasistatic forcing of M̈_T (the p_n of the G vector);
    ``d`` the quasistatic forcing of Ṁ_T through the damping (the D vector); ``phi_tip`` φ_n(L).
    """

    M_qq: np.ndarray
    K_qq: np.ndarray
    C_qq: np.ndarray
    p: np.ndarray
    d: np.ndarray
    phi_tip: np.ndarray


def modal_matrices(modes: CantileverModes, zeta, damping: str = "modal") -> ModalMatrices:
    """Mass, stiffness and damping of the fixed-base modes and the quasistatic forcing (Eq 19), for both engines.

    The shapes are normalised to ∫φ_n² dx = L, so M_qq = diag(m_n) with the modal mass
    m_n = ρA∫φ_n² + m_tip φ_n(L)² (the modes are orthogonal under that inner product) and
    p_n = [ρA∫x²φ_n + m_tip L²φ_n(L)]/(2EI) = −(∫ρA v_qs φ_n + m_tip v_qs(L) φ_n(L))/M_T.

    * ``modal``: C = diag(2ζ_nω_n) on the mass-normalised modes φ_n/√m_n, i.e. C_qq = diag(2ζ_nω_n m_n); the
      damping acts on the whole body-frame velocity v̇ = v̇_qs + Σ q̇_n φ_n, so its Ṁ_T forcing is
      d_n = 2ζ_nω_n p_n.  Mode n rings down at ratio ζ_n.
    * ``distributed``: Eq 7 and Eq 19 as printed, c = 2ζ_nω_nρA on the beam only, the diagonal of
      c∫φ_nφ_m kept: C_qq = diag(2ζ_nω_nρA∫φ_n²), d_n = 2ζ_nω_nρA∫x²φ_n/(2EI).  Mode n rings down at
      ζ_n ρA∫φ_n²/m_n (:func:`effective_zeta`).

    Parameters
    ----------
    modes : CantileverModes
        The fixed-base modes (L, ρA, EI, m_tip, N).
    zeta : float or array_like
        ζ for every mode, or N per-mode ratios ζ_n.
    damping : str
        ``"modal"`` or ``"distributed"``.

    Returns
    -------
    ModalMatrices
    """
    if damping not in DAMPING_READINGS:
        raise ValueError(f"damping must be one of {', '.join(DAMPING_READINGS)}, got {damping!r}")
    zeta_n = np.broadcast_to(np.asarray(zeta, dtype=float), (modes.N,))
    tip = modes.phi_tip
    gram = modes.gram()
    x2phi = modes.integral(modes.x**2)
    M_qq = modes.rhoA * gram + modes.m_tip * np.outer(tip, tip)
    p = (modes.rhoA * x2phi + modes.m_tip * modes.L**2 * tip) / (2.0 * modes.EI)
    two_zeta_omega = 2.0 * zeta_n * modes.omega
    if damping == "modal":
        C_qq, d = np.diag(two_zeta_omega * np.diag(M_qq)), two_zeta_omega * p
    else:
        c_n = two_zeta_omega * modes.rhoA
        C_qq, d = np.diag(c_n * np.diag(gram)), c_n * x2phi / (2.0 * modes.EI)
    return ModalMatrices(M_qq, modes.EI * modes.gram(derivative=2), C_qq, p, d, tip)


def modal_mass(modes: CantileverModes) -> tuple[np.ndarray, np.ndarray]:
    """The modal mass of each mode and the tip's share of it.

    Parameters
    ----------
    modes : CantileverModes
        The fixed-base modes.

    Returns
    -------
    tuple of numpy.ndarray
        (m_n, s_n): m_n = ρA∫φ_n² + m_tip φ_n(L)² (kg, shapes with ∫φ² = L) and s_n = m_tip φ_n(L)²/m_n.
    """
    tip2 = modes.m_tip * modes.phi_tip**2
    m_n = modes.rhoA * np.diag(modes.gram()) + tip2
    return m_n, tip2 / m_n


def effective_zeta(modes: CantileverModes, zeta, damping: str = "modal") -> np.ndarray:
    """The damping ratio each fixed-base mode rings down at under a damping reading.

    Parameters
    ----------
    modes : CantileverModes
        The fixed-base modes.
    zeta : float or array_like
        ζ, or N per-mode ratios.
    damping : str
        ``"modal"`` (ζ_n) or ``"distributed"`` (ζ_n (1 − s_n), s_n the tip's share of the modal mass).

    Returns
    -------
    numpy.ndarray
        (N,) ratios.
    """
    if damping not in DAMPING_READINGS:
        raise ValueError(f"damping must be one of {', '.join(DAMPING_READINGS)}, got {damping!r}")
    zeta_n = np.broadcast_to(np.asarray(zeta, dtype=float), (modes.N,)).copy()
    return zeta_n if damping == "modal" else zeta_n * (1.0 - modal_mass(modes)[1])
