"""The plant node records what it publishes: MCAP (log.mcap_path) and a Rerun .rrd (rerun.mode save), read back.

The plant runs a sunrise at t = 0 (the flux arrives on ``sun_flux`` before
the start) for 10 s, is stopped with SIGINT, and must exit 0 with both files
closed.  The MCAP is decoded by mcap_ros2 (an independent reader); the .rrd
by Rerun's reader.  Both must hold every sample, at log time = header stamp =
k / rate, with θ equal to the batch simulation of the same sunrise.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import rerun_util as RU
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from ros_util import CONFIG, params, start_node, wait_until
from std_msgs.msg import Float64
from std_srvs.srv import SetBool

import procs
from thermal_attitude.model import params as P
from thermal_attitude.model.planar.simulate import simulate
from thermal_attitude.ros.qos import qos
from thermal_attitude.topics import planar as M
from thermal_attitude.viz import blueprint as B
from thermal_attitude.viz import record as rv
from thermal_attitude.viz.mirror_process import SHAPE_POINTS

pytestmark = pytest.mark.ros

pytest_plugins = ["ros_util"]

RATE, DURATION, DT = 10.0, 10.0, 0.01
N = int(DURATION * RATE) + 1


def test_plant_records_mcap_and_rrd(probe, tmp_path):
    mcap_path, rrd_path = tmp_path / "plant.mcap", tmp_path / "plant.rrd"
    plant = start_node("plant_node", *params(
        node__autostart=False, node__real_time_factor=0.0, node__publish_rate=RATE, node__stop_time=DURATION,
        node__telemetry_reliability="reliable", node__telemetry_depth=4 * N, log__mcap_path=str(mcap_path),
        rerun__mode="save", rerun__path=str(rrd_path),
    ), params_file=CONFIG / "boom.yaml")
    reliable = qos(M.TELEMETRY, "reliable", 4 * N)
    boxes = [probe.record(name, M.TOPICS[name][0], reliable) for name in M.OUTPUT_TOPICS]
    flux = probe.publisher("sun_flux", Float64, qos(M.COMMAND))
    probe.wait_recording(plant)
    probe.wait_matched(flux, plant)
    S0 = P.SCHEMA["thermal.S0"].default
    flux.publish(Float64(data=S0))
    assert flux.wait_for_all_acked(), "the flux command reached the plant"
    assert probe.call(SetBool, "/plant/run", SetBool.Request(data=True), plant).success
    # the last sample on every topic (imu goes out first): the plant is stopped after its last sample, not within it
    wait_until(lambda: all(len(box) >= N for box in boxes), 60, "every sample on every topic", plant)
    assert procs.stop(plant) == 0, procs.output(plant)

    _, base = P.load_yaml(CONFIG / "boom.yaml")
    batch = simulate(P.validate({"sun.sunrise_time": 0.0}, base=base), duration=DURATION, dt=DT)
    expected_ns = [round(k / RATE * 1e9) for k in range(N)]
    theta_expected = batch["theta"][:: round(1 / (RATE * DT))]

    got: dict[str, list] = {}
    with open(mcap_path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, message, decoded in reader.iter_decoded_messages():
            got.setdefault(channel.topic, []).append((message.log_time, decoded))
    assert {f"/{name}" for name in M.OUTPUT_TOPICS} <= set(got), sorted(got)
    for name in M.OUTPUT_TOPICS:
        assert [t for t, _ in got[f"/{name}"]] == expected_ns, f"{name}: one record per sample at its sim time"
    assert [(t, m.data) for t, m in got["/sun_flux"]] == [(0, S0)], "the input is logged when applied"
    theta = np.array([M.theta_from_quaternion(m.orientation) for _, m in got["/imu"]])
    assert np.max(np.abs(theta - theta_expected)) < 1e-6 * np.max(np.abs(theta_expected))
    assert all(M.stamp_ns(m.header) == t for t, m in got["/disturbance_torque"])

    t_ns, theta_deg = rv.read_series(rrd_path, "attitude/theta")
    assert t_ns.tolist() == expected_ns
    frames_ns, strips = RU.column(rrd_path, B.APPENDAGE, "LineStrips2D:strips")  # sampled in the mirror's process
    assert frames_ns.tolist() == expected_ns, "a drawing frame every 0.1 s of sim time: at every 10 Hz sample"
    assert all(len(strip[0]) == SHAPE_POINTS for strip in strips)
    assert np.max(np.abs(np.radians(theta_deg) - theta_expected)) < 1e-6 * np.max(np.abs(theta_expected))
    assert math.isclose(np.max(np.abs(theta_expected)), np.max(np.abs(theta)), rel_tol=1e-9)
