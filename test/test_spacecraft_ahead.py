"""Samples ahead: ``samples_ahead(n, count)`` and ``peek(n)`` of the 3-axis plant against stepping it.

The burst runs the same compiled step as ``step(n)``, so every sample, and the state the plant stands at, equals
the stepped one bit for bit.  With a finite-difference appendage the plant steps boundary by boundary; its
samples ahead go through ``step`` and ``outputs``, and ``peek`` must leave the FD temperatures as they were.
"""

import numpy as np
import pytest

from thermal_attitude.model.spacecraft import SpacecraftPlant, config
from thermal_attitude.model.spacecraft.plant import MAX_AHEAD
from thermal_attitude.runtime.spacecraft import SpacecraftRuntimePlant


def tumbling(**extra) -> dict:
    """wings_and_boom.yaml tumbling with the sun fixed in N (the incidence follows the attitude)."""
    _, p = config.load_yaml("config/wings_and_boom.yaml")
    return config.validate({"initial.omega": [0.002, -0.001, 0.003], "sun.direction": [0.6, 0.0, 0.8], **extra},
                           base=p)


LAG = tumbling()
FD = tumbling(**{"appendages.mag_boom.thermal.model": "boom_tube_fd"})


def lit(p: dict, steps: int = 30) -> SpacecraftPlant:
    """A plant some steps into a partial sun with a torque held: modes, ΔT and rate all moving."""
    plant = SpacecraftPlant(p)
    plant.set_illumination(0.7)
    plant.set_torque([0.02, -0.01, 0.03])
    plant.step(steps)
    return plant


def same_state(a: SpacecraftPlant, b: SpacecraftPlant) -> bool:
    za, qa, wa = a.state()
    zb, qb, wb = b.state()
    return a.k == b.k and np.array_equal(za, zb) and np.array_equal(qa, qb) and np.array_equal(wa, wb)


@pytest.mark.parametrize("p", [LAG, FD], ids=["lag", "fd"])
@pytest.mark.parametrize("n", [1, 7])
def test_samples_ahead_equal_stepping_bit_for_bit(p, n):
    """count samples n steps apart (with FD: across thermal boundaries every 88 steps) == step(n) + outputs()."""
    count = 30
    ahead, stepped = lit(p), lit(p)
    rows = []
    for out in ahead.samples_ahead(n, count):
        stepped.step(n)
        assert out == stepped.outputs()  # every column, exactly
        assert same_state(ahead, stepped)  # the plant stands at each sample as it is yielded
        rows.append(out)
    assert len(rows) == count and ahead.k == 30 + n * count
    assert [r["t"] for r in rows] == [(30 + n * j) * ahead.dt for j in range(1, count + 1)]
    assert all(r["ux"] == 0.02 and r["uz"] == 0.03 for r in rows)  # the inputs held throughout
    assert rows[0]["wing_pos.dT"] != rows[-1]["wing_pos.dT"] and rows[0]["qx"] != rows[-1]["qx"]
    if p is FD:
        assert rows[0]["mag_boom.dT_1"] != rows[-1]["mag_boom.dT_1"]


@pytest.mark.parametrize("p", [LAG, FD], ids=["lag", "fd"])
def test_stopping_early_leaves_the_plant_at_the_last_sample(p):
    plant, ref = lit(p), lit(p)
    it = plant.samples_ahead(5, 40)
    for _ in range(3):
        last = next(it)
    it.close()
    ref.step(15)
    assert same_state(plant, ref) and last == ref.outputs() == plant.outputs()
    plant.step(100)  # and it steps on from there as the stepped plant does
    ref.step(100)
    assert same_state(plant, ref)


@pytest.mark.parametrize("p", [LAG, FD], ids=["lag", "fd"])
@pytest.mark.parametrize("n", [1, 10, 200])
def test_peek_does_not_move_the_plant_and_step_reaches_it(p, n):
    """peek(n) == outputs after step(n), the plant unmoved (FD: its temperatures too, over several boundaries)."""
    plant, ref = lit(p), lit(p)
    seen = plant.peek(n)
    assert same_state(plant, ref) and plant.outputs() == ref.outputs()
    if p is FD:
        assert all(np.array_equal(a.T, b.T) for a, b in zip(plant.drive.steppers, ref.drive.steppers, strict=True))
    ref.step(n)
    assert seen == ref.outputs()
    plant.step(n)
    assert same_state(plant, ref) and plant.outputs() == seen
    assert plant.peek(0) == plant.outputs()


def test_peek_after_an_input_uses_it():
    """An input set before peek acts over the peeked steps, as it does over step."""
    plant, ref = lit(LAG), lit(LAG)
    for x in (plant, ref):
        x.set_torque([0.0, 0.5, 0.0])
        x.set_sun_vector([0.0, 1.0, 0.0])
    seen = plant.peek(25)
    ref.step(25)
    assert seen == ref.outputs() and seen["uy"] == 0.5


def test_max_ahead_and_bad_arguments():
    plant = lit(LAG)
    assert plant.max_ahead(1) == plant.max_ahead(50) == MAX_AHEAD >= 64
    assert plant.max_ahead(0) == 0
    assert list(plant.samples_ahead(3, 0)) == [] and plant.k == 30
    for n, count in ((0, 5), (-1, 5), (1, -1), (1, MAX_AHEAD + 1)):
        with pytest.raises(ValueError, match="samples ahead"):
            plant.samples_ahead(n, count)  # refused at the call, before any iteration
    with pytest.raises(ValueError, match="peek"):
        plant.peek(-1)
    assert plant.k == 30
    assert len(list(plant.samples_ahead(1, MAX_AHEAD))) == MAX_AHEAD and plant.k == 30 + MAX_AHEAD


@pytest.mark.parametrize("p", [LAG, FD], ids=["lag", "fd"])
def test_runtime_plant_ahead_keeps_sim_time_and_the_flux(p):
    """The runtime wrapper: t in sim time after start_at, S and t_S of the flux in use, as its outputs()."""
    ahead, stepped = (SpacecraftRuntimePlant(SpacecraftPlant(p)) for _ in range(2))
    for rt in (ahead, stepped):
        rt.start_at(12.5)
        rt.set_illumination(0.5)
        rt.set_torque([0.0, 0.0, 0.01])
        rt.step(3)
    assert ahead.max_ahead(10) == MAX_AHEAD
    with pytest.raises(ValueError, match="samples ahead"):
        ahead.samples_ahead(0, 3)
    seen = ahead.peek(10)
    assert seen["t"] == pytest.approx(12.5 + 0.13, abs=1e-12) and seen["S"] == 0.5 * ahead.S0 and seen["t_S"] == 12.5
    rows = list(ahead.samples_ahead(10, 4))
    stepped.step(10)
    assert rows[0] == seen == stepped.outputs()
    for row in rows[1:]:
        stepped.step(10)
        assert row == stepped.outputs()
    assert ahead.outputs() == rows[-1] and ahead.t == stepped.t
