"""Plant parameters: run-time rejection with a reason (the plant keeps publishing), atomic sets, model rebuild,
and start-up errors (exit status 2, one line naming the parameter and its range, no traceback).
"""

from __future__ import annotations

import math
import subprocess

import numpy as np
import pytest
from geometry_msgs.msg import Vector3Stamped
from rcl_interfaces.srv import DescribeParameters
from ros_util import CONFIG, params, start_node, wait_until
from sensor_msgs.msg import Imu
from std_srvs.srv import SetBool

import procs
from thermal_attitude.model import params as P
from thermal_attitude.model.planar.plant import Plant
from thermal_attitude.ros.qos import qos
from thermal_attitude.topics import planar as M

pytestmark = pytest.mark.ros

pytest_plugins = ["ros_util"]

RATE, DT = 10.0, 0.01


def newest_stamp(box) -> int:
    return M.stamp_ns(box[-1].header) if box else -1


def still_publishing(box, plant, after_ns: int) -> None:
    wait_until(lambda: newest_stamp(box) > after_ns + 1e9, 30, "samples after the rejected change", plant)


def test_bad_parameters_are_rejected_with_a_reason_and_the_plant_keeps_publishing(probe):
    plant = start_node("plant_node", *params(node__real_time_factor=10.0, node__publish_rate=RATE),
                       params_file=CONFIG / "boom.yaml")
    imu = probe.record("imu", Imu, qos(M.TELEMETRY))
    probe.wait_recording(plant)
    wait_until(lambda: imu, 20, "telemetry", plant)

    for name, value, words in [
        ("appendage.L", -1.0, ["appendage.L"]),
        ("appendage.L", math.nan, ["appendage.L"]),
        ("hub.I_hub", math.inf, ["hub.I_hub"]),
        ("appendage.EI", 0.0, ["appendage.EI", "(0, 1e+12]"]),  # inside the ROS range, outside the open bound
        ("thermal.model", "steel", ["thermal.model", "boom_tube"]),
        ("node.publish_rate", 33.0, ["node.publish_rate", "whole number"]),
        ("log.mcap_path", "/tmp/x.mcap", ["read-only"]),
    ]:
        before = newest_stamp(imu)
        (result,) = probe.set_parameters("/plant", {name: value}, proc=plant)
        assert not result.successful, f"{name} = {value!r} was accepted"
        for word in words:
            assert word in result.reason, f"{name} = {value!r}: reason {result.reason!r} lacks {word!r}"
        still_publishing(imu, plant, before)

    values = probe.get_parameters("/plant", ["appendage.L", "hub.I_hub", "appendage.EI", "node.publish_rate"], plant)
    assert values == {"appendage.L": 7.5, "hub.I_hub": 1250.0, "appendage.EI": 84.0, "node.publish_rate": RATE}

    # atomic: one bad entry rejects the whole set, the good one is not applied either
    (result,) = probe.set_parameters("/plant", {"appendage.EI": 100.0, "sim.dt": 0.03}, atomically=True, proc=plant)
    assert not result.successful and "publish_rate" in result.reason
    assert probe.get_parameters("/plant", ["appendage.EI", "sim.dt"], plant) == {"appendage.EI": 84.0, "sim.dt": DT}


def test_descriptors_carry_units_and_ranges(probe):
    plant = start_node("plant_node", *params(node__autostart=False), params_file=CONFIG / "boom.yaml")
    response = probe.call(DescribeParameters, "/plant/describe_parameters",
                          DescribeParameters.Request(names=["appendage.L", "appendage.N_modes", "node.frame_id",
                                                            "log.mcap_path"]), plant)
    L, N, frame, mcap = response.descriptors
    assert "[m]" in L.description and L.floating_point_range[0].from_value == 0.0
    assert L.floating_point_range[0].to_value == 1e3 and "(0, 1000]" in L.additional_constraints
    assert (N.integer_range[0].from_value, N.integer_range[0].to_value) == (1, 100)
    assert not frame.read_only and mcap.read_only


@pytest.mark.parametrize("change", [
    {"appendage.EI": 120.0},
    # the damping reading and per-mode ratios (a list set at run time on a list declared empty)
    {"appendage.damping": "distributed", "appendage.zeta_modes": [0.05, 0.04, 0.03, 0.02, 0.01]},
], ids=["EI", "damping"])
def test_physics_change_rebuilds_the_model_keeps_time_and_carries_the_state(probe, change):
    plant = start_node("plant_node", *params(node__real_time_factor=20.0, node__publish_rate=RATE,
                                             node__telemetry_reliability="reliable", node__telemetry_depth=1000,
                                             node__autostart=False),
                       params_file=CONFIG / "boom.yaml")
    imu = probe.record("imu", Imu, qos(M.TELEMETRY, "reliable", 1000))
    applied = probe.record("sun_flux_applied", Vector3Stamped, qos(M.TELEMETRY, "reliable", 1000))
    probe.wait_recording(plant)
    assert probe.call(SetBool, "/plant/set_sunlight", SetBool.Request(data=True), plant).success
    assert probe.call(SetBool, "/plant/run", SetBool.Request(data=True), plant).success
    wait_until(lambda: newest_stamp(imu) > 5e9, 30, "5 s of sunlight", plant)
    assert {m.vector.y for m in applied} == {0.0}, "sunlight from t = 0"
    (result,) = probe.set_parameters("/plant", change, atomically=True, proc=plant)
    assert result.successful, result.reason
    wait_until(lambda: applied and applied[-1].vector.y > 0.0, 30, "the rebuild", plant)
    t_rebuild = applied[-1].vector.y
    wait_until(lambda: newest_stamp(imu) * 1e-9 > t_rebuild + 20.0, 30, "20 s after the rebuild", plant)

    stamps = [M.stamp_ns(m.header) for m in imu]
    assert stamps == sorted(stamps) and len(set(stamps)) == len(stamps), "sim time carries on through a rebuild"
    assert t_rebuild == pytest.approx(round(t_rebuild * RATE) / RATE, abs=1e-9), "rebuilt at a sample boundary"
    # by hand: the old model lit from t = 0 to the rebuild; the new one from its state (θ, θ̇ and ΔT, and the
    # modal state where the modes are unchanged: a damping change keeps them, another EI restarts them at q = 0)
    _, base = P.load_yaml(CONFIG / "boom.yaml")
    k_rebuild = round(t_rebuild / DT)
    old, new, cont = Plant(base), Plant(P.validate(change, base=base)), Plant(base)
    for plant_ in (old, new, cont):
        plant_.set_flux(base["thermal.S0"])
    old.step(k_rebuild)
    X, X_dot, n = np.zeros(new.model.n_dof), old.rates(), new.model.n_dof
    X[0] = old.z[0]
    if "appendage.EI" in change:
        X_dot[1:] = 0.0
    else:
        X[1:] = old.z[1:n]
    new.set_state(X, X_dot, old.z[2 * n])
    cont.z = old.z.copy()
    expected, unchanged = {}, {}
    for k in range(0, 201):
        expected[k], unchanged[k] = new.outputs()["theta"], cont.outputs()["theta"]
        new.step(10)
        cont.step(10)
    after = {round(M.stamp_ns(m.header) * 1e-9 / DT) - k_rebuild: M.theta_from_quaternion(m.orientation)
             for m in imu if k_rebuild <= round(M.stamp_ns(m.header) * 1e-9 / DT) <= k_rebuild + 2000}
    ks = sorted(after)
    got = np.array([after[k] for k in ks])
    ref = np.array([expected[k // 10] for k in ks])
    scale = np.max(np.abs(ref))
    assert np.max(np.abs(got - ref)) < 1e-9 * scale, f"{np.max(np.abs(got - ref)):.3g} of {scale:.3g}"
    other = np.array([unchanged[k // 10] for k in ks])
    assert np.max(np.abs(other - ref)) > 1e-4 * scale, "the change matters"
    before = [M.theta_from_quaternion(m.orientation) for m in imu if M.stamp_ns(m.header) * 1e-9 < t_rebuild - 1e-9]
    assert abs(got[0]) > 1e-4 and abs(got[0] - before[-1]) < 0.05 * abs(got[0]), "theta carried, not back to rest"


def run_plant_expecting_failure(*args: str) -> subprocess.CompletedProcess:
    cmd = [procs.PYTHON, "-m", "thermal_attitude.ros.plant_node", "--ros-args", *args]
    return subprocess.run(cmd, env=procs.ros_env(), capture_output=True, text=True, timeout=60)


def yaml_with(tmp_path, old: str, new: str) -> str:
    text = (CONFIG / "boom.yaml").read_text()
    assert old in text
    path = tmp_path / "bad.yaml"
    path.write_text(text.replace(old, new, 1))
    return str(path)


@pytest.mark.parametrize("edit, words", [
    (("      L: 7.5", "      L: -7.5"), ["appendage.L", "(0, 1000]", "m"]),
    (("      EI: 84.0", "      EI: .nan"), ["appendage.EI"]),
    (("      N_modes: 5", "      N_modes: 500"), ["appendage.N_modes", "[1, 100]"]),
    (("      I_hub: 1250.0", "      I_hub: 1250.0\n      I_hbu: 1.0"), ["unknown", "hub.I_hbu"]),
    (("      dt: 0.01", "      dt: 0.013"), ["publish_rate", "sim.dt"]),
    (("    hub:\n", "    hub: [\n"), ["params file"]),
])
def test_bad_start_up_parameters_exit_with_one_clear_line(isolated_domain, tmp_path, edit, words):
    result = run_plant_expecting_failure("--params-file", yaml_with(tmp_path, *edit))
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr
    line = [ln for ln in result.stderr.splitlines() if ln.startswith("plant: error:")]
    assert len(line) == 1, result.stderr
    for word in words:
        assert word in line[0], f"{line[0]!r} lacks {word!r}"


def test_bad_override_on_the_command_line_exits(isolated_domain):
    result = run_plant_expecting_failure("--params-file", str(CONFIG / "boom.yaml"),
                                         "-p", "node.real_time_factor:=-2.0")
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert "node.real_time_factor" in result.stderr and "[0, 1e+06]" in result.stderr
