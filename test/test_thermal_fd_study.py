"""The paper's thermal claims against the FD models (docs/thermal.md), and the rows ``paper --json`` gains."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.optimize import brentq

from thermal_attitude.model.planar.presets import thermal_model
from thermal_attitude.model.thermal.fd_panel import HoneycombPanelFD
from thermal_attitude.studies import thermal_fd_study as study

S0 = 1367.0


@pytest.fixture(scope="module")
def panel_steps():
    return study.step_responses(thermal_model(study.fd_params("solar_panel")))


@pytest.fixture(scope="module")
def boom_steps():
    return study.step_responses(thermal_model(study.fd_params("boom")))


def test_panel_eq2_is_not_20_percent_above_the_fd_time_constant(panel_steps):
    """With 6061-T6 facesheets the FD panel is slower than Eq 2, not 20 % faster; heating and cooling agree."""
    tau2 = 9.525e-3**2 * 36.8 * 921.0 / 1.5
    assert 2.0 < panel_steps["tau63_heat"] < 2.3 and 2.0 < panel_steps["tau63_cool"] < 2.3
    assert -0.1 < tau2 / panel_steps["tau63_heat"] - 1.0 < 0.0
    assert abs(panel_steps["tau63_cool"] / panel_steps["tau63_heat"] - 1.0) < 0.05
    A, tau = panel_steps["fit_heat"]
    assert abs(tau / panel_steps["tau63_heat"] - 1.0) < 0.05 and abs(A / panel_steps["dT_ss"] - 1.0) < 0.02


def test_panel_20_percent_holds_at_about_three_quarters_of_the_facesheet_heat_capacity():
    tau2 = thermal_model(study.fd_params("solar_panel")).tau
    f = study.face_factor_for(tau2 / 1.2)
    assert 0.7 < f < 0.85
    assert_allclose(study.heating_tau63(study.panel_variant(f, f)), tau2 / 1.2, rtol=2e-3)
    # radiation is not the cause: switching it off moves τ₆₃ by under 2 %
    with_rad = study.heating_tau63(study.panel_variant())
    assert abs(study.heating_tau63(study.panel_variant(radiation=False)) / with_rad - 1.0) < 0.02


def test_panel_with_massless_faces_and_no_radiation_has_the_slab_time_constant():
    """The limit where the FD panel is the slab heated at y = 0 and insulated at y = L: τ₆₃ from the series."""
    L, kappa = 9.525e-3, 1.5 / (36.8 * 921.0)
    n = np.arange(1, 400, 2)

    def fraction(t):  # ΔT(t) / ΔT(∞) of the slab series
        return 1.0 - 8.0 / math.pi**2 * np.sum(np.exp(-(n**2) * math.pi**2 * kappa * t / L**2) / n**2)

    slab = brentq(lambda t: fraction(t) - (1.0 - math.exp(-1.0)), 1e-4, 1.0, xtol=1e-10)
    fine = HoneycombPanelFD(t_core=L, t_face=2.54e-4, rho=36.8, k=1.5, c=921.0, absorptivity=0.79,
                                  emissivity=0.0, emissivity_lower=0.0, alpha_cte=2.3e-5, EI=817.0, rho_face=0.0,
                                  n_core=64)
    assert_allclose(study.heating_tau63(fine, horizon=10.0), slab, rtol=2e-3)


def test_boom_steady_delta_T_is_eq23_with_the_radiating_time_constant():
    th = thermal_model(study.fd_params("boom"))
    ss = th.dT_steady(S0)
    assert_allclose(ss, study.eq23(th, th.lag.tau_tube), rtol=1e-3)  # Eq 23 with τ of Eq 24
    assert study.eq23(th, th.lag.tau_eq2) / ss - 1.0 > 0.03  # Eq 23 with τ of Eq 2: 3.9 % high


def test_boom_cooling_follows_eq24_and_heating_is_two_speed(boom_steps):
    th = thermal_model(study.fd_params("boom"))
    assert_allclose(boom_steps["tau63_cool"], th.lag.tau_tube, rtol=0.01)
    assert_allclose(boom_steps["fit_cool"][1], th.lag.tau_tube, rtol=0.01)
    # from 200 K the tube radiates less: ΔT heads for more than ΔT_ss, then sinks as the tube warms
    assert boom_steps["fit_heat"][0] > 1.02 * boom_steps["dT_ss"]
    assert boom_steps["tau63_heat"] < th.lag.tau_tube < th.lag.tau_eq2


def test_orbit_schedule_has_the_36_minute_umbra_and_10_second_ramps():
    flux, period = study.orbit_schedule(3)
    assert_allclose(period, 5676.98, atol=0.05)
    t = np.arange(0.0, 3 * period, 0.5)
    S = flux(t)
    assert_allclose(np.sum(S == 0.0) * 0.5, 3 * study.ECLIPSE, atol=3 * 0.5)
    ramp = (S > 0.0) & (S < S0)
    assert_allclose(np.sum(ramp) * 0.5, 6 * study.PENUMBRA, atol=6 * 0.5)


def test_paper_rows_layout_and_values():
    rows = study.paper_rows()
    assert set(rows) == {"boom", "solar_panel"}
    for name, r in rows.items():
        assert set(r) == set(study.FD_ROWS)
        for key in ("tau63_fd_s", "dT_ss_fd_K"):
            assert set(r[key]) == {"ours", "paper", "rel_diff"}
            assert_allclose(r[key]["rel_diff"], r[key]["ours"] / r[key]["paper"] - 1.0, rtol=1e-12)
        at = r["dT_fd_at_K"]
        assert at["t_s"] == list(study.SAMPLE_TIMES[name]) and len(at["ours"]) == len(at["paper"])
        assert np.all(np.diff(at["ours"]) > 0)  # heating
        A, tau = study.PAPER_EQ1[name]
        assert_allclose(at["paper"], A * -np.expm1(-np.array(at["t_s"]) / tau), rtol=1e-12)
    th = thermal_model(study.fd_params("solar_panel"))
    assert_allclose(rows["solar_panel"]["dT_ss_fd_K"]["ours"], th.lag.dT_steady(S0), rtol=1e-8)  # Eq 26–27
    assert_allclose(rows["solar_panel"]["tau63_fd_s"]["paper"], 1.99 / 1.2)
    merged = study.add_paper_rows({"boom": {"tau_s": {"ours": 1.0}}, "solar_panel": {}})
    assert set(merged["boom"]) == {"tau_s", *study.FD_ROWS}
