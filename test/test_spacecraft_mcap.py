"""``simulate <3-axis config> --mcap``: the 3-axis node's telemetry from a batch run, read back independently.

The recording is read by rosbags (AnyReader) and by mcap's reader with mcap_ros2's decoder, and every
decoded field is compared with the batch columns at the node's publish rate.
"""

from __future__ import annotations

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from thermal_attitude.cli import main
from thermal_attitude.model import spacecraft

CONFIG = "config/wings_and_boom.yaml"
DURATION, SUNRISE = 6.0, 2.0


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    """(path, batch columns at the publish rate, params) of a short run with the sun rising at t = 2 s."""
    path = tmp_path_factory.mktemp("sc_mcap") / "sc.mcap"
    sets = [f"sun.sunrise_time={SUNRISE}", "sun.mode=sunrise"]
    argv = ["simulate", CONFIG, "--duration", str(DURATION), "--mcap", str(path)]
    assert main(argv + [a for s in sets for a in ("--set", s)]) == 0
    p = spacecraft.validate({"sun.sunrise_time": SUNRISE, "sun.mode": "sunrise"}, base=spacecraft.load_yaml(CONFIG)[1])
    out = spacecraft.simulate(p, duration=DURATION)
    every = round(1 / (p["node.publish_rate"] * p["sim.dt"]))
    return path, {k: v[::every] for k, v in out.items()}, p


def _rosbags(path):
    from rosbags.highlevel import AnyReader

    got: dict[str, list] = {}
    with AnyReader([path]) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        for conn, t, raw in reader.messages():
            got.setdefault(conn.topic, []).append((t, reader.deserialize(raw, conn.msgtype)))
    return types, got


def test_rosbags_reads_every_topic_with_the_batch_values(recording):
    path, out, p = recording
    names = p["appendages.names"]
    types, got = _rosbags(path)
    expected = {"/attitude", "/imu", "/disturbance_torque", "/angular_momentum", "/sun_flux_applied",
                "/control_torque_applied", *(f"/{k}/{n}" for n in names for k in ("tip_deflection", "delta_T"))}
    assert set(types) == expected
    assert types["/attitude"] == "geometry_msgs/msg/QuaternionStamped" and types["/imu"] == "sensor_msgs/msg/Imu"
    stamps = [round(t * 1e9) for t in out["t"]]
    att = got["/attitude"]
    assert [t for t, _ in att] == stamps
    assert [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for _, m in att] == stamps
    for a in "wxyz":
        assert [getattr(m.quaternion, a) for _, m in att] == out[f"q{a}"].tolist()
        assert [getattr(m.orientation, a) for _, m in got["/imu"]] == out[f"q{a}"].tolist()
    for a in "xyz":
        assert [getattr(m.angular_velocity, a) for _, m in got["/imu"]] == out[f"w{a}"].tolist()
        assert [getattr(m.wrench.torque, a) for _, m in got["/disturbance_torque"]] == out[f"T{a}"].tolist()
        assert [getattr(m.vector, a) for _, m in got["/angular_momentum"]] == out[f"H{a}"].tolist()
        assert [getattr(m.wrench.torque, a) for _, m in got["/control_torque_applied"]] == out[f"u{a}"].tolist()
    assert {m.header.frame_id for _, m in att} == {"inertial"}
    assert {m.header.frame_id for _, m in got["/imu"]} == {"body"}
    assert np.ptp(out["Tx"]) > 0 and np.ptp(out["qx"]) > 0  # the run moves on all axes compared


def test_mcap_ros2_decodes_the_appendages_and_the_flux(recording):
    path, out, p = recording
    got: dict[str, list] = {}
    with open(path, "rb") as f:
        for _, channel, _, decoded in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            got.setdefault(channel.topic, []).append(decoded)
    t = out["t"]
    S = np.where(t >= SUNRISE, p["sun.S0"], 0.0)  # the sunrise schedule, written out here
    assert [m.vector.x for m in got["/sun_flux_applied"]] == S.tolist()
    assert [m.vector.y for m in got["/sun_flux_applied"]] == np.where(t >= SUNRISE, SUNRISE, 0.0).tolist()
    kinds = set()
    for name in p["appendages.names"]:
        tip = got[f"/tip_deflection/{name}"]
        for a in "xyz":
            assert [getattr(m.vector, a) for m in tip] == out[f"{name}.tip_{a}"].tolist()
        dT = got[f"/delta_T/{name}"]
        boom = f"{name}.dT_1" in out
        kinds.add(boom)
        x, y = (out[f"{name}.dT_1"], out[f"{name}.dT_2"]) if boom else (out[f"{name}.dT"], np.zeros(len(t)))
        assert [m.vector.x for m in dT] == x.tolist() and [m.vector.y for m in dT] == y.tolist()
        assert [m.vector.z for m in dT] == out[f"{name}.S"].tolist()
        assert max(abs(m.vector.x) for m in dT) > 0  # heated after sunrise
    assert kinds == {True, False}  # a boom (two bending directions) and a panel are both covered


def test_info_reads_the_recording(recording, capsys):
    path, out, _ = recording
    assert main(["info", str(path)]) == 0
    text = capsys.readouterr().out
    assert "Status:            complete" in text and f"Count: {len(out['t'])}" in text


def test_topics_select_and_unknown_topic_is_one_line(recording, tmp_path, capsys):
    path = tmp_path / "sel.mcap"
    assert main(["simulate", CONFIG, "--duration", "1", "--mcap", str(path), "--topics", "attitude", "/imu"]) == 0
    types, got = _rosbags(path)
    assert set(types) == {"/attitude", "/imu"} and len(got["/imu"]) == 51
    capsys.readouterr()
    assert main(["simulate", CONFIG, "--duration", "1", "--mcap", str(tmp_path / "x.mcap"),
                 "--topics", "theta"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "unknown telemetry topic(s) theta" in err[0]


def test_publish_rate_that_does_not_divide_the_step_fails_before_the_run(tmp_path, capsys):
    path = tmp_path / "rate.mcap"
    assert main(["simulate", CONFIG, "--mcap", str(path), "--set", "node.publish_rate=30"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "publish_rate" in err[0] and not path.exists()
