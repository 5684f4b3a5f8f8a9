"""Independent readers decode our recordings to the simulated values.

One batch recording of the boom sunrise is read by rosbags (AnyReader on the
bare .mcap), by mcap_ros2's DecoderFactory, by Rerun's MCAP importer
(``rerun mcap convert`` → .rrd, read back with RrdReader) and by our own
reader; each must give back the simulation arrays bit for bit.
"""

from __future__ import annotations

import math
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from thermal_attitude.io.mcap_reader import McapReader
from thermal_attitude.io.mcap_writer import log_simulation
from thermal_attitude.model import params as P
from thermal_attitude.model.planar.presets import BOOM
from thermal_attitude.model.planar.simulate import simulate
from thermal_attitude.topics import planar as M

DURATION, DT = 30.0, 0.02
RERUN = Path(shutil.which("rerun") or Path(__import__("sys").executable).with_name("rerun"))


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    """(path, simulate output, stamps in ns) of a 30 s boom sunrise at 50 Hz, every telemetry topic."""
    p = P.validate(BOOM)
    out = simulate(p, duration=DURATION, dt=DT)
    path = tmp_path_factory.mktemp("readers") / "boom.mcap"
    log_simulation(out, path, p)
    stamps = np.array([round(t * 1e9) for t in out["t"]], dtype=np.int64)
    return path, out, stamps


def test_rosbags_anyreader_decodes_the_bare_mcap(recording):
    from rosbags.highlevel import AnyReader
    from rosbags.interfaces import QosReliability

    path, out, stamps = recording
    n = len(stamps)
    with AnyReader([path]) as reader:
        conns = {c.topic: c for c in reader.connections}
        assert set(conns) == {"/" + t for t in M.OUTPUT_TOPICS}
        assert conns["/imu"].msgtype == "sensor_msgs/msg/Imu" and conns["/imu"].msgcount == n
        (qos,) = conns["/theta"].ext.offered_qos_profiles
        assert qos.reliability == QosReliability.BEST_EFFORT and qos.depth == 5
        assert reader.duration == stamps[-1] - stamps[0] + 1
        values: dict[str, list] = {t: [] for t in conns}
        for conn, timestamp, raw in reader.messages():
            values[conn.topic].append((timestamp, reader.deserialize(raw, conn.msgtype)))
    theta = [m.data for _, m in values["/theta"]]
    assert theta == out["theta"].tolist()
    assert [t for t, _ in values["/attitude"]] == stamps.tolist()
    att = [m for _, m in values["/attitude"]]
    assert [a.header.stamp.sec * 10**9 + a.header.stamp.nanosec for a in att] == stamps.tolist()
    assert [a.quaternion.z for a in att] == [math.sin(0.5 * x) for x in out["theta"]]
    assert {a.header.frame_id for a in att} == {"inertial"}
    tip = [m.vector.y for _, m in values["/tip_deflection"]]
    assert tip == out["tip"].tolist()
    imu = [m for _, m in values["/imu"]]
    assert [m.angular_velocity.z for m in imu] == out["theta_dot"].tolist()
    assert {m.linear_acceleration_covariance[0] for m in imu} == {-1.0}


def test_mcap_ros2_decoder_factory_decodes_every_field(recording):
    path, out, stamps = recording
    got: dict[str, list] = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, message, decoded in reader.iter_decoded_messages(log_time_order=True):
            got.setdefault(channel.topic, []).append((message.log_time, decoded))
    assert [d.wrench.torque.z for _, d in got["/disturbance_torque"]] == out["T_TID"].tolist()
    assert [d.wrench.torque.z for _, d in got["/thermal_moment"]] == out["M_T"].tolist()
    assert [d.temperature for _, d in got["/delta_T"]] == out["dT"].tolist()
    assert {d.variance for _, d in got["/delta_T"]} == {0.0}
    assert [d.vector.z for _, d in got["/angular_momentum"]] == out["H"].tolist()
    assert [d.vector.x for _, d in got["/sun_flux_applied"]] == out["S"].tolist()
    assert {d.vector.y for _, d in got["/sun_flux_applied"]} == {0.0}  # the flux took its value at t = 0
    assert [t for t, _ in got["/delta_T"]] == stamps.tolist()
    assert {d.header.frame_id for _, d in got["/delta_T"]} == {"body"}


def rrd_columns(rrd: Path, entity: str, column: str) -> list[tuple[int, object]]:
    """(message_log_time ns, value) of ``column`` of ``entity`` in an .rrd, over all its chunks."""
    from rerun.chunk import RrdReader

    rows = []
    for chunk in RrdReader(rrd).store().stream():
        if chunk.entity_path != entity or chunk.is_static:
            continue
        batch = chunk.to_record_batch()
        if column not in batch.schema.names:
            continue
        times = batch.column("message_log_time").cast("int64").to_pylist()
        rows += list(zip(times, batch.column(column).to_pylist(), strict=True))
    return sorted(rows, key=lambda r: r[0])


def test_rerun_mcap_importer_reads_the_values(recording, tmp_path):
    path, out, stamps = recording
    rrd = tmp_path / "boom.rrd"
    done = subprocess.run([str(RERUN), "mcap", "convert", str(path), "-o", str(rrd)], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    theta = rrd_columns(rrd, "/theta", "std_msgs.msg.Float64:message")
    assert [t for t, _ in theta] == stamps.tolist()
    assert [v[0]["data"] for _, v in theta] == out["theta"].tolist()
    temperature = rrd_columns(rrd, "/delta_T", "Measurements:values")  # Rerun's semantic Temperature decoder
    assert [v[0] for _, v in temperature] == out["dT"].tolist()
    wrench = rrd_columns(rrd, "/disturbance_torque", "geometry_msgs.msg.WrenchStamped:message")
    assert [v[0]["wrench"]["torque"]["z"] for _, v in wrench] == out["T_TID"].tolist()
    assert {v[0]["header"]["frame_id"] for _, v in wrench} == {"body"}


def test_our_reader_decodes_with_the_files_schemas(recording):
    path, out, stamps = recording
    reader = McapReader(path)
    assert not reader.recovered and reader.message_count == 10 * len(stamps)
    assert reader.topics["/tip_deflection"].rate == pytest.approx(1 / DT, rel=1e-12)
    decoded = list(reader.decoded(["tip_deflection"]))
    assert [d.vector.y for _, d in decoded] == out["tip"].tolist()
    assert [m.log_time for m, _ in decoded] == stamps.tolist()
    window = list(reader.messages(["/theta"], start_time=int(1e9), end_time=int(2e9)))
    assert [m.log_time for m in window] == [s for s in stamps.tolist() if 1e9 <= s < 2e9]
