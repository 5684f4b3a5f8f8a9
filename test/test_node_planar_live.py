"""The live planar plant over DDS, between real processes: the config's sun schedule and the state across a rebuild.

The plant runs `plant --ros-args --params-file config/boom.yaml` (sun.mode sunrise: lit from t = 0) in fast
mode with reliable telemetry.  With no input, every published sample equals the batch
:func:`~thermal_attitude.model.planar.simulate.simulate` of the same file: the flux bit for bit, the signals to
1e-12 of their peaks; after ``~/reset`` it follows the schedule again (a ``sun.*`` change taking effect).  A
run-time ``appendage.zeta`` change carries θ, ΔT and the tip across (compared with the model stepped by hand,
its state copied), and a change that cannot carry the state is refused and counted in /diagnostics.
"""

from __future__ import annotations

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import QuaternionStamped, Vector3Stamped, WrenchStamped
from ros_util import CONFIG, latest_status, params, start_node, wait_until
from sensor_msgs.msg import Imu, Temperature
from std_msgs.msg import Float64
from std_srvs.srv import SetBool, Trigger

from thermal_attitude.model import params as P
from thermal_attitude.model.planar.plant import Plant
from thermal_attitude.model.planar.simulate import simulate
from thermal_attitude.ros.qos import qos
from thermal_attitude.topics import planar as M

pytestmark = pytest.mark.ros

pytest_plugins = ["ros_util"]

BOOM = CONFIG / "boom.yaml"
RATE = 50.0  # the preset's node.publish_rate: 2 steps of 0.01 s per sample
ECLIPSES = {"sun.mode": "eclipses", "sun.events": [1.0, 3.0], "sun.ramp": 0.5}

TOPICS = {
    "theta": (Float64, lambda m: m.data),
    "imu": (Imu, lambda m: m.angular_velocity.z),
    "attitude": (QuaternionStamped, lambda m: m.quaternion.z),
    "tip_deflection": (Vector3Stamped, lambda m: m.vector.y),
    "delta_T": (Temperature, lambda m: m.temperature),
    "disturbance_torque": (WrenchStamped, lambda m: m.wrench.torque.z),
    "thermal_moment": (WrenchStamped, lambda m: m.wrench.torque.z),
    "angular_momentum": (Vector3Stamped, lambda m: m.vector.z),
    "sun_flux_applied": (Vector3Stamped, lambda m: m.vector.x),
}
"""Topic → (type, the field compared); ``theta`` (Float64) has no header and goes by arrival order."""
BATCH = {"theta": "theta", "imu": "theta_dot", "attitude": None, "tip_deflection": "tip", "delta_T": "dT",
         "disturbance_torque": "T_TID", "thermal_moment": "M_T", "angular_momentum": "H", "sun_flux_applied": "S"}


def inputs_status(diag) -> dict:
    return latest_status(diag, "plant: inputs")


def stamped(msgs) -> dict[int, object]:
    return {M.stamp_ns(m.header): m for m in list(msgs)}


def record_all(probe, depth: int) -> dict[str, list]:
    reliable = qos(M.TELEMETRY, "reliable", depth)
    return {name: probe.record(name, msg_type, reliable) for name, (msg_type, _) in TOPICS.items()}


def compare(run: dict[str, list], batch: dict, n: int, first: int = 0) -> dict[str, float]:
    """Every topic's samples ``first`` … ``first + n − 1`` against the batch: S exactly, the rest to 1e-12 of the
    peak; returns each signal's largest difference relative to its peak."""
    ks = 2 * np.arange(n)
    gaps = {}
    for name, (_, field) in TOPICS.items():
        msgs = run[name][first : first + n]
        if name != "theta":
            assert [M.stamp_ns(m.header) for m in msgs] == [round(k * 0.01 * 1e9) for k in ks], name
        got = np.array([field(m) for m in msgs])
        key = BATCH[name]
        ref = batch[key][ks] if key else np.array([M.quaternion_z(th)[2] for th in batch["theta"][ks]])
        scale = np.max(np.abs(ref))
        assert scale > 0, name
        gaps[name] = float(np.max(np.abs(got - ref)) / scale)
        if name == "sun_flux_applied":
            np.testing.assert_array_equal(got, ref, err_msg="the flux, sample for sample")
        else:
            assert gaps[name] <= 1e-12, f"{name}: {gaps[name]:.3g} of the peak {scale:.3g}"
    return gaps


def test_the_live_planar_plant_follows_the_configs_sun_schedule_as_the_batch_run(probe):
    stop = 6.0
    n = int(stop * RATE) + 1
    plant = start_node("plant_node", *params(
        node__autostart=False, node__real_time_factor=0.0, node__stop_time=stop, node__diagnostics_period=0.2,
        node__telemetry_reliability="reliable", node__telemetry_depth=4 * n), params_file=BOOM)
    run = record_all(probe, 4 * n)
    flux = run["sun_flux_applied"]
    probe.wait_recording(plant)
    assert probe.call(SetBool, "/plant/run", SetBool.Request(data=True), plant).success
    wait_until(lambda: all(len(msgs) >= n for msgs in run.values()), 120, "every sample to stop_time", plant)

    _, base = P.load_yaml(BOOM)
    assert base["sun.mode"] == "sunrise" and base["sun.sunrise_time"] == 0.0
    gaps = compare(run, simulate(base, duration=stop, dt=base["sim.dt"]), n)
    print("live - batch, relative to the peak:", {k: f"{v:.2g}" for k, v in gaps.items()})
    assert all(m.vector.x == base["thermal.S0"] and m.vector.y == 0.0 for m in flux[:n]), "lit from t = 0"

    # a sun.* change while held, then ~/reset: the new schedule from t = 0, as its batch run
    (ok,) = probe.set_parameters("/plant", {"sun.mode": ECLIPSES["sun.mode"], "sun.events": ECLIPSES["sun.events"],
                                            "sun.ramp": ECLIPSES["sun.ramp"]}, atomically=True, proc=plant)
    assert ok.successful, ok.reason
    reply = probe.call(Trigger, "/plant/reset", Trigger.Request(), plant)
    assert reply.success and "schedule" in reply.message, reply.message
    wait_until(lambda: all(len(msgs) >= 2 * n for msgs in run.values()), 120, "every sample after the reset", plant)
    compare(run, simulate(P.validate(ECLIPSES, base=base), duration=stop, dt=base["sim.dt"]), n, first=n)
    assert {m.vector.x for m in flux[n:]} >= {0.0, base["thermal.S0"]}, "dark, then lit, then dark"


def test_a_zeta_change_carries_the_state_and_a_change_that_cannot_is_refused_and_counted(probe):
    t1, t2 = 3.0, 5.0
    n = int(t2 * RATE) + 1
    plant = start_node("plant_node", *params(
        node__autostart=False, node__real_time_factor=0.0, node__stop_time=t1, node__diagnostics_period=0.2,
        node__telemetry_reliability="reliable", node__telemetry_depth=4 * n), params_file=BOOM)
    run = record_all(probe, 4 * n)
    diag = probe.record(M.DIAGNOSTICS_TOPIC, DiagnosticArray, qos(M.COMMAND))
    probe.wait_recording(plant)
    assert probe.call(SetBool, "/plant/run", SetBool.Request(data=True), plant).success
    held_at = round(t1 * 1e9)
    wait_until(lambda: held_at in stamped(run["tip_deflection"]), 60, "the samples to t1", plant)

    (refused,) = probe.set_parameters("/plant", {"appendage.N_modes": 3}, proc=plant)
    assert not refused.successful and "N_modes" in refused.reason and "restart" in refused.reason, refused.reason
    wait_until(lambda: inputs_status(diag).get("parameter_sets_rejected") == "1", 30, "the refusal counted", plant)
    assert "N_modes" in inputs_status(diag)["last_parameter_rejection"]
    (ok,) = probe.set_parameters("/plant", {"appendage.zeta": 0.05}, proc=plant)
    assert ok.successful, ok.reason
    (ok,) = probe.set_parameters("/plant", {"node.stop_time": t2}, proc=plant)
    assert ok.successful, ok.reason
    wait_until(lambda: all(len(msgs) >= n for msgs in run.values()), 60, "the samples to t2", plant)

    # by hand: the boom lit from t = 0 (its sunrise schedule) to t1, then the zeta = 0.05 model from the same state
    _, values = P.load_yaml(BOOM)
    first, second = Plant(values), Plant(P.validate({"appendage.zeta": 0.05}, base=values))
    first.set_flux(values["thermal.S0"])
    second.set_flux(values["thermal.S0"])
    k1 = int(t1 * RATE)
    expected = []
    for k in range(k1 + 1):
        expected.append(first.outputs())
        if k < k1:
            first.step(2)
    second.z = first.z.copy()  # zeta changes neither the mass matrix nor the thermal forcing: the same state
    for _ in range(k1 + 1, n):
        second.step(2)
        expected.append(second.outputs())
    stamps = [round(k / RATE * 1e9) for k in range(n)]
    for name, key in (("tip_deflection", "tip"), ("delta_T", "dT"), ("imu", "theta_dot")):
        at = stamped(run[name])
        got = np.array([TOPICS[name][1](at[s]) for s in stamps])
        ref = np.array([out[key] for out in expected])
        scale = np.max(np.abs(ref))
        assert np.max(np.abs(got - ref)) <= 1e-12 * scale, f"{name}: {np.max(np.abs(got - ref)):.3g} of {scale:.3g}"
    H = np.array([TOPICS["angular_momentum"][1](stamped(run["angular_momentum"])[s]) for s in stamps])
    rate = np.max(np.abs([out["theta_dot"] for out in expected]))
    assert np.max(np.abs(H)) <= 1e-12 * second.model.I_sc * rate, "no torque: H stays 0 across the change"
    theta = np.array([m.data for m in run["theta"][:n]])
    ref = np.array([out["theta"] for out in expected])
    assert np.max(np.abs(theta - ref)) <= 1e-12 * np.max(np.abs(ref))
    # continuous across the change: the step from t1 to the next sample is the reference's, not a jump to rest
    tip = np.array([TOPICS["tip_deflection"][1](stamped(run["tip_deflection"])[s]) for s in stamps])
    assert abs(tip[k1]) > 1e-3 and abs(theta[k1]) > 1e-5, "not at rest before the change"
    for got, ref_key in ((tip, "tip"), (theta, "theta")):
        jump, usual = abs(got[k1 + 1] - got[k1]), np.max(np.abs(np.diff(got[k1 - 10 : k1 + 1])))
        assert jump <= 2 * usual, f"{ref_key} jumps by {jump:.3g} across the change (steps before: {usual:.3g})"
