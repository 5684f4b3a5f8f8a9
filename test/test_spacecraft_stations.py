"""The 3-axis batch run's deflections at stations along each appendage (``<name>.v_0.25L`` …), in its own bending
directions, against an independent evaluation of Eq 14 + 17 on the stepping plant's state.

The reference rebuilds the shape from the state by hand: the quasistatic parabola −M_T x²/(2EI) with
M_T = c_M ΔT (Eq 14) plus Σ q_n φ_n(x) with the modes solved afresh by :mod:`thermal_attitude.model.beam`
(Eq 17); the engine uses its own deflection map.  The planar boom config, one direction, must also give the
planar engine's ``v_0.25L`` … (the reduction).
"""

from __future__ import annotations

import numpy as np
import pytest

import procs
from thermal_attitude.model import spacecraft as SC
from thermal_attitude.model.beam import CantileverModes
from thermal_attitude.model.spacecraft import stations as ST

CONFIG = procs.REPO_ROOT / "config"
STEPS = 700


def _params(name: str) -> dict:
    _, base = SC.load_yaml(CONFIG / name)
    return SC.validate({"initial.omega": [0.001, 0.002, 0.0005]}, base=base)


def _by_hand(model, z) -> dict[str, float]:
    """Eq 14 + 17 of state z at every station, per appendage and direction, evaluated from the state slices."""
    lay, out = model.layout, {}
    q, dT = z[lay.q], z[lay.dT]
    for i, g in enumerate(model.appendages):
        modes = CantileverModes.solve(g.app.L, g.app.rhoA, g.app.EI, g.app.m_tip, g.app.N)
        for j, d in enumerate(range(lay.dirs[i].start, lay.dirs[i].stop)):
            suffix = "" if g.n_dir == 1 else f"_{j + 1}"
            for f in ST.STATION_FRACTIONS:
                x = f * g.app.L
                qs = -model.c_M[d] * dT[d] * x**2 / (2.0 * g.app.EI)
                modal = q[lay.modes[d]] @ modes.phi(np.array([x]))[:, 0]
                out[f"{g.name}.{ST.station_name(f)}{suffix}"] = qs + modal
    return out


@pytest.mark.parametrize("config", ["two_wing.yaml", "wings_and_boom.yaml", "boom_3axis.yaml"])
def test_station_deflections_are_eq14_plus_the_modes(config):
    p = _params(config)
    plant = SC.SpacecraftPlant(p)
    plant.set_illumination(1.0)
    plant.step(STEPS)
    expected = _by_hand(plant.model, plant.z)
    out = SC.simulate(p, duration=STEPS * p["sim.dt"])
    assert set(expected) == set(ST.station_column_names(plant.model)) <= set(out)
    tip = max(abs(v) for v in expected.values())
    assert tip > 1e-3
    for name, value in expected.items():
        assert out[name][STEPS] == pytest.approx(value, rel=1e-9, abs=1e-12 * tip), name
    for g in plant.model.appendages:  # the tip station is the tip deflection along each direction
        tip_B = plant.tip(g.name)
        for j, b in enumerate(g.directions):
            suffix = "" if g.n_dir == 1 else f"_{j + 1}"
            assert expected[f"{g.name}.v_L{suffix}"] == pytest.approx(float(tip_B @ b), rel=1e-9, abs=1e-15)


def test_the_quasistatic_part_is_the_eq14_parabola():
    """Without modal motion (q = 0) each station reads −c_M ΔT x²/(2EI): v(x)/v(L) = x²/L² exactly."""
    model = SC.build_model(_params("two_wing.yaml"))
    z = np.zeros(model.n_state)
    z[model.layout.dT] = 7.0
    cols = ST.station_columns(model, z[None])
    for g in model.appendages:
        v_L = cols[f"{g.name}.v_L"][0]
        assert v_L == pytest.approx(-model.c_M[model.layout.dirs[0].start] * 7.0 * g.app.L**2 / (2 * g.app.EI))
        for f in ST.STATION_FRACTIONS:
            assert cols[f"{g.name}.{ST.station_name(f)}"][0] == pytest.approx(f**2 * v_L, rel=1e-12)


def test_the_planar_boom_reduces_to_the_planar_engines_stations():
    from thermal_attitude.model import params as P
    from thermal_attitude.model.planar.presets import BOOM
    from thermal_attitude.model.planar.simulate import simulate

    planar = simulate(P.validate(dict(BOOM)), duration=5.0)
    _, base = SC.load_yaml(CONFIG / "boom_3axis.yaml")  # the paper's boom, sun fixed in B: one heated direction
    out = SC.simulate(SC.validate({}, base=base), duration=5.0)
    for f in (0.25, 0.5, 0.75):
        heated = max(("_1", "_2"), key=lambda s: np.abs(out[f"boom.v_{f:g}L{s}"]).max())
        v = planar[f"v_{f:g}L"]
        np.testing.assert_allclose(np.abs(out[f"boom.v_{f:g}L{heated}"]), np.abs(v), rtol=1e-6,
                                   atol=1e-9 * np.abs(v).max())
