"""The 3-axis plant's inputs over DDS, between real processes: torque frames, sun-vector stamps and the sun it
heats with, the config's sun schedule, and the quaternion tolerance.

Every expected value is computed here independently of the plant: rotations with scipy's ``Rotation`` from the
attitude the plant published, the schedule's flux and the trajectory from the batch
:func:`thermal_attitude.model.spacecraft.simulate` of the same history.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import QuaternionStamped, Vector3Stamped, WrenchStamped
from ros_util import CONFIG, latest_status, params, start_node, wait_until
from scipy.spatial.transform import Rotation
from sensor_msgs.msg import Imu
from std_msgs.msg import Float64
from std_srvs.srv import SetBool, Trigger

import procs
from thermal_attitude.model import spacecraft
from thermal_attitude.ros.qos import qos
from thermal_attitude.topics import planar as M

pytestmark = pytest.mark.ros

pytest_plugins = ["ros_util"]

SHIPPED = CONFIG / "two_wing.yaml"
DT, RATE = 0.01, 20.0
Q6 = [0.707107, 0.0, 0.0, 0.707107]  # 90 deg about B3 typed to 6 decimals: |q| = 1 + 2.1e-7
OMEGA0 = [0.01, -0.02, 0.03]
TORQUE_N = (0.4, -0.3, 0.2)
SUN_N = (0.0, 0.6, 0.8)


def inputs_status(diag) -> dict:
    return latest_status(diag, "plant: inputs")


def vec(v) -> np.ndarray:
    return np.array([v.x, v.y, v.z])


def quat(m) -> np.ndarray:
    return np.array([m.quaternion.w, m.quaternion.x, m.quaternion.y, m.quaternion.z])


def by_stamp(msgs) -> dict:
    return {M.stamp_ns(m.header): m for m in list(msgs)}


def to_body(q_wxyz: np.ndarray, v_N) -> np.ndarray:
    """v in B for v in N, q of B relative to N (scalar first): scipy's rotation of B to N, inverted."""
    return Rotation.from_quat(np.roll(q_wxyz, -1)).inv().apply(np.asarray(v_N, dtype=float))


def header(stamp_ns: int, frame: str):
    h = M.header(0, frame)
    h.stamp.sec, h.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    return h


def test_torque_frames_sun_vector_stamps_and_the_sun_in_use(probe):
    """Body and reference-frame torques are accepted (the reference one rotated with the attitude of the step it
    applies at), any other frame is rejected and counted; sun_vector stamps are checked; sun_vector_applied is the
    sun in B at every sample; a quaternion typed to 6 decimals is normalised."""
    stop = 2.0
    n = int(stop * RATE) + 1
    plant = start_node("plant_node", *params(
        node__autostart=False, node__real_time_factor=0.0, node__publish_rate=RATE, node__stop_time=stop,
        node__telemetry_reliability="reliable", node__telemetry_depth=4 * n, node__diagnostics_period=0.2,
        initial__quaternion=Q6, initial__omega=OMEGA0), params_file=SHIPPED)
    reliable = qos(M.TELEMETRY, "reliable", 4 * n)
    attitude = probe.record("attitude", QuaternionStamped, reliable)
    applied = probe.record("control_torque_applied", WrenchStamped, reliable)
    sun_applied = probe.record("sun_vector_applied", Vector3Stamped, reliable)
    diag = probe.record(M.DIAGNOSTICS_TOPIC, DiagnosticArray, qos(M.COMMAND))
    torque_pub = probe.publisher("control_torque", WrenchStamped, qos(M.COMMAND))
    sun_pub = probe.publisher("sun_vector", Vector3Stamped, qos(M.COMMAND))
    probe.wait_recording(plant)
    probe.wait_matched(torque_pub, plant)
    probe.wait_matched(sun_pub, plant)

    def torque(frame: str, u) -> WrenchStamped:
        msg = WrenchStamped(header=header(0, frame))
        msg.wrench.torque.x, msg.wrench.torque.y, msg.wrench.torque.z = u
        return msg

    def sun(stamp_ns: int) -> Vector3Stamped:
        msg = Vector3Stamped(header=header(stamp_ns, "inertial"))
        msg.vector.x, msg.vector.y, msg.vector.z = SUN_N
        return msg

    torque_pub.publish(torque("not_a_frame", (9.0, 9.0, 9.0)))
    wait_until(lambda: inputs_status(diag).get("rejected_control_torque") == "1", 30, "the bad frame rejected", plant)
    assert "not_a_frame" in inputs_status(diag)["last_rejection"]
    torque_pub.publish(torque("inertial", TORQUE_N))
    sun_pub.publish(sun(2_000_000_000 * 1_000_000_000))  # 2e9 s: another clock
    sun_pub.publish(sun(-5_000_000_000))  # -5 s
    sun_pub.publish(sun(0))
    wait_until(lambda: inputs_status(diag).get("accepted_sun_vector") == "1"
               and inputs_status(diag).get("rejected_sun_vector") == "2"
               and inputs_status(diag).get("accepted_control_torque") == "1", 30, "the inputs checked", plant)
    assert probe.call(SetBool, "/plant/run", SetBool.Request(data=True), plant).success
    wait_until(lambda: len(attitude) >= n and len(applied) >= n and len(sun_applied) >= n, 120, "every sample", plant)

    q_at, u_at, s_at = by_stamp(attitude), by_stamp(applied), by_stamp(sun_applied)
    assert sorted(q_at) == sorted(u_at) == sorted(s_at) == [round(k / RATE * 1e9) for k in range(n)]
    q0 = quat(q_at[0])
    assert abs(np.linalg.norm(q0) - 1.0) < 1e-15, "the typed quaternion is normalised"
    np.testing.assert_allclose(q0, np.asarray(Q6) / np.linalg.norm(Q6), rtol=0, atol=1e-15)
    expected_u = to_body(q0, TORQUE_N)  # rotated with the attitude at t = 0, where it applies, then held in B
    for stamp, msg in u_at.items():
        np.testing.assert_allclose(vec(msg.wrench.torque), expected_u, rtol=0, atol=1e-12, err_msg=f"u at {stamp}")
        assert msg.header.frame_id == "body"
    assert np.max(np.abs(to_body(quat(q_at[max(q_at)]), TORQUE_N) - expected_u)) > 1e-3, "the attitude moved"
    for stamp, msg in s_at.items():
        np.testing.assert_allclose(vec(msg.vector), to_body(quat(q_at[stamp]), SUN_N), rtol=0, atol=1e-12,
                                   err_msg=f"sun in B at {stamp}")
    status = inputs_status(diag)
    assert status["rejected_control_torque"] == "1" and status["rejected_sun_vector"] == "2"


def test_a_quaternion_beyond_the_tolerance_is_refused_in_one_line():
    plant = start_node("plant_node", *params(initial__quaternion=[1.0, 0.0, 0.0, 0.002]), params_file=SHIPPED)
    code = plant.wait(timeout=60)
    out = procs.output(plant)
    assert code == 2, out
    assert "initial.quaternion" in out and "1e-06" in out and "Traceback" not in out


EVENTS = [0.5, 1.5]  # sunrise at 0.5 s (ramp 0.25 s), sunset at 1.5 s
STOP = 2.5


def test_the_live_plant_follows_the_configs_sun_schedule_until_an_input_overrides_it(probe):
    """sun.mode eclipses: the live run equals the batch run of the same schedule; an illumination input ends it."""
    _, values = spacecraft.load_yaml(SHIPPED)
    values = spacecraft.config.validate({**values, "sun.mode": "eclipses", "sun.events": EVENTS, "sun.ramp": 0.25,
                                         "sim.dt": DT})
    names = values["appendages.names"]
    n = int(STOP * RATE) + 1
    plant = start_node("plant_node", *params(
        node__autostart=False, node__real_time_factor=0.0, node__publish_rate=RATE, node__stop_time=STOP,
        node__telemetry_reliability="reliable", node__telemetry_depth=4 * n, node__diagnostics_period=0.2,
        sim__dt=DT, sun__mode="eclipses",
        sun__events=EVENTS, sun__ramp=0.25), params_file=SHIPPED)
    reliable = qos(M.TELEMETRY, "reliable", 4 * n)
    attitude = probe.record("attitude", QuaternionStamped, reliable)
    flux = probe.record("sun_flux_applied", Vector3Stamped, reliable)
    dT = {name: probe.record(f"delta_T/{name}", Vector3Stamped, reliable) for name in names}
    diag = probe.record(M.DIAGNOSTICS_TOPIC, DiagnosticArray, qos(M.COMMAND))
    illumination = probe.publisher("illumination", Float64, qos(M.COMMAND))
    probe.wait_recording(plant)
    probe.wait_matched(illumination, plant)
    assert probe.call(SetBool, "/plant/run", SetBool.Request(data=True), plant).success
    wait_until(lambda: len(attitude) >= n and all(len(b) >= n for b in dT.values()), 120, "every sample", plant)

    batch = spacecraft.simulate(values, duration=STOP, dt=DT)
    ks = [round(k / (RATE * DT)) for k in range(n)]
    S0 = values["sun.S0"]
    got_S = by_stamp(flux)
    assert max(m.vector.x for m in got_S.values()) == S0, "lit by the schedule, no input sent"
    for name in names:
        got = by_stamp(dT[name])
        for col, axis in ((f"{name}.S", "z"), (f"{name}.dT" if f"{name}.dT" in batch else f"{name}.dT_1", "x")):
            live = np.array([getattr(got[round(k * DT * 1e9)].vector, axis) for k in ks])
            ref = batch[col][ks]
            assert np.max(np.abs(ref)) > 0, col
            assert np.max(np.abs(live - ref)) <= 1e-12 * np.max(np.abs(ref)), col
    live_q = np.array([quat(by_stamp(attitude)[round(k * DT * 1e9)]) for k in ks])
    ref_q = np.column_stack([batch[c][ks] for c in ("qw", "qx", "qy", "qz")])
    assert np.max(np.abs(live_q - ref_q)) <= 1e-12 and np.max(np.abs(ref_q[:, 1:])) > 1e-6

    # held at STOP (the schedule dark since 1.5 s): an illumination input overrides it from then on
    illumination.publish(Float64(data=0.25))
    wait_until(lambda: inputs_status(diag).get("accepted_illumination") == "1", 30, "the illumination taken", plant)
    (result,) = probe.set_parameters("/plant", {"node.stop_time": STOP + 1.0}, proc=plant)
    assert result.successful, result.reason
    after = round((STOP + 1.0) * 1e9)
    wait_until(lambda: after in by_stamp(flux), 60, "the samples after the override", plant)
    late = [m.vector.x for stamp, m in by_stamp(flux).items() if stamp > round(STOP * 1e9)]
    assert late and all(S == 0.25 * S0 for S in late), late


def test_a_physics_change_at_run_time_carries_the_state_over(probe):
    """zeta changed while held at t1: the run goes on from the same state (compared with an engine whose state is
    copied by hand); another N_modes is refused with its reason; initial.* changes only what ~/reset restores."""
    t1, t2 = 2.0, 4.0
    omega0, omega_reset = [0.002, -0.001, 0.003], [0.0, 0.0, 0.01]
    n = int(t2 * RATE) + 1
    plant = start_node("plant_node", *params(
        node__autostart=False, node__real_time_factor=0.0, node__publish_rate=RATE, node__stop_time=t1,
        node__telemetry_reliability="reliable", node__telemetry_depth=8 * n, node__diagnostics_period=0.2,
        sim__dt=DT, initial__omega=omega0), params_file=SHIPPED)
    reliable = qos(M.TELEMETRY, "reliable", 8 * n)
    attitude = probe.record("attitude", QuaternionStamped, reliable)
    imu = probe.record("imu", Imu, reliable)
    tip = probe.record("tip_deflection/wing_pos", Vector3Stamped, reliable)
    probe.wait_recording(plant)
    assert probe.call(SetBool, "/plant/run", SetBool.Request(data=True), plant).success
    wait_until(lambda: round(t1 * 1e9) in by_stamp(attitude), 60, "the samples to t1", plant)

    (refused,) = probe.set_parameters("/plant", {"appendages.wing_pos.N_modes": 3}, proc=plant)
    assert not refused.successful and "N_modes" in refused.reason and "restart" in refused.reason, refused.reason
    (ok,) = probe.set_parameters("/plant", {"appendages.wing_pos.zeta": 0.02, "initial.omega": omega_reset},
                                 atomically=True, proc=plant)
    assert ok.successful, ok.reason
    (ok,) = probe.set_parameters("/plant", {"node.stop_time": t2}, proc=plant)
    assert ok.successful, ok.reason
    wait_until(lambda: len(by_stamp(attitude)) >= n and len(by_stamp(tip)) >= n, 60, "the samples to t2", plant)

    # the same history by hand: the engine lit from t = 0 (sunrise), stepped to t1; a new engine with the new zeta
    # takes its state as it is (zeta changes neither the mass matrix nor the thermal forcing), steps on to t2
    _, values = spacecraft.load_yaml(SHIPPED)
    values = spacecraft.config.validate({**values, "sim.dt": DT, "initial.omega": omega0})
    steps = round(1.0 / (RATE * DT))
    first = spacecraft.SpacecraftPlant(values)
    first.set_illumination(1.0)
    expected = {}
    for k in range(int(t1 * RATE)):
        expected[k] = (first.outputs(), first.q.copy())
        first.step(steps)
    second = spacecraft.SpacecraftPlant({**values, "appendages.wing_pos.zeta": 0.02})
    second.set_illumination(1.0)
    second.z, second.q = first.z.copy(), first.q.copy()
    for k in range(int(t1 * RATE), n):
        expected[k] = (second.outputs(), second.q.copy())
        second.step(steps)
    q_at, w_at, tip_at = by_stamp(attitude), by_stamp(imu), by_stamp(tip)
    stamps = [round(k / RATE * 1e9) for k in range(n)]
    got_q = np.array([quat(q_at[s]) for s in stamps])
    got_w = np.array([vec(w_at[s].angular_velocity) for s in stamps])
    got_tip = np.array([vec(tip_at[s].vector) for s in stamps])
    ref_q = np.array([expected[k][1] for k in range(n)])
    ref_w = np.array([[expected[k][0][f"w{a}"] for a in "xyz"] for k in range(n)])
    ref_tip = np.array([[expected[k][0][f"wing_pos.tip_{a}"] for a in "xyz"] for k in range(n)])
    for name, got, ref in (("q", got_q, ref_q), ("omega", got_w, ref_w), ("tip", got_tip, ref_tip)):
        scale = np.max(np.abs(ref))
        assert np.max(np.abs(got - ref)) <= 1e-12 * scale, f"{name}: {np.max(np.abs(got - ref)):.3g} of {scale:.3g}"
    assert np.max(np.abs(ref_tip[-1])) > 1e-3 and np.max(np.abs(ref_q[-1, 1:])) > 1e-4, "the state is not at rest"

    reply = probe.call(Trigger, "/plant/reset", Trigger.Request(), plant)
    assert reply.success and "initial" in reply.message, reply.message
    wait_until(lambda: len(imu) > n, 60, "the first sample after the reset", plant)
    restart = imu[n]
    assert M.stamp_ns(restart.header) == 0
    restarted = spacecraft.simulate({**values, "appendages.wing_pos.zeta": 0.02, "initial.omega": omega_reset},
                                    duration=DT, dt=DT)  # the batch run from the new initial.*, lit at t = 0
    np.testing.assert_allclose(vec(restart.angular_velocity), [restarted[f"w{a}"][0] for a in "xyz"], rtol=0,
                               atol=1e-15)
    assert abs(restart.angular_velocity.z - omega_reset[2]) < 1e-6  # the sunrise impulse moves ω by ~1e-8 only


def test_one_orbit_geometry_for_sun_source_the_live_plant_and_the_batch_run(probe):
    """beta = 30 deg: the sun sun_source publishes is the one the live plant (sun.mode orbit) heats with and the one
    the batch run's wing flux follows, S = S0 |n . s| at the initial attitude."""
    beta = 30.0
    source = start_node("sun_source", *params(beta_deg=beta, publish_rate=50.0, start_phase_deg=0.0))
    plant = start_node("plant_node", *params(
        node__autostart=False, node__real_time_factor=0.0, node__publish_rate=RATE, node__stop_time=0.5,
        node__telemetry_reliability="reliable", node__telemetry_depth=100, sun__mode="orbit",
        sun__beta_deg=beta, sun__start_phase_deg=0.0), params_file=SHIPPED)
    published = probe.record("sun_vector", Vector3Stamped, qos(M.COMMAND))
    applied = probe.record("sun_vector_applied", Vector3Stamped, qos(M.TELEMETRY, "reliable", 100))
    probe.wait_recording(plant)
    wait_until(lambda: published, 30, "a sun vector from sun_source", source)
    assert probe.call(SetBool, "/plant/run", SetBool.Request(data=True), plant).success
    wait_until(lambda: applied, 60, "the sun the plant heats with", plant)
    s_N = vec(published[-1].vector)
    np.testing.assert_allclose(vec(applied[0].vector), s_N, rtol=0, atol=1e-15)  # q = identity at t = 0

    _, values = spacecraft.load_yaml(SHIPPED)
    values = spacecraft.config.validate({**values, "sun.mode": "orbit", "sun.beta_deg": beta,
                                         "sun.start_phase_deg": 0.0})
    batch = spacecraft.simulate(values, duration=0.1)
    for name in values["appendages.names"]:
        n = np.asarray(values[f"appendages.{name}.normal"])
        assert batch[f"{name}.S"][0] == pytest.approx(values["sun.S0"] * abs(n @ s_N), rel=1e-12), name
    assert batch[f"{values['appendages.names'][0]}.S"][0] > 0


def test_angular_acceleration_appendage_momenta_and_thermal_moments_are_published(probe):
    """ω̇ against the central difference of the published ω; J_hub ω + Σ h_k against the published H rotated into B;
    each wing's M_T against Eq 28, EI α_cte ΔT / (t_core + t_face), from the config and the published ΔT."""
    rate, stop = 100.0, 3.0  # one sample per step: the differences are over dt
    n = int(stop * rate) + 1
    _, values = spacecraft.load_yaml(SHIPPED)
    names = values["appendages.names"]
    plant = start_node("plant_node", *params(
        node__autostart=False, node__real_time_factor=0.0, node__publish_rate=rate, node__stop_time=stop,
        node__telemetry_reliability="reliable", node__telemetry_depth=2 * n, sim__dt=DT, initial__omega=OMEGA0),
        params_file=SHIPPED)
    reliable = qos(M.TELEMETRY, "reliable", 2 * n)
    box = {"q": probe.record("attitude", QuaternionStamped, reliable), "imu": probe.record("imu", Imu, reliable),
           "w_dot": probe.record("angular_acceleration", Vector3Stamped, reliable),
           "H": probe.record("angular_momentum", Vector3Stamped, reliable)}
    for name in names:
        box[f"h/{name}"] = probe.record(f"angular_momentum/{name}", Vector3Stamped, reliable)
        box[f"M_T/{name}"] = probe.record(f"thermal_moment/{name}", Vector3Stamped, reliable)
        box[f"dT/{name}"] = probe.record(f"delta_T/{name}", Vector3Stamped, reliable)
    probe.wait_recording(plant)
    assert probe.call(SetBool, "/plant/run", SetBool.Request(data=True), plant).success
    wait_until(lambda: all(len(b) >= n for b in box.values()), 120, "every sample", plant)
    stamps = [round(k / rate * 1e9) for k in range(n)]
    at = {key: by_stamp(b) for key, b in box.items()}
    series = lambda key, field: np.array([vec(field(at[key][s])) for s in stamps])  # noqa: E731

    w = series("imu", lambda m: m.angular_velocity)
    w_dot = series("w_dot", lambda m: m.vector)
    central = (w[2:] - w[:-2]) / (2 * DT)
    scale = np.max(np.abs(w_dot[1:-1]))
    assert scale > 1e-6
    assert np.max(np.abs(central[5:] - w_dot[1:-1][5:])) <= 1e-2 * scale, "ω̇ is the derivative of ω"

    J_hub = np.asarray(values["hub.J_hub"]).reshape(3, 3)
    h_sum = sum(series(f"h/{name}", lambda m: m.vector) for name in names)
    H_B = np.array([to_body(quat(at["q"][s]), vec(at["H"][s].vector)) for s in stamps])
    assert np.max(np.abs(w @ J_hub.T + h_sum - H_B)) <= 1e-12 * np.max(np.abs(H_B))

    for name in names:
        g = f"appendages.{name}."
        c_M = values[g + "EI"] * values[g + "thermal.alpha_cte"] / (values[g + "thermal.t_core"]
                                                                     + values[g + "thermal.t_face"])
        M_T = series(f"M_T/{name}", lambda m: m.vector)
        dT = series(f"dT/{name}", lambda m: m.vector)
        np.testing.assert_allclose(M_T[:, 0], c_M * dT[:, 0], rtol=1e-12, atol=0.0, err_msg=name)
        assert np.all(M_T[:, 1:] == 0.0) and np.max(np.abs(M_T[:, 0])) > 0, name


def test_leaving_the_models_range_is_warned_once_and_in_diagnostics(probe):
    """999 N m per axis for 20 s (an allowed torque) on a step coarser than the fastest mode wants: the rate and the
    tip deflections leave the model's range; each is logged once and listed in /diagnostics."""
    rate, stop = 10.0, 20.0
    plant = start_node("plant_node", *params(
        node__autostart=False, node__real_time_factor=0.0, node__publish_rate=rate, node__stop_time=stop,
        node__diagnostics_period=0.2, sim__dt=0.02), params_file=SHIPPED)
    _, values = spacecraft.load_yaml(SHIPPED)
    model = spacecraft.build_model(values)
    f = model.system_frequencies
    assert 2 * math.pi * f[-1] * 0.02 > 1.0 > 2 * math.pi * f[-1] * values["sim.dt"], "0.02 s is coarse, 0.01 not"
    diag = probe.record(M.DIAGNOSTICS_TOPIC, DiagnosticArray, qos(M.COMMAND))
    torque_pub = probe.publisher("control_torque", WrenchStamped, qos(M.COMMAND))
    probe.wait_recording(plant)
    probe.wait_matched(torque_pub, plant)

    def range_status():
        for array in reversed(list(diag)):
            for status in array.status:
                if status.name == "plant: model range":
                    return status
        return None

    wait_until(lambda: range_status() is not None and range_status().values, 30, "the step warning", plant)
    assert [kv.key for kv in range_status().values] == ["step"]
    u = WrenchStamped(header=header(0, "body"))
    u.wrench.torque.x = u.wrench.torque.y = u.wrench.torque.z = 999.0
    torque_pub.publish(u)
    wait_until(lambda: inputs_status(diag).get("accepted_control_torque") == "1", 30, "the torque taken", plant)
    assert probe.call(SetBool, "/plant/run", SetBool.Request(data=True), plant).success
    names = values["appendages.names"]
    wanted = {"step", "rate", *(f"tip_{n}" for n in names)}
    wait_until(lambda: {kv.key for kv in range_status().values} == wanted, 120, "every range warning", plant)
    status = range_status()
    assert status.level == DiagnosticStatus.WARN
    text = {kv.key: kv.value for kv in status.values}
    assert "linear in the deflection" in text[f"tip_{names[0]}"] and "small-rate" in text["rate"]
    seen = len(diag)
    wait_until(lambda: len(diag) >= seen + 5, 30, "more diagnostics while held (no new warning)", plant)
    assert procs.stop(plant) == 0
    log = procs.output(plant)
    for key in ("sim.dt = 0.02 s is coarse", "|omega| =", *(f"{n}: tip deflection" for n in names)):
        assert log.count(key) == 1, f"{key!r} logged {log.count(key)} times:\n{log}"
