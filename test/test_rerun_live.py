"""Live mirroring between processes, and the servers' bind address.

* ``serve``: the gRPC server and the web viewer listen on 127.0.0.1 only
  (inspected on the listening sockets), and the web viewer answers there.
* ``spawn``: the spawned viewer (headless, as on a machine without a display)
  listens on 127.0.0.1 only, and a second process (``rerun --save``) pulls
  from it exactly what was logged.
* the plant node: it serves gRPC on a loopback port while it runs; a second
  process saves from that server, and the saved θ(t) is the batch
  simulation of the same sunrise (published on ``sun_flux`` while it runs).
"""

from __future__ import annotations

import math
import urllib.request
import warnings

import numpy as np
import psutil
import pytest
from geometry_msgs.msg import Vector3Stamped
from rerun.chunk import RrdReader
from ros_util import CONFIG, params, start_node, wait_until
from std_msgs.msg import Float64
from std_srvs.srv import SetBool

import procs
from thermal_attitude.model import params as P
from thermal_attitude.model.planar.presets import BOOM, coupled_model
from thermal_attitude.model.planar.simulate import simulate
from thermal_attitude.ros.qos import qos
from thermal_attitude.topics import planar as M
from thermal_attitude.viz import blueprint as B
from thermal_attitude.viz import drawing as D
from thermal_attitude.viz import mirror as mir
from thermal_attitude.viz import record as R
from thermal_attitude.viz import servers
from thermal_attitude.viz import view as V

pytest_plugins = ["ros_util"]

DEG = 180.0 / math.pi


def _listening(pid: int, port: int, children: bool = False) -> set[str]:
    """Addresses on which process ``pid`` (or, with ``children``, one of its child processes) listens on TCP
    ``port``."""
    proc = psutil.Process(pid)
    found = set()
    for p in [proc, *proc.children(recursive=True)] if children else [proc]:
        try:
            found |= {c.laddr.ip for c in p.net_connections(kind="inet")
                      if c.status == psutil.CONN_LISTEN and c.laddr.port == port}
        except psutil.NoSuchProcess:  # a child that ended meanwhile
            pass
    return found


def _save_from(url: str, path) -> object:
    """A second process that saves everything the gRPC server at ``url`` holds (its own server on loopback)."""
    port = servers.free_port("127.0.0.1")
    return procs.spawn([servers.rerun_executable(), "--save", path, "--bind", "127.0.0.1", "--port", port, url],
                       procs.ros_env())


STILL_BEING_WRITTEN = ("exceeds file size", "file too small to be an RRD", "does not exist in the chunk store",
                       "No recording store found")
"""What reading an .rrd says while the saver is in the middle of a frame, or has written no data yet (a file
with the blueprint store only has no recording store)."""


def _saved(path, entity: str, n: int):
    """The entity's series once the file being saved holds at least n samples, else None.

    A file caught in the middle of a write reads as None; any other error surfaces.
    """
    if not path.exists():
        return None
    try:
        t_ns, values = R.read_series(path, entity)
    except (RuntimeError, ValueError) as exc:
        if any(text in str(exc) for text in STILL_BEING_WRITTEN):
            return None
        raise
    return (t_ns, values) if t_ns.size >= n else None


def test_serve_binds_loopback_by_default(capsys):
    mirror = mir.RerunMirror("serve", grpc_port=0, web_port=0)
    try:
        assert mirror.wait_ready(60), mirror.error
        grpc = f"rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{mirror.grpc_port}%2Fproxy"
        printed = f"Rerun web viewer: http://127.0.0.1:{mirror.web_port}/?url={grpc}"
        assert printed in capsys.readouterr().out.splitlines()
        assert mirror.bind == "127.0.0.1"
        assert _listening(psutil.Process().pid, mirror.grpc_port) == {"127.0.0.1"}
        assert _listening(mirror.viewer_process.pid, mirror.web_port) == {"127.0.0.1"}
        assert mirror.url == f"rerun+http://127.0.0.1:{mirror.grpc_port}/proxy"
        assert mirror.web_url.startswith(f"http://127.0.0.1:{mirror.web_port}/?url=rerun%2Bhttp")
        with urllib.request.urlopen(f"http://127.0.0.1:{mirror.web_port}/", timeout=30) as page:
            assert page.status == 200 and b"<canvas" in page.read().lower()
    finally:
        mirror.close()
    assert mirror.viewer_process.poll() is not None, "close() stops the web viewer it started"


def _row(tk: float) -> dict:
    """A sample whose every output differs, so that each series read back is checked against its own formula."""
    return {"theta": 1e-3 * math.sin(tk), "theta_qs": 2e-3 * math.sin(tk), "T_TID": math.cos(tk),
            "tip": 1e-2 * math.sin(2 * tk), "dT": 10.0 + math.cos(3 * tk), "M_T": 0.1 * math.sin(tk / 7),
            "S": 1367.0}


@pytest.mark.slow
def test_late_joiner_gets_a_bounded_backlog_and_the_static_styles(tmp_path):
    """The server keeps at most SERVER_MEMORY_LIMIT of history: a viewer joining after 1500 s at 50 Hz, all
    queued before the sender drains once (rows arriving far faster than real time, at the extreme), receives
    every series' newest part, contiguous up to the last sample (the oldest is dropped), and the static styles.

    The server drops whole messages, oldest first; the mirror's micro batches hold at most BATCH_ROWS rows,
    so the series' kept histories start within one batch of each other (none is dropped for the drawing).
    """
    mirror = mir.RerunMirror("serve", grpc_port=0, web_port=0, flush_period=3600.0)  # drains on send_now only
    try:
        assert mirror.wait_ready(60), mirror.error
        x = np.linspace(0.0, 1.0, D.SHAPE_POINTS)
        t = np.arange(1, 75_001) * 0.02
        for tk in t:
            v = 1e-3 * math.sin(tk) * x**2 if mirror.wants_shape(tk) else None
            assert mirror.log(tk, _row(tk), x, v)
        assert mirror.sent_rows == 0
        mirror.send_now()
        wait_until(lambda: mirror.sent_rows == t.size, 120, "the mirror to send every sample")
        out = tmp_path / "late.rrd"
        saver = _save_from(mirror.url, out)
        # sun/S is the last series of each batch: once it has the newest sample, every series has been saved
        wait_until(lambda: (lambda s: s and s[0][-1] == R.to_ns(t[-1]))(_saved(out, "sun/S", 1)), 120,
                   "the late joiner to reach the newest sample", saver)
        procs.stop(saver)
    finally:
        mirror.close()
    expected = {k: np.array([_row(tk)[k] for tk in t]) for k in B.OUTPUT_KEYS}
    first = {}
    for s in B.SERIES:
        t_ns, values = R.read_series(out, s.entity)
        assert t_ns.size and t_ns[-1] == R.to_ns(t[-1]), f"{s.entity} reaches the newest sample"
        k = np.searchsorted(R.to_ns(t), t_ns)
        np.testing.assert_array_equal(k, np.arange(k[0], t.size), err_msg=s.entity)  # contiguous to the last
        np.testing.assert_allclose(values, expected[s.key][k] * s.factor, rtol=1e-15, err_msg=s.entity)
        first[s.entity] = k[0]
    assert 0 < min(first.values()), f"the backlog was bounded: {first}"
    assert max(first.values()) - min(first.values()) <= mir.BATCH_ROWS, f"every series kept alike: {first}"
    assert _has_static(out, "torque/T_TID", "SeriesLines:names"), "static styles are never dropped"


@pytest.mark.slow
def test_a_served_batch_run_reaches_a_late_joiner_whole(tmp_path):
    """A batch run arrives all at once, series after series: the serve mode keeps all of it (no series dropped)."""
    p = P.validate(dict(BOOM, **{"sun.mode": "sunrise", "sun.sunrise_time": 0.0}))
    out = simulate(p, duration=900.0)
    mirror = V.log_simulation(out, coupled_model(p), mode="serve", grpc_port=0, web_port=0)
    try:
        assert mirror.wait_ready(60), mirror.error
        wait_until(lambda: mirror.sent_rows == out["t"].size, 120, "the mirror to send the run")
        saved = tmp_path / "joined.rrd"
        saver = _save_from(mirror.url, saved)
        wait_until(lambda: _saved(saved, "sun/S", out["t"].size), 180, "the whole run saved", saver)
        procs.stop(saver)
    finally:
        mirror.close()
    for s in B.SERIES:  # the first series sent included: nothing was dropped for memory
        t_ns, values = R.read_series(saved, s.entity)
        np.testing.assert_array_equal(t_ns, R.to_ns(out["t"]), err_msg=s.entity)
        np.testing.assert_array_equal(values, out[s.key] * s.factor, err_msg=s.entity)


def _has_static(path, entity: str, component: str) -> bool:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        chunks = list(RrdReader(path).stream().to_chunks())
    return any(c.to_record_batch().schema.metadata[b"rerun:entity_path"].decode() == f"/{entity}"
               and component in c.to_record_batch().schema.names for c in chunks)


@pytest.mark.slow
def test_spawned_viewer_is_on_loopback_and_receives_the_data(tmp_path):
    mirror = mir.RerunMirror("spawn", grpc_port=0, headless=True)
    try:
        assert mirror.wait_ready(90), mirror.error
        assert _listening(mirror.viewer_process.pid, mirror.grpc_port) == {"127.0.0.1"}
        t = np.arange(1, 501) * 0.01
        for tk in t:
            assert mirror.log(tk, {"theta": 1e-3 * tk, "T_TID": math.sin(tk)})
        wait_until(lambda: mirror.sent_rows == t.size, 30, "the mirror to send every sample")
        out = tmp_path / "from_viewer.rrd"
        saver = _save_from(mirror.url, out)
        got = wait_until(lambda: _saved(out, "torque/T_TID", t.size), 60, "the saved samples", saver)
        np.testing.assert_array_equal(got[0], R.to_ns(t))
        np.testing.assert_array_equal(got[1], np.sin(t))
        procs.stop(saver)
    finally:
        mirror.close()
        procs.stop(mirror.viewer_process)  # a spawned viewer outlives the mirror; the test ends it


RATE, STOP = 10.0, 60.0
N_SAMPLES = int(STOP * RATE) + 1


@pytest.mark.ros
@pytest.mark.slow
def test_plant_node_serves_grpc_and_another_process_saves_it(probe, tmp_path):
    """Every wait is on a condition: the plant's own sim time (its ``sun_flux_applied`` stamps) says when to
    publish the sunrise and that it took effect before the stop; the saved file is read once both series
    hold every sample (the mirror sends θ first and S last in each batch: neither stands for the other)."""
    grpc_port, web_port = servers.free_port("127.0.0.1"), servers.free_port("127.0.0.1")
    applied = probe.record("sun_flux_applied", Vector3Stamped, qos(M.TELEMETRY))
    plant = start_node("plant_node", *params(
        node__autostart=False, node__real_time_factor=10.0, node__publish_rate=RATE, node__stop_time=STOP,
        rerun__mode="serve", rerun__grpc_port=grpc_port, rerun__web_port=web_port,
        sun__mode="dark",  # the test publishes the sunrise itself
    ), params_file=CONFIG / "boom.yaml")
    url = f"rerun+http://127.0.0.1:{grpc_port}/proxy"
    flux = probe.publisher("sun_flux", Float64, qos(M.COMMAND))
    probe.wait_matched(flux, plant)
    probe.wait_recording(plant)
    # the server is the plant's mirror process's (viz/mirror_process.py)
    wait_until(lambda: _listening(plant.pid, grpc_port, children=True), 30, "the plant's gRPC server", plant)
    assert _listening(plant.pid, grpc_port, children=True) == {"127.0.0.1"}
    web = f"http://127.0.0.1:{web_port}/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{grpc_port}%2Fproxy"
    wait_until(lambda: f"Rerun web viewer: {web}" in procs.output(plant), 30, "the web viewer URL on stdout", plant)
    out = tmp_path / "live.rrd"
    saver = _save_from(url, out)
    assert probe.call(SetBool, "/plant/run", SetBool.Request(data=True), plant).success
    stamp = lambda m: m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec  # noqa: E731
    wait_until(lambda: applied and stamp(applied[-1]) >= 2.0, 60, "2 s of sim time on sun_flux_applied", plant)
    S0 = P.SCHEMA["thermal.S0"].default
    flux.publish(Float64(data=S0))  # the sunrise, while the plant runs
    lit_msg = wait_until(lambda: next((m for m in applied if m.vector.x == S0 or stamp(m) >= STOP), None), 60,
                         "the flux applied, or the stop time", plant)
    assert lit_msg.vector.x == S0, f"the plant reached {stamp(lit_msg):g} s before the flux arrived"
    t_S = lit_msg.vector.y  # the sim time at which the flux took its value

    def complete():
        series = [_saved(out, entity, N_SAMPLES) for entity in ("attitude/theta", "sun/S")]
        return series if all(series) else None

    (t_ns, theta), (t_S_ns, S) = wait_until(complete, 120, "every sample of θ and S saved", saver)
    procs.stop(saver)
    np.testing.assert_array_equal(t_ns, np.arange(N_SAMPLES, dtype=np.int64) * 100_000_000)
    np.testing.assert_array_equal(t_S_ns, t_ns)
    lit = np.flatnonzero(S > 0)
    assert lit.size and np.all(S[lit[0]:] == S0) and np.all(S[:lit[0]] == 0.0)
    # the flux was applied at a step boundary between the last dark sample and the first lit one
    # (10 steps of 10 ms apart): exactly one of those sunrise times reproduces the saved θ(t), and it is
    # the one the plant reported on sun_flux_applied
    _, base = P.load_yaml(CONFIG / "boom.yaml")
    k = np.round(t_ns / 10_000_000).astype(int)
    errors = {}
    for k_S in range(k[lit[0]] - 9, k[lit[0]] + 1):
        batch = simulate(P.validate({"sun.mode": "sunrise", "sun.sunrise_time": k_S * 0.01}, base=base),
                         duration=STOP)
        expected = batch["theta"][k] * DEG
        errors[k_S] = np.max(np.abs(theta - expected)) / np.max(np.abs(expected))
    best = sorted(errors, key=errors.get)
    assert np.max(np.abs(theta)) > 0.05
    assert errors[best[0]] < 1e-6 < errors[best[1]], errors
    assert best[0] == round(t_S / 0.01), (best[0], t_S)
