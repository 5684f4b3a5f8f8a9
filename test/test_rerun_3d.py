"""The 3-axis spacecraft in Rerun: .rrd files written through the real SDK sinks, read back with ``RrdReader``.

Batch runs (``log_simulation`` and ``thermal-attitude view`` of simulate's
CSV/Parquet) and the live mirror fed from the stepping plant: the series
must be the engine's floats bit for bit on the integer-nanosecond times
k dt, the body transform the attitude quaternion, each appendage drawn from
its root along its axis to root + L a + scale × its tip deflection (B), and
the sun arrow pointing from the sun at the spacecraft.
"""

from __future__ import annotations

import numpy as np
import pytest
import rerun_util as RU
from cli_util import run_here, run_process
from rerun.chunk import RrdReader
from rerun.components import AggregationPolicy

import procs
from thermal_attitude.model import spacecraft as SC
from thermal_attitude.viz import blueprint3d as B3
from thermal_attitude.viz import mirror as mir
from thermal_attitude.viz import record as R
from thermal_attitude.viz import spacecraft3d as S3
from thermal_attitude.viz import view as V

CONFIG = procs.REPO_ROOT / "config"
DURATION = 20.0
OMEGA0 = [0.002, 0.004, 0.001]
"""A slow tumble, so that every quaternion component and the sun's body direction change."""


def _params(name: str, **overrides) -> dict:
    _, base = SC.load_yaml(CONFIG / name)
    return SC.validate(overrides, base=base)


@pytest.fixture(scope="module")
def batch_run(tmp_path_factory):
    """wings_and_boom (two panels and a two-direction boom), tumbling in sunlight, saved with log_simulation."""
    p = _params("wings_and_boom.yaml", **{"initial.omega": OMEGA0})
    out = SC.simulate(p, duration=DURATION)
    model = SC.build_model(p)
    path = tmp_path_factory.mktemp("rrd3") / "run.rrd"
    mirror = V.log_simulation(out, model, path=path, sun=V.sun_in_N(p, out))
    assert mirror.error is None and mirror.dropped == 0
    return p, out, model, path


def _view_names(path) -> dict[str, str]:
    """Display name → view class of the file's blueprint."""
    reader = RrdReader(path)
    names = {}
    for chunk in reader.stream(store=reader.blueprints()[0]).to_chunks():
        batch = chunk.to_record_batch()
        if "ViewBlueprint:display_name" in batch.schema.names:
            names[batch.column("ViewBlueprint:display_name").to_pylist()[0][0]] = \
                batch.column("ViewBlueprint:class_identifier").to_pylist()[0][0]
    return names


def test_every_series_is_the_engine_output(batch_run):
    _, out, model, path = batch_run
    scene = S3.scene_for(model)
    k = np.arange(len(out["t"]), dtype=np.int64)
    series = B3.series_for(scene, out)
    assert {s.column for s in series} >= {"qw", "wz", "Tx", "Hy", "ux", "wing_pos.tip_z", "mag_boom.dT_2",
                                          "wing_neg.S"}
    for s in series:
        t_ns, values = R.read_series(path, s.entity)
        np.testing.assert_array_equal(t_ns, k * 10_000_000, err_msg=s.entity)
        np.testing.assert_array_equal(values, out[s.column], err_msg=s.entity)
    assert np.ptp(out["qx"]) > 1e-3 and np.max(np.abs(out["wing_pos.tip_z"])) > 0


def test_body_frame_follows_the_attitude_quaternion(batch_run):
    _, out, _, path = batch_run
    t_ns, quats = RU.column(path, B3.BODY, "Transform3D:quaternion")
    assert len(quats) == int(round(DURATION / mir.SHAPE_PERIOD)) + 1
    k = np.round(t_ns / 10_000_000).astype(int)
    got = np.array([q[0] for q in quats])
    expected = np.column_stack([out[c][k] for c in ("qx", "qy", "qz", "qw")])  # Rerun's order: x, y, z, w
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-7)  # stored as float32


def test_appendages_are_drawn_from_root_to_the_exaggerated_tip(batch_run):
    _, out, model, path = batch_run
    scene = S3.scene_for(model)
    for geo in model.appendages:
        t_ns, strips = RU.column(path, B3.appendage_entity(geo.name), "LineStrips3D:strips")
        k = np.round(t_ns / 10_000_000).astype(int)
        for i in (len(strips) // 2, len(strips) - 1):
            pts = np.array(strips[i][0])
            tip = np.array([out[f"{geo.name}.tip_{a}"][k[i]] for a in "xyz"])
            np.testing.assert_allclose(pts[0], geo.root, atol=1e-6)
            np.testing.assert_allclose(pts[-1], geo.root + geo.app.L * geo.axis + scene.scale * tip, atol=1e-5)
            assert abs(float(tip @ geo.axis)) < 1e-9 * max(1.0, float(np.linalg.norm(tip)))  # bending ⟂ the axis
    half = np.array(RU.static(path, B3.HUB3D, "Boxes3D:half_sizes")[0])
    assert np.all(half >= np.max(np.abs([g.root for g in model.appendages]), axis=0) - 1e-6)


def test_sun_arrow_points_from_the_sun_at_the_spacecraft(batch_run):
    p, _, model, path = batch_run
    s = np.array(p["sun.direction"]) / np.linalg.norm(p["sun.direction"])
    _, vectors = RU.column(path, B3.SUN3D, "Arrows3D:vectors")
    _, origins = RU.column(path, B3.SUN3D, "Arrows3D:origins")
    v, o = np.array(vectors[-1][0]), np.array(origins[-1][0])
    np.testing.assert_allclose(v / np.linalg.norm(v), -s, atol=1e-6)
    np.testing.assert_allclose(o / np.linalg.norm(o), s, atol=1e-6)


def test_blueprint_has_the_3d_view_with_its_factors_and_the_plots(batch_run):
    _, out, model, path = batch_run
    views = _view_names(path)
    scene = S3.scene_for(model)
    assert views[scene.title()] == "3D"
    assert f"×{scene.scale:g}" in scene.title() and f"×{scene.attitude_scale:g}" in scene.title()
    plots = {name for name, kind in views.items() if kind == "TimeSeries"}
    for start in ("Pointing error vs q(0)", "Body rate ω", "Disturbance torque T", "Tip deflection ⟂ axis", "ΔT",
                  "Flux S", "Momentum drift"):
        assert any(name.startswith(start) for name in plots), (start, plots)
    assert np.all(out["ux"] == 0) and not any(name.startswith("Control torque") for name in plots)  # 0: no plot
    assert not any("quaternion" in name for name in plots)  # qw = 1 hides qx..qz: the pointing error replaces it
    assert RU.static(path, "attitude/qw", "SeriesLines:aggregation_policy") == [AggregationPolicy.MinMax.value]


def test_boom_is_drawn_bending_away_from_the_sun(tmp_path):
    """boom_3axis: the sun fixed in B along +B2 heats the boom's +B2 face, so its drawn tip droops along −B2."""
    p = _params("boom_3axis.yaml")
    out = SC.simulate(p, duration=DURATION)
    path = tmp_path / "boom.rrd"
    V.log_simulation(out, SC.build_model(p), path=path, sun=V.sun_in_N(p, out))
    _, strips = RU.column(path, B3.appendage_entity("boom"), "LineStrips3D:strips")
    tip = np.array(strips[-1][0])[-1]
    assert tip[1] < -0.05 and abs(tip[2]) < 1e-9


def test_live_mirror_saves_what_the_plant_computed(tmp_path):
    p = _params("two_wing.yaml", **{"initial.omega": OMEGA0})
    plant = SC.SpacecraftPlant(p)
    plant.set_illumination(1.0)
    sampler = S3.ShapeSampler3D(plant.model)
    path = tmp_path / "live.rrd"
    mirror = mir.RerunMirror("save", path=path, model=plant.model)
    seen, tips = [], {}
    for _ in range(500):
        plant.step()
        out = plant.outputs()
        shape = sampler(plant.z) if mirror.wants_shape(plant.t) else None
        if shape is not None:
            tips[int(R.to_ns(plant.t))] = {n: plant.tip(n) for n in plant.names}
        assert mirror.log(plant.t, out, None, shape, sun=plant.sun_vector)
        seen.append(out)
    mirror.close()
    assert mirror.error is None and mirror.dropped == 0 and mirror.sent_rows == 500
    expected_t = R.to_ns([o["t"] for o in seen])
    for column, entity in (("wz", "rate/wz"), ("Tx", "torque/Tx"), ("qy", "attitude/qy"),
                           (f"{plant.names[0]}.tip_z", f"appendages/{plant.names[0]}/tip_z")):
        t_ns, values = R.read_series(path, entity)
        np.testing.assert_array_equal(t_ns, expected_t)
        np.testing.assert_array_equal(values, [o[column] for o in seen])
    scene = S3.scene_for(plant.model)
    for geo in plant.model.appendages:
        t_ns, strips = RU.column(path, B3.appendage_entity(geo.name), "LineStrips3D:strips")
        assert sorted(tips) == t_ns.tolist() and len(tips) == 50  # a frame every 0.1 s of sim time
        for t, strip in zip(t_ns.tolist(), strips, strict=True):  # each frame's tip is the plant's own
            expected = geo.root + geo.app.L * geo.axis + scene.scale * tips[t][geo.name]
            np.testing.assert_allclose(np.array(strip[0])[-1], expected, atol=1e-5)
    np.testing.assert_allclose(sampler(plant.z)[plant.names[0]][-1], plant.tip(plant.names[0]), rtol=1e-12,
                               atol=1e-15)


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_view_converts_a_3axis_table(tmp_path, suffix):
    config = CONFIG / "two_wing.yaml"
    table = tmp_path / f"run{suffix}"
    done = run_here("simulate", config, "--duration", "10", "--out", table)
    assert done.returncode == 0, done.stderr
    out = tmp_path / "run.rrd"
    done = run_here("view", table, "--config", config, "-o", out)
    assert done.returncode == 0, done.stderr
    columns = V.read_table(table)
    for column, entity in (("qz", "attitude/qz"), ("Tz", "torque/Tz"), ("Hx", "momentum/Hx")):
        t_ns, values = R.read_series(out, entity)
        np.testing.assert_array_equal(t_ns, R.to_ns(columns["t"]))
        np.testing.assert_array_equal(values, columns[column])
    assert RU.column(out, B3.BODY, "Transform3D:quaternion")[0].size > 0
    no_config = run_here("view", table, "-o", tmp_path / "bare.rrd")
    assert no_config.returncode == 2 and "--config" in no_config.stderr
    assert len(no_config.stderr.strip().splitlines()) == 1, no_config.stderr


def test_view_refuses_a_planar_log_with_a_3axis_config(tmp_path):
    table = tmp_path / "planar.csv"
    assert run_here("simulate", CONFIG / "boom.yaml", "--duration", "2", "--out", table).returncode == 0
    done = run_process("view", table, "--config", CONFIG / "two_wing.yaml", "-o", tmp_path / "x.rrd")
    assert done.returncode == 2 and "is a 3-axis spacecraft" in done.stderr, done.stderr
    assert len(done.stderr.strip().splitlines()) == 1, done.stderr
