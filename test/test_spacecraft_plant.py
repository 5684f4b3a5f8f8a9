"""The stepping 3-axis plant: same trajectory as the batch run, held inputs, setters, resets, shapes."""

import math

import numpy as np
import pytest

from thermal_attitude.model.spacecraft import SpacecraftPlant, config, simulate


@pytest.fixture(scope="module")
def params():
    _, p = config.load_yaml("config/wings_and_boom.yaml")
    return config.validate({"initial.omega": [0.002, -0.001, 0.003], "sim.dt": 0.02}, base=p)


def test_stepping_reproduces_the_batch_run_with_changing_inputs(params):
    """Torque and illumination changed between steps, the sun vector turned: stepping == batch.

    The same compiled step runs both; the outputs differ only by the rounding of one-row against many-row
    matrix products (and the plant's renormalisation of the sun vector).
    """
    dt, K = 0.02, 500
    t = np.arange(K + 1) * dt
    nu = np.where(t < 3.0, 0.0, np.where(t < 7.0, 1.0, 0.4))
    torque = np.column_stack((0.1 * np.sin(t), 0.05 * np.ones_like(t), -0.2 * (t > 5.0)))
    ang = 0.05 * t
    sun = np.column_stack((np.cos(ang) * 0.6, np.sin(ang) * 0.6, np.full_like(t, 0.8)))
    batch = simulate(params, duration=K * dt, illumination=lambda _t: nu, torque=lambda _t: torque,
                     sun=lambda _t: sun)
    plant = SpacecraftPlant(params)
    rows = []
    for k in range(K + 1):
        plant.set_illumination(nu[k])
        plant.set_torque(torque[k])
        plant.set_sun_vector(sun[k])
        rows.append(plant.outputs())
        plant.step()
    for name in batch:
        stepped = np.array([r[name] for r in rows])
        scale = max(np.max(np.abs(batch[name])), 1e-300)
        assert np.max(np.abs(stepped - batch[name])) <= 1e-12 * scale, name
    assert plant.k == K + 1 and plant.t == pytest.approx((K + 1) * dt)
    assert np.max(np.abs(batch["mag_boom.dT_2"])) > 0.0 and np.max(np.abs(batch["ux"])) > 0.0


def test_flux_and_illumination_setters(params):
    plant = SpacecraftPlant(params)
    plant.set_flux(1367.0 * 0.25)
    assert plant.illumination == pytest.approx(0.25)
    for bad in (-1.0, math.nan, math.inf):
        with pytest.raises(ValueError, match="flux"):
            plant.set_flux(bad)
    for bad in (-0.1, 1.5, math.nan):
        with pytest.raises(ValueError, match="illumination"):
            plant.set_illumination(bad)
    for bad in ([0.0, 0.0, 0.0], [1.0, math.nan, 0.0], [1.0, 0.0]):
        with pytest.raises(ValueError, match="sun vector"):
            plant.set_sun_vector(bad)
    with pytest.raises(ValueError, match="control torque"):
        plant.set_torque([0.0, math.inf, 0.0])
    assert plant.illumination == pytest.approx(0.25)  # rejected inputs leave the held ones alone
    plant.set_sun_vector([0.0, 0.0, 3.0])
    assert np.array_equal(plant.sun_vector, [0.0, 0.0, 1.0])


def test_reset_and_shape(params):
    plant = SpacecraftPlant(params)
    plant.set_illumination(1.0)
    plant.step(200)
    first = plant.outputs()
    x = np.linspace(0.0, 7.5, 6)
    shape = plant.shape("wing_pos", x)
    assert shape.shape == (6, 3) and np.allclose(shape[0], 0.0, rtol=0, atol=1e-15)  # clamped root
    assert np.allclose(shape[-1], plant.tip("wing_pos"), rtol=0, atol=1e-15)
    assert np.allclose(plant.tip("wing_pos"), [first[f"wing_pos.tip_{c}"] for c in "xyz"], rtol=0, atol=1e-15)
    n = np.array(params["appendages.wing_pos.normal"])
    assert np.allclose(np.cross(shape, n), 0.0, atol=1e-15)  # a panel deflects along its normal only
    plant.reset()
    assert plant.k == 0 and plant.illumination == 0.0
    again = plant.outputs()
    assert again["wx"] == pytest.approx(params["initial.omega"][0], rel=1e-12) and again["wing_pos.dT"] == 0.0
    with pytest.raises(KeyError, match="no appendage named 'nope'"):
        plant.shape("nope", x)
