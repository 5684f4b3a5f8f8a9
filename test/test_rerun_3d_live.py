"""The 3-axis view's reference attitude, the live mirror's sun and fitted ranges, the panel width and the labels,
read back from .rrd files written through the real SDK.

The pointing error relative to a controller's q_ref (scipy's rotations) and the plot's title naming it; the live
mirror fed a run's rows sample by sample with the plant's flux in use S = ν S0 (the sun arrow hidden in eclipse,
entry and exit logged, ν S0 beside the flux) and its ΔT / M_T ranges fitted as the data grows (the blueprints it
sends); the panels' width from their mass and layers; the appendages' names clear of the body axes' labels.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
import rerun_util as RU
from scipy.spatial.transform import Rotation

import procs
from thermal_attitude.model import spacecraft as SC
from thermal_attitude.viz import blueprint as B
from thermal_attitude.viz import blueprint3d as B3
from thermal_attitude.viz import mirror as mir
from thermal_attitude.viz import record as R
from thermal_attitude.viz import spacecraft3d as S3
from thermal_attitude.viz import view as V

CONFIG = procs.REPO_ROOT / "config"
DURATION = 30.0
EVENTS = [0.0, 12.0, 20.0]
"""Sunrise at 0, eclipse 12-20 s."""
Q_REF = (math.cos(0.05), 0.0, 0.0, math.sin(0.05))
"""A target attitude 0.1 rad about B3 (the 3-axis loop test's)."""


def _params(name: str = "two_wing.yaml", **overrides) -> dict:
    _, base = SC.load_yaml(CONFIG / name)
    return SC.validate({"sun.mode": "eclipses", "sun.events": EVENTS, "sun.ramp": 0.0,
                        "initial.omega": [0.0005, 0.001, 0.0002], **overrides}, base=base)


@pytest.fixture(scope="module")
def two_wing():
    p = _params()
    return p, SC.simulate(p, duration=DURATION), SC.build_model(p)


def _rot(q):
    q = np.atleast_2d(np.asarray(q, dtype=float))
    return Rotation.from_quat(q[:, [1, 2, 3, 0]])


def _quats(out):
    return np.column_stack([out[c] for c in ("qw", "qx", "qy", "qz")])


def test_pointing_error_is_relative_to_q_ref_and_the_title_says_so(two_wing, tmp_path):
    p, out, model = two_wing
    path = tmp_path / "qref.rrd"
    V.log_simulation(out, model, path=path, sun=V.sun_in_N(p, out), q_ref=Q_REF)
    expected = (_rot(Q_REF).inv() * _rot(_quats(out))).as_rotvec() * S3.ARCSEC
    for j, a in enumerate("xyz"):
        _, values = R.read_series(path, f"pointing/phi_{a}")
        np.testing.assert_allclose(values, expected[:, j], rtol=1e-9, atol=1e-6)
    assert abs(expected[0, 2]) > 0.09 * S3.ARCSEC  # 0.1 rad from q_ref at t = 0, not 0 as from q(0)
    names = {v["name"] for v in RU.views(path) if v["kind"] == "TimeSeries"}
    assert any(n.startswith("Pointing error vs q_ref") for n in names), names
    assert not any("q(0)" in n for n in names)
    _, texts = RU.column(path, B3.OVERLAY3D, "TextDocument:text")
    assert "arcsec (from q_ref)" in texts[0][0]
    # the ghost triad turns k × φ from q_ref
    t_ns, ghosts = RU.column(path, B3.GHOST, "Transform3D:quaternion")
    k = np.round(t_ns / 1e7).astype(int)
    ghost = Rotation.from_quat(np.array([g[0] for g in ghosts]))
    k_att = S3.scene_for(model).attitude_scale
    drawn = _rot(Q_REF) * Rotation.from_rotvec(k_att * expected[k] / S3.ARCSEC)
    np.testing.assert_allclose((drawn.inv() * ghost).magnitude(), 0.0, atol=1e-6)


def test_q_ref_is_checked_as_the_controller_checks_it(two_wing):
    _, _, model = two_wing
    with pytest.raises(ValueError, match="q_ref"):
        S3.scene_for(model, q_ref=[1.0, 0.1, 0.0, 0.0])


def _sent(mirror, rows: int) -> None:
    """Drain now and wait until ``rows`` rows have been sent (one batch per second of sim time, as a live run)."""
    mirror.send_now()
    deadline = time.monotonic() + 30.0
    while mirror.sent_rows < rows and time.monotonic() < deadline:
        time.sleep(0.002)
    assert mirror.sent_rows == rows


def _live(path, p, out, model, with_flux=True, **kwargs) -> None:
    """Feed a batch run's rows to a live mirror one sample at a time, as the plant node does."""
    nu = V.illumination(p, out["t"])
    s_N = V.sun_in_N(p, out)[0]
    sampler = S3.ShapeSampler3D(model)
    zero = {name: np.zeros((x.size, 3)) for name, x in sampler.x.items()}
    mirror = mir.RerunMirror("save", path=path, model=model, flush_period=0.05, fit_period=0.0, **kwargs)
    keys = [k for k in out if k != "t"]
    for i, t in enumerate(out["t"]):
        row = {k: float(out[k][i]) for k in keys}
        if with_flux:
            row["S"] = float(nu[i] * p["sun.S0"])
        assert mirror.log(t, row, None, zero if mirror.wants_shape(t) else None, sun=s_N)
        if i % 100 == 99:
            _sent(mirror, i + 1)
    mirror.close()
    assert mirror.error is None and mirror.dropped == 0


@pytest.fixture(scope="module")
def live(two_wing, tmp_path_factory):
    p, out, model = two_wing
    path = tmp_path_factory.mktemp("live3d") / "live.rrd"
    _live(path, p, out, model)
    return p, out, model, path


def test_live_mirror_hides_the_sun_arrow_in_eclipse_and_logs_entry_and_exit(live):
    p, out, _, path = live
    t_ns, vectors = RU.column(path, B3.SUN3D, "Arrows3D:vectors")
    dark = (t_ns / 1e9 >= EVENTS[1]) & (t_ns / 1e9 < EVENTS[2])
    assert dark.sum() >= 70 and (~dark).sum() >= 200
    assert all(len(v) == (0 if d else 1) for v, d in zip(vectors, dark, strict=True))
    _, texts = RU.column(path, B.EVENTS, "TextLog:text")
    assert [t[0].split(",")[0] for t in texts] == [f"t = {EVENTS[0]:.2f} s: eclipse exit",
                                                   f"t = {EVENTS[1]:.2f} s: eclipse entry",
                                                   f"t = {EVENTS[2]:.2f} s: eclipse exit"]
    _, nu_S0 = R.read_series(path, "flux/S0_nu")
    np.testing.assert_array_equal(nu_S0, V.illumination(p, out["t"]) * p["sun.S0"])
    flux = next(v for v in RU.views(path) if v["name"].startswith("Flux S"))
    assert "/flux/S0_nu" in flux["ViewContents:query"]
    t_ns, overlay = RU.column(path, B3.OVERLAY3D, "TextDocument:text")
    i = int(np.searchsorted(t_ns, int(15e9)))
    assert "sun: ν S0 = 0 W/m² (eclipse)" in overlay[i][0]
    assert f"sun: ν S0 = {p['sun.S0']:.0f} W/m²" in overlay[-1][0]


def test_live_mirror_without_the_flux_draws_the_sun_and_marks_nothing(two_wing, tmp_path):
    p, out, model = two_wing
    path = tmp_path / "noflux.rrd"
    _live(path, p, out, model, with_flux=False)
    _, vectors = RU.column(path, B3.SUN3D, "Arrows3D:vectors")
    assert vectors and all(len(v) == 1 for v in vectors)
    assert R.read_series(path, "flux/S0_nu")[0].size == 0


@pytest.mark.slow
def test_live_delta_T_range_is_fitted_from_0_as_the_data_grows(live):
    _, out, model, path = live
    scene = S3.scene_for(model)
    ((title, columns),) = B3.live_fitted(scene, out).items()
    n = RU.blueprint_count(path)
    assert n >= 3  # the default, then a few refits while ΔT rises
    assert "ScalarAxis:range" not in RU.plots(path, B.OVERVIEW_TAB, 0)[title]  # nothing to fit yet
    tops = [RU.plots(path, B.OVERVIEW_TAB, i)[title]["ScalarAxis:range"][0][1] for i in range(1, n)]
    assert tops == sorted(tops) and len(set(tops)) == len(tops), tops  # each one grew (in the order sent)
    lo, hi = RU.plots(path, B.OVERVIEW_TAB, -1)[title]["ScalarAxis:range"][0]
    top = max(float(np.max(out[c])) for c in columns)
    assert lo == 0.0 and top <= hi <= (1.0 + B.LIVE_HEADROOM) * top * (1.0 + 1e-12), (hi, top)
    others = [v for name, v in RU.plots(path, B.OVERVIEW_TAB, -1).items() if name != title]
    assert others and all("ScalarAxis:range" not in v for v in others)  # the others follow their data


def test_live_fit_is_sent_again_only_when_the_data_outgrows_its_range():
    fit = B.LiveFit({"p": ("a",)})
    assert fit.update({"a": (None, [0.0, 0.0])}) is False  # only zeros: nothing to fit
    assert fit.update({"a": (None, [0.5, 1.0])}) and fit.fits()["p"].range == (0.0, 1.25)
    assert fit.update({"a": (None, [1.1, 0.9])}) is False  # within the margin of the top
    assert fit.update({"a": (None, [1.2])}) and fit.fits()["p"].range == (0.0, 1.5)
    assert fit.update({"a": (None, [-0.2])}) and fit.fits()["p"].range == (-0.25, 1.5)


def test_planar_live_mirror_fits_delta_T_and_M_T(tmp_path):
    path = tmp_path / "planar.rrd"
    mirror = mir.RerunMirror("save", path=path, flush_period=0.05, fit_period=0.0)
    t = np.arange(1, 3001) * 0.01
    for tk in t:
        dT = 3.0 * (1.0 - math.exp(-tk / 5.0))
        mirror.log(tk, {"theta": 0.0, "theta_qs": 0.0, "T_TID": 0.0, "tip": 0.0, "dT": dT, "M_T": 0.02 * dT,
                        "S": 1367.0})
        if round(tk * 100) % 100 == 0:
            _sent(mirror, round(tk * 100))
    mirror.close()
    final = RU.plots(path, B.OVERVIEW_TAB, -1)
    for title, top in zip(B.LIVE_FITTED, (3.0 * (1 - math.exp(-6.0)), 0.06 * (1 - math.exp(-6.0))), strict=True):
        lo, hi = final[title]["ScalarAxis:range"][0]
        assert lo == 0.0 and top <= hi <= 1.25 * top * (1 + 1e-9), (title, hi, top)
    assert RU.blueprint_count(path) >= 3
    assert final["Sun flux S (W/m²)"]["ScalarAxis:range"][0] == [0.0, B.FLUX_HEADROOM * 1367.0]


def test_panels_are_drawn_at_their_mass_derived_width(two_wing, tmp_path):
    p, out, model = two_wing
    path = tmp_path / "width.rrd"
    V.log_simulation(out, model, path=path)
    scene = S3.scene_for(model)
    for a in scene.appendages:
        q = f"appendages.{a.name}"
        areal = 2.0 * S3.FACE_DENSITY * p[f"{q}.thermal.t_face"] + p[f"{q}.thermal.rho"] * p[f"{q}.thermal.t_core"]
        width = p[f"{q}.rhoA"] / areal
        assert width == pytest.approx(1.028, abs=1e-3)  # the paper's panel: 7.5 m × 1.0 m
        _, verts = RU.column(path, B3.panel_entity(a.name, 1), "Mesh3D:vertex_positions")
        v = np.array(verts[0])
        np.testing.assert_allclose(np.linalg.norm(v[1] - v[0]), width, rtol=1e-6)  # stored as float32
    generic = SC.build_model(_params(**{"appendages.wing_pos.thermal.model": "generic"}))
    assert S3.scene_for(generic).panel_width(0) == pytest.approx(S3.PANEL_WIDTH_FRACTION * 7.5)  # no layers: nominal


def test_appendage_names_sit_beyond_the_tips_clear_of_the_body_axes_labels(two_wing, tmp_path):
    _, out, model = two_wing
    path = tmp_path / "labels.rrd"
    V.log_simulation(out, model, path=path)
    scene = S3.scene_for(model)
    axes = 0.6 * scene.extent * np.eye(3)  # Rerun puts an arrow's label at its middle
    for a in scene.appendages:
        assert RU.static(path, B3.label_entity(a.name), "Points3D:labels") == [a.name]
        at = np.array(RU.static(path, B3.label_entity(a.name), "Points3D:positions")[0])
        np.testing.assert_allclose(at, a.root + B3.LABEL_REACH * a.L * a.axis)
        for j in range(3):
            assert np.linalg.norm(at - 0.5 * axes[j]) > 0.5 * scene.extent, (a.name, f"B{j + 1}")
        with pytest.raises(AssertionError):  # the strip itself carries no label (Rerun would put it mid-span)
            RU.static(path, B3.appendage_entity(a.name), "LineStrips3D:labels")
