"""The Rerun mirror in a child process (viz/mirror_process.py): the .rrd it saves is the in-process mirror's, its
bad input and its failures are one line, and it finishes the file when its parent is killed."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap

import numpy as np
import psutil
import pytest
from rerun.chunk import RrdReader
from test_wire import build as planar_messages

import procs
from thermal_attitude.model import params as P
from thermal_attitude.model import spacecraft as SC
from thermal_attitude.model.planar.plant import Plant
from thermal_attitude.ros.plant_node import _derived
from thermal_attitude.ros.sinks import _packed_outputs
from thermal_attitude.ros.wire import SampleWire
from thermal_attitude.runtime.spacecraft import SpacecraftRuntimePlant
from thermal_attitude.viz import blueprint as B
from thermal_attitude.viz import record as R
from thermal_attitude.viz.drawing import ShapeSampler
from thermal_attitude.viz.mirror import RerunMirror
from thermal_attitude.viz.mirror_process import SHAPE_POINTS, MirrorProcess
from thermal_attitude.viz.spacecraft3d import ShapeSampler3D

CONFIG = procs.REPO_ROOT / "config"
N = 800


def _planar():
    """The boom in sunlight: (model, samples of (t, outputs, shape_x, shape, state, sun) at every step, its
    wire)."""
    _, values = P.load_yaml(CONFIG / "boom.yaml")
    plant = Plant(values)
    plant.set_flux(1367.0)
    sampler = ShapeSampler(plant.model, np.linspace(0.0, plant.model.app.L, SHAPE_POINTS))
    samples = []
    for _ in range(N):
        plant.step(1)
        out = dict(plant.outputs(), t_S=0.0)
        samples.append((out["t"], out, sampler.x, sampler(plant.z), plant.z.copy(), None))
    return plant.model, samples, SampleWire(planar_messages, samples[0][1], _derived)


def _three_axis():
    """two_wing tumbling in sunlight (the sun drawn in N), samples as for :func:`_planar`; no wire."""
    _, base = SC.load_yaml(CONFIG / "two_wing.yaml")
    plant = SpacecraftRuntimePlant(SC.SpacecraftPlant(SC.validate({"initial.omega": [0.002, 0.004, 0.001]},
                                                                  base=base)))
    plant.set_illumination(1.0)
    sampler = ShapeSampler3D(plant.plant.model)
    samples = []
    for _ in range(N):
        plant.step(1)
        out = plant.outputs()
        samples.append((out["t"], out, None, sampler(plant.plant.z), plant.plant.z.copy(), plant.plant.sun_vector))
    return plant.plant.model, samples, None


def _everything(path):
    """Every entity's columns of an .rrd on the sim-time timeline, as one arrow table."""
    store = RrdReader(path).stream().collect()
    return store.reader(index=B.TIMELINE, contents="/**").to_arrow_table()


@pytest.mark.slow  # the fast tier's minute (docs/testing.md)
@pytest.mark.parametrize("engine", [_planar, _three_axis], ids=["planar wire", "3-axis outputs packed"])
def test_the_mirror_process_saves_what_the_mirror_saves(tmp_path, engine):
    """Rows cut from the wire's buffer (planar) or from the outputs packed (3-axis, as the plant does for a wire
    without one), and drawing frames sampled in the child from the state: every series and drawing frame as the
    in-process mirror logs them, the shapes sampled here."""
    model, samples, wire = engine()
    alone = RerunMirror("save", path=tmp_path / "alone.rrd", model=model)
    child = MirrorProcess("save", path=tmp_path / "child.rrd", model=model)
    child.model(model, sun=samples[0][5] is not None)
    for t, out, x, shape, z, sun in samples:
        assert alone.log(t, out, x, shape if alone.wants_shape(t) else None, sun)
        if wire is None:
            row, offsets = _packed_outputs(out)
        else:
            row, offsets = wire.encode_packed(out, round(t * 1e9))[0], wire.offsets
        if t == samples[0][0]:
            child.rows(offsets, len(row))
        if child.wants_shape(t):
            child.log_frame(t, z, sun)
        assert child.log(t, row)
        child.poll()
    alone.close()
    child.close()
    assert (child.sent_rows, child.dropped, child.error, child.rerun_error) == (N, 0, None, None)
    assert alone.sent_rows == N
    expected, got = _everything(tmp_path / "alone.rrd"), _everything(tmp_path / "child.rrd")
    assert got.num_rows == expected.num_rows == N and sorted(got.column_names) == sorted(expected.column_names)
    drawn = [c for c in expected.column_names if c.endswith("strips") and got[c].null_count == N - N // 10]
    assert drawn, "the appendages drawn every 0.1 s (10 steps)"
    for column in expected.column_names:
        assert got[column].equals(expected[column]), column
    t_ns, _ = R.read_series(tmp_path / "child.rrd", "attitude/qw" if wire is None else "attitude/theta")
    assert t_ns.tolist() == R.to_ns([s[0] for s in samples]).tolist()


def test_options_the_mirror_refuses_are_the_constructors_error(tmp_path):
    with pytest.raises(OSError, match="mode 'save' needs path=FILE.rrd"):
        MirrorProcess("save")
    with pytest.raises(OSError, match="bind must be an IP address"):
        MirrorProcess("serve", bind="localhost")
    with pytest.raises(ValueError, match="cannot be sent to its process"):
        MirrorProcess("save", path=tmp_path / "m.rrd", model=lambda: None)


def test_rows_of_another_size_are_dropped_and_counted(tmp_path):
    mirror = MirrorProcess("save", path=tmp_path / "m.rrd")
    mirror.rows({"theta": 4}, 16)
    assert mirror.log(0.0, bytes(16)) and mirror.log(0.01, bytes(8)) and mirror.log(0.02, bytes(16))
    assert not mirror.log(0.03, bytearray(16)), "not bytes: dropped at once"
    mirror.close()
    assert (mirror.sent_rows, mirror.dropped, mirror.error) == (2, 2, None)


def test_a_killed_mirror_process_is_one_error_and_the_feeder_carries_on(tmp_path):
    mirror = MirrorProcess("save", path=tmp_path / "m.rrd")
    mirror.rows({"theta": 0}, 8)
    os.kill(mirror._proc.pid, signal.SIGKILL)
    mirror._proc.wait()
    for k in range(20_000):  # fills the pipe: the pass that meets the closed pipe ends the feed
        mirror.log(0.01 * k, bytes(8))
        mirror.poll()
        if mirror.error is not None:
            break
    assert mirror.error is not None and "the Rerun mirror process stopped" in mirror.error
    assert not mirror.log(1e6, bytes(8))
    with pytest.raises(OSError, match="the Rerun mirror process stopped"):
        mirror.close()


PARENT = textwrap.dedent("""
    import sys, time
    from thermal_attitude.viz.mirror_process import MirrorProcess
    mirror = MirrorProcess("save", path=sys.argv[1])
    mirror.rows({"theta": 0}, 8)
    import struct
    for k in range(int(sys.argv[2])):
        mirror.log(0.01 * k, struct.pack("<d", float(k)))
    while mirror.queued or mirror._unsent:
        mirror.poll()
        time.sleep(0.01)
    print("passed", mirror._proc.pid, flush=True)
    time.sleep(600)
""")


@pytest.mark.slow
def test_the_mirror_process_finishes_the_rrd_when_its_parent_is_killed(tmp_path):
    """SIGKILL of the parent: the child's input closes, the mirror sends what it holds and the file is whole."""
    path, n = tmp_path / "killed.rrd", 3000
    parent = subprocess.Popen([sys.executable, "-c", PARENT, str(path), str(n)], stdout=subprocess.PIPE,
                              env=procs.ros_env(), text=True)
    line = parent.stdout.readline().split()
    assert line[:1] == ["passed"], line
    child = psutil.Process(int(line[1]))
    parent.kill()
    parent.wait()
    child.wait(60)
    t_ns, theta = R.read_series(path, "attitude/theta")
    assert t_ns.size == n
    np.testing.assert_allclose(np.radians(theta), np.arange(n, dtype=float), rtol=1e-15)  # logged in degrees


@pytest.mark.parametrize("data", [b"", b"O\x05\x00\x00\x00{bad}", b"X" * 64])
def test_bad_input_to_the_mirror_process_is_one_line(data):
    """Input that is not the parent's frames: exit status 1 (0 for an empty input), at most one line on stderr,
    no traceback (the status lines go to stdout here)."""
    proc = subprocess.run([sys.executable, "-m", "thermal_attitude.viz.mirror_child", "1"], input=data,
                          capture_output=True, timeout=60)
    err = proc.stderr.decode()
    assert proc.returncode == (0 if not data else 1), err
    assert "Traceback" not in err and len(err.splitlines()) == (0 if not data else 1), err
