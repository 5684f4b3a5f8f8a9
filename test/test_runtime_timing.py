"""Stepping by events: the boundary each input acts from, in real-time, unlimited and lockstep modes.

The runtime advances the plant from event to event in one product (several
physics steps per telemetry sample here), so these tests use a sample every
ten steps.  Every trajectory is compared with the batch :func:`simulate` of
the same inputs at the boundaries the semantics name (one matrix run over
the whole history, another code path), to 1e-12 of the signal's peak.  The
real-time test checks the boundary against the pacing schedule and the
wall-clock instants around each offer, which holds however loaded the
machine is; nothing here asserts a duration.
"""

from __future__ import annotations

import queue
import threading
import time

import numpy as np
import pytest
from runtime_util import run_until

from procs import REPO_ROOT
from thermal_attitude.model import params as P
from thermal_attitude.model.planar.simulate import simulate
from thermal_attitude.runtime.planar import build_plant, publish_every
from thermal_attitude.runtime.runner import Runtime

DT, RATE = 0.001, 100.0
EVERY = round(1 / (RATE * DT))
TOPICS = ("sun_flux", "control_torque")
FLUXES = (1367.0, 400.0, 900.0, 0.0, 1200.0)


def boom_values(**node) -> dict:
    _, values = P.load_yaml(REPO_ROOT / "config" / "boom.yaml")
    return P.validate({f"node.{k}": v for k, v in node.items()} | {"sim.dt": DT, "node.publish_rate": RATE,
                                                                   "sun.mode": "dark"}, base=values)


def wait_samples(rt: Runtime, samples: list, n: int, timeout: float = 60.0) -> None:
    """Wait (a condition, with a generous timeout) until n more samples are in."""
    target, deadline = len(samples) + n, time.monotonic() + timeout
    while len(samples) < target:
        assert rt.stats.loop_errors == 0, rt.stats.last_loop_error
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.001)


def recording(values: dict, **callbacks) -> tuple[Runtime, list]:
    """A runtime that keeps every sample's outputs."""
    samples: list = []
    return Runtime(build_plant(values), values, publish_every(values), TOPICS,
                   on_sample=lambda t, out: samples.append(out), **callbacks), samples


def steps_of(t) -> np.ndarray:
    return np.rint(np.asarray(t) / DT).astype(int)


def piecewise(changes: list[tuple[int, float]]):
    """A callable of t: the value of the last change at a boundary k ≤ t/dt (0 before the first)."""
    ks = np.array([k for k, _ in changes])
    vs = np.array([0.0] + [v for _, v in changes])

    def f(t):
        return vs[np.searchsorted(ks, steps_of(t), side="right")]
    return f


def assert_matches_batch(values: dict, samples: list, flux: list, torque: list | None = None,
                         names=("theta", "theta_dot", "T_TID", "tip")) -> None:
    """Every sample equals the batch run with these (boundary, value) changes, to 1e-12 of the peak."""
    k = steps_of([s["t"] for s in samples])
    assert np.all(k == EVERY * np.arange(len(samples))), "one sample every EVERY steps, none missing"
    batch = simulate(values, duration=k[-1] * DT, dt=DT, flux=piecewise(flux),
                     torque=None if torque is None else piecewise(torque))
    for name in names:
        got = np.array([s[name] for s in samples])
        scale = np.max(np.abs(batch[name]))
        assert scale > 0 and np.max(np.abs(got - batch[name][k])) <= 1e-12 * scale, name


def flux_changes(samples: list) -> list[tuple[int, float]]:
    """(boundary, flux) of each change the samples show, from the flux in use and its time t_S."""
    changes = []
    for s in samples:
        k = round(s["t_S"] / DT)
        if s["S"] != (changes[-1][1] if changes else 0.0):
            changes.append((k, s["S"]))
    return changes


def test_unlimited_input_offered_at_a_sample_acts_from_the_next_step_and_matches_the_batch():
    values = boom_values(real_time_factor=0.0, stop_time=20.0)
    samples: list = []
    rt: Runtime
    script = {3: FLUXES[0], 250: FLUXES[1], 1200: FLUXES[2]}

    def on_sample(t, out):
        samples.append(out)
        m = len(samples) - 1
        if m in script:
            rt.offer("sun_flux", "set_sun_flux", lambda S=script[m]: S)

    rt = Runtime(build_plant(values), values, publish_every(values), TOPICS, on_sample=on_sample)
    run_until(rt, lambda: rt.held() and len(samples) == 2001)
    expected = [(EVERY * m + 1, S) for m, S in script.items()]
    assert flux_changes(samples) == expected, "offered while sample m went out: acts from step 10 m + 1"
    assert rt.stats.steps == 20000, "every physics step computed"
    assert_matches_batch(values, samples, expected)


def test_unlimited_inputs_from_another_thread_act_at_boundaries_and_match_the_batch():
    values = boom_values(real_time_factor=0.0)  # no stop time: the run lasts until the feeder is done
    rt, samples = recording(values)
    stop, done_at = threading.Event(), []

    def feeder():
        for S in FLUXES:
            n = len(samples)
            while len(samples) < n + 200 and not stop.is_set():
                time.sleep(0.001)
            rt.offer("sun_flux", "set_sun_flux", lambda S=S: S)
        done_at.append(len(samples))

    thread = threading.Thread(target=feeder)
    thread.start()
    try:
        run_until(rt, lambda: done_at and len(samples) >= done_at[0] + 200)
    finally:
        stop.set()
        thread.join()
    changes = flux_changes(samples)
    assert [S for _, S in changes] == list(FLUXES)
    assert_matches_batch(values, samples, changes)


def test_real_time_input_acts_from_the_first_boundary_due_at_or_after_its_arrival():
    values = boom_values(real_time_factor=1.0, max_lag=0.0)
    prepared: list = []
    rt, samples = recording(values, on_prepare=lambda t, out: prepared.append((t, out)))
    windows = []
    rt.start()
    try:
        for S in FLUXES:
            wait_samples(rt, samples, 3)  # a few samples apart, so that each change shows in the telemetry
            before = time.monotonic()
            rt.offer("sun_flux", "set_sun_flux", lambda S=S: S)
            windows.append((before, time.monotonic()))
        wait_samples(rt, samples, 3)
    finally:
        rt.stop()
    changes = flux_changes(samples)
    assert [S for _, S in changes] == list(FLUXES)
    for (j, _), (before, after) in zip(changes, windows, strict=True):
        assert rt.pacer.deadline(j) >= before, "not before the boundary its arrival falls in"
        assert rt.pacer.deadline(j - 1) < after, "not after it either"
    assert_matches_batch(values, samples, changes)
    assert len(rt.stats.overhead) == len(samples) - 1 and all(x >= 0.0 for x in rt.stats.overhead)
    sent_ahead = {id(out) for _, out in prepared} & {id(s) for s in samples}
    assert sent_ahead, "samples computed before their deadline went out as prepared"


@pytest.mark.parametrize("rtf", [0.0, 1.0])
@pytest.mark.parametrize("answered_on", ["the stepping thread", "another thread"])
def test_lockstep_torque_acts_from_its_sample_and_other_inputs_from_the_next_step(rtf, answered_on):
    """The controller answers in ``on_sample`` itself, or on a thread of its own (as the node's executor does:
    unlimited, the answer is then served on that thread, the next sample sent from there)."""
    values = boom_values(real_time_factor=rtf, lockstep=True, lockstep_timeout=30.0, stop_time=2.0)
    samples: list = []
    sent: queue.SimpleQueue = queue.SimpleQueue()
    done = threading.Event()
    rt: Runtime

    def law(out) -> float:
        return -300.0 * out["theta"] - 900.0 * out["theta_dot"] + 1.0

    def answer(t, out):
        if len(samples) == 40:
            rt.offer("sun_flux", "set_sun_flux", lambda: FLUXES[0])
        sec, nanosec = divmod(round(t * 1e9), 1_000_000_000)
        rt.offer("control_torque", "set_torque", lambda: law(out), stamp=(sec, nanosec))

    def controller(t, out):
        samples.append(out)
        answer(t, out) if answered_on == "the stepping thread" else sent.put((t, out))

    def controller_thread():
        while not done.is_set():
            try:
                answer(*sent.get(timeout=0.05))
            except queue.Empty:
                pass

    rt = Runtime(build_plant(values), values, publish_every(values), TOPICS, on_sample=controller)
    thread = threading.Thread(target=controller_thread, daemon=True)
    thread.start()
    try:
        run_until(rt, lambda: rt.held() and len(samples) == 201)
    finally:
        done.set()
        thread.join()
    assert rt.stats.lockstep_timeouts == 0
    served_there = answered_on == "another thread" and rtf == 0.0
    assert (rt.stats.answers_served_on_arrival > 100) == served_there, rt.stats.answers_served_on_arrival
    assert flux_changes(samples) == [(EVERY * 39 + 1, FLUXES[0])], "the flux offered at sample 39 acts from 391"
    for before, after in zip(samples, samples[1:], strict=False):
        assert after["u"] == law(before), "the torque of sample m acts over the steps after it"
    torques = [(EVERY * m, law(s)) for m, s in enumerate(samples[:-1])]
    # a sample goes out before the torque that answers it: its T_TID (which feeds the torque through) is the
    # batch's just before that boundary, so the state outputs are compared
    assert_matches_batch(values, samples, flux_changes(samples), torques, names=("theta", "theta_dot", "tip"))


def test_torque_timeout_and_stop_time_fall_between_samples():
    values = boom_values(real_time_factor=0.0, torque_timeout=0.0252, stop_time=0.0573)
    rt, samples = recording(values)
    rt.offer("control_torque", "set_torque", lambda: 2.0, stamp=(0, 0))
    run_until(rt, lambda: rt.held())
    assert rt.k == 57, "held at the first boundary at or after stop_time - dt/2"
    assert [s["u"] for s in samples] == [2.0, 2.0, 2.0, 0.0, 0.0, 0.0]
    assert rt.stats.torque_timeouts == 1
    assert rt.plant.outputs()["u"] == 0.0
    assert_matches_batch(values, samples, [], [(0, 2.0), (25, 0.0)])


@pytest.mark.parametrize("n", [1, 7, 512, 1300])
def test_k_step_products_equal_repeated_single_steps(n):
    _, values = P.load_yaml(REPO_ROOT / "config" / "boom.yaml")
    prop = build_plant(values).plant.propagator
    rng = np.random.default_rng(n)
    z, w = rng.normal(size=prop.n_state), np.array([3.0, -0.5])
    ref = z
    for _ in range(n):
        ref = prop.Phi @ ref + prop.Gamma @ w  # the single step, Φ z + Γ w
    got = prop.advance(z, w, n)
    assert np.max(np.abs(got - ref)) <= 1e-12 * np.max(np.abs(ref))
    count = min(4, prop.horizon // n)
    if count:
        rows = prop.ahead(z, w, n, count)
        assert np.max(np.abs(rows[-1, :prop.n_state] - prop.advance(z, w, n * count))) <= 1e-12 * np.max(np.abs(ref))
        assert np.all(rows[:, prop.n_state:] == w)
