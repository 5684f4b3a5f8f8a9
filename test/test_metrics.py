"""The run metrics: each measurement on signals with a known answer; one definition for make run, sweep, paper."""

from __future__ import annotations

import math

import numpy as np
import pytest

from thermal_attitude.cli import demo
from thermal_attitude.model import params as P
from thermal_attitude.model.planar.presets import BOOM, SOLAR_PANEL
from thermal_attitude.model.planar.simulate import simulate
from thermal_attitude.studies import metrics as M
from thermal_attitude.studies import paper, sweep


def test_upward_crossings_of_a_sine_are_its_period_starts():
    t = np.linspace(0.0, 10.0, 10_001)
    crossings = M.upward_crossings(t, np.sin(2.0 * math.pi * 0.7 * t - 0.3))
    expected = (0.3 / (2.0 * math.pi) + np.arange(7)) / 0.7
    np.testing.assert_allclose(crossings, expected, atol=1e-6)


def test_the_frequency_of_a_decaying_oscillation_is_counted_without_bias_after_the_settling_time():
    t = np.arange(0.0, 200.0, 0.01)
    f, tau = 0.23, 3.0
    decaying = 0.5 * np.exp(-t / 400.0) * np.sin(2 * np.pi * f * t)
    assert M.measured_frequency(t, decaying, tau, f) == pytest.approx(f, rel=1e-6)
    # crossings before 10 τ are not counted: a transient that shifts them early on changes nothing
    disturbed = decaying + 0.4 * np.exp(-t / tau)
    crossings = M.settled_crossings(t, disturbed, tau, f)
    assert crossings[0] > 10 * tau and crossings[-1] <= 10 * tau + 20 / f and crossings.size in (20, 21)
    assert M.measured_frequency(t, disturbed, tau, f) == pytest.approx(f, rel=1e-6)
    # nor after 20 periods: noise once the oscillation has died out changes nothing either
    noisy = np.where(t > 10 * tau + 21 / f, 1e-3 * np.sin(2 * np.pi * 7.7 * t), decaying)
    assert M.measured_frequency(t, noisy, tau, f) == pytest.approx(f, rel=1e-6)
    assert math.isnan(M.measured_frequency(t, decaying + 0.6, tau, f))  # never crosses zero
    assert math.isnan(M.measured_frequency(t, decaying, 19.5, f))  # settles at 195 s: one crossing left


def test_the_mean_over_whole_periods_is_the_offset_of_a_sine():
    t = np.arange(0.0, 100.0, 0.001)
    y = np.sin(2 * np.pi * 0.3 * t + 1.0)
    assert M.mean_over_periods(t, 0.7 + 0.2 * y, y, 1.0, 0.3) == pytest.approx(0.7, abs=1e-6)
    assert math.isnan(M.mean_over_periods(t, y, y + 2.0, 1.0, 0.3))


def test_peak_to_peak_is_max_minus_min_over_the_run():
    t = np.arange(0.0, 50.0, 0.01)
    x = 0.5 * np.exp(-t / 40.0) * np.sin(2 * np.pi * 0.5 * t) + 3.0
    # the first swing: the peak near t = 0.5 s and the trough near 1.5 s
    assert M.peak_to_peak(x) == pytest.approx(0.5 * (math.exp(-0.5 / 40.0) + math.exp(-1.5 / 40.0)), rel=1e-5)
    assert M.peak_to_peak(np.array([2.0, -1.0, 0.5])) == 3.0


def test_every_metric_is_documented():
    p = P.validate(BOOM)
    assert list(M.point_metrics(p, 300.0, 0.02)) == list(M.METRICS)


@pytest.mark.parametrize("name,preset", [("boom", BOOM), ("solar_panel", SOLAR_PANEL)])
def test_make_run_sweep_and_paper_report_the_same_numbers_for_the_same_run(name, preset):
    p = P.validate(preset)
    run = paper.application_run(name)
    from_sweep = sweep.evaluate_point(p, 600.0, 0.01, samples_per_period=4)
    from_demo = demo.summarize(p, simulate(p, duration=600.0, dt=0.01))
    assert from_sweep["dt_s"] == 0.01
    assert run.metrics == from_sweep == from_demo
    values = paper.our_values(run)
    for key in ("jitter_pp_deg", "tip_pp_m", "theta_ss_deg", "f_system_Hz"):
        assert values[key] == from_sweep[key]
    # the tip oscillation has the jitter's frequency: one mode dominates both, and the higher modes shift
    # single crossings, which limits a count over 20 cycles to a few 1e-4
    assert values["f_tip_Hz"] == pytest.approx(from_sweep["f_measured_Hz"], rel=1e-3)
