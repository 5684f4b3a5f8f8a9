"""Isolation, determinism and file hygiene (issue 9).

* Two plants in one domain, namespaces /sc1 and /sc2 (each with
  ``-r /clock:=clock``, so that its /clock moves into its namespace too):
  commands to one never act on the other, each publishes only under its own
  namespace, and each records its resolved names (/sc1/attitude, /sc1/clock,
  /sc1/sun_flux) with its own /diagnostics.
* Two plants in two ROS domains, same names: the same separation.
* Determinism: the plant in lockstep with pd_controller, fast mode, sunlight
  from t = 0, run twice: byte-identical MCAP payloads and log times on every
  topic except /diagnostics (which carries wall-clock measurements).  Batch
  ``simulate --mcap`` twice: byte-identical files.
* Paths: ``simulate --out --mcap`` and the plant with ``log.mcap_path`` and a
  Rerun .rrd, run from a private copy of the package and its config, with
  HOME, the working directory, TMPDIR and ROS_LOG_DIR in fresh directories
  and ROS_HOME unset: only the given files appear; the package tree, HOME
  and the working directory are unchanged.  (A copy, because on a shared
  checkout other people's edits would show up in a snapshot of the
  repository; the code that runs is the same.)
"""

from __future__ import annotations

import os
import random
import shutil
import subprocess
from pathlib import Path

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped, WrenchStamped
from mcap.reader import make_reader
from ros_util import CONFIG, Probe, params, start_node, wait_until
from sensor_msgs.msg import Imu
from std_msgs.msg import Float64
from std_srvs.srv import SetBool

import procs
from thermal_attitude.io.mcap_reader import McapReader
from thermal_attitude.ros.qos import qos
from thermal_attitude.topics import planar as M

pytestmark = pytest.mark.ros

pytest_plugins = ["ros_util"]

RATE = 10.0
RELIABLE = qos(M.TELEMETRY, "reliable", 2000)


def fast_plant(*extra: str, **values):
    args = dict(node__real_time_factor=4.0, node__publish_rate=RATE, node__telemetry_reliability="reliable",
                node__telemetry_depth=2000, node__diagnostics_period=0.3, sun__mode="dark")
    args.update(values)
    return start_node("plant_node", *params(**args), *extra, params_file=CONFIG / "boom.yaml")


def watch(probe, ns: str) -> dict:
    return {"applied": probe.record(f"{ns}/sun_flux_applied", Vector3Stamped, RELIABLE),
            "torque": probe.record(f"{ns}/control_torque_applied", WrenchStamped, RELIABLE),
            "flux": probe.publisher(f"{ns}/sun_flux", Float64, qos(M.COMMAND)),
            "control": probe.publisher(f"{ns}/control_torque", WrenchStamped, qos(M.COMMAND))}


def command_and_check(probe_a, a, plant_a, probe_b, b, plant_b) -> None:
    """Flux 1000 W/m² to A, torque 3 N m to B: each acts on its plant only."""
    for probe, w, plant in ((probe_a, a, plant_a), (probe_b, b, plant_b)):
        probe.wait_recording(plant)
        probe.wait_matched(w["flux"], plant)
        probe.wait_matched(w["control"], plant)
    # both plants seen untouched first, so that the sets below must hold the value before the command too
    wait_until(lambda: a["applied"] and a["torque"] and b["applied"] and b["torque"], 30, "samples of both", plant_b)
    a["flux"].publish(Float64(data=1000.0))
    torque = WrenchStamped()
    torque.wrench.torque.z = 3.0
    b["control"].publish(torque)
    wait_until(lambda: a["applied"] and a["applied"][-1].vector.x == 1000.0, 30, "A lit", plant_a)
    wait_until(lambda: b["torque"] and b["torque"][-1].wrench.torque.z == 3.0, 30, "B torqued", plant_b)
    n_a, n_b = len(a["applied"]), len(b["applied"])
    wait_until(lambda: len(a["applied"]) > n_a + 10 and len(b["applied"]) > n_b + 10, 30, "1 s more of both", plant_b)
    assert {m.vector.x for m in b["applied"]} == {0.0}, "A's flux did not reach B"
    assert {m.wrench.torque.z for m in a["torque"]} == {0.0}, "B's torque did not reach A"
    assert {m.vector.x for m in a["applied"]} == {0.0, 1000.0} and {m.wrench.torque.z for m in b["torque"]} \
        == {0.0, 3.0}


def test_two_plants_in_two_namespaces_do_not_cross_talk(probe, tmp_path):
    paths = {ns: tmp_path / f"{ns}.mcap" for ns in ("sc1", "sc2")}
    plants = {ns: fast_plant("-r", f"__ns:=/{ns}", "-r", "/clock:=clock", log__mcap_path=str(paths[ns]))
              for ns in paths}
    a, b = watch(probe, "/sc1"), watch(probe, "/sc2")
    command_and_check(probe, a, plants["sc1"], probe, b, plants["sc2"])
    graph = dict(probe.node.get_topic_names_and_types())
    for name in M.OUTPUT_TOPICS:
        assert f"/sc1/{name}" in graph and f"/sc2/{name}" in graph and f"/{name}" not in graph, name
        assert probe.node.count_publishers(f"/sc1/{name}") == 1
    assert probe.node.count_publishers("/clock") == 0 and probe.node.count_publishers("/sc1/clock") == 1
    for plant in plants.values():
        assert procs.stop(plant) == 0, procs.output(plant)

    for ns, path in paths.items():
        reader = McapReader(path)
        assert not reader.recovered, reader.problem
        topics = set(reader.topics)
        assert {f"/{ns}/{name}" for name in M.OUTPUT_TOPICS} | {f"/{ns}/clock", M.DIAGNOSTICS_TOPIC} <= topics
        assert all(t.startswith(f"/{ns}/") or t == M.DIAGNOSTICS_TOPIC for t in topics), topics
        inputs = {t for t in topics if t.rsplit("/", 1)[1] in M.INPUT_TOPICS}
        assert inputs == ({f"/{ns}/sun_flux"} if ns == "sc1" else {f"/{ns}/control_torque"}), inputs
        hardware = {s.hardware_id for _, d in reader.decoded([M.DIAGNOSTICS_TOPIC]) for s in d.status}
        assert hardware == {f"/{ns}/plant"}, hardware


def test_two_plants_in_two_domains_do_not_cross_talk(probe, isolated_domain, monkeypatch):
    plant_a = fast_plant()
    a = watch(probe, "")
    session = int(os.environ.get("ROS_DOMAIN_ID", "0"))
    other = random.SystemRandom().choice([d for d in range(1, 101) if d not in (isolated_domain, session)])
    monkeypatch.setenv("ROS_DOMAIN_ID", str(other))
    probe_b = Probe("probe_b")
    try:
        plant_b = fast_plant()
        b = watch(probe_b, "")
        command_and_check(probe, a, plant_a, probe_b, b, plant_b)
        for p in (probe, probe_b):
            assert p.node.count_publishers("imu") == 1, "one plant per domain"
            assert p.node.count_subscribers("sun_flux") == 1
    finally:
        probe_b.close()


# --- determinism --------------------------------------------------------------------------------------------------

STOP = 5.0
N = round(STOP * RATE) + 1


def lockstep_run(probe, path: Path) -> list[tuple]:
    """Plant + pd_controller in lockstep, unlimited speed, sunlight from t = 0 to STOP; the file's messages."""
    plant = start_node("plant_node", *params(
        node__autostart=False, node__real_time_factor=0.0, node__publish_rate=RATE, node__stop_time=STOP,
        node__lockstep=True, node__lockstep_timeout=30.0, node__telemetry_reliability="reliable",
        node__telemetry_depth=2000, node__diagnostics_period=0.3, log__mcap_path=str(path),
    ), params_file=CONFIG / "boom.yaml")
    controller = start_node("pd_controller", *params(imu_reliability="reliable"))
    diag = probe.record(M.DIAGNOSTICS_TOPIC, DiagnosticArray, qos(M.COMMAND))
    wait_until(lambda: probe.node.count_publishers("control_torque") >= 1 and
               probe.node.count_subscribers("control_torque") >= 1 and probe.node.count_subscribers("imu") >= 1,
               20, "the controller and the plant", plant)
    # The graph shows both ends before Fast DDS has matched every writer to its reader; the plant itself holds
    # a lockstep run's first sample until its torque reader and imu writer are matched with the controller
    # (node.lockstep: the peers wait), and a lost torque would show as a lockstep timeout below.
    assert probe.call(SetBool, "/plant/set_sunlight", SetBool.Request(data=True), plant).success
    assert probe.call(SetBool, "/plant/run", SetBool.Request(data=True), plant).success

    def done():
        for array in reversed(list(diag)):
            values = {s.name: {kv.key: kv.value for kv in s.values} for s in array.status}
            inputs, timing = values.get("plant: inputs"), values.get("plant: timing")
            if inputs and timing:
                return (timing["state"] == "held at stop_time" and inputs["accepted_control_torque"] == str(N)
                        and inputs)
        return False

    inputs = wait_until(done, 60, "the run to STOP with every torque applied", plant)
    assert inputs["lockstep_timeouts"] == "0", "every step waited for its torque"
    assert int(inputs["lockstep_answers_on_arrival"]) > N // 2, "answers served on the executor, as they arrive"
    assert procs.stop(plant) == 0, procs.output(plant)
    procs.stop(controller)
    with open(path, "rb") as f:
        return [(c.topic, m.log_time, m.publish_time, m.data) for _, c, m in make_reader(f).iter_messages()]


def test_same_inputs_give_byte_identical_mcap_payloads(probe, tmp_path):
    runs = [lockstep_run(probe, tmp_path / f"run{i}.mcap") for i in (1, 2)]
    kept = [[m for m in run if m[0] != M.DIAGNOSTICS_TOPIC] for run in runs]
    counts = {t: sum(1 for m in kept[0] if m[0] == t) for t in {m[0] for m in kept[0]}}
    print(f"determinism: {len(kept[0])} messages on {len(counts)} topics identical; /diagnostics excluded")
    assert counts == {**{f"/{name}": N for name in M.OUTPUT_TOPICS}, M.CLOCK_TOPIC: N, "/control_torque": N}, counts
    assert kept[0] == kept[1], "same inputs, same bytes"
    assert any(m[0] == M.DIAGNOSTICS_TOPIC for m in runs[0])


def test_batch_simulate_mcap_is_byte_identical_across_runs(tmp_path):
    files = []
    for i in (1, 2):
        path = tmp_path / f"run{i}" / "batch.mcap"  # the file name is in the rosbag2 metadata
        path.parent.mkdir()
        subprocess.run([procs.PYTHON, "-m", "thermal_attitude.cli", "simulate", str(CONFIG / "solar_panel.yaml"),
                        "--duration", "20", "--mcap", str(path)], check=True, timeout=120, env=procs.ros_env(),
                       capture_output=True)
        files.append(path.read_bytes())
    assert files[0] == files[1] and len(files[0]) > 10_000


# --- nothing written outside the given paths -------------------------------------------------------------------

def tree(root: Path) -> dict[str, tuple[int, int]]:
    """relative path → (size, mtime_ns) of every file and directory under root."""
    out = {}
    for dirpath, dirnames, filenames in os.walk(root):
        for name in dirnames + filenames:
            p = Path(dirpath) / name
            st = p.lstat()
            out[str(p.relative_to(root))] = (st.st_size if p.is_file() else 0, st.st_mtime_ns if p.is_file() else 0)
    return out


def test_nothing_is_written_outside_the_given_paths(probe, tmp_path):
    dirs = {name: tmp_path / name for name in ("home", "cwd", "tmp", "ros_log", "out", "package")}
    for d in dirs.values():
        d.mkdir()
    ignore = shutil.ignore_patterns("__pycache__")
    shutil.copytree(procs.REPO_ROOT / "thermal_attitude", dirs["package"] / "thermal_attitude", ignore=ignore)
    shutil.copytree(CONFIG, dirs["package"] / "config")
    config = dirs["package"] / "config" / "boom.yaml"
    env = procs.ros_env({"HOME": str(dirs["home"]), "TMPDIR": str(dirs["tmp"]), "ROS_LOG_DIR": str(dirs["ros_log"]),
                         "PYTHONPATH": str(dirs["package"]), "PYTHONDONTWRITEBYTECODE": "1"})
    env.pop("ROS_HOME", None)  # ROS's default then is $HOME/.ros
    given = {dirs["out"] / n for n in ("run.csv", "run.mcap", "plant.mcap", "plant.rrd")}
    where = subprocess.run([procs.PYTHON, "-c", "import thermal_attitude; print(thermal_attitude.__file__)"],
                           cwd=dirs["cwd"], env=env, capture_output=True, text=True, timeout=60)
    assert Path(where.stdout.strip()).is_relative_to(dirs["package"]), "the children run the copy"
    before = {"package": tree(dirs["package"]), "home": tree(dirs["home"])}

    done = subprocess.run([procs.PYTHON, "-m", "thermal_attitude.cli", "simulate", str(config),
                           "--duration", "5", "--out", str(dirs["out"] / "run.csv"), "--mcap",
                           str(dirs["out"] / "run.mcap")], cwd=dirs["cwd"], env=env, capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    args = [procs.PYTHON, "-m", "thermal_attitude.ros.plant_node", "--ros-args", "--params-file",
            str(config), *params(node__real_time_factor=0.0, node__stop_time=2.0,
                                               node__autostart=False, rerun__mode="save",
                                               log__mcap_path=str(dirs["out"] / "plant.mcap"),
                                               rerun__path=str(dirs["out"] / "plant.rrd"))]
    plant = procs.spawn(args, env, cwd=dirs["cwd"])
    imu = probe.record("imu", Imu, qos(M.TELEMETRY))
    probe.wait_recording(plant)
    assert probe.call(SetBool, "/plant/run", SetBool.Request(data=True), plant).success
    wait_until(lambda: imu and M.stamp_ns(imu[-1].header) >= 2e9, 30, "the plant at t = 2 s", plant)
    assert procs.stop(plant) == 0, procs.output(plant)

    assert {p for p in dirs["out"].iterdir()} == given, "exactly the given files"
    assert McapReader(dirs["out"] / "plant.mcap").message_count > 0
    assert tree(dirs["home"]) == before["home"] == {}, "nothing in HOME"
    assert list(dirs["cwd"].iterdir()) == [], "nothing in the working directory"
    changed = sorted(set(tree(dirs["package"]).items()) ^ set(before["package"].items()))
    assert not changed, f"the package tree changed: {changed[:10]}"
    assert any(dirs["ros_log"].iterdir()), "ROS logs went to ROS_LOG_DIR"
