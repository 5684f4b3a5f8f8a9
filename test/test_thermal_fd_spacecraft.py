"""The 3-axis engine with finite-difference thermal models per appendage, heated by their incident flux."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.optimize import fsolve

from thermal_attitude.model import params as P
from thermal_attitude.model.planar.presets import PRESETS
from thermal_attitude.model.planar.simulate import simulate as simulate_planar
from thermal_attitude.model.spacecraft import SpacecraftPlant, config, simulate

S0 = 1367.0
SIGMA = 5.670374419e-8
FD = {"boom": "boom_tube_fd", "panel": "honeycomb_panel_fd"}
PLANAR = {"boom": "boom", "panel": "solar_panel"}


def spacecraft(kind: str, sun=(0.0, 1.0, 0.0), **extra) -> dict:
    """One appendage along +B1 rooted at R_sc = 1 m, bending along B2, the sun fixed in B: the planar preset."""
    preset = PRESETS[PLANAR[kind]]
    group = {f"appendages.a.{k.split('.', 1)[1] if k.startswith('appendage.') else k}": v
             for k, v in preset.items() if not k.startswith("hub.")}
    group["appendages.a.thermal.model"] = FD[kind]
    return config.validate({"hub.J_hub": [1000.0, 0.0, 0.0, 0.0, 1000.0, 0.0, 0.0, 0.0, 1250.0],
                            "appendages.names": ["a"], **group, "appendages.a.kind": kind,
                            "appendages.a.root": [1.0, 0.0, 0.0], "appendages.a.axis": [1.0, 0.0, 0.0],
                            "appendages.a.normal": [0.0, 1.0, 0.0], "sun.frame": "body",
                            "sun.direction": list(sun), **extra})


def planar(kind: str) -> dict:
    return P.validate({"thermal.model": FD[kind]}, base=P.validate(PRESETS[PLANAR[kind]]))


@pytest.mark.parametrize("kind", ["boom", "panel"])
def test_planar_limit_with_fd_models(kind):
    """About a fixed axis the 3-axis engine with the FD model reproduces the planar FD run: ΔT at every sample
    (the engine's lag state is landed on the FD line), θ, θ̇, the tip and T_TID to the error of its held targets,
    exponential between samples where the planar first-order hold is linear (θ: 3e-8 boom, 2e-6 panel)."""
    duration = 300.0 if kind == "boom" else 60.0
    out = simulate(spacecraft(kind), duration=duration, dt=0.01)
    ref = simulate_planar(planar(kind), duration=duration, dt=0.01)
    dT = out["a.dT_1"] if kind == "boom" else out["a.dT"]
    assert np.max(np.abs(dT - ref["dT"])) < 1e-9 * np.max(np.abs(ref["dT"]))
    theta = 2.0 * np.arctan2(out["qz"], out["qw"])
    for ours, theirs, tol in ((theta, ref["theta"], 1e-5), (out["wz"], ref["theta_dot"], 1e-4),
                              (out["a.tip_y"], ref["tip"], 1e-5), (out["Tz"], ref["T_TID"], 1e-3)):
        assert np.max(np.abs(ours - theirs)) < tol * np.max(np.abs(theirs))
    assert np.max(np.abs(theta)) > 1e-3


def test_boom_lit_across_its_section_turns_the_gradient_with_the_sun():
    """Sun at 45° between b_1 and b_2 (fixed in B): the FD ring is the planar one turned by 4 of its 32 nodes,
    so (ΔT_1, ΔT_2) = ΔT_planar (cos 45°, sin 45°) to round-off."""
    c = math.sqrt(0.5)
    out = simulate(spacecraft("boom", sun=(0.0, c, c)), duration=120.0, dt=0.01)
    ref = simulate_planar(planar("boom"), duration=120.0, dt=0.01)
    scale = np.max(ref["dT"])
    assert np.max(np.abs(out["a.dT_1"] - c * ref["dT"])) < 1e-10 * scale
    assert np.max(np.abs(out["a.dT_2"] - c * ref["dT"])) < 1e-10 * scale
    assert_allclose(out["a.S"], S0, rtol=1e-12)


def test_panel_lit_from_behind_heats_its_lower_face():
    """Sun along −n: the lower face absorbs αS, each face keeps its emissivity; ΔT = T_upper − T_lower tends to
    the Eq 26–27 balance with the faces' roles exchanged (solved here by fsolve)."""
    a, eu, el, k, t = 0.79, 0.81, 0.86, 1.5, 9.525e-3

    def residual(T):
        Tu, Tl = T
        return [a * S0 - SIGMA * eu * Tu**4 - SIGMA * el * Tl**4, k * (Tl - Tu) / t - SIGMA * eu * Tu**4]

    Tu, Tl = fsolve(residual, [300.0, 305.0], xtol=1e-14)
    # 3000 s to the steady state at dt = 0.5 s: the final ΔT is the same to 1e-12 at dt = 0.05 s (10× the steps)
    out = simulate(spacecraft("panel", sun=(0.0, -1.0, 0.0), **{"sim.dt": 0.5}), duration=3000.0, dt=0.5)
    assert out["a.dT"][-1] < 0.0
    assert_allclose(out["a.dT"][-1], Tu - Tl, rtol=2e-3)
    theta = 2.0 * np.arctan2(out["qz"], out["qw"])
    assert theta[-1] < 0.0  # the bend, and so the pointing error, change sign with the heated face


def test_spacecraft_plant_steps_the_fd_model_like_the_batch_run():
    p = spacecraft("boom", **{"sun.frame": "inertial", "initial.omega": [0.02, 0.0, 0.0]})
    plant = SpacecraftPlant(p)
    m, K = plant.drive.m, 4 * plant.drive.m + 17
    nu = np.where(np.arange(K + 1) >= m + 5, 1.0, 0.0)  # sunrise between thermal boundaries
    batch = simulate(p, duration=K * 0.01, dt=0.01, illumination=lambda t: np.where(t >= (m + 5) * 0.01 - 1e-9,
                                                                                    1.0, 0.0))
    rows = []
    for k in range(K + 1):
        if nu[k] != plant.illumination:
            plant.set_illumination(nu[k])
        rows.append(plant.outputs())
        plant.step()
    for key in ("qx", "qz", "wx", "Tz", "a.dT_1", "a.dT_2", "a.tip_y", "a.tip_z"):
        ours = np.array([r[key] for r in rows])
        assert np.max(np.abs(ours - batch[key])) <= 1e-9 * np.max(np.abs(batch[key])), key
    assert np.max(np.abs(batch["a.dT_2"])) > 1e-3  # the spin turned the sun across the section
