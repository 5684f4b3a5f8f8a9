"""Fixed-base cantilever (+ tip mass) eigenproblem: closed forms, the FE reference, mode-shape identities."""

import math

import numpy as np
import pytest
from fe_reference import FEReference
from numpy.testing import assert_allclose
from scipy.integrate import quad

from thermal_attitude.model.beam import CantileverModes, eigenvalues

# Roots of 1 + cos λ cosh λ = 0 (clamped-free beam), standard tabulated values (e.g. Blevins, Table 8-1).
CLAMPED_FREE = [1.87510406871196, 4.69409113297418, 7.85475743823761, 10.9955407348755, 14.1371683910465]


def test_clamped_free_roots():
    assert_allclose(eigenvalues(0.0, 5), CLAMPED_FREE, rtol=1e-13)


@pytest.mark.parametrize("N", [20, 40])
def test_clamped_free_asymptotics_many_modes(N):
    """cos λ = −1/cosh λ ⇒ λ_n = (2n−1)π/2 + (−1)^{n+1}·2e^{−(2n−1)π/2} + O(e^{−2λ})."""
    n = np.arange(1, N + 1)
    lam0 = (2 * n - 1) * math.pi / 2
    approx = lam0 + (-1.0) ** (n + 1) * 2 * np.exp(-lam0)
    lam = eigenvalues(0.0, N)
    assert_allclose(lam[5:], approx[5:], rtol=0, atol=1e-12)
    assert np.all(np.diff(lam) > 2.5)  # no root skipped or repeated


def test_tip_mass_tabulated_root():
    # μ = m_tip/(ρA L) = 1: λ_1 = 1.24792 (Blevins, Formulas for Natural Frequency and Mode Shape, Table 8-8)
    assert_allclose(eigenvalues(1.0, 1)[0], 1.24792, atol=1e-5)


@pytest.mark.parametrize("rhoA,EI,m_tip", [(0.087, 84.0, 1.5), (1.77, 817.0, 0.0), (0.5, 10.0, 20.0)])
def test_frequencies_match_fe_cantilever(rhoA, EI, m_tip):
    fe = FEReference.build(I_hub=1.0, R_sc=1.0, L=7.5, rhoA=rhoA, EI=EI, m_tip=m_tip, n_el=40)
    modes = CantileverModes.solve(7.5, rhoA, EI, m_tip, 3)
    # Hermite cubics converge as h⁴: at 40 elements the FE error of mode 3 is ~1e-6
    assert_allclose(modes.omega, fe.fixed_base_frequencies()[:3], rtol=3e-6)


def modes_boom(N=6):
    return CantileverModes.solve(7.5, 0.087, 84.0, 1.5, N)


def test_normalisation_and_mass_orthogonality():
    m = modes_boom()
    for i in range(m.N):
        norm, _ = quad(lambda x, i=i: m.phi([x])[i, 0] ** 2, 0.0, m.L, limit=200, epsabs=0, epsrel=1e-12)
        assert_allclose(norm, m.L, rtol=1e-10)
    P = m.rhoA * m.gram() + m.m_tip * np.outer(m.phi_tip, m.phi_tip)
    off = P - np.diag(np.diag(P))
    assert np.abs(off).max() < 1e-11 * np.abs(np.diag(P)).max()


def test_boundary_conditions():
    m = modes_boom()
    at0 = [m.phi([0.0], d)[:, 0] for d in (0, 1)]
    assert_allclose(at0, 0.0, atol=1e-12)  # Eq 12a–b
    assert_allclose(m.phi([m.L], 2)[:, 0] / m.beta**2, 0.0, atol=1e-10)  # Eq 12d with M_T = 0
    # Eq 12c with θ = 0: EI φ'''(L) = m_tip φ̈(L) = −m_tip ω² φ(L)
    assert_allclose(m.EI * m.phi([m.L], 3)[:, 0], -m.m_tip * m.omega**2 * m.phi_tip, rtol=1e-9)


def test_field_equation_and_rayleigh_quotient():
    m = modes_boom()
    x = np.linspace(0.5, 7.0, 9)
    h = 1e-4
    d4 = (m.phi(x + h, 3) - m.phi(x - h, 3)) / (2 * h)
    assert_allclose(d4 / m.beta[:, None] ** 4, m.phi(x), rtol=0, atol=1e-6)
    # EI ∫φ''² = ω² (ρA ∫φ² + m_tip φ(L)²), with independent quadrature
    for i in range(m.N):
        strain, _ = quad(lambda s, i=i: m.phi([s], 2)[i, 0] ** 2, 0.0, m.L, limit=200, epsrel=1e-12)
        kinetic = m.rhoA * m.L + m.m_tip * m.phi_tip[i] ** 2
        assert_allclose(m.EI * strain, m.omega[i] ** 2 * kinetic, rtol=1e-9)


def test_fifty_modes_well_conditioned():
    m = CantileverModes.solve(7.5, 1.77, 817.0, 0.0, 50)
    assert np.all(np.isfinite(m.phi(m.x)))
    assert_allclose(np.diag(m.gram()), m.L, rtol=1e-11)
    off = m.gram() - np.diag(np.diag(m.gram()))
    assert np.abs(off).max() < 1e-10 * m.L
    scale = np.outer(m.beta**2, m.beta**2) * m.L
    assert_allclose(m.gram(2) / scale, np.eye(m.N), rtol=0, atol=1e-9)


@pytest.mark.parametrize("mu,N", [(-0.1, 3), (math.nan, 3), (0.5, 0)])
def test_eigenvalues_reject_bad_input(mu, N):
    with pytest.raises(ValueError):
        eigenvalues(mu, N)
