"""Absolute-deadline pacing (thermal_attitude.runtime.pacing) on a simulated clock: no drift, catch-up, resync.

The clock is simulated so that each sleep overshoots by a known amount; a
pacer that slept relative to "now" would drift by the sum of the overshoots,
the absolute-deadline pacer by at most one overshoot.
"""

from __future__ import annotations

import pytest

from thermal_attitude.runtime.pacing import Pacer


class SimClock:
    """time.monotonic stand-in; ``Sleeper.wait`` advances it."""

    def __init__(self):
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


class Sleeper:
    """threading.Event stand-in: wait(dt) sleeps dt + overshoot on the simulated clock."""

    def __init__(self, clock: SimClock, overshoot: float):
        self.clock, self.overshoot = clock, overshoot
        self.sleeps = 0

    def wait(self, dt: float) -> bool:
        self.sleeps += 1
        self.clock.t += dt + self.overshoot
        return False

    def is_set(self) -> bool:
        return False


def run(pacer: Pacer, sleeper: Sleeper, n: int, work=lambda k: 0.0, k0: int = 0) -> None:
    """n steps: do ``work(k)`` seconds of computation, then wait for step k + 1."""
    for k in range(k0, k0 + n):
        sleeper.clock.t += work(k)
        assert pacer.wait(k + 1, sleeper)


def test_sleep_overshoot_does_not_accumulate():
    clock = SimClock()
    dt, overshoot, n = 0.01, 0.0004, 10_000
    pacer, sleeper = Pacer(dt, 1.0, clock=clock), Sleeper(clock, overshoot)
    pacer.restart(0)
    start = clock.t
    run(pacer, sleeper, n, work=lambda k: 0.002)
    drift = (clock.t - start) - n * dt
    assert 0.0 <= drift <= overshoot + 1e-9, "sim time and wall time stay within one sleep overshoot"
    assert n * overshoot > 100 * drift, "a relative sleep would have drifted by n x overshoot"
    count, p50, p99, worst = pacer.take_lateness()
    assert count == n and p50 == pytest.approx(overshoot) and worst == pytest.approx(overshoot)
    assert pacer.overruns == 0


def test_late_steps_catch_up_without_skipping():
    clock = SimClock()
    dt = 0.01
    pacer, sleeper = Pacer(dt, 1.0, clock=clock), Sleeper(clock, 0.0)
    pacer.restart(0)
    start = clock.t
    stall = 0.055  # one step takes 5.5 periods longer
    run(pacer, sleeper, 100, work=lambda k: stall if k == 50 else 0.001)
    assert clock.t - start == pytest.approx(100 * dt), "back on the absolute schedule after catching up"
    # steps 51..55 start late by 4.6, 3.6, 2.6, 1.6, 0.6 periods (+ the work): the first four missed their slot
    assert pacer.overruns == 4
    assert pacer.resyncs == 0


def test_max_lag_restarts_the_schedule():
    clock = SimClock()
    dt = 0.01
    pacer, sleeper = Pacer(dt, 1.0, max_lag=0.5, clock=clock), Sleeper(clock, 0.0)
    pacer.restart(0)
    start = clock.t
    run(pacer, sleeper, 100, work=lambda k: 2.0 if k == 10 else 0.0)
    assert pacer.resyncs == 1
    # the stalled step's own period is absorbed in the stall; the 2 s are not caught up
    assert clock.t - start == pytest.approx(2.0 + 99 * dt)


def test_real_time_factor_scales_the_period_and_zero_is_unlimited():
    clock = SimClock()
    pacer, sleeper = Pacer(0.01, 20.0, clock=clock), Sleeper(clock, 0.0)
    pacer.restart(0)
    run(pacer, sleeper, 2000)
    assert clock.t - 100.0 == pytest.approx(2000 * 0.01 / 20.0)
    clock2 = SimClock()
    unlimited, sleeper2 = Pacer(0.01, 0.0, clock=clock2), Sleeper(clock2, 0.0)
    unlimited.restart(0)
    run(unlimited, sleeper2, 2000)
    assert sleeper2.sleeps == 0 and clock2.t == 100.0


def test_bad_configuration_is_rejected():
    with pytest.raises(ValueError, match="dt > 0"):
        Pacer(0.0, 1.0)
    with pytest.raises(ValueError):
        Pacer(0.01, -1.0)
