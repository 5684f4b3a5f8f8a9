"""The independent flutter reference (test/flutter_reference.py) on its own: the cubic, and the orientation.

Conventions: θ0 is the angle from the appendage's root→tip axis a to the direction towards the sun s
(cos θ0 = s·a), measured towards the first bending direction b_1.  θ0 < 90°: the tip points towards the sun.
"""

import numpy as np
import pytest
from flutter_reference import FlutterFE, cubic_roots, cubic_stable, envelope_rate, tube_constants

BOOM = dict(L=7.5, rhoA=0.087, EI=84.0, m_tip=1.5)
TUBE = dict(R_tube=0.00953, h_wall=0.000203, rho=8026.0, c=502.0, k=16.6, absorptivity=0.3, alpha_cte=1.69e-5,
            EI=84.0)


def reference(theta0_deg, zeta=0.0, I_hub=1e9):
    c_M, dTdS, tau = tube_constants(**TUBE)
    kappa = np.cos(np.radians(theta0_deg)) * dTdS * 1367.0
    return FlutterFE.build(I_hub=I_hub, R_sc=1.0, c_M=c_M, tau=tau, kappa=kappa, zeta=zeta, n_el=40, **BOOM)


@pytest.mark.parametrize("theta0", [135.0, 45.0])
def test_fe_first_mode_matches_the_single_mode_cubic(theta0):
    fe = reference(theta0)
    omega, g = fe.single_mode_gain(0)
    roots = cubic_roots(omega, 0.0, fe.tau, g)
    root = roots[roots.imag > 0][0]
    lam = fe.oscillatory()[0]
    assert lam.real == pytest.approx(root.real, rel=2e-3)
    assert lam.imag == pytest.approx(root.imag, rel=1e-6)
    assert np.sign(g) == np.sign(np.cos(np.radians(theta0)))


@pytest.mark.slow
def test_tip_away_from_the_sun_flutters_and_towards_decays_in_the_time_domain():
    rates = {}
    for theta0 in (135.0, 45.0):
        fe = reference(theta0)
        X = fe.propagate(fe.mode_state(0, 1e-3), 0.1, 30000)
        t = np.arange(X.shape[0]) * 0.1
        rates[theta0] = envelope_rate(t, fe.tip(X))
        assert rates[theta0] == pytest.approx(fe.oscillatory()[0].real, rel=0.02)
        work = np.trapezoid(fe.thermal_power(X), t)
        assert np.sign(work) == np.sign(rates[theta0])  # the thermal load feeds the mode exactly when it grows
    assert rates[135.0] > 3e-4 and rates[45.0] < -3e-4


def test_cubic_routh_hurwitz_criterion_matches_its_roots():
    rng = np.random.default_rng(0)
    for _ in range(200):
        omega, zeta, tau = rng.uniform(0.1, 5), rng.uniform(0, 0.01), rng.uniform(1, 100)
        g = rng.uniform(-0.1, 1.2)
        assert cubic_stable(omega, zeta, tau, g) == bool(np.all(cubic_roots(omega, zeta, tau, g).real < 0))
