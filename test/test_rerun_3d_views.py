"""What the 3-axis Rerun view shows a GNC engineer, read back from .rrd files written through the real SDK.

The pointing error and its exaggerated ghost triad (checked with scipy's
rotations), the eclipse (sun arrow hidden, entry and exit marked, ν S0 beside
the flux), the drawn shape (the model's own, checked against the stepping
plant's deflection at 17 stations), the camera fit, panels as surfaces with
their canted normal, the plots' layout and the per-frame text.
"""

from __future__ import annotations

import numpy as np
import pytest
import rerun.blueprint as rrb
import rerun_util as RU
from scipy.spatial.transform import Rotation

import procs
from thermal_attitude.model import spacecraft as SC
from thermal_attitude.viz import blueprint as B
from thermal_attitude.viz import blueprint3d as B3
from thermal_attitude.viz import record as R
from thermal_attitude.viz import spacecraft3d as S3
from thermal_attitude.viz import view as V

CONFIG = procs.REPO_ROOT / "config"
DURATION = 30.0
EVENTS = [0.0, 12.0, 20.0]
"""Sunrise at 0, eclipse 12-20 s."""
OMEGA0 = [0.0005, 0.001, 0.0002]


def _params(name: str, **overrides) -> dict:
    _, base = SC.load_yaml(CONFIG / name)
    return SC.validate(overrides, base=base)


def _eclipse_params(name: str) -> dict:
    return _params(name, **{"sun.mode": "eclipses", "sun.events": EVENTS, "sun.ramp": 0.0, "initial.omega": OMEGA0})


@pytest.fixture(scope="module", params=["two_wing.yaml", "wings_and_boom.yaml"])
def run(request, tmp_path_factory):
    """(params, columns, model, .rrd) of a slowly tumbling run with an eclipse, saved with log_simulation."""
    p = _eclipse_params(request.param)
    out = SC.simulate(p, duration=DURATION)
    model = SC.build_model(p)
    path = tmp_path_factory.mktemp("rrd3v") / "run.rrd"
    V.log_simulation(out, model, path=path, sun=V.sun_in_N(p, out), nu=V.illumination(p, out["t"]), S0=p["sun.S0"])
    return p, out, model, path


def _k(t_ns, dt=0.01):
    return np.round(np.asarray(t_ns) / (dt * 1e9)).astype(int)


def _rotations(out, k):
    return Rotation.from_quat(np.column_stack([out[c][k] for c in ("qx", "qy", "qz", "qw")]))


def test_pointing_error_is_the_rotation_from_the_initial_attitude_in_arcsec(run):
    _, out, _, path = run
    expected = (_rotations(out, [0]).inv() * _rotations(out, np.arange(len(out["t"])))).as_rotvec()
    expected *= 180.0 / np.pi * 3600.0
    for j, a in enumerate("xyz"):
        t_ns, values = R.read_series(path, f"pointing/phi_{a}")
        np.testing.assert_array_equal(_k(t_ns), np.arange(len(out["t"])))
        np.testing.assert_allclose(values, expected[:, j], rtol=1e-9, atol=1e-9 * np.abs(expected).max())
    assert np.abs(expected).max() > 10.0  # arcsec: visible on its own axis, invisible as qx..qz beside qw = 1


def test_ghost_triad_turns_k_times_the_pointing_error(run):
    _, out, model, path = run
    k_att = S3.scene_for(model).attitude_scale
    t_ns, quats = RU.column(path, B3.GHOST, "Transform3D:quaternion")
    k = _k(t_ns)
    ghost = Rotation.from_quat(np.array([q[0] for q in quats]))  # stored x, y, z, w
    rotvec = (_rotations(out, [0]).inv() * ghost).as_rotvec()
    expected = k_att * (_rotations(out, [0]).inv() * _rotations(out, k)).as_rotvec()
    np.testing.assert_allclose(rotvec, expected, atol=1e-6)
    assert np.degrees(np.linalg.norm(expected, axis=1)).max() > 2.0  # drawn large enough to see
    labels = RU.static(path, B3.GHOST_AXES, "Arrows3D:labels")
    assert labels == [f"ghost B1: rotation ×{k_att:g}", "", ""]


def test_sun_arrow_is_hidden_in_eclipse_and_shown_in_sunlight(run):
    _, _, _, path = run
    t_ns, vectors = RU.column(path, B3.SUN3D, "Arrows3D:vectors")
    t = t_ns / 1e9
    dark = (t >= EVENTS[1]) & (t < EVENTS[2])
    assert dark.sum() >= 70 and (~dark).sum() >= 200
    assert all(len(v) == 0 for v, d in zip(vectors, dark, strict=True) if d)
    assert all(len(v) == 1 for v, d in zip(vectors, dark, strict=True) if not d)


def test_eclipse_entry_and_exit_are_marked_on_every_plot_and_logged(run):
    p, out, model, path = run
    plots = RU.plots(path, B.OVERVIEW_TAB)
    for view in plots.values():
        query = view["ViewContents:query"]
        markers = [q for q in query if q.endswith(("/eclipse_entry", "/eclipse_exit"))]
        assert len(markers) == 2, (view["name"], query)
        t_entry, _ = R.read_series(path, markers[0].lstrip("/"))
        t_exit, _ = R.read_series(path, markers[1].lstrip("/"))
        assert t_entry.tolist() == [int(EVENTS[1] * 1e9)], view["name"]
        assert t_exit.tolist() == [0, int(EVENTS[2] * 1e9)], view["name"]  # the sunrise at t = 0 is an exit
    _, texts = RU.column(path, B.EVENTS, "TextLog:text")
    assert [t[0].split(",")[0] for t in texts] == [f"t = {EVENTS[0]:.2f} s: eclipse exit",
                                                   f"t = {EVENTS[1]:.2f} s: eclipse entry",
                                                   f"t = {EVENTS[2]:.2f} s: eclipse exit"]
    t_ns, nu_S0 = R.read_series(path, "flux/S0_nu")
    np.testing.assert_array_equal(nu_S0, V.illumination(p, out["t"]) * p["sun.S0"])
    flux = next(v for v in plots.values() if v["name"].startswith("Flux S"))
    assert "/flux/S0_nu" in flux["ViewContents:query"]


def test_drawn_shape_is_the_models_own_at_every_station(run):
    """The stepping plant's deflection at the 17 drawing stations (the model's Eq 14 + 17 map of its state) against
    the shape drawn from the batch log's stations: within 0.5 % of the tip; the tip-load cubic misses by far more."""
    p, out, model, path = run
    plant = SC.SpacecraftPlant(p)
    sampler = S3.ShapeSampler3D(plant.model)
    scene = S3.scene_for(model)
    nu = V.illumination(p, out["t"])
    t_ns, _ = RU.column(path, B3.appendage_entity(scene.names[0]), "LineStrips3D:strips")
    frames = {int(k): i for i, k in enumerate(_k(t_ns))}
    checked = 0
    for step in range(max(frames) + 1):
        if step in frames and step % 500 == 250:  # the plant at t = 2.5 s, 7.5 s, … (lit and dark)
            truth = sampler(plant.z)
            for a in scene.appendages:
                strips = RU.column(path, B3.appendage_entity(a.name), "LineStrips3D:strips")[1]
                strip = np.array(strips[frames[step]][0])
                drawn = (strip - (a.root + a.stations()[:, None] * a.axis)) / scene.scale
                err = np.abs(drawn - truth[a.name]).max()
                tip = np.linalg.norm(truth[a.name][-1])
                assert tip > 1e-4 and err < 5e-3 * tip, (a.name, step, err, tip)
                x = a.stations()
                cubic = (x**2 * (3 * a.L - x) / (2 * a.L**3))[:, None] * truth[a.name][-1]
                assert np.abs(cubic - truth[a.name]).max() > 10 * err  # the old drawing, for scale
            checked += 1
        plant.set_illumination(float(nu[step]))
        plant.step()
    assert checked >= 5


def test_deflection_plot_is_along_each_bending_direction(run):
    _, out, model, path = run
    scene = S3.scene_for(model)
    for a in scene.appendages:
        for s in a.suffixes:
            _, values = R.read_series(path, f"deflection/{a.name}{s}")
            np.testing.assert_allclose(values, out[f"{a.name}.v_L{s}"], rtol=1e-9, atol=1e-12)


def test_plots_sit_two_to_a_row_without_empty_cells_or_zero_plots(run):
    _, out, model, path = run
    containers = RU.containers(path)
    scene = S3.scene_for(model)
    for tab in (B.OVERVIEW_TAB, B.DETAIL_TAB):
        grid = next(c for c in containers.values() if c.get("ContainerBlueprint:display_name") == [tab])
        rows = [containers[r] for r in grid["ContainerBlueprint:contents"]]
        assert all(len(r["ContainerBlueprint:contents"]) == 2 for r in rows[:-1]), tab
        assert 1 <= len(rows[-1]["ContainerBlueprint:contents"]) <= 2
    plots = RU.plots(path, B.OVERVIEW_TAB)
    assert len(plots) <= 8
    for view in plots.values():
        assert view["PlotLegend:visible"] == [False], view["name"]  # the title names the series and colours
        assert len(view["name"]) <= B3.TITLE_CHARS, view["name"]  # fits a plot at 1400 px
    assert not any(name.startswith("Control torque") for name in plots)  # u ≡ 0 here
    for view in RU.plots(path, B.DETAIL_TAB).values():
        assert view["TimeAxis:link"] == [rrb.components.LinkAxis.LinkToGlobal.value]
    for view in plots.values():
        assert view["TimeAxis:link"] == [rrb.components.LinkAxis.Independent.value]
        assert view["TimeAxis:view_range"] == [{"start": None, "end": None}]
    colors = [tuple(RU.static(path, s.entity, "SeriesLines:colors")) for s in B3.series_for(scene, out)
              if s.entity.startswith("delta_T/")]
    assert len(set(colors)) == len(colors)  # a boom's ΔT_1 and ΔT_2 apart


def test_camera_fits_everything_drawn(run):
    """The eye sees the sphere that holds every drawn point (centrelines, panel surfaces, axes) whole, and no
    more than 5 % farther away than that needs: the spacecraft fills the view."""
    _, _, model, path = run
    scene = S3.scene_for(model)
    reach = 1.25 * scene.extent  # the N axes and the sun arrow
    for a in scene.appendages:
        for entity, component in ((B3.appendage_entity(a.name), "LineStrips3D:strips"),
                                  (f"{B3.appendage_entity(a.name)}/surface", "Mesh3D:vertex_positions")):
            if component.startswith("Mesh") and a.kind != "panel":
                continue
            _, rows = RU.column(path, entity, component)
            points = [np.array(r[0] if component.startswith("Line") else r) for r in rows]
            reach = max(reach, max(np.linalg.norm(p, axis=-1).max() for p in points))
    eye = np.array(next(v for v in RU.views(path) if v["kind"] == "3D")["EyeControls3D:position"][0])
    d = np.linalg.norm(eye)
    half_fov = 0.5 * min(S3.FOV_Y, 2 * np.arctan(B3.VIEW_ASPECT * np.tan(0.5 * S3.FOV_Y)))
    assert np.arcsin(min(1.0, reach / d)) <= half_fov + 1e-6
    assert d <= 1.05 * reach / np.sin(half_fov), (d, reach)


def test_panels_are_surfaces_with_their_canted_normal(run):
    """At t = 0 (undeformed) each panel's triangles are normal to its n: the wings' 16.3° cant is drawn."""
    _, _, model, path = run
    scene = S3.scene_for(model)
    panels = [(i, a) for i, a in enumerate(scene.appendages) if a.kind == "panel"]
    assert panels
    for i, a in panels:
        entity = f"{B3.appendage_entity(a.name)}/surface"
        _, verts = RU.column(path, entity, "Mesh3D:vertex_positions")
        v = np.array(verts[0])
        tri = np.array(RU.static(path, entity, "Mesh3D:triangle_indices"))
        normals = np.cross(v[tri[:, 1]] - v[tri[:, 0]], v[tri[:, 2]] - v[tri[:, 0]])
        normals /= np.linalg.norm(normals, axis=1, keepdims=True)
        np.testing.assert_allclose(np.abs(normals @ a.directions[0]), 1.0, atol=1e-6)
        np.testing.assert_allclose(np.linalg.norm(v[1] - v[0]), scene.panel_width(i), rtol=1e-6)
        cant = np.degrees(np.arccos(abs(a.directions[0][2])))
        assert cant == pytest.approx(16.26, abs=0.01)
        ghost = np.array(RU.static(path, f"{B3.appendage_entity(a.name)}/undeformed", "LineStrips3D:strips")[0])
        np.testing.assert_allclose(ghost, [a.root, a.root + a.L * a.axis], atol=1e-6)
    assert "draws this long" in RU.static(path, B3.SCALE_BAR3D, "LineStrips3D:labels")[0]


def test_frame_text_gives_time_pointing_error_and_tips(run):
    _, out, model, path = run
    t_ns, texts = RU.column(path, B3.OVERLAY3D, "TextDocument:text")
    i = len(t_ns) // 2
    k = _k(t_ns[i : i + 1])[0]
    text = texts[i][0]
    assert text.startswith(f"t = {out['t'][k]:.2f} s")
    phi = np.linalg.norm([R.read_series(path, f"pointing/phi_{a}")[1][k] for a in "xyz"])
    assert f"|φ| = {phi:.2f} arcsec" in text
    for a in S3.scene_for(model).appendages:
        for s in a.suffixes:
            assert f"{a.name}{s} tip: {out[f'{a.name}.v_L{s}'][k]:+.4f} m" in text


def test_the_sunlit_face_of_each_panel_is_shaded(run):
    """The face whose normal points at the sun (s_B · n > 0: the +n face; < 0: the −n face) has the appendage's
    colour, the other the shadow colour; in eclipse both are in shadow."""
    p, out, model, path = run
    scene = S3.scene_for(model)
    s_N = np.array(p["sun.direction"]) / np.linalg.norm(p["sun.direction"])
    for i, a in enumerate(scene.appendages):
        if a.kind != "panel":
            continue
        t_ns, front = RU.column(path, B3.panel_entity(a.name, 1), "Mesh3D:albedo_factor")
        _, back = RU.column(path, B3.panel_entity(a.name, -1), "Mesh3D:albedo_factor")
        k = _k(t_ns)
        s_B = _rotations(out, k).inv().apply(s_N)
        cos = s_B @ a.directions[0]
        dark = (t_ns / 1e9 >= EVENTS[1]) & (t_ns / 1e9 < EVENTS[2])
        lit_rgba = int.from_bytes(bytes([*B3.appendage_color(i), 255]), "big")
        shade_rgba = int.from_bytes(bytes([*B3.unlit_color(i), 255]), "big")
        front_lit = np.array([c[0] == lit_rgba for c in front])
        back_lit = np.array([c[0] == lit_rgba for c in back])
        assert all(c[0] in (lit_rgba, shade_rgba) for c in front + back)
        np.testing.assert_array_equal(front_lit, (cos > 0) & ~dark)
        np.testing.assert_array_equal(back_lit, (cos < 0) & ~dark)
        assert front_lit.any() and not (front_lit & back_lit).any()
