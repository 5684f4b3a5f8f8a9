"""``thermal-attitude view``: plant logs (MCAP, simulate's CSV/Parquet) become .rrd files with the same content.

The MCAP log is a real file written by the project's ``McapLogger`` from the
plant's own messages (``messages.to_messages``), exactly as the node records
it; the conversions run the command in this process, the exit-status and
one-line-error checks as a separate process; the .rrd is read back with
``rerun.chunk.RrdReader``.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from cli_util import run_here, run_process
from rerun.chunk import RrdReader

import procs
from thermal_attitude.io.mcap_writer import McapLogger
from thermal_attitude.model import params as P
from thermal_attitude.model.planar.plant import Plant
from thermal_attitude.model.planar.presets import BOOM, coupled_model, flux_history
from thermal_attitude.topics import planar as M
from thermal_attitude.viz import blueprint as B
from thermal_attitude.viz import drawing as D
from thermal_attitude.viz import record as R
from thermal_attitude.viz import view as V

CONFIG = procs.REPO_ROOT / "config" / "boom.yaml"
DEG = 180.0 / math.pi


@pytest.fixture(scope="module")
def plant_log(tmp_path_factory):
    """A namespaced plant recorded to MCAP for 20 s (sunrise at 1 s, sunset at 12 s): (path, samples)."""
    params = P.validate(dict(BOOM, **{"sun.mode": "eclipses", "sun.events": [1.0, 12.0]}))
    plant, S = Plant(params), flux_history(params)
    path = tmp_path_factory.mktemp("mcap") / "plant.mcap"
    seen = []
    with McapLogger(path) as logger:
        for k in range(2001):  # as the node: the flux of step k is set, the sample at t_k published, then the step
            plant.set_flux(float(S(plant.t)))
            out = plant.outputs()
            stamp = k * 10_000_000
            for topic, msg in M.to_messages(out, stamp).items():
                logger.write(f"/sc1/{topic}", msg, stamp)
            seen.append(out)
            plant.step()
    return path, {key: np.array([o[key] for o in seen]) for key in seen[0]}


@pytest.mark.xdist_group("rerun_view_plant_log")  # one plant_log fixture, not one per worker
def test_mcap_log_converts_with_the_plant_values(plant_log, tmp_path):
    path, seen = plant_log
    out = tmp_path / "plant.rrd"
    done = run_here("view", path, "--config", CONFIG, "-o", out)
    assert done.returncode == 0, done.stderr
    assert f"wrote {out}" in done.stdout
    stamps = np.arange(2001, dtype=np.int64) * 10_000_000
    for entity, key in (("torque/T_TID", "T_TID"), ("tip/v_L", "tip"), ("delta_T/dT", "dT"),
                        ("thermal_moment/M_T", "M_T"), ("sun/S", "S")):
        t_ns, values = R.read_series(out, entity)
        np.testing.assert_array_equal(t_ns, stamps, err_msg=entity)
        np.testing.assert_array_equal(values, seen[key], err_msg=entity)
    # θ travels as a quaternion: equal to rounding; θ_qs is rebuilt from M_T with the configured model
    _, theta = R.read_series(out, "attitude/theta")
    np.testing.assert_allclose(theta, seen["theta"] * DEG, rtol=1e-12, atol=1e-15)
    _, theta_qs = R.read_series(out, "attitude/theta_qs")
    np.testing.assert_allclose(theta_qs, seen["theta_qs"] * DEG, rtol=1e-12, atol=1e-15)
    assert np.max(np.abs(theta)) > 0.05
    t_exit, _ = R.read_series(out, B.ECLIPSE_EXIT)
    t_entry, _ = R.read_series(out, B.ECLIPSE_ENTRY)
    np.testing.assert_array_equal(t_exit, [1_000_000_000])
    np.testing.assert_array_equal(t_entry, [12_000_000_000])
    assert [b.application_id for b in RrdReader(out).blueprints()] == [B.APPLICATION_ID]


@pytest.mark.xdist_group("rerun_view_plant_log")  # one plant_log fixture, not one per worker
def test_mcap_without_config_still_converts_and_says_what_is_missing(plant_log, tmp_path):
    path, seen = plant_log
    log_copy = tmp_path / "copy.mcap"
    log_copy.write_bytes(path.read_bytes())
    done = run_here("view", log_copy)
    assert done.returncode == 0, done.stderr
    assert "no --config" in done.stderr and "θ_qs is not shown" in done.stderr
    out = log_copy.with_suffix(".rrd")  # the default output name
    _, torque = R.read_series(out, "torque/T_TID")
    np.testing.assert_array_equal(torque, seen["T_TID"])
    assert R.read_series(out, "attitude/theta_qs")[0].size == 0


@pytest.mark.xdist_group("rerun_view_plant_log")  # one plant_log fixture, not one per worker
def test_rosbag2_directory_converts(plant_log, tmp_path):
    path, seen = plant_log
    bag = tmp_path / "bag"
    bag.mkdir()
    (bag / "bag_0.mcap").write_bytes(path.read_bytes())
    out = tmp_path / "bag.rrd"
    done = run_here("view", bag, "--config", CONFIG, "-o", out)
    assert done.returncode == 0, done.stderr
    np.testing.assert_array_equal(R.read_series(out, "tip/v_L")[1], seen["tip"])


@pytest.mark.slow
@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_simulate_table_converts(tmp_path, suffix):
    table = tmp_path / f"run{suffix}"
    done = run_here("simulate", CONFIG, "--duration", "30", "--set", "sun.mode=eclipses", "--set",
                "sun.events=[2.0, 20.0]", "--out", table)
    assert done.returncode == 0, done.stderr
    out = tmp_path / "run.rrd"
    done = run_here("view", table, "--config", CONFIG, "-o", out, "--scale", "8")
    assert done.returncode == 0, done.stderr
    columns = V.read_table(table)
    for s in B.SERIES:
        t_ns, values = R.read_series(out, s.entity)
        np.testing.assert_array_equal(t_ns, R.to_ns(columns["t"]), err_msg=s.entity)
        np.testing.assert_array_equal(values, columns[s.key] * s.factor, err_msg=s.entity)
    np.testing.assert_array_equal(R.read_series(out, B.ECLIPSE_EXIT)[0], [2_000_000_000])


def test_config_sizes_the_drawing(tmp_path, plant_log):
    """With --config the appendage tip is drawn at (R_sc + L, scale·v(L)) in the body frame (boom: 8.5 m out)."""
    import pyarrow.compute as pc

    path, seen = plant_log
    out = tmp_path / "drawn.rrd"
    assert run_here("view", path, "--config", CONFIG, "-o", out).returncode == 0
    model = coupled_model(P.load_yaml(CONFIG)[1])
    column = f"/{B.APPENDAGE}:LineStrips2D:strips"
    table = RrdReader(out).stream().collect().reader(index=B.TIMELINE, contents=f"/{B.APPENDAGE}").to_arrow_table()
    table = table.filter(pc.is_valid(table[column])).sort_by(B.TIMELINE)
    assert table[B.TIMELINE].cast("int64").to_numpy()[-1] == 20_000_000_000
    tip = np.array(table[column][-1].as_py()[0])[-1]
    expected = math.hypot(model.hub.R_sc + model.app.L, D.DEFAULT_SCALE * seen["tip"][-1])
    assert math.hypot(*tip) == pytest.approx(expected, rel=1e-6)


@pytest.mark.parametrize("args, message", [
    (["nowhere.mcap"], "no such file"),
    (["{empty}"], "no plant telemetry topics"),
    (["{empty}", "--scale", "-1"], "scale must be"),
    (["{empty}", "--set", "hub.R_sc=2"], "--set needs --config"),
    (["{header_only}"], "header_only.csv: no rows under the header"),
    (["{text}"], "text.csv: could not convert"),
])
def test_bad_input_is_one_line_and_status_2(tmp_path, args, message):
    (tmp_path / "header_only.csv").write_text("t,theta\n")
    (tmp_path / "text.csv").write_text("t,theta\n0,x\n")
    done = run_here("view", *[a.format(empty=_inputs_only(tmp_path), header_only=tmp_path / "header_only.csv",
                                       text=tmp_path / "text.csv") for a in args])
    assert done.returncode == 2, done.stdout + done.stderr
    assert message in done.stderr and len(done.stderr.strip().splitlines()) == 1, done.stderr


def test_bad_input_from_a_real_process_is_one_line_and_status_2(tmp_path):
    """What a shell sees: status 2 and one line, no traceback (what an interpreter adds is not seen in-process)."""
    done = run_process("view", _inputs_only(tmp_path))
    assert done.returncode == 2 and "Traceback" not in done.stderr, done.stderr
    assert done.stderr.strip().splitlines() == [done.stderr.strip()] and "no plant telemetry topics" in done.stderr


def _inputs_only(tmp_path):
    """A log with only command topics: nothing to plot."""
    from std_msgs.msg import Float64

    empty = tmp_path / "inputs_only.mcap"
    with McapLogger(empty) as logger:
        logger.write("sun_flux", Float64(data=1367.0), 0)
    return empty


@pytest.mark.slow
def test_truncated_mcap_converts_up_to_the_cut_with_one_warning(plant_log, tmp_path):
    """A log cut off mid-file (a killed recorder) converts what precedes the cut; one warning line, as ``info``."""
    path, seen = plant_log
    cut = tmp_path / "cut.mcap"
    data = path.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    out = tmp_path / "cut.rrd"
    done = run_process("view", cut, "--config", CONFIG, "-o", out)
    assert done.returncode == 0, done.stderr
    warnings = [line for line in done.stderr.splitlines() if "warning" in line]
    assert len(warnings) == 1 and f"{cut} is truncated" in warnings[0] and "messages recovered" in warnings[0], \
        done.stderr
    t_ns, torque = R.read_series(out, "torque/T_TID")
    assert 0 < t_ns.size < len(seen["T_TID"])
    np.testing.assert_array_equal(torque, seen["T_TID"][: t_ns.size])
    complete = run_process("view", path, "--config", CONFIG, "-o", tmp_path / "whole.rrd")
    assert "warning" not in complete.stderr, complete.stderr


def _stdout_lines(proc):
    """A queue that receives the child's standard output line by line (read on a thread)."""
    import queue
    import threading

    lines: queue.Queue = queue.Queue()
    threading.Thread(target=lambda: [lines.put(raw.decode(errors="replace")) for raw in proc.stdout],
                     daemon=True).start()
    return lines


def _line_starting(lines, proc, prefix: str, timeout: float = 120.0) -> str:
    """The next line that starts with ``prefix``."""
    import queue

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            line = lines.get(timeout=1.0)
        except queue.Empty:
            continue
        if line.startswith(prefix):
            return line.strip()
    raise AssertionError(f"no line {prefix!r} within {timeout:g} s:\n{procs.output(proc)}")


@pytest.mark.slow
def test_view_serve_binds_loopback_prints_the_url_and_serves_the_run(tmp_path):
    """``view run.csv --serve``: the URL printed is 127.0.0.1's, the gRPC server listens on loopback only, a second
    process saves what it serves (the CSV's T_TID bit for bit), and Ctrl-C stops it with status 0."""
    import subprocess
    from urllib.parse import unquote, urlparse

    import psutil

    from thermal_attitude.viz import servers

    table = tmp_path / "run.csv"
    assert run_here("simulate", CONFIG, "--duration", "5", "--out", table).returncode == 0
    proc = procs.spawn([procs.PYTHON, "-m", "thermal_attitude.cli", "view", table, "--config", CONFIG,
                        "--serve", "--grpc-port", "0", "--web-port", "0"], procs.ros_env(), stdout=subprocess.PIPE)
    lines = _stdout_lines(proc)
    url = _line_starting(lines, proc, "Rerun web viewer: ").split(": ", 1)[1]
    _line_starting(lines, proc, "serving ")
    web = urlparse(url)
    grpc = urlparse(unquote(url.split("?url=", 1)[1]))
    assert web.hostname == "127.0.0.1" and grpc.hostname == "127.0.0.1"
    listening = {c.laddr.ip for c in psutil.Process(proc.pid).net_connections(kind="inet")
                 if c.status == psutil.CONN_LISTEN and c.laddr.port == grpc.port}
    assert listening == {"127.0.0.1"}
    saved = tmp_path / "pulled.rrd"
    port = servers.free_port("127.0.0.1")
    puller = procs.spawn([servers.rerun_executable(), "--save", saved, "--bind", "127.0.0.1", "--port", port,
                          unquote(url.split("?url=", 1)[1])], procs.ros_env())
    expected = V.read_table(table)
    deadline = time.monotonic() + 120.0
    got = None
    while time.monotonic() < deadline and got is None:
        try:
            t_ns, values = R.read_series(saved, "torque/T_TID") if saved.exists() else (np.empty(0), None)
        except Exception:  # noqa: BLE001 - the file is still being written
            t_ns = np.empty(0)
        got = (t_ns, values) if t_ns.size == expected["t"].size else None
        time.sleep(0.5)
    procs.stop(puller)
    assert got is not None, procs.output(puller)
    np.testing.assert_array_equal(got[0], R.to_ns(expected["t"]))
    np.testing.assert_array_equal(got[1], expected["T_TID"])
    assert procs.stop(proc) == 0, procs.output(proc)
