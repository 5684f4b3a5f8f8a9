"""What an outside rclpy client meets: parameter sets, namespaces, /clock, /diagnostics stamps, --help, the log.

Every test talks to the plant over DDS from the probe node in this process
(the executables run as child processes), except ``--help``, which must not
start a node at all.
"""

from __future__ import annotations

import math
import re
import subprocess

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from ros_util import CONFIG, params, start_node, wait_until
from rosgraph_msgs.msg import Clock
from scipy.integrate import quad
from scipy.optimize import brentq
from std_srvs.srv import SetBool

import procs
from thermal_attitude.model import params as P
from thermal_attitude.ros.qos import qos
from thermal_attitude.topics import planar as M

pytestmark = pytest.mark.ros

pytest_plugins = ["ros_util"]


def diagnostics(box, part: str) -> list[tuple[DiagnosticArray, dict]]:
    return [(a, {kv.key: kv.value for kv in s.values}) for a in box for s in a.status if s.name.endswith(part)]


def paused_plant(probe, *extra, params_file=CONFIG / "boom.yaml", **values):
    return start_node("plant_node", *params(node__autostart=False, node__diagnostics_period=0.2, **values), *extra,
                      params_file=params_file)


# --- parameter sets -------------------------------------------------------------------------------------------------

REJECTED_SETS = [  # (parameters, words the reason must contain)
    ({"appendage.L": -1.0}, "(0, 1000]"),
    ({"appendage.L": 0.0}, "(0, 1000]"),
    ({"appendage.L": 2000.0}, "(0, 1000]"),
    ({"appendage.L": "long"}, "appendage.L"),
    ({"appendage.N_modes": 2.5}, "appendage.N_modes"),
    ({"log.mcap_path": "/tmp/x.mcap"}, "read-only"),
    ({"appendage.LL": 8.0}, "appendage.LL"),
    ({"no_such_parameter": True}, "no_such_parameter"),
    ({"node.publish_rate": 33.0}, "whole number"),
    ({"node.autostart": 1}, "node.autostart"),
]


def test_every_rejected_parameter_set_is_counted_logged_and_named(probe):
    plant = paused_plant(probe)
    diag = probe.record(M.DIAGNOSTICS_TOPIC, DiagnosticArray, qos(M.COMMAND))
    probe.wait_recording(plant)
    for i, (values, words) in enumerate(REJECTED_SETS):
        result = probe.set_parameters("/plant", values, atomically=bool(i % 2), proc=plant)[0]
        assert not result.successful, values
        assert words in result.reason and "Min" not in result.reason and "[]" not in result.reason, result.reason

    def counted():
        inputs = diagnostics(diag, "inputs")
        return inputs and inputs[-1][1]["parameter_sets_rejected"] == str(len(REJECTED_SETS)) and inputs[-1][1]

    last = wait_until(counted, 30, f"{len(REJECTED_SETS)} rejected sets in /diagnostics", plant)
    assert "node.autostart" in last["last_parameter_rejection"]
    assert procs.output(plant).count("parameter change rejected") == len(REJECTED_SETS)
    assert probe.get_parameters("/plant", ["appendage.L"], plant)["appendage.L"] == 7.5, "nothing changed"


def test_whole_numbers_are_accepted_for_float_parameters_at_run_time_and_start_up(probe):
    plant = paused_plant(probe, appendage__EI=90)
    got = probe.get_parameters("/plant", ["appendage.EI"], plant)
    assert got["appendage.EI"] == 90.0 and isinstance(got["appendage.EI"], float), "start-up: a double"
    result = probe.set_parameters("/plant", {"appendage.L": 8}, proc=plant)[0]
    assert result.successful, result.reason
    got = probe.get_parameters("/plant", ["appendage.L"], plant)["appendage.L"]
    assert got == 8.0 and isinstance(got, float), "run time: stored as a double, as at start-up"


# --- namespaces and parameter files ---------------------------------------------------------------------------------


def test_shipped_presets_apply_in_any_namespace(probe):
    plant = start_node("plant_node", "-r", "__ns:=/sc1", *params(node__autostart=False),
                       params_file=CONFIG / "solar_panel.yaml")
    _, preset = P.load_yaml(CONFIG / "solar_panel.yaml")
    names = ["appendage.L", "appendage.EI", "thermal.model"]
    got = probe.get_parameters("/sc1/plant", names, plant)
    assert got == {n: preset[n] for n in names} and got["thermal.model"] != P.SCHEMA["thermal.model"].default
    assert "has no key" not in procs.output(plant)


def test_a_parameter_file_with_no_key_for_the_node_is_warned_about(probe, tmp_path):
    other = tmp_path / "other.yaml"
    other.write_text("controller:\n  ros__parameters:\n    kp: 1.0\n")
    plant = paused_plant(probe, "--params-file", str(other))
    wait_until(lambda: "has no key" in procs.output(plant), 30, "the warning", plant)
    line = next(ln for ln in procs.output(plant).splitlines() if "has no key" in ln)
    assert str(other) in line and "/plant" in line and "controller" in line
    assert str(CONFIG / "boom.yaml") not in procs.output(plant), "the matching file is not warned about"


# --- /clock and /diagnostics ----------------------------------------------------------------------------------------

CLOCK_RATE, CLOCK_SPAN = 100.0, 60.0


def tick_ns(msg: Clock) -> int:
    return msg.clock.sec * 1_000_000_000 + msg.clock.nanosec


def test_clock_in_unlimited_mode_is_what_the_node_guarantees(probe):
    """Strictly increasing multiples of the sample period, and the last tick before the hold always arrives."""
    plant = paused_plant(probe, node__real_time_factor=0.0, node__publish_rate=CLOCK_RATE,
                         node__stop_time=CLOCK_SPAN)
    ticks = probe.record(M.CLOCK_TOPIC, Clock, qos(M.TELEMETRY, "reliable", 10))
    probe.wait_recording(plant)
    assert probe.call(SetBool, "/plant/run", SetBool.Request(data=True), plant).success
    last = round(CLOCK_SPAN * 1e9)
    wait_until(lambda: ticks and tick_ns(ticks[-1]) == last, 120, "the last tick", plant)
    period = round(1e9 / CLOCK_RATE)
    stamps = [tick_ns(m) for m in list(ticks)]
    assert all(b > a for a, b in zip(stamps, stamps[1:], strict=False)), "monotone"
    assert all(s % period == 0 for s in stamps) and stamps[-1] == last
    print(f"unlimited mode: {len(stamps)} of {round(CLOCK_SPAN * CLOCK_RATE) + 1} ticks reached the subscriber")


def test_diagnostics_are_stamped_with_sim_time(probe):
    plant = paused_plant(probe, node__real_time_factor=0.0, node__stop_time=5.0)
    diag = probe.record(M.DIAGNOSTICS_TOPIC, DiagnosticArray, qos(M.COMMAND))
    probe.wait_recording(plant)
    assert probe.call(SetBool, "/plant/run", SetBool.Request(data=True), plant).success
    held = wait_until(lambda: [(a, v) for a, v in diagnostics(diag, "timing") if v["state"] == "held at stop_time"],
                      60, "diagnostics while held", plant)
    for array, values in diagnostics(diag, "timing"):
        assert M.stamp_ns(array.header) == round(float(values["sim_time_s"]) * 1e9)
    assert M.stamp_ns(held[-1][0].header) == 5_000_000_000


# --- --help and the start-up log ------------------------------------------------------------------------------------


@pytest.mark.parametrize("module", ["plant_node", "sun_source", "pd_controller"])
def test_help_prints_usage_and_exits_without_starting_a_node(module):
    done = subprocess.run([procs.PYTHON, "-m", f"thermal_attitude.ros.{module}", "--help"], env=procs.ros_env(),
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("usage: ") and "--params-file" in done.stdout
    assert "docs/parameters.md" in done.stdout and done.stderr == ""



@pytest.mark.parametrize("module, topics", [("sun_source", ("sun_flux", "illumination", "eclipse", "sun_vector")),
                                            ("pd_controller", ("imu", "control_torque"))])
def test_help_names_every_parameter_and_topic(module, topics):
    import importlib

    schema = importlib.import_module(f"thermal_attitude.ros.{module}").SCHEMA
    done = subprocess.run([procs.PYTHON, "-m", f"thermal_attitude.ros.{module}", "--help"], env=procs.ros_env(),
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    words = {line.split()[0] for line in done.stdout.splitlines() if line.startswith("  ") and line.split()}
    assert set(schema) <= words, set(schema) - words
    assert "\ntopics" in done.stdout and set(topics) <= words, set(topics) - words


def cantilever_tip_mass_frequency(L: float, rhoA: float, EI: float, m_tip: float) -> float:
    """Fundamental of a clamped-free beam with a tip mass: 1 + cos λ cosh λ + μλ (cos λ sinh λ − sin λ cosh λ) = 0."""
    mu = m_tip / (rhoA * L)

    def f(lam):
        return 1 + math.cos(lam) * math.cosh(lam) + mu * lam * (math.cos(lam) * math.sinh(lam)
                                                                 - math.sin(lam) * math.cosh(lam))

    lam = brentq(f, 0.1, 1.8751041 + 1e-6)
    return lam**2 / (2 * math.pi * L**2) * math.sqrt(EI / rhoA)


def test_start_up_log_gives_composite_inertia_and_frequencies(probe):
    plant = paused_plant(probe)
    line = wait_until(lambda: next((ln for ln in procs.output(plant).splitlines() if "I_sc =" in ln), None), 30,
                      "the start-up log", plant)
    _, v = P.load_yaml(CONFIG / "boom.yaml")
    R, L, rhoA, m_tip = v["hub.R_sc"], v["appendage.L"], v["appendage.rhoA"], v["appendage.m_tip"]
    I_sc = v["hub.I_hub"] + quad(lambda x: rhoA * (R + x) ** 2, 0.0, L)[0] + m_tip * (R + L) ** 2  # Eq 9
    numbers = dict(re.findall(r"(I_sc|coupled \(free hub\) frequency|fixed-base frequency) =? ?([0-9.e+-]+)", line))
    assert float(numbers["I_sc"]) == pytest.approx(I_sc, rel=1e-5)
    f_fixed = cantilever_tip_mass_frequency(L, rhoA, v["appendage.EI"], m_tip)
    assert float(numbers["fixed-base frequency"]) == pytest.approx(f_fixed, rel=1e-5)
    assert float(numbers["coupled (free hub) frequency"]) > f_fixed, "a free hub stiffens the fundamental"


def test_a_context_shut_down_while_the_executor_builds_its_wait_set_is_a_clean_exit(monkeypatch, capsys):
    """SIGTERM can shut rclpy's context down between two spins: rclpy then raises its RCLError from the wait set.

    The executor's spin is replaced by one that does what that race does (shutdown, then the RCLError), so the
    race is hit every time; run() must return 0 with nothing on stderr.
    """
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    from thermal_attitude.ros.spin import run

    def spin_into_the_race(self):
        rclpy.shutdown()
        raise RuntimeError("failed to initialize wait set: the given context is not valid")

    monkeypatch.setattr(SingleThreadedExecutor, "spin", spin_into_the_race)
    assert run(lambda: Node("spin_race"), ["spin_race"]) == 0
    assert capsys.readouterr().err == ""


def test_an_error_while_the_context_is_valid_is_not_swallowed(monkeypatch):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    from thermal_attitude.ros.spin import run

    def failing_spin(self):
        assert rclpy.ok()
        raise RuntimeError("a real failure")

    monkeypatch.setattr(SingleThreadedExecutor, "spin", failing_spin)
    with pytest.raises(RuntimeError, match="a real failure"):
        run(lambda: Node("spin_error"), ["spin_error"])
