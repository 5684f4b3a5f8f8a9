"""Checks 4 and 5: sun incidence on panels and booms, and the cancellation of symmetric wings.

Expected values come from the planar thermal models (Eq 23 for the boom, Eq 26–27 solved by brentq for the
panel) and from Eq 1 for the lag, not from the engine's incidence kernel (Newton's method for the panel).
"""

import math

import numpy as np
import pytest

from thermal_attitude.model.planar.presets import BOOM, SOLAR_PANEL, thermal_model
from thermal_attitude.model.spacecraft import SpacecraftPlant, build_model, config, simulate

S60, C60 = math.sin(math.radians(60.0)), math.cos(math.radians(60.0))


def single(kind: str, J=(1000.0, 1000.0, 1250.0), **sun) -> dict:
    """One appendage along +B1 at 1 m, bending along +B2 (and B3 for a boom), with the paper's properties."""
    preset = BOOM if kind == "boom" else SOLAR_PANEL
    g = "appendages.a."
    values = {"hub.J_hub": [J[0], 0.0, 0.0, 0.0, J[1], 0.0, 0.0, 0.0, J[2]], "appendages.names": ["a"],
              g + "kind": kind, g + "root": [1.0, 0.0, 0.0], g + "axis": [1.0, 0.0, 0.0],
              g + "normal": [0.0, 1.0, 0.0]}
    for k, v in preset.items():
        if k.startswith("appendage."):
            values[g + k.split(".", 1)[1]] = v
        elif k.startswith("thermal."):
            values[g + k] = v
    values.update({f"sun.{k}": v for k, v in sun.items()})
    return config.validate(values)


def planar_thermal(kind: str):
    p = dict(BOOM if kind == "boom" else SOLAR_PANEL, **{"thermal.S0": 1367.0})
    return thermal_model(p)


@pytest.mark.parametrize("behind", [False, True])
def test_panel_at_60_degrees_sees_cos_60(behind):
    sign = -1.0 if behind else 1.0
    p = single("panel", frame="body", direction=[S60, sign * C60, 0.0])
    plant = SpacecraftPlant(p)
    plant.set_illumination(1.0)
    expected = planar_thermal("panel").dT_steady(1367.0 * C60)
    plant.step(3000)  # 30 s = 15 τ
    out = plant.outputs()
    assert out["a.S"] == pytest.approx(1367.0 * C60, rel=1e-14)
    tau = planar_thermal("panel").tau
    assert out["a.dT"] == pytest.approx(sign * expected * (1.0 - math.exp(-30.0 / tau)), rel=1e-12)
    assert np.sign(out["a.tip_y"]) == -sign  # bends away from the sun
    full = planar_thermal("panel").dT_steady(1367.0)
    assert expected < 0.6 * full  # Eq 26–27 are nonlinear in S: not simply half of the full-sun value


def test_incidence_follows_the_attitude():
    """Sun fixed in N, spacecraft turned 30° about B3: the panel sees the body-frame angle s_B = C(q)ᵀ s_N."""
    half = math.radians(15.0)
    s_B = np.array([S60, C60, 0.0])
    c, s = math.cos(math.radians(30.0)), math.sin(math.radians(30.0))
    s_N = np.array([c * s_B[0] - s * s_B[1], s * s_B[0] + c * s_B[1], 0.0])
    p = config.validate({"initial.quaternion": [math.cos(half), 0.0, 0.0, math.sin(half)],
                         "sun.direction": s_N.tolist()}, base=single("panel", frame="inertial"))
    plant = SpacecraftPlant(p)
    plant.set_illumination(1.0)
    assert plant.outputs()["a.S"] == pytest.approx(1367.0 * C60, rel=1e-12)
    plant.set_sun_vector(s_B)  # now in N: 30° further round, C(q)ᵀ s = B1, edge-on to the panel
    assert abs(plant.outputs()["a.S"]) <= 1e-12 * 1367.0


@pytest.mark.parametrize("J", [(1000.0, 1250.0, 1250.0), (1000.0, 1000.0, 1250.0)])
def test_boom_at_60_degrees_sees_sin_60_and_bends_in_the_sun_plane(J):
    psi = math.radians(30.0)  # the sun's perpendicular component, 30° from b_1 = B2 towards b_2 = B3
    s_B = [C60, S60 * math.cos(psi), S60 * math.sin(psi)]
    p = single("boom", J=J, frame="body", direction=s_B)
    out = simulate(p, duration=200.0, dt=0.01)
    th = planar_thermal("boom")
    assert np.allclose(out["a.S"], 1367.0 * S60, rtol=1e-14)
    lag = th.dT_steady(1367.0 * S60) * (1.0 - np.exp(-out["t"] / th.tau))
    scale = th.dT_steady(1367.0 * S60)
    assert np.max(np.abs(out["a.dT_1"] - lag * math.cos(psi))) <= 1e-12 * scale  # Eq 1, component along b_1
    assert np.max(np.abs(out["a.dT_2"] - lag * math.sin(psi))) <= 1e-12 * scale
    tip = np.column_stack([out[f"a.tip_{c}"] for c in "xyz"])
    normal_to_plane = np.cross([1.0, 0.0, 0.0], s_B)
    normal_to_plane /= np.linalg.norm(normal_to_plane)
    perp = np.array(s_B) - C60 * np.array([1.0, 0.0, 0.0])
    away = -(tip @ perp) / np.linalg.norm(perp)
    assert np.all(away[1:] > 0.0)  # bends away from the sun
    out_of_plane = np.abs(tip @ normal_to_plane)
    if J[1] == J[2]:  # axisymmetric about the boom: both directions have the same dynamics, the plane is exact
        assert np.max(out_of_plane) <= 1e-12 * np.max(away)
    else:  # the two directions couple to different hub inertias: only the quasistatic part is in the plane
        assert 1e-6 * np.max(away) < np.max(out_of_plane) < 0.05 * np.max(away)


def two_wings(direction) -> dict:
    _, p = config.load_yaml("config/two_wing.yaml")
    return config.validate({"appendages.wing_pos.normal": [0.0, 0.0, 1.0],
                            "appendages.wing_neg.normal": [0.0, 0.0, 1.0], "sun.direction": direction}, base=p)


@pytest.mark.parametrize("direction", [[0.0, 0.0, 1.0], [0.6, 0.0, 0.8]])
def test_symmetric_wings_cancel(direction):
    """Wings on ±B2 with the shared normal B3, the sun in their plane of mirror symmetry (B1–B3).

    Each wing bends along B3 at arms along ±B2, so its momentum and torque are along B1 only (r × n and a × n
    are ±B1): Ty and Tz vanish wing by wing, and the two B1 components are equal and opposite.  So T, ω and
    the attitude stay zero to round-off, while each wing's own torque on the hub is of order 1 N m.
    """
    out = simulate(two_wings(direction), duration=120.0, dt=0.01)
    h_pos, h_neg = out["wing_pos.hx"], out["wing_neg.hx"]
    wing_torque = np.max(np.abs(np.gradient(h_pos, out["t"])))
    assert wing_torque > 0.1
    for c in ("Tx", "Ty", "Tz"):
        assert np.max(np.abs(out[c])) <= 1e-12 * wing_torque, c
    assert np.max(np.abs(h_pos + h_neg)) <= 1e-12 * np.max(np.abs(h_pos))
    for c in ("wing_pos.hy", "wing_pos.hz", "wing_neg.hy", "wing_neg.hz"):
        assert np.max(np.abs(out[c])) == 0.0, c
    assert np.max(np.abs(out["qx"])) <= 1e-14 and np.max(np.abs(out["wx"])) <= 1e-15


def test_compiled_panel_equations_match_the_planar_root_finder():
    """Newton's method on Eq 26–27 (the stepping kernel's) against the planar model's brentq, 0 to 2 S0."""
    from thermal_attitude.model.spacecraft.incidence import dT_honeycomb
    from thermal_attitude.model.thermal.lag import SIGMA_SB

    th = planar_thermal("panel")
    for S in np.concatenate(([0.0, 1e-6], np.geomspace(1e-3, 2734.0, 40))):
        ours = dT_honeycomb(S, th.absorptivity, SIGMA_SB * th.emissivity, SIGMA_SB * th.emissivity_lower,
                            th.k / th.t_core)
        # the planar value is T_upper − T_lower: its rounding is a few ulp of T_upper, large at low flux
        rounding = 4.0 * np.finfo(float).eps * th.face_temperatures(S)[0]
        assert ours == pytest.approx(th.dT_steady(S), rel=1e-12, abs=rounding), S


def test_sun_along_a_boom_or_edge_on_to_a_panel_heats_neither():
    """The degenerate incidences: no perpendicular component (boom) and grazing sun (panel) give S = 0, ΔT = 0."""
    panel = {f"appendages.panel.{k}": v for k, v in SOLAR_PANEL.items() if k.startswith("thermal.")}
    model = build_model(config.validate({
        "appendages.names": ["boom", "panel"], "appendages.panel.kind": "panel",
        "appendages.panel.root": [0.0, 1.0, 0.0], "appendages.panel.axis": [0.0, 1.0, 0.0],
        "appendages.panel.normal": [0.0, 0.0, 1.0], **panel}))  # the boom keeps the defaults: the paper's boom
    target, S = model.table.targets(np.array([1.0, 0.0, 0.0]), 1.0, 1367.0)  # along the boom, in the panel plane
    assert np.array_equal(target, np.zeros(3)) and np.array_equal(S, np.zeros(2))
    target, S = model.table.targets(np.array([0.0, 0.0, -1.0]), 0.5, 1367.0)  # behind the panel, across the boom
    assert target[2] == pytest.approx(-planar_thermal("panel").dT_steady(0.5 * 1367.0), rel=1e-12)
    assert target[0] == 0.0 and target[1] == pytest.approx(-planar_thermal("boom").dT_steady(0.5 * 1367.0))
    assert S == pytest.approx([0.5 * 1367.0, 0.5 * 1367.0])
