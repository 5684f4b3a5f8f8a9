"""The plant runtime without ROS: inputs at step boundaries, lockstep, reconfiguration, services, pacing.

Every trajectory is compared with the batch :func:`simulate` of the same
model (another code path: one matrix run over the whole input history); the
engine-agnostic contract is checked with a stand-in 3-axis plant whose
torque is a 3-vector.
"""

from __future__ import annotations

import numpy as np
import pytest
from runtime_util import run_until

from procs import REPO_ROOT
from thermal_attitude.model import params as P
from thermal_attitude.model.planar.plant import Plant
from thermal_attitude.model.planar.simulate import simulate
from thermal_attitude.runtime.inbox import checked_stamp
from thermal_attitude.runtime.planar import build_plant, publish_every
from thermal_attitude.runtime.runner import Request, Runtime

DT = 0.01
S0 = 1367.0
TOPICS = ("sun_flux", "eclipse", "control_torque")


def boom_values(**node) -> dict:
    """The boom preset, dark until an input lights it (sun.mode dark: the tests script the flux)."""
    _, values = P.load_yaml(REPO_ROOT / "config" / "boom.yaml")
    return P.validate({f"node.{k}": v for k, v in node.items()} | {"sim.dt": DT, "sun.mode": "dark"}, base=values)


def runtime(values: dict, samples: list | None = None, **callbacks) -> Runtime:
    on_sample = (lambda t, out: samples.append(out)) if samples is not None else (lambda t, out: None)
    return Runtime(build_plant(values), values, publish_every(values), TOPICS, on_sample=on_sample, **callbacks)


def scripted(values: dict, script: dict, **callbacks) -> tuple[Runtime, list]:
    """A threaded unlimited runtime sampling every step; ``script[k]`` is offered from the callback of sample k."""
    samples: list = []
    rt: Runtime

    def on_sample(t, out):
        samples.append(out)
        for args in script.get(len(samples) - 1, ()):
            rt.offer(*args)

    rt = Runtime(build_plant(values), values, publish_every(values), TOPICS, on_sample=on_sample, **callbacks)
    return rt, samples


def test_inputs_apply_at_the_step_boundary_after_their_arrival():
    values = boom_values(real_time_factor=0.0, publish_rate=100.0, stop_time=4.0)
    script = {36: [("sun_flux", "set_sun_flux", lambda: S0)], 299: [("eclipse", "set_eclipse", lambda: True)]}
    rt, samples = scripted(values, script)
    run_until(rt, lambda: rt.held() and len(samples) == 401)
    batch = simulate(values, duration=4.0, dt=DT, flux=lambda t: np.where((t > 0.365) & (t < 2.995), S0, 0.0))
    theta = np.array([s["theta"] for s in samples])
    scale = np.max(np.abs(batch["theta"]))
    assert scale > 0 and np.max(np.abs(theta - batch["theta"])) <= 1e-12 * scale
    assert [s["S"] for s in samples[36:38]] == [0.0, S0], "offered during step 36, applied at step 37"
    assert samples[-1]["t_S"] == pytest.approx(3.0, abs=1e-12), "the flux in use changed last at the eclipse"


def test_rejected_inputs_are_counted_and_change_nothing():
    rejected = []
    rt = runtime(boom_values(autostart=False), on_reject=lambda topic, exc: rejected.append((topic, str(exc))))

    def bad():
        raise ValueError("sun_flux: nan is not finite")

    assert not rt.offer("sun_flux", "set_sun_flux", bad)
    assert not rt.offer("control_torque", "set_torque", lambda: 1.0, stamp=(-1, 0))
    assert rt.offer("control_torque", "set_torque", lambda: 1.0, stamp=(0, 500_000_000))
    assert not rt.offer("control_torque", "set_torque", lambda: 1.0, stamp=(0, 400_000_000))
    rt.drain()
    c = rt.inbox.counts
    assert (c.accepted["sun_flux"], c.rejected["sun_flux"]) == (0, 1)
    assert (c.accepted["control_torque"], c.rejected["control_torque"]) == (1, 2)
    assert "out of order" in c.last_rejection and [t for t, _ in rejected] == ["sun_flux", *["control_torque"] * 2]
    assert rt.plant.plant.S == 0.0 and rt.plant.torque == 1.0


def test_stamp_checks():
    with pytest.raises(ValueError, match="ahead"):
        checked_stamp(1, 5, 0, 0, 1.0, "x")
    assert checked_stamp(1, 0, 0, 0, 1.0, "x") == 1_000_000_000, "exactly the lead is accepted"
    assert checked_stamp(2, 0, 2_000_000_000, 2_000_000_000, 0.0, "x") == 2_000_000_000, "an equal stamp is accepted"
    for sec, nanosec, words in [(-1, 0, "malformed"), (0, 10**9, "malformed"), (0, 1, "out of order")]:
        with pytest.raises(ValueError, match=words):
            checked_stamp(sec, nanosec, 2, 10, 1.0, "x")


def test_torque_timeout_zeroes_the_torque_at_the_step_it_expires():
    warnings = []
    values = boom_values(real_time_factor=0.0, publish_rate=100.0, stop_time=1.0, torque_timeout=0.5)
    rt, samples = scripted(values, {}, warn=warnings.append)
    rt.offer("control_torque", "set_torque", lambda: 2.0, stamp=(0, 0))
    run_until(rt, lambda: rt.held() and len(samples) == 101)
    assert [s["u"] for s in samples] == [2.0] * 50 + [0.0] * 51
    assert rt.stats.torque_timeouts == 1 and len(warnings) == 1 and "not refreshed" in warnings[0]


def test_services_reset_sunlight_and_run():
    samples: list = []
    rt = runtime(boom_values(autostart=False, real_time_factor=0.0, stop_time=1.0), samples)
    rt.inbox.put(Request("sunlight", True))
    rt.advance(30)
    assert rt.plant.plant.S == S0 and rt.t == pytest.approx(0.3)
    rt.inbox.put(req := Request("reset"))
    rt.drain()
    assert req.done.is_set() and rt.t == 0.0 and rt.plant.plant.S == 0.0 and rt.plant.torque == 0.0
    assert rt.inbox.newest_stamp == -1
    assert rt.request("run", True, timeout=0.0).startswith("queued")  # no stepping thread yet: not served
    run_until(rt, lambda: rt.held() and len(samples) == 51)
    assert [round(s["t"], 9) for s in samples] == [round(0.02 * k, 9) for k in range(51)], "50 Hz, held at 1 s"


def test_reconfiguration_keeps_the_sample_grid_and_the_held_inputs():
    values = boom_values(autostart=False)
    rt = runtime(values)
    rt.offer("sun_flux", "set_sun_flux", lambda: S0)
    rt.advance(3)
    new_values = P.validate({"appendage.L": 6.0}, base=values)
    rt.reconfigure(new_values, publish_every(new_values), build_plant(new_values))
    rt.advance(1)  # k = 3 is off the 50 Hz grid (2 steps per sample): not yet
    assert rt.plant.plant.params["appendage.L"] != 6.0
    rt.drain()  # k = 4: on the grid
    assert rt.plant.plant.params["appendage.L"] == 6.0 and rt.k == 0
    assert rt.t == pytest.approx(0.04) and rt.plant.t_S == pytest.approx(0.04) and rt.plant.plant.S == S0
    rt.advance(200)
    # the state carries over: another L changes the modes, so theta, theta_dot and Delta T are kept and the
    # appendage restarts at its quasistatic shape (q = 0, q_dot = 0); the momenta follow from the new model
    old, new = Plant(values), Plant(new_values)
    old.set_flux(S0)
    old.step(4)
    new.set_flux(S0)
    X, X_dot = np.zeros(new.model.n_dof), np.zeros(new.model.n_dof)
    X[0], X_dot[0] = old.outputs()["theta"], old.outputs()["theta_dot"]
    new.set_state(X, X_dot, old.outputs()["dT"])
    new.step(200)
    assert old.outputs()["theta"] != 0.0 and old.outputs()["dT"] > 0.0, "not at rest when rebuilt"
    assert rt.plant.outputs()["theta"] == pytest.approx(new.outputs()["theta"], rel=1e-12, abs=0.0)
    assert rt.plant.outputs()["dT"] == pytest.approx(new.outputs()["dT"], rel=1e-12, abs=0.0)


def test_lockstep_applies_the_torque_of_each_sample_over_the_next_step():
    values = boom_values(autostart=True, real_time_factor=0.0, lockstep=True, lockstep_timeout=30.0,
                         stop_time=2.0, publish_rate=100.0)
    samples: list = []
    rt: Runtime

    def controller(t, out):  # answers each sample from the stepping thread's callback, as a fast controller would
        samples.append(out)
        sec, nanosec = divmod(round(t * 1e9), 1_000_000_000)
        rt.offer("control_torque", "set_torque", lambda: -300.0 * out["theta"] - 900.0 * out["theta_dot"] + 1.0,
                 stamp=(sec, nanosec))

    rt = Runtime(build_plant(values), values, publish_every(values), TOPICS, on_sample=controller)
    rt.offer("sun_flux", "set_sun_flux", lambda: S0)
    run_until(rt, lambda: rt.held() and len(samples) == 201)
    assert rt.stats.lockstep_timeouts == 0
    for before, after in zip(samples, samples[1:], strict=False):
        assert after["u"] == -300.0 * before["theta"] - 900.0 * before["theta_dot"] + 1.0


class ThreeAxisStandIn:
    """The runtime's plant contract with a 3-vector torque: a rigid body, J ω̇ = u, explicit steps."""

    dt = 0.01

    def __init__(self):
        self.reset()

    def reset(self):
        self.k, self.t0, self.w, self.u = 0, 0.0, np.zeros(3), np.zeros(3)

    @property
    def t(self):
        return self.t0 + self.k * self.dt

    def start_at(self, t):
        self.t0 = t - self.k * self.dt

    def step(self, n=1):
        for _ in range(n):
            self.w = self.w + self.dt * self.u / 10.0
            self.k += 1

    def outputs(self):
        return {"t": self.t, "w": self.w.copy()}

    def set_torque(self, u):
        self.u = np.asarray(u, dtype=float)


def test_any_plant_with_the_contract_runs_and_a_vector_torque_times_out_to_zero_vector():
    values = boom_values(autostart=False, torque_timeout=0.1)
    rt = Runtime(ThreeAxisStandIn(), values, 1, ("control_torque",), on_sample=lambda t, out: None)
    rt.offer("control_torque", "set_torque", lambda: np.array([1.0, -2.0, 3.0]), stamp=(0, 0))
    rt.advance(20)
    assert np.allclose(rt.plant.w, 0.1 * np.array([1.0, -2.0, 3.0]) / 10.0)
    assert np.array_equal(rt.plant.u, np.zeros(3)) and rt.stats.torque_timeouts == 1
