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
from thermal_attitude.model.planar.plant import Plant
from thermal_attitude.model.planar.presets import BOOM, coupled_model, flux_history
from thermal_attitude.model.planar.simulate import simulate
from thermal_attitude.viz import blueprint as B
from thermal_attitude.viz import drawing as D
from thermal_attitude.viz import mirror as mir
from thermal_attitude.viz import record as R
from thermal_attitude.viz import servers
from thermal_attitude.viz import view as V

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
    mirror = V.log_simulation(out, model, path=path)
    assert mirror.error is None and mirror.dropped == 0
    return out, model, path


def _run_plant(params, mirror, duration: float) -> dict[str, list]:
    """Step the plant as the node does (flux set before each step, a sample after it) and mirror every sample."""
    plant = Plant(params)
    S = flux_history(params)
    x = np.linspace(0.0, plant.model.app.L, 17)
    sampler = D.ShapeSampler(plant.model, x)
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
    table = store.reader(index=B.TIMELINE, contents=f"/{entity}").to_arrow_table()
    column = f"/{entity}:LineStrips2D:strips"
    table = table.filter(pa.compute.is_valid(table[column])).sort_by(B.TIMELINE)
    strips = [np.array(row[0], dtype=float) for row in table[column].to_pylist()]
    return table[B.TIMELINE].cast(pa.int64()).to_numpy(), strips


def test_batch_series_equal_simulation(batch_run):
    out, _, path = batch_run
    k = np.arange(len(out["t"]), dtype=np.int64)
    for s in B.SERIES:
        t_ns, values = R.read_series(path, s.entity)
        np.testing.assert_array_equal(t_ns, k * 10_000_000, err_msg=s.entity)  # dt = 10 ms exactly
        np.testing.assert_array_equal(values, out[s.key] * s.factor, err_msg=s.entity)
    t_ns, theta = R.read_series(path, "attitude/theta")
    assert np.max(np.abs(theta)) > 0.05, "the run must actually move (θ peaks near 0.16 deg)"


def test_live_mirror_saves_what_the_plant_computed(params, tmp_path):
    path = tmp_path / "live.rrd"
    mirror = mir.RerunMirror("save", path=path, model=coupled_model(params))
    seen = _run_plant(params, mirror, 20.0)
    mirror.close()
    assert mirror.error is None and mirror.dropped == 0 and mirror.sent_rows == len(seen["t"])
    expected_t = R.to_ns(seen["t"])
    np.testing.assert_array_equal(expected_t, np.arange(1, 2001, dtype=np.int64) * 10_000_000)
    for entity, key, factor in (("attitude/theta", "theta", DEG), ("torque/T_TID", "T_TID", 1.0)):
        t_ns, values = R.read_series(path, entity)
        np.testing.assert_array_equal(t_ns, expected_t)
        np.testing.assert_array_equal(values, np.array(seen[key]) * factor)
    # the shape the drawing is made from is the model's own v(x): its end is the tip output
    np.testing.assert_allclose(seen["shape_tip"], seen["tip"], rtol=1e-12, atol=1e-15)


def test_file_carries_the_blueprint_and_one_recording(batch_run):
    _, _, path = batch_run
    reader = RrdReader(path)
    assert [r.application_id for r in reader.recordings()] == [B.APPLICATION_ID]
    assert [b.application_id for b in reader.blueprints()] == [B.APPLICATION_ID]


def test_eclipse_entry_and_exit_at_the_scheduled_times(batch_run):
    _, _, path = batch_run
    t_exit, S_exit = R.read_series(path, B.ECLIPSE_EXIT)
    t_entry, S_entry = R.read_series(path, B.ECLIPSE_ENTRY)
    np.testing.assert_array_equal(t_exit, [1_000_000_000, 40_000_000_000])
    np.testing.assert_array_equal(t_entry, [20_000_000_000])
    assert np.all(S_exit == P.SCHEMA["thermal.S0"].default) and np.all(S_entry == 0.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        store = RrdReader(path).stream().collect()
    log = store.reader(index=B.TIMELINE, contents=f"/{B.EVENTS}").to_arrow_table().to_pydict()
    rows = [(t, row[0]) for t, row in zip(log[B.TIMELINE], log[f"/{B.EVENTS}:TextLog:text"], strict=True) if row]
    assert [text for _, text in rows] == ["t = 1.00 s: eclipse exit, S = 1367 W/m²",
                                          "t = 20.00 s: eclipse entry, S = 0 W/m²",
                                          "t = 40.00 s: eclipse exit, S = 1367 W/m²"]
    assert [t for t, _ in rows] == [np.timedelta64(s, "s") for s in (1, 20, 40)]


def test_drawing_is_the_deflected_appendage_exaggerated(batch_run):
    """Root on the hub at radius R_sc; hub rotation scale·θ; offset from the body axis = scale·v(L)."""
    out, model, path = batch_run
    d = D.drawing_for(model)
    t_ns, strips = _strips(path, B.APPENDAGE)
    assert len(strips) == int(round(DURATION / mir.SHAPE_PERIOD)) + 1  # one frame per 100 ms of sim time
    k = np.round(t_ns / 10_000_000).astype(int)
    for i in (len(strips) // 3, len(strips) - 1):
        pts = strips[i] * [1.0, -1.0]  # the 2-D view has y down; back to N2 up
        phi = d.scale * out["theta"][k[i]]
        root, tip = pts[0], pts[-1]
        assert math.hypot(*root) == pytest.approx(model.hub.R_sc, rel=1e-6)
        assert math.atan2(root[1], root[0]) == pytest.approx(phi, rel=1e-5)
        axis = np.array([math.cos(phi), math.sin(phi)])
        normal = np.array([-math.sin(phi), math.cos(phi)])
        assert tip @ axis == pytest.approx(model.hub.R_sc + model.app.L, rel=1e-6)
        assert tip @ normal == pytest.approx(d.scale * out["tip"][k[i]], rel=1e-4)
    _, hubs = _strips(path, B.HUB)
    assert hubs[-1].shape == (5, 2) and np.allclose(hubs[-1][0], hubs[-1][-1])  # closed square
    t_needle, needles = _strips(path, B.NEEDLE)
    np.testing.assert_array_equal(t_needle, t_ns)
    end = needles[-1][-1] * [1.0, -1.0]
    assert math.atan2(-end[1], -end[0]) == pytest.approx(d.theta_scale * out["theta"][k[-1]], rel=1e-6)


def test_drawing_is_the_true_shape_magnified(batch_run):
    """Every drawn point is off N1 by scale × its true inertial offset (R_sc + x) θ + v(x), to small-angle order.

    So the appendage rises above N1 only where it physically does: near the root, where the hub rotation
    outweighs the bending (v grows as x²).
    """
    out, model, path = batch_run
    d = D.drawing_for(model)
    t_ns, strips = _strips(path, B.APPENDAGE)
    k = np.round(t_ns / 10_000_000).astype(int)
    i = len(strips) // 3  # lit, bent, the hub rotated
    theta = out["theta"][k[i]]
    x = np.linspace(0.0, model.app.L, D.SHAPE_POINTS)
    drawn = strips[i] * [1.0, -1.0]
    for frac, key in ((0.25, "v_0.25L"), (0.5, "v_0.5L"), (0.75, "v_0.75L"), (1.0, "tip")):
        j = int(np.argmin(np.abs(x - frac * model.app.L)))
        true_offset = (model.hub.R_sc + x[j]) * theta + out[key][k[i]]  # the simulation's own v(x), not the drawing's
        assert drawn[j, 1] == pytest.approx(d.scale * true_offset, rel=2e-3), key
    assert theta > 0 and out["tip"][k[i]] < 0
    assert drawn[-1, 1] < 0 and np.flatnonzero(drawn[1:, 1] > 0).size < x.size // 3, "only the inner part rises"


def test_overlay_states_t_theta_tip_and_torque(batch_run):
    out, _, path = batch_run
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        store = RrdReader(path).stream().collect()
    table = store.reader(index=B.TIMELINE, contents=f"/{B.OVERLAY}").to_arrow_table()
    column = f"/{B.OVERLAY}:Points2D:labels"
    table = table.filter(pa.compute.is_valid(table[column])).sort_by(B.TIMELINE)
    t_ns = table[B.TIMELINE].cast(pa.int64()).to_numpy()
    labels = [row[0] for row in table[column].to_pylist()]
    i = len(labels) // 2
    k = int(round(t_ns[i] / 10_000_000))
    lines = labels[i].split("\n")
    assert lines[0] == f"t = {out['t'][k]:.2f} s"
    assert float(lines[1].split("=")[1].split()[0]) == pytest.approx(out["theta"][k] * DEG, abs=1e-4)
    assert float(lines[2].split("=")[1].split()[0]) == pytest.approx(out["tip"][k], abs=1e-4)
    assert float(lines[3].split("=")[1].split()[0]) == pytest.approx(out["T_TID"][k], abs=1e-4)


def test_shape_from_stations_recovers_the_model_shape(params):
    """Four stations and four fitted modes reproduce v(x) of a 5-mode state to well below the drawing scale."""
    model = coupled_model(params)
    z = np.zeros(model.n_state)
    z[1:model.n_dof] = [2e-2, -3e-3, 1e-3, -4e-4, 1e-5]
    z[2 * model.n_dof] = 5.0  # ΔT = 5 K
    x = np.linspace(0.0, model.app.L, 21)
    x_st = np.array([0.25, 0.5, 0.75, 1.0]) * model.app.L
    v_st = model.shape(z, x_st)[None, :]
    v = D.shape_from_stations(x_st, v_st, x, model=model, M_T=[model.c_M * 5.0])[0]
    exact = model.shape(z, x)
    assert np.max(np.abs(v - exact)) < 2e-3 * np.max(np.abs(exact))
    np.testing.assert_allclose(v[[5, 10, 15, 20]], v_st[0], rtol=1e-9)
    free = D.shape_from_stations([2.0], [[0.4]], [0.0, 1.0, 2.0])[0]  # clamped-free cubic x²(3L−x)/(2L³)
    np.testing.assert_allclose(free, [0.0, 0.4 * 5.0 / 16.0, 0.4], rtol=1e-12)


def test_two_mirrors_in_one_process_keep_their_data_apart(tmp_path):
    a, b = mir.RerunMirror("save", path=tmp_path / "a.rrd"), mir.RerunMirror("save", path=tmp_path / "b.rrd")
    for k in range(200):
        a.log(k * 0.01, {"theta": 1.0, "T_TID": float(k)})
        b.log(k * 0.02, {"theta": 2.0, "T_TID": -float(k)})
    a.close()
    b.close()
    ta, va = R.read_series(tmp_path / "a.rrd", "torque/T_TID")
    tb, vb = R.read_series(tmp_path / "b.rrd", "torque/T_TID")
    np.testing.assert_array_equal(va, np.arange(200.0))
    np.testing.assert_array_equal(vb, -np.arange(200.0))
    np.testing.assert_array_equal(tb, 2 * ta)
    ids = {RrdReader(tmp_path / f).recordings()[0].recording_id for f in ("a.rrd", "b.rrd")}
    assert len(ids) == 2


def test_log_never_raises_and_counts_what_it_drops(tmp_path):
    path = tmp_path / "bad.rrd"
    mirror = mir.RerunMirror("save", path=path)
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
    t_ns, torque = R.read_series(path, "torque/T_TID")
    np.testing.assert_array_equal(t_ns, R.to_ns([0.0, 0.3, 0.4, 0.5]))
    np.testing.assert_array_equal(torque, [1.0, 2.0, 3.0, 1.0])
    _, theta = R.read_series(path, "attitude/theta")
    assert theta[0] == 0.01 * DEG and np.isnan(theta[1]) and np.isnan(theta[2])


def test_full_queue_drops_and_counts(tmp_path):
    """With the sender held back, rows beyond max_queue are dropped (counted) and the rest still arrive."""
    path = tmp_path / "full.rrd"
    mirror = mir.RerunMirror("save", path=path, max_queue=100, flush_period=1e6)
    accepted = [mirror.log(k * 0.01, {"theta": 0.0, "T_TID": float(k)}) for k in range(130)]
    assert accepted == [True] * 100 + [False] * 30
    mirror.close()
    assert mirror.dropped == 30
    _, torque = R.read_series(path, "torque/T_TID")
    np.testing.assert_array_equal(torque, np.arange(100.0))


@pytest.mark.slow
def test_unreachable_viewer_never_blocks_the_caller():
    """While the sender is still trying to reach a viewer that is not there, log() keeps returning at once."""
    port = servers.free_port("127.0.0.1")
    mirror = mir.RerunMirror("connect", url=f"rerun+http://127.0.0.1:{port}/proxy")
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
        mir.RerunMirror(mode, **kwargs)


def test_unknown_keyword_is_rejected():
    with pytest.raises(TypeError):
        mir.RerunMirror("save", path="x.rrd", plant=None)
