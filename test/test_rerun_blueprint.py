"""What a saved .rrd tells the viewer: the blueprint and the static styles, read back with ``rerun.chunk.RrdReader``.

The blueprint store of the file is read chunk by chunk (entity path → its
components), so these are the properties the viewer receives, not the
Python objects that built them.
"""

from __future__ import annotations

import numpy as np
import pytest
import rerun.blueprint as rrb
import rerun_util as RU
from rerun.chunk import RrdReader

from thermal_attitude.model import params as P
from thermal_attitude.model.planar.presets import BOOM, coupled_model
from thermal_attitude.model.planar.simulate import simulate
from thermal_attitude.viz import blueprint as B
from thermal_attitude.viz import drawing as D
from thermal_attitude.viz import record as R
from thermal_attitude.viz import view as V

S0 = P.SCHEMA["thermal.S0"].default
EVENTS = [1.0, 20.0, 40.0]


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    """A 50 s eclipse run saved with log_simulation: (simulate output, model, .rrd path)."""
    params = P.validate(dict(BOOM, **{"sun.mode": "eclipses", "sun.events": EVENTS, "sun.ramp": 0.0}))
    out = simulate(params, duration=50.0)
    model = coupled_model(params)
    path = tmp_path_factory.mktemp("rrd") / "run.rrd"
    V.log_simulation(out, model, path=path)
    return out, model, path


def _blueprint_views(path) -> dict[str, dict]:
    """Views of the file's blueprint by display name: every component of the view and of its property entities."""
    reader = RrdReader(path)
    entities: dict[str, dict] = {}
    for chunk in reader.stream(store=reader.blueprints()[0]).to_chunks():
        batch = chunk.to_record_batch()
        entity = batch.schema.metadata[b"rerun:entity_path"].decode()
        props = entities.setdefault(entity, {})
        props.update({n: batch.column(n).to_pylist()[-1] for n in batch.schema.names if ":" in n})
    views = {}
    for entity, props in entities.items():
        if "ViewBlueprint:display_name" in props:
            merged = dict(props)
            for sub, sub_props in entities.items():
                if sub.startswith(entity + "/"):
                    merged.update(sub_props)
            views[props["ViewBlueprint:display_name"][0]] = merged
    return views


def _plots(views):
    return {name: v for name, v in views.items() if v["ViewBlueprint:class_identifier"] == ["TimeSeries"]}


def test_plots_open_on_the_whole_run_beside_a_linked_zoom_tab(saved):
    """Overview tab (open): each plot on its own axis over −∞ … +∞; the detail tab: one shared (linked) axis."""
    path = saved[2]
    overview, detail = RU.plots(path, B.OVERVIEW_TAB), RU.plots(path, B.DETAIL_TAB)
    assert len(overview) == len(detail) == len(B.PLOTS) == 6 and overview.keys() == detail.keys()
    for name, view in overview.items():
        assert view["TimeAxis:link"] == [rrb.components.LinkAxis.Independent.value], name
        assert view["TimeAxis:view_range"] == [{"start": None, "end": None}], name  # −∞ .. +∞
    for name, view in detail.items():
        assert view["TimeAxis:link"] == [rrb.components.LinkAxis.LinkToGlobal.value], name
    tabs = next(c for c in RU.containers(path).values() if c.get("ContainerBlueprint:active_tab"))
    active = RU.containers(path)[tabs["ContainerBlueprint:active_tab"][0]]
    assert active["ContainerBlueprint:display_name"] == [B.OVERVIEW_TAB]


def _range(view):
    return view["ScalarAxis:range"][0]


def test_flux_plot_spans_zero_to_above_S0(saved):
    """The step from darkness is visible: 0 at the bottom edge, S0 below the top, with room for the legend."""
    for tab in (B.OVERVIEW_TAB, B.DETAIL_TAB):
        flux = next(v for name, v in RU.plots(saved[2], tab).items() if name.startswith("Sun flux"))
        lo, hi = _range(flux)
        assert lo == 0.0 and 1.05 * S0 <= hi <= 2.0 * S0, (lo, hi)


@pytest.mark.parametrize("key", ["dT", "M_T"])
def test_dT_and_M_T_axes_run_from_zero_to_a_margin_above_the_maximum(saved, key):
    """At steady state the trace sits well inside a 0-based axis, not zoomed into its last digits."""
    out, _, path = saved
    view = next(v for name, v in RU.plots(path, B.OVERVIEW_TAB).items() if name.startswith(
        next(p.title for p in B.PLOTS if key in p.keys)))
    lo, hi = _range(view)
    top = float(np.max(out[key]))
    assert lo == 0.0 and 1.05 * top < hi < 1.25 * top, (lo, hi, top)


def test_every_trace_stays_inside_its_plot(saved):
    out, _, path = saved
    overview = RU.plots(path, B.OVERVIEW_TAB)
    for p in B.PLOTS:
        lo, hi = _range(next(v for name, v in overview.items() if name.startswith(p.title)))
        for k in p.keys:
            values = out[k] * B.BY_KEY[k].factor
            assert lo <= values.min() and values.max() <= hi, (p.title, k, lo, hi)


def test_no_legend_covers_the_data_and_titles_name_the_series(saved):
    """A legend on a plot this size hides its traces (a sunrise legend sat on an eclipse's falling trace): none is
    shown; the titles fit (<= 48 characters) and name every series, with its colour where there are two."""
    views = RU.plots(saved[2], B.OVERVIEW_TAB)
    for p in B.PLOTS:
        view = views[p.title]
        assert view["PlotLegend:visible"] == [False], p.title
        assert len(p.title) <= 48, p.title
    theta = next(p.title for p in B.PLOTS if "theta_qs" in p.keys)
    assert "θ (red)" in theta and "θ_qs (blue)" in theta
    assert B.BY_KEY["theta"].color[0] > 200 > max(B.BY_KEY["theta"].color[1:])
    assert B.BY_KEY["theta_qs"].color[2] > 150 > B.BY_KEY["theta_qs"].color[0]


def test_event_log_shows_time_and_text_only(saved):
    views = _blueprint_views(saved[2])
    log = next(v for v in views.values() if v["ViewBlueprint:class_identifier"] == ["TextLog"])
    from rerun.blueprint.encodings.text_log_column_kind import TextLogColumnKind

    assert log["TextLogColumns:text_log_columns"] == [{"visible": True, "kind": TextLogColumnKind.Body.value}]
    assert log["TextLogColumns:timeline_columns"] == [{"visible": False, "timeline": B.TIMELINE}]  # in the text


def test_every_plot_holds_its_eclipse_markers(saved):
    """Each plot's contents include its markers, and the markers sit on the plotted curve at the event times."""
    out, _, path = saved
    plots = _plots(_blueprint_views(path))
    for p in B.PLOTS:
        view = next(v for name, v in plots.items() if name.startswith(p.title))
        query = view["ViewContents:query"]
        assert all(f"/{m}" in query for m in p.markers), (p.title, query)
        series = B.BY_KEY[p.keys[0]]
        for marker, times in ((p.markers[0], [20.0]), (p.markers[1], [1.0, 40.0])):
            t_ns, values = R.read_series(path, marker)
            np.testing.assert_array_equal(t_ns, R.to_ns(times), err_msg=marker)
            k = np.round(np.array(times) / 0.01).astype(int)
            np.testing.assert_array_equal(values, out[series.key][k] * series.factor, err_msg=marker)


@pytest.mark.parametrize("entity", ["attitude/theta", "torque/T_TID", "tip/v_L"])
def test_peaks_are_kept_when_zoomed_out(saved, entity):
    """MinMax aggregation: a pixel that holds many samples draws their min and max, not a thinned-out sample."""
    from rerun.components import AggregationPolicy

    assert RU.static(saved[2], entity, "SeriesLines:aggregation_policy") == [AggregationPolicy.MinMax.value]


def test_drawing_states_its_factors(saved):
    _, model, path = saved
    views = _blueprint_views(path)
    d = D.drawing_for(model)
    assert d.title() in views
    assert f"×{d.scale:g}" in d.title() and f"×{d.theta_scale:g}" in d.title()
    assert RU.static(path, B.NEEDLE, "LineStrips2D:labels") == [f"B1 attitude θ ×{d.theta_scale:g}"]
    bar_label = RU.static(path, B.SCALE_BAR, "LineStrips2D:labels")[0]
    bar = np.array(RU.static(path, B.SCALE_BAR, "LineStrips2D:strips")[0])
    length = float(np.hypot(*(bar[1] - bar[0])))
    assert model.app.L == 7.5 and length == pytest.approx(1.0) and bar_label.startswith("1 m")  # 1, 2, 5 × 10^k <= L/4
    assert f"{length / d.scale:.3g} m" in bar_label


def test_scale_bar_is_clear_of_the_drawn_spacecraft(saved):
    """The bar sits under the needle, at least 3 % of the span from the appendage, the hub and the needle in
    every frame (it overlapped the deflected tip)."""
    _, model, path = saved
    d = D.drawing_for(model)
    bar = np.array(RU.static(path, B.SCALE_BAR, "LineStrips2D:strips")[0])
    along = np.linspace(0.0, 1.0, 50)[:, None]
    bar_pts = bar[0] + along * (bar[1] - bar[0])
    for entity in (B.APPENDAGE, B.HUB, B.NEEDLE):
        _, strips = RU.column(path, entity, "LineStrips2D:strips")
        pts = np.concatenate([np.array(s[0]) for s in strips])
        gap = np.min(np.linalg.norm(pts[:, None, :] - bar_pts[None], axis=-1))
        assert gap > 0.03 * d.span, (entity, gap)
    x_range, y_range = d.bounds()
    assert x_range[0] <= bar[:, 0].min() and bar[:, 0].max() <= x_range[1]
    assert y_range[0] <= bar[:, 1].min() and bar[:, 1].max() <= y_range[1]
