"""``simulate <3-axis config> --mcap``: the 3-axis node's telemetry from a batch run, read back independently.

The recording is read by rosbags (AnyReader) and by mcap's reader with mcap_ros2's decoder, and every
decoded field is compared with the batch columns at the node's publish rate; ``view --config`` converts it
to the 3-D Rerun recording, read back with Rerun's own reader.
"""

from __future__ import annotations

import numpy as np
import pytest
import rerun_util as RU
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from thermal_attitude.cli import main
from thermal_attitude.model import spacecraft
from thermal_attitude.viz import blueprint3d as B3
from thermal_attitude.viz import record as R
from thermal_attitude.viz import spacecraft3d as S3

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
                "/sun_vector_applied", "/control_torque_applied", "/angular_acceleration",
                *(f"/{k}/{n}" for n in names
                  for k in ("tip_deflection", "delta_T", "angular_momentum", "thermal_moment"))}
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
    from scipy.spatial.transform import Rotation

    q_xyzw = np.column_stack([out[f"q{a}"] for a in "xyzw"])
    sun_B = Rotation.from_quat(q_xyzw).inv().apply(np.asarray(p["sun.direction"]))  # N to B, by scipy
    got_sun = np.array([[m.vector.x, m.vector.y, m.vector.z] for _, m in got["/sun_vector_applied"]])
    np.testing.assert_allclose(got_sun, sun_B, rtol=0, atol=1e-12)
    assert np.ptp(got_sun[:, 0]) > 1e-6, "the sun turns in B with the attitude"
    for name in names:  # the appendages' momenta are the batch columns as they are
        for a in "xyz":
            assert [getattr(m.vector, a) for _, m in got[f"/angular_momentum/{name}"]] == out[f"{name}.h{a}"].tolist()
    # ω̇ against the central difference of ω over one physics step of the same batch run, away from t = 0 and the
    # sunrise (where ω̇ jumps)
    full = spacecraft.simulate(p, duration=DURATION)
    dt, every = p["sim.dt"], round(1 / (p["node.publish_rate"] * p["sim.dt"]))
    w_full = np.column_stack([full[f"w{a}"] for a in "xyz"])
    w_dot = np.array([[m.vector.x, m.vector.y, m.vector.z] for _, m in got["/angular_acceleration"]])
    ks = [j for j in range(1, len(stamps) - 1) if abs(out["t"][j] - SUNRISE) > 0.05]
    central = np.array([(w_full[j * every + 1] - w_full[j * every - 1]) / (2 * dt) for j in ks])
    assert np.max(np.abs(central - w_dot[ks])) <= 1e-2 * np.max(np.abs(w_dot[ks]))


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


def test_view_converts_the_recording_to_the_3d_view(recording, tmp_path):
    path, out, p = recording
    rrd = tmp_path / "sc.rrd"
    assert main(["view", str(path), "--config", CONFIG, "--set", f"sun.sunrise_time={SUNRISE}", "-o", str(rrd)]) == 0
    series = B3.series_for(S3.scene_for(spacecraft.build_model(p)), out)
    assert {s.column for s in series} >= {"qx", "wy", "Tz", "Hx", "mag_boom.dT_2", "wing_pos.tip_z", "wing_neg.S"}
    stamps = [round(t * 1e9) for t in out["t"]]
    for s in series:  # read back by Rerun's own reader
        t_ns, values = R.read_series(rrd, s.entity)
        assert t_ns.tolist() == stamps, s.entity
        np.testing.assert_array_equal(values, out[s.column], err_msg=s.entity)
    t_body, quats = RU.column(rrd, B3.BODY, "Transform3D:quaternion")  # the 3-D drawing's body frame
    k = np.searchsorted(stamps, t_body)
    assert len(k) > 10 and np.array_equal(np.asarray(stamps)[k], t_body)
    xyzw = np.column_stack([out[c][k] for c in ("qx", "qy", "qz", "qw")])
    np.testing.assert_allclose(np.array(quats, dtype=float).reshape(-1, 4), xyzw, atol=1e-7)  # float32 in Rerun


def test_view_of_a_planar_recording_with_a_3axis_config_is_one_line(tmp_path, capsys):
    planar = tmp_path / "planar.mcap"
    assert main(["simulate", "config/boom.yaml", "--duration", "1", "--mcap", str(planar)]) == 0
    capsys.readouterr()
    assert main(["view", str(planar), "--config", CONFIG, "-o", str(tmp_path / "x.rrd")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "tip_deflection/wing_pos" in err[0] and "not a run of this 3-axis config" in err[0]


def test_view_without_config_takes_the_parameters_the_recording_holds(recording, tmp_path, capsys):
    path, out, p = recording
    rrd = tmp_path / "bare.rrd"
    assert main(["view", str(path), "-o", str(rrd)]) == 0, capsys.readouterr().err
    for column, entity in (("qx", "attitude/qx"), ("Hx", "momentum/Hx"), ("wing_pos.tip_z", None)):
        entity = entity or next(s.entity for s in B3.series_for(S3.scene_for(spacecraft.build_model(p)), out)
                                if s.column == column)
        t_ns, values = R.read_series(rrd, entity)
        assert t_ns.tolist() == [round(t * 1e9) for t in out["t"]], entity
        np.testing.assert_array_equal(values, out[column], err_msg=entity)


def test_view_of_a_3axis_recording_without_parameters_or_config_is_one_line(recording, tmp_path):
    from cli_util import run_process
    from mcap.writer import Writer

    path, _, _ = recording
    bare = tmp_path / "no_params.mcap"
    with open(path, "rb") as f, open(bare, "wb") as g:  # the same messages, no Metadata record
        reader, writer = make_reader(f), Writer(g)
        writer.start(profile="ros2", library="test")
        summary = reader.get_summary()
        schemas = {sid: writer.register_schema(s.name, s.encoding, s.data) for sid, s in summary.schemas.items()}
        channels = {cid: writer.register_channel(c.topic, c.message_encoding, schemas[c.schema_id], c.metadata)
                    for cid, c in summary.channels.items()}
        for _, channel, message in reader.iter_messages(log_time_order=False):
            writer.add_message(channels[channel.id], message.log_time, message.data, message.publish_time)
        writer.finish()
    done = run_process("view", bare, "-o", tmp_path / "x.rrd")
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "3-axis" in lines[0] and "--config" in lines[0], done.stderr
    assert not (tmp_path / "x.rrd").exists()
