"""The live planar plant without ROS: the config's sun schedule, and the state across a physics rebuild.

The schedule is checked through the runtime's stepping thread (unlimited: bursts from one product, so the
schedule's breakpoints bound them) against the batch :func:`simulate` of the same parameter set with no
inputs: the flux sample for sample bit for bit, the trajectory to 1e-12 of each signal's peak.  The state
carried across a rebuild is checked against the model's own stepping with the state set by hand.
"""

from __future__ import annotations

import numpy as np
import pytest
from runtime_util import run_until

from procs import REPO_ROOT
from thermal_attitude.model import params as P
from thermal_attitude.model.planar.plant import Plant
from thermal_attitude.model.planar.simulate import simulate
from thermal_attitude.runtime.planar import build_plant, check_carry, publish_every
from thermal_attitude.runtime.runner import Request, Runtime

DT, STOP = 0.01, 8.0
SIGNALS = ("theta", "theta_dot", "tip", "dT", "T_TID", "H", "M_T")
SCHEDULES = {
    "boom": {},
    "late sunrise": {"sun.sunrise_time": 1.234},
    "eclipses with penumbra": {"sun.mode": "eclipses", "sun.events": [0.5, 3.0, 5.0], "sun.ramp": 0.37},
    "orbit through the shadow exit": {"sun.mode": "orbit", "sun.altitude": 500e3, "sun.start_phase_deg": 248.0},
    "dark": {"sun.mode": "dark"},
    "finite-difference boom": {"thermal.model": "boom_tube_fd", "sun.mode": "eclipses", "sun.events": [0.5, 3.0],
                               "sun.ramp": 0.3},
}


def boom(**changes) -> dict:
    _, values = P.load_yaml(REPO_ROOT / "config" / "boom.yaml")
    return P.validate({"sim.dt": DT, **changes}, base=values)


def unlimited(values: dict, stop: float) -> tuple[Runtime, list]:
    samples: list = []
    values = P.validate({"node.real_time_factor": 0.0, "node.stop_time": stop}, base=values)
    rt = Runtime(build_plant(values), values, publish_every(values), ("sun_flux", "illumination", "eclipse"),
                 on_sample=lambda t, out: samples.append(out))
    return rt, samples


def assert_batch(samples: list, values: dict, every: int) -> None:
    """The samples are the batch run's, stamped k dt: S bit for bit, the signals to 1e-12 of their peaks."""
    k = np.rint(np.array([s["t"] for s in samples]) / DT).astype(int)
    assert np.array_equal(k, every * np.arange(len(samples))), "one sample every n steps from t = 0"
    batch = simulate(values, duration=k[-1] * DT, dt=DT)
    np.testing.assert_array_equal([s["S"] for s in samples], batch["S"][k])
    for name in SIGNALS:
        got, ref = np.array([s[name] for s in samples]), batch[name][k]
        scale = np.max(np.abs(ref))
        assert np.max(np.abs(got - ref)) <= 1e-12 * scale, f"{name}: {np.max(np.abs(got - ref)):.3g} of {scale:.3g}"


@pytest.mark.parametrize("changes", SCHEDULES.values(), ids=SCHEDULES.keys())
def test_the_live_plant_follows_the_configs_sun_schedule_as_the_batch_run(changes):
    values = boom(**changes)
    rt, samples = unlimited(values, STOP)
    n = publish_every(values)
    run_until(rt, lambda: rt.held() and len(samples) == round(STOP / DT) // n + 1)
    assert_batch(samples, values, n)
    S = {s["S"] for s in samples}
    assert S == {0.0} if values["sun.mode"] == "dark" else len(S) > 1 or S == {values["thermal.S0"]}


def test_an_input_ends_the_schedule_a_reset_restores_it_and_a_sun_change_applies_from_its_instant():
    values = boom(**{"sun.mode": "eclipses", "sun.events": [0.1, 0.5], "node.autostart": False})
    rt, samples = unlimited(values, STOP)
    S0 = values["thermal.S0"]
    rt.advance(20)
    assert rt.plant.S == S0, "lit by the schedule at 0.2 s"
    rt.offer("eclipse", "set_eclipse", lambda: True)
    rt.advance(10)
    assert rt.plant.S == 0.0
    rt.offer("eclipse", "set_eclipse", lambda: False)
    rt.advance(10)
    assert rt.plant.S == S0, "the schedule ran on under the eclipse"
    rt.offer("illumination", "set_illumination", lambda: 0.25)
    rt.advance(30)  # past the scheduled sunset at 0.5 s: the input's flux holds
    assert rt.plant.S == 0.25 * S0 and rt.plant.t_S == pytest.approx(0.4, abs=1e-12)
    rt.inbox.put(req := Request("reset"))
    rt.drain()
    assert "schedule" in req.message and rt.t == 0.0 and rt.plant.S == 0.0, "dark until the sunrise at 0.1 s"
    rt.advance(20)
    assert rt.plant.S == S0, "the schedule again after the reset"
    rt.reconfigure(P.validate({"sun.mode": "dark"}, base=rt.values), rt.n_pub)
    rt.advance(2)
    assert rt.plant.S == 0.0 and rt.plant.t_S == pytest.approx(0.2, abs=1e-12), "sun.* applies from that instant"


def carried(values: dict, changes: dict, t: float) -> tuple[Plant, Plant, Runtime]:
    """The live plant lit by its schedule to t, then rebuilt with ``changes``; and the old model stepped to t."""
    rt, _ = unlimited(P.validate({"node.autostart": False}, base=values), STOP)
    steps = round(t / DT)
    rt.advance(steps)
    new_values = P.validate(changes, base=rt.values)
    check_carry(rt.values, new_values)
    rt.reconfigure(new_values, publish_every(new_values), build_plant(new_values))
    rt.drain()
    old = Plant(values)
    old.set_flux(values["thermal.S0"])
    old.step(steps)
    return old, Plant(new_values), rt


def test_a_zeta_change_carries_the_whole_state():
    values = boom()
    old, new, rt = carried(values, {"appendage.zeta": 0.05}, 3.0)
    before, after = old.outputs(), rt.plant.outputs()
    for name in ("theta", "theta_dot", "tip", "dT", "M_T"):
        assert after[name] == pytest.approx(before[name], rel=1e-13, abs=0.0), name
    assert abs(after["H"] - before["H"]) <= 1e-13 * rt.plant.plant.model.I_sc * abs(before["theta_dot"]), "H = 0 kept"
    np.testing.assert_allclose(rt.plant.plant.z, old.z, rtol=0.0, atol=1e-13 * np.max(np.abs(old.z)))
    assert abs(before["tip"]) > 1e-3 and abs(before["theta"]) > 1e-5, "the state is not at rest"
    new.set_flux(values["thermal.S0"])
    new.z = old.z.copy()
    new.step(100)
    rt.advance(100)
    got, ref = rt.plant.outputs(), new.outputs()
    for name in SIGNALS:
        assert got[name] == pytest.approx(ref[name], rel=1e-11, abs=1e-14), name


@pytest.mark.parametrize("changes", [{"appendage.L": 6.5}, {"appendage.m_tip": 0.5}])
def test_new_modes_keep_theta_its_rate_and_delta_T_and_restart_the_appendage_at_its_quasistatic_shape(changes):
    old, new, rt = carried(boom(), changes, 3.0)
    before, after = old.outputs(), rt.plant.outputs()
    for name in ("theta", "theta_dot", "dT"):
        assert after[name] == pytest.approx(before[name], rel=1e-13, abs=0.0), name
    n = new.model.n_dof
    assert np.all(rt.plant.plant.z[1:n] == 0.0) and np.allclose(rt.plant.plant.rates()[1:], 0.0, atol=1e-15)
    assert after["tip"] == pytest.approx(new.model.tip_qs(new.model.c_M * before["dT"]), rel=1e-13)


def test_the_hub_inertia_keeps_the_modal_state_and_the_rates():
    old, _, rt = carried(boom(), {"hub.I_hub": 900.0}, 3.0)
    before, after = old.outputs(), rt.plant.outputs()
    for name in ("theta", "theta_dot", "tip", "dT"):
        assert after[name] == pytest.approx(before[name], rel=1e-12, abs=0.0), name
    assert after["H"] != pytest.approx(before["H"], rel=1e-6), "H follows the new inertia"


@pytest.mark.parametrize(("changes", "words"), [
    ({"appendage.N_modes": 3}, "N_modes"),
    ({"thermal.model": "boom_tube_fd"}, "finite-difference"),
])
def test_a_change_that_cannot_carry_the_state_is_refused_with_the_reason(changes, words):
    values = boom()
    with pytest.raises(ValueError, match=words) as info:
        check_carry(values, P.validate(changes, base=values))
    assert "restart" in str(info.value)
    fd = boom(**{"thermal.model": "boom_tube_fd"})
    with pytest.raises(ValueError, match="finite-difference"):
        check_carry(fd, P.validate({"appendage.zeta": 0.01}, base=fd))
    check_carry(fd, P.validate({"thermal.model": "boom_tube"}, base=fd))  # to a lag model: ΔT carries
