"""The planar plant as the runtime steps it: the model's :class:`Plant` with the shared sun inputs.

Its setters: those of :class:`~.sunlit.Sunlit` (``set_sun_flux``,
``set_illumination``, ``set_eclipse``, ``set_sunlight``) and
``set_torque(u)``, the external hub torque about B3, N m.
``outputs()["t_S"]`` is the sim time at which the flux in use took its value.
"""

from __future__ import annotations

import numpy as np

from ..model.planar.plant import Plant
from .sunlit import Sunlit


class PlanarPlant(Sunlit):
    """A :class:`Plant` with source flux, illumination, eclipse and torque inputs."""

    def __init__(self, plant: Plant):
        super().__init__(plant, plant.params["thermal.S0"])

    @property
    def plant(self) -> Plant:
        """The planar engine."""
        return self.engine

    def max_ahead(self, n: int) -> int:
        """How many samples n steps apart :meth:`samples_ahead` gives at once."""
        return self.plant.max_ahead // n

    def set_torque(self, u: float) -> None:
        """External hub torque u, N m."""
        self.engine.set_torque(u)

    @property
    def torque(self) -> float:
        """The torque in use, N m."""
        return self.engine.u


def publish_every(values: dict) -> int:
    """Physics steps per telemetry sample, 1/(node.publish_rate sim.dt); ValueError unless a whole number ≥ 1."""
    rate, dt = values["node.publish_rate"], values["sim.dt"]
    ratio = 1.0 / (rate * dt)
    n = round(ratio)
    if n < 1 or abs(ratio - n) > 1e-9 * ratio:
        raise ValueError(
            f"node.publish_rate = {rate:g} Hz with sim.dt = {dt:g} s gives {ratio:.6g} steps per sample;"
            " 1/(publish_rate * dt) must be a whole number >= 1"
        )
    return n


def build_plant(values: dict) -> PlanarPlant:
    """The plant for a validated set; ValueError if it cannot be built or its propagator is not finite."""
    try:
        plant = Plant(values)
    except (ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
        raise ValueError(f"cannot build the model: {exc}") from None
    if not (np.all(np.isfinite(plant.propagator.Phi)) and np.all(np.isfinite(plant.propagator.Gamma))):
        raise ValueError("cannot build the model: the discrete propagator is not finite for these parameters")
    return PlanarPlant(plant)


def model_summary(plant: PlanarPlant) -> str:
    """I_sc (Eq 9) and the coupled and fixed-base fundamental frequencies, for sizing gains."""
    m = plant.plant.model
    return (f"I_sc = {m.I_sc:.6g} kg m^2, coupled (free hub) frequency {m.f_system:.6g} Hz,"
            f" fixed-base frequency {m.f_fixed_base:.6g} Hz, tau = {m.tau:.6g} s")
