"""The topic table and conversions of thermal_attitude.topics.planar, and the PD law, without DDS."""

from __future__ import annotations

import math

import numpy as np
import pytest
from geometry_msgs.msg import WrenchStamped
from std_msgs.msg import Bool, Float64

from procs import REPO_ROOT
from thermal_attitude.model import params as P
from thermal_attitude.model.planar.plant import Plant
from thermal_attitude.model.planar.presets import BOOM
from thermal_attitude.ros.pd_controller import SCHEMA as PD_SCHEMA
from thermal_attitude.ros.pd_controller import pd_torque
from thermal_attitude.topics import planar as M


@pytest.fixture(scope="module")
def sample() -> dict:
    plant = Plant(P.validate(BOOM))
    plant.set_flux(1367.0)
    plant.set_torque(0.25)
    plant.step(1234)
    out = plant.outputs()
    out["t_S"] = 0.0
    return out


def test_every_output_topic_is_built_with_its_table_type(sample):
    msgs = M.to_messages(sample, 12_340_000_000, "body", "inertial")
    assert list(msgs) == list(M.OUTPUT_TOPICS)
    for name, msg in msgs.items():
        assert type(msg) is M.TOPICS[name][0], name
        if hasattr(msg, "header"):
            assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (12, 340_000_000), name
    assert msgs["attitude"].header.frame_id == "inertial" and msgs["imu"].header.frame_id == "body"
    assert msgs["angular_momentum"].header.frame_id == "inertial"


def test_values_land_in_the_documented_fields(sample):
    m = M.to_messages(sample, 0)
    q = m["attitude"].quaternion
    assert math.isclose(q.x**2 + q.y**2 + q.z**2 + q.w**2, 1.0) and q.x == q.y == 0.0
    assert M.theta_from_quaternion(q) == pytest.approx(sample["theta"], rel=1e-14)
    assert m["imu"].angular_velocity.z == sample["theta_dot"] and m["theta"].data == sample["theta"]
    assert m["imu"].linear_acceleration_covariance[0] == -1.0, "sensor_msgs/Imu: not provided"
    assert m["disturbance_torque"].wrench.torque.z == sample["T_TID"]
    assert m["tip_deflection"].vector.y == sample["tip"] and m["tip_deflection"].vector.x == 0.0
    assert m["delta_T"].temperature == sample["dT"] and m["thermal_moment"].wrench.torque.z == sample["M_T"]
    assert m["angular_momentum"].vector.z == sample["H"]
    assert (m["sun_flux_applied"].vector.x, m["sun_flux_applied"].vector.y) == (1367.0, 0.0)
    assert m["control_torque_applied"].wrench.torque.z == 0.25
    missing = dict(sample)
    del missing["t_S"]
    assert math.isnan(M.to_messages(missing, 0)["sun_flux_applied"].vector.y)


def test_theta_round_trips_through_the_quaternion_on_the_whole_circle():
    for theta in (-3.1, -1.0, -1e-9, 0.0, 1e-9, 0.5, 3.1):
        x, y, z, w = M.quaternion_z(theta)
        q = type("Q", (), {"z": z, "w": w})
        assert M.theta_from_quaternion(q) == pytest.approx(theta, abs=1e-15)


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf, -1.0, 1e30])
def test_bad_flux_is_rejected(value):
    with pytest.raises(ValueError, match="sun_flux"):
        M.flux_value(Float64(data=value), 2e4)


@pytest.mark.parametrize("value", [math.nan, -0.01, 1.01, math.inf])
def test_bad_illumination_is_rejected(value):
    with pytest.raises(ValueError, match="illumination"):
        M.illumination_value(Float64(data=value))


@pytest.mark.parametrize("part, axis, value", [("torque", "z", math.nan), ("torque", "z", 1e30),
                                               ("force", "y", -math.inf), ("torque", "x", 2e3)])
def test_bad_torque_is_rejected(part, axis, value):
    msg = WrenchStamped()
    setattr(getattr(msg.wrench, part), axis, value)
    with pytest.raises(ValueError, match="control_torque"):
        M.torque_value(msg, 1e3)


def test_good_inputs_pass():
    assert M.flux_value(Float64(data=0.0), 2e4) == 0.0 and M.flux_value(Float64(data=1367.0), 2e4) == 1367.0
    assert M.illumination_value(Float64(data=1.0)) == 1.0 and M.eclipse_value(Bool(data=True)) is True
    msg = WrenchStamped()
    msg.wrench.torque.z, msg.wrench.force.x = -0.3, 5.0  # a force does not act on the planar plant
    assert M.torque_value(msg, 1e3) == -0.3


def test_pd_law():
    g = P.validate({"kp": 344.0, "kd": 963.0, "max_torque": 10.0}, schema=PD_SCHEMA)
    assert pd_torque(0.01, 0.001, g) == pytest.approx(-344.0 * 0.01 - 963.0 * 0.001)
    assert pd_torque(1.0, 0.0, g) == -10.0 and pd_torque(-1.0, 0.0, g) == 10.0, "clipped to max_torque"
    near_pi = P.validate({"theta_ref": -math.pi + 0.01}, base=g, schema=PD_SCHEMA)
    assert pd_torque(math.pi - 0.01, 0.0, near_pi) == pytest.approx(344.0 * 0.02), "error wrapped across ±π"


def test_quaternion_pd_law_against_the_axis_angle_of_the_error_rotation():
    from scipy.spatial.transform import Rotation

    from thermal_attitude.ros.pd_controller import quaternion_torque, target_quaternion

    g = P.validate({"law": "quaternion", "max_torque": 1e9}, schema=PD_SCHEMA)
    rng = np.random.default_rng(7)
    for _ in range(20):
        r, r_ref = Rotation.random(random_state=rng), Rotation.random(random_state=rng)
        omega = rng.normal(size=3) * 0.01
        q = np.roll(r.as_quat(), 1)  # scalar first
        q_ref = target_quaternion(np.roll(r_ref.as_quat(), 1))
        err = (r_ref.inv() * r).as_rotvec()  # B relative to the target, axis * angle in (-pi, pi]
        angle = np.linalg.norm(err)
        expected = -2.0 * g["kp"] * np.sin(angle / 2) * err / angle - g["kd"] * omega
        assert np.allclose(quaternion_torque(q, omega, g, q_ref), expected, rtol=1e-12, atol=1e-12)
        assert np.allclose(quaternion_torque(-q, omega, g, q_ref), expected, rtol=1e-12, atol=1e-12), "q and -q"
    small = Rotation.from_rotvec([0.0, 0.0, 1e-4])
    u = quaternion_torque(np.roll(small.as_quat(), 1), np.zeros(3), g, target_quaternion([1, 0, 0, 0]))
    assert u[2] == pytest.approx(pd_torque(1e-4, 0.0, g), rel=1e-8), "small angles: the planar law"
    clipped = P.validate({"law": "quaternion", "max_torque": 1.0}, schema=PD_SCHEMA)
    assert np.all(np.abs(quaternion_torque(q, omega * 1e6, clipped, q_ref)) <= 1.0)
    with pytest.raises(ValueError, match="q_ref"):
        target_quaternion([0.0, 0.0, 0.0, 0.0])


def test_3_axis_inputs_are_checked():
    from geometry_msgs.msg import Vector3Stamped

    from thermal_attitude.model.spacecraft.config import ReferenceTorque
    from thermal_attitude.topics import spacecraft as SM

    values = {"node.max_torque": 10.0, "node.frame_id": "body", "node.reference_frame_id": "inertial",
              "sun.frame": "inertial", "node.max_flux": 2e4}
    s = Vector3Stamped(header=M.header(0, "inertial"))
    s.vector.x, s.vector.y, s.vector.z = 0.0, 3.0, 4.0
    assert np.allclose(SM.read_input("sun_vector", s, values), [0.0, 0.6, 0.8])
    for x, frame, words in [(math.nan, "inertial", "not finite"), (0.0, "body", "frame_id"), (None, "", "direction")]:
        bad = Vector3Stamped(header=M.header(0, frame))
        if x is not None:
            bad.vector.x, bad.vector.y = x, 1.0
        with pytest.raises(ValueError, match=words):
            SM.read_input("sun_vector", bad, values)
    with pytest.raises(ValueError, match="fixed in B"):
        SM.read_input("sun_vector", s, {**values, "sun.frame": "body"})
    u = WrenchStamped()
    u.wrench.torque.x, u.wrench.torque.y, u.wrench.torque.z = 1.0, -2.0, 3.0
    assert np.array_equal(SM.read_input("control_torque", u, values), [1.0, -2.0, 3.0])
    for frame in ("body", ""):
        u.header.frame_id = frame
        assert np.array_equal(SM.read_input("control_torque", u, values), [1.0, -2.0, 3.0]), frame
    u.header.frame_id = "inertial"
    ref = SM.read_input("control_torque", u, values)
    assert isinstance(ref, ReferenceTorque) and np.array_equal(ref.u_N, [1.0, -2.0, 3.0])
    u.header.frame_id = "not_a_frame"
    with pytest.raises(ValueError, match="'not_a_frame'.*'body'.*'inertial'"):
        SM.read_input("control_torque", u, values)
    u.header.frame_id = "body"
    u.wrench.torque.y = 11.0
    with pytest.raises(ValueError, match="exceeds"):
        SM.read_input("control_torque", u, values)


def test_3_axis_messages_carry_the_outputs():
    from thermal_attitude.model import spacecraft
    from thermal_attitude.runtime.spacecraft import SpacecraftRuntimePlant
    from thermal_attitude.topics import spacecraft as SM

    _, values = spacecraft.load_yaml(REPO_ROOT / "config" / "wings_and_boom.yaml")
    p = SpacecraftRuntimePlant(spacecraft.SpacecraftPlant(values))
    p.set_sunlight(True)
    p.set_torque([0.1, 0.2, 0.3])
    p.step(300)
    out = p.outputs()
    names = p.names
    msgs = SM.to_messages(out, names, 3_000_000_000, "body", "inertial")
    assert list(msgs) == list(SM.output_topics(names))
    q = msgs["attitude"].quaternion
    assert (q.w, q.x, q.y, q.z) == (out["qw"], out["qx"], out["qy"], out["qz"])
    assert msgs["attitude"].header.frame_id == "inertial" and msgs["imu"].header.frame_id == "body"
    w = msgs["imu"].angular_velocity
    assert (w.x, w.y, w.z) == (out["wx"], out["wy"], out["wz"]) and msgs["imu"].orientation == q
    assert msgs["disturbance_torque"].wrench.torque.z == out["Tz"] and msgs["angular_momentum"].vector.x == out["Hx"]
    assert msgs["sun_flux_applied"].vector.x == out["S"] > 0
    for name in names:
        tip, dT = msgs[f"tip_deflection/{name}"].vector, msgs[f"delta_T/{name}"].vector
        assert (tip.x, tip.y, tip.z) == (out[f"{name}.tip_x"], out[f"{name}.tip_y"], out[f"{name}.tip_z"])
        if f"{name}.dT_1" in out:
            assert (dT.x, dT.y) == (out[f"{name}.dT_1"], out[f"{name}.dT_2"])
        else:
            assert (dT.x, dT.y) == (out[f"{name}.dT"], 0.0)
        assert dT.z == out[f"{name}.S"]
    assert any(f"{n}.dT_1" in out for n in names) and any(f"{n}.dT" in out for n in names), "a boom and a panel"
