"""The plant's MCAP recording under namespaces, filters, pauses and resets; bad values of the new parameters.

* ``log.topics`` in namespace /sc3: only the named topics are recorded, under
  their resolved names (/sc3/imu, /clock, /sc3/sun_flux).  While the plant
  is paused, an input it applied reaches the disk through the executor's poll
  timer (no other write closes the chunk), read while the plant still runs.
* ``~/reset``: header stamps restart at 0; MCAP log times keep increasing (the
  offset grows by the sim time reached plus one step).
* Start-up values out of range for ``node.torque_timeout``,
  ``node.max_stamp_lead`` and ``log.topics``: exit 2 with one line naming the
  parameter and what is allowed.
"""

from __future__ import annotations

import subprocess

import pytest
from ros_util import CONFIG, params, start_node, wait_until
from std_msgs.msg import Float64
from std_srvs.srv import SetBool, Trigger

import procs
from thermal_attitude.io.mcap_reader import McapReader, McapReadError
from thermal_attitude.ros.qos import qos
from thermal_attitude.topics import planar as M

pytestmark = pytest.mark.ros

pytest_plugins = ["ros_util"]

RATE, DT, STOP = 10.0, 0.01, 1.0
N = round(STOP * RATE) + 1


def messages(path, topic: str | None = None) -> list:
    """Messages readable now (the file may still be open: then recovered up to the last closed chunk)."""
    try:
        return [m for m in McapReader(path).messages() if topic is None or m.topic == topic]
    except McapReadError:
        return []


def test_log_topics_are_recorded_under_resolved_names_and_reach_the_disk_while_paused(probe, tmp_path):
    path = tmp_path / "filtered.mcap"
    plant = start_node("plant_node", *params(
        node__autostart=False, node__real_time_factor=0.0, node__publish_rate=RATE, node__stop_time=STOP,
        log__mcap_path=str(path)), "-p", "log.topics:=[imu, /clock, sun_flux]", "-r", "__ns:=/sc3",
        params_file=CONFIG / "boom.yaml")
    flux = probe.publisher("/sc3/sun_flux", Float64, qos(M.COMMAND))
    probe.wait_matched(flux, plant)
    flux.publish(Float64(data=500.0))
    got = wait_until(lambda: messages(path), 30, "the applied input on disk", plant)
    assert plant.poll() is None, "read while the plant runs (paused)"
    assert [(m.topic, m.log_time) for m in got] == [("/sc3/sun_flux", 0)]

    assert probe.call(SetBool, "/sc3/plant/run", SetBool.Request(data=True), plant).success
    wait_until(lambda: len(messages(path, "/sc3/imu")) >= N, 30, "the run to STOP on disk", plant)
    assert procs.stop(plant) == 0, procs.output(plant)
    reader = McapReader(path)
    assert not reader.recovered
    assert set(reader.topics) == {"/sc3/imu", "/clock", "/sc3/sun_flux"}
    assert reader.topics["/sc3/imu"].count == reader.topics["/clock"].count == N


def test_log_time_keeps_increasing_across_reset(probe, tmp_path):
    path = tmp_path / "reset.mcap"
    plant = start_node("plant_node", *params(
        node__autostart=False, node__real_time_factor=0.0, node__publish_rate=RATE, node__stop_time=STOP,
        log__mcap_path=str(path)), params_file=CONFIG / "boom.yaml")
    assert probe.call(SetBool, "/plant/set_sunlight", SetBool.Request(data=True), plant).success
    assert probe.call(SetBool, "/plant/run", SetBool.Request(data=True), plant).success
    wait_until(lambda: len(messages(path, "/imu")) >= N, 30, "the first run on disk", plant)
    assert probe.call(Trigger, "/plant/reset", Trigger.Request(), plant).success  # still running: a second run
    wait_until(lambda: len(messages(path, "/imu")) >= 2 * N, 30, "the second run on disk", plant)
    assert procs.stop(plant) == 0, procs.output(plant)

    reader = McapReader(path)
    imu = list(reader.decoded(["/imu"]))
    log_times = [m.log_time for m, _ in imu]
    stamps = [M.stamp_ns(msg.header) for _, msg in imu]
    period, offset = round(1e9 / RATE), round((STOP + DT) * 1e9)
    assert stamps == 2 * [k * period for k in range(N)], "header stamps restart at 0"
    assert log_times == [k * period for k in range(N)] + [offset + k * period for k in range(N)]
    assert [m.publish_time for m, _ in imu] == stamps
    for topic in reader.topics:
        times = [m.log_time for m in reader.messages([topic])]
        assert times == sorted(times), f"{topic}: log time never goes back"


@pytest.mark.parametrize("override, words", [
    ("node.torque_timeout:=-1.0", ["node.torque_timeout", "[0, 1e+09]", "s"]),
    ("node.max_stamp_lead:=-0.5", ["node.max_stamp_lead", "[0, 1e+12]"]),
    ("log.topics:=[imu, no_such_topic]", ["log.topics", "no_such_topic", "attitude"]),
    ("log.topics:=[1, 2]", ["log.topics", "a list of strings"]),
])
def test_bad_values_of_the_reliability_parameters_exit_with_one_line(isolated_domain, override, words):
    cmd = [procs.PYTHON, "-m", "thermal_attitude.ros.plant_node", "--ros-args", "--params-file",
           str(CONFIG / "boom.yaml"), "-p", override]
    done = subprocess.run(cmd, env=procs.ros_env(), capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and "Traceback" not in done.stderr, done.stderr
    line = [ln for ln in done.stderr.splitlines() if ln.startswith("plant: error:")]
    assert len(line) == 1, done.stderr
    for word in words:
        assert word in line[0], f"{line[0]!r} lacks {word!r}"
