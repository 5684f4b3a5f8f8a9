"""A run-time rebuild of the 3-axis runtime plant carries the slope-feedback lag states over (take_state).

The paper's boom on boom_3axis with the sun at 135° from the boom axis in B, in full sun for 30 s: the slope
lag states e (docs/flutter.md) are then far from zero.  The rebuilt plant must hold the same e where the modes are
unchanged, keep the quasistatic slope's states (the coefficient of x) where the modes change, and start them at
rest where the feedback is switched on.
"""

import numpy as np
import pytest

from procs import REPO_ROOT
from thermal_attitude.model import spacecraft
from thermal_attitude.runtime.spacecraft import SpacecraftRuntimePlant

SUN_135 = [-np.sqrt(0.5), np.sqrt(0.5), 0.0]


def _plant(values: dict) -> SpacecraftRuntimePlant:
    plant = SpacecraftRuntimePlant(spacecraft.SpacecraftPlant(values))
    plant.set_illumination(1.0)
    return plant


def _values(**changes) -> dict:
    _, values = spacecraft.load_yaml(REPO_ROOT / "config" / "boom_3axis.yaml")
    base = {**values, "sun.direction": SUN_135, "sun.frame": "body", "sim.dt": 0.05}
    return spacecraft.config.validate({**base, **{k.replace("__", "."): v for k, v in changes.items()}})


@pytest.fixture(scope="module")
def heated():
    plant = _plant(_values())
    plant.engine.step(600)  # 30 s
    return plant


def _e(plant) -> np.ndarray:
    return plant.engine.z[plant.engine.model.layout.e]


def test_unchanged_modes_keep_every_slope_lag_state(heated):
    e = _e(heated)
    assert e.size == 2 * (heated.engine.params["appendages.boom.N_modes"] + 1) and np.max(np.abs(e)) > 1e-3
    new = _plant(_values(appendages__boom__zeta=0.02))
    new.take_state(heated)
    assert np.array_equal(_e(new), e)


def test_changed_modes_keep_the_quasistatic_slope_and_restart_the_modal_lags(heated):
    N = heated.engine.params["appendages.boom.N_modes"]
    new = _plant(_values(appendages__boom__L=7.0))
    new.take_state(heated)
    e_old, e_new = _e(heated).reshape(2, N + 1), _e(new).reshape(2, N + 1)
    assert np.array_equal(e_new[:, N], e_old[:, N]) and np.max(np.abs(e_old[:, N])) > 0.0
    assert np.all(e_new[:, :N] == 0.0)


def test_slope_feedback_switched_on_starts_at_rest(heated):
    off = _plant(_values(appendages__boom__thermal__slope_feedback=False))
    off.engine.step(600)
    assert _e(off).size == 0
    on = _plant(_values())
    on.take_state(off)
    assert _e(on).size > 0 and np.all(_e(on) == 0.0)
    assert np.array_equal(on.engine.z[on.engine.model.layout.dT], off.engine.z[off.engine.model.layout.dT])
