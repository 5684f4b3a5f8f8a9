"""Read-back of .rrd recordings: what the Rerun mirror saved is exactly what the simulation computed.

Every file here is written through the real Rerun SDK sinks and read back
with Rerun's own reader (``rerun.chunk.RrdReader``, the ``rerun-sdk[catalog]``
extra).  The sim times must be the integer nanoseconds k dt, and the values
the simulation's floats bit for bit (θ, θ_qs converted to degrees).
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pyarrow as pa
import pytest
from rerun.chunk import RrdReader

from thermal_attitude.model import params as P
from thermal_attitude.model.plant import Plant
from thermal_attitude.model.presets import BOOM, coupled_model, flux_history
from thermal_attitude.model.simulate import simulate
from thermal_attitude.viz import rerun_view as rv

EVENTS = [1.0, 20.0, 40.0]
"""Sunrise at 1 s, sunset at 20 s, sunrise at 40 s (steps, no ramp)."""
DURATION = 50.0
DEG = 180.0 / math.pi


@pytest.fixture(scope="module")
def params():
    return P.validate(dict(BOOM, **{"sun.mode": "eclipses", "sun.events": EVENTS, "sun.ramp": 0.0}))


@pytest.fixture(scope="module")
def batch_run(params, tmp_path_factory):
    """A 50 s batch run saved with log_simulation: (simulate output, model, .rrd path)."""
    out = simulate(params, duration=DURATION)
    model = coupled_model(params)
    path = tmp_path_factory.mktemp("rrd") / "batch.rrd"
    mirror = rv.log_simulation(out, model, path=path)
    assert mirror.error is None and mirror.dropped == 0
    return out, model, path


def _run_plant(params, mirror, duration: float) -> dict[str, list]:
    """Step the plant as the node does (flux set before each step, a sample after it) and mirror every sample."""
    plant = Plant(params)
    S = flux_history(params)
    x = np.linspace(0.0, plant.model.app.L, 17)
    sampler = rv.ShapeSampler(plant.model, x)
    seen: dict[str, list] = {"t": [], "theta": [], "T_TID": [], "tip": [], "shape_tip": []}
    for _ in range(int(round(duration / plant.dt))):
        plant.set_flux(float(S(plant.t)))
        plant.step()
        out = plant.outputs()
        v = sampler(plant.z)
        assert mirror.log(plant.t, out, x, v)
        for key in ("t", "theta", "T_TID", "tip"):
            seen[key].append(out[key])
        seen["shape_tip"].append(v[-1])
    return seen


def _strips(path, entity: str) -> tuple[np.ndarray, list[np.ndarray]]:
    """(sim_time ns, list of (n, 2) float arrays) of a LineStrips2D entity with one strip per row."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        store = RrdReader(path).stream().collect()
    table = store.reader(index=rv.TIMELINE, contents=f"/{entity}").to_arrow_table()
    column = f"/{entity}:LineStrips2D:strips"
    table = table.filter(pa.compute.is_valid(table[column])).sort_by(rv.TIMELINE)
    strips = [np.array(row[0], dtype=float) for row in table[column].to_pylist()]
    return table[rv.TIMELINE].cast(pa.int64()).to_numpy(), strips


def test_batch_series_equal_simulation(batch_run):
    out, _, path = batch_run
    k = np.arange(len(out["t"]), dtype=np.int64)
    for s in rv.SERIES:
        t_ns, values = rv.read_series(path, s.entity)
        np.testing.assert_array_equal(t_ns, k * 10_000_000, err_msg=s.entity)  # dt = 10 ms exactly
        np.testing.assert_array_equal(values, out[s.key] * s.factor, err_msg=s.entity)
    t_ns, theta = rv.read_series(path, "attitude/theta")
    assert np.max(np.abs(theta)) > 0.05, "the run must actually move (θ peaks near 0.16 deg)"


def test_live_mirror_saves_what_the_plant_computed(params, tmp_path):
    path = tmp_path / "live.rrd"
    mirror = rv.RerunMirror("save", path=path, model=coupled_model(params))
    seen = _run_plant(params, mirror, 20.0)
    mirror.close()
    assert mirror.error is None and mirror.dropped == 0 and mirror.sent_rows == len(seen["t"])
    expected_t = rv.to_ns(seen["t"])
    np.testing.assert_array_equal(expected_t, np.arange(1, 2001, dtype=np.int64) * 10_000_000)
    for entity, key, factor in (("attitude/theta", "theta", DEG), ("torque/T_TID", "T_TID", 1.0)):
        t_ns, values = rv.read_series(path, entity)
        np.testing.assert_array_equal(t_ns, expected_t)
        np.testing.assert_array_equal(values, np.array(seen[key]) * factor)
    # the shape the drawing is made from is the model's own v(x): its end is the tip output
    np.testing.assert_allclose(seen["shape_tip"], seen["tip"], rtol=1e-12, atol=1e-15)


def test_file_carries_the_blueprint_and_one_recording(batch_run):
    _, _, path = batch_run
    reader = RrdReader(path)
    assert [r.application_id for r in reader.recordings()] == [rv.APPLICATION_ID]
    assert [b.application_id for b in reader.blueprints()] == [rv.APPLICATION_ID]


def test_eclipse_entry_and_exit_at_the_scheduled_times(batch_run):
    _, _, path = batch_run
    t_exit, S_exit = rv.read_series(path, rv.ECLIPSE_EXIT)
    t_entry, S_entry = rv.read_series(path, rv.ECLIPSE_ENTRY)
    np.testing.assert_array_equal(t_exit, [1_000_000_000, 40_000_000_000])
    np.testing.assert_array_equal(t_entry, [20_000_000_000])
    assert np.all(S_exit == P.SCHEMA["thermal.S0"].default) and np.all(S_entry == 0.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        store = RrdReader(path).stream().collect()
    log = store.reader(index=rv.TIMELINE, contents=f"/{rv.EVENTS}").to_arrow_table().to_pydict()
    texts = [row[0] for row in log[f"/{rv.EVENTS}:TextLog:text"] if row]
    assert [t.split(" at ")[0] for t in texts] == ["eclipse exit", "eclipse entry", "eclipse exit"]


def test_drawing_is_the_deflected_appendage_exaggerated(batch_run):
    """Root on the hub at radius R_sc; hub rotation theta_scale·θ; offset from the body axis = scale·v(L)."""
    out, model, path = batch_run
    d = rv.drawing_for(model)
    t_ns, strips = _strips(path, rv.APPENDAGE)
    assert len(strips) == int(round(DURATION / rv.SHAPE_PERIOD)) + 1  # one frame per 100 ms of sim time
    k = np.round(t_ns / 10_000_000).astype(int)
    for i in (len(strips) // 3, len(strips) - 1):
        pts = strips[i] * [1.0, -1.0]  # the 2-D view has y down; back to N2 up
        phi = d.theta_scale * out["theta"][k[i]]
        root, tip = pts[0], pts[-1]
        assert math.hypot(*root) == pytest.approx(model.hub.R_sc, rel=1e-6)
        assert math.atan2(root[1], root[0]) == pytest.approx(phi, rel=1e-5)
        axis = np.array([math.cos(phi), math.sin(phi)])
        normal = np.array([-math.sin(phi), math.cos(phi)])
        assert tip @ axis == pytest.approx(model.hub.R_sc + model.app.L, rel=1e-6)
        assert tip @ normal == pytest.approx(d.scale * out["tip"][k[i]], rel=1e-4)
    _, hubs = _strips(path, rv.HUB)
    assert hubs[-1].shape == (5, 2) and np.allclose(hubs[-1][0], hubs[-1][-1])  # closed square


def test_shape_from_stations_recovers_the_model_shape(params):
    """Four stations and four fitted modes reproduce v(x) of a 5-mode state to well below the drawing scale."""
    model = coupled_model(params)
    z = np.zeros(model.n_state)
    z[1:model.n_dof] = [2e-2, -3e-3, 1e-3, -4e-4, 1e-5]
    z[2 * model.n_dof] = 5.0  # ΔT = 5 K
    x = np.linspace(0.0, model.app.L, 21)
    x_st = np.array([0.25, 0.5, 0.75, 1.0]) * model.app.L
    v_st = model.shape(z, x_st)[None, :]
    v = rv.shape_from_stations(x_st, v_st, x, model=model, M_T=[model.c_M * 5.0])[0]
    exact = model.shape(z, x)
    assert np.max(np.abs(v - exact)) < 2e-3 * np.max(np.abs(exact))
    np.testing.assert_allclose(v[[5, 10, 15, 20]], v_st[0], rtol=1e-9)
    free = rv.shape_from_stations([2.0], [[0.4]], [0.0, 1.0, 2.0])[0]  # clamped-free cubic x²(3L−x)/(2L³)
    np.testing.assert_allclose(free, [0.0, 0.4 * 5.0 / 16.0, 0.4], rtol=1e-12)


def test_two_mirrors_in_one_process_keep_their_data_apart(tmp_path):
    a, b = rv.RerunMirror("save", path=tmp_path / "a.rrd"), rv.RerunMirror("save", path=tmp_path / "b.rrd")
    for k in range(200):
        a.log(k * 0.01, {"theta": 1.0, "T_TID": float(k)})
        b.log(k * 0.02, {"theta": 2.0, "T_TID": -float(k)})
    a.close()
    b.close()
    ta, va = rv.read_series(tmp_path / "a.rrd", "torque/T_TID")
    tb, vb = rv.read_series(tmp_path / "b.rrd", "torque/T_TID")
    np.testing.assert_array_equal(va, np.arange(200.0))
    np.testing.assert_array_equal(vb, -np.arange(200.0))
    np.testing.assert_array_equal(tb, 2 * ta)
    ids = {RrdReader(tmp_path / f).recordings()[0].recording_id for f in ("a.rrd", "b.rrd")}
    assert len(ids) == 2


def test_log_never_raises_and_counts_what_it_drops(tmp_path):
    path = tmp_path / "bad.rrd"
    mirror = rv.RerunMirror("save", path=path)
    good = {"theta": 0.01, "T_TID": 1.0}
    assert mirror.log(0.0, good)
    assert not mirror.log(float("nan"), good)
    assert not mirror.log(float("inf"), good)
    assert not mirror.log("later", good)
    assert not mirror.log(0.1, None)
    assert not mirror.log(0.2, 42)
    assert mirror.log(0.3, {"theta": "not a number", "T_TID": 2.0})  # kept; the bad value becomes a gap
    assert mirror.log(0.4, {"T_TID": 3.0})  # missing outputs are gaps, not errors
    assert mirror.log(0.5, good, [0.0, 1.0], [0.0, 0.1, 0.2])  # a shape that does not fit x: no frame
    mirror.close()
    assert not mirror.log(0.6, good)
    assert mirror.dropped == 6 and mirror.error is None
    t_ns, torque = rv.read_series(path, "torque/T_TID")
    np.testing.assert_array_equal(t_ns, rv.to_ns([0.0, 0.3, 0.4, 0.5]))
    np.testing.assert_array_equal(torque, [1.0, 2.0, 3.0, 1.0])
    _, theta = rv.read_series(path, "attitude/theta")
    assert theta[0] == 0.01 * DEG and np.isnan(theta[1]) and np.isnan(theta[2])


def test_full_queue_drops_and_counts(tmp_path):
    """With the sender held back, rows beyond max_queue are dropped (counted) and the rest still arrive."""
    path = tmp_path / "full.rrd"
    mirror = rv.RerunMirror("save", path=path, max_queue=100, flush_period=1e6)
    accepted = [mirror.log(k * 0.01, {"theta": 0.0, "T_TID": float(k)}) for k in range(130)]
    assert accepted == [True] * 100 + [False] * 30
    mirror.close()
    assert mirror.dropped == 30
    _, torque = rv.read_series(path, "torque/T_TID")
    np.testing.assert_array_equal(torque, np.arange(100.0))


@pytest.mark.slow
def test_unreachable_viewer_never_blocks_the_caller():
    """While the sender is still trying to reach a viewer that is not there, log() keeps returning at once."""
    port = rv.free_port("127.0.0.1")
    mirror = rv.RerunMirror("connect", url=f"rerun+http://127.0.0.1:{port}/proxy")
    accepted = [mirror.log(k * 0.01, {"theta": 0.0}) for k in range(1000)]
    connecting = not mirror.ready.is_set()
    mirror.close(timeout=60.0)
    assert all(accepted)
    assert connecting, "the 1000 samples were queued while the connection attempt was still going on"
    assert not mirror.log(10.0, {"theta": 0.0})


@pytest.mark.parametrize("kwargs, match", [
    ({"mode": "stream"}, "mode must be one of"),
    ({"mode": "save"}, "needs path"),
    ({"mode": "connect", "url": "http://127.0.0.1:9876"}, "url must be"),
    ({"mode": "serve", "bind": "localhost"}, "bind must be an IP address"),
    ({"mode": "serve", "grpc_port": 70000}, "grpc_port must be"),
    ({"mode": "serve", "web_port": -1}, "web_port must be"),
    ({"mode": "serve", "scale": 0.0}, "scale must be"),
    ({"mode": "serve", "theta_scale": float("nan")}, "theta_scale must be"),
    ({"mode": "save", "path": "x.rrd", "max_queue": 0}, "max_queue must be"),
])
def test_bad_configuration_is_a_clear_error(kwargs, match):
    mode = kwargs.pop("mode")
    with pytest.raises(ValueError, match=match):
        rv.RerunMirror(mode, **kwargs)


def test_unknown_keyword_is_rejected():
    with pytest.raises(TypeError):
        rv.RerunMirror("save", path="x.rrd", plant=None)
