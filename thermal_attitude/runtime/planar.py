"""The planar plant as the runtime steps it: the model's :class:`Plant` with the shared sun inputs.

Its setters: those of :class:`~.sunlit.Sunlit` (``set_sun_flux``,
``set_illumination``, ``set_eclipse``, ``set_sunlight``) and
``set_torque(u)``, the external hub torque about B3, N m.
``outputs()["t_S"]`` is the sim time at which the flux in use took its value.
"""

from __future__ import annotations

from ..model.plant import Plant
from .sunlit import Sunlit


class PlanarPlant(Sunlit):
    """A :class:`Plant` with source flux, illumination, eclipse and torque inputs."""

    def __init__(self, plant: Plant):
        super().__init__(plant, plant.params["thermal.S0"])

    @property
    def plant(self) -> Plant:
        """The planar engine."""
        return self.engine

    def outputs(self) -> dict:
        """The model's outputs at the current time (:meth:`Plant.outputs`), t in sim time, and t_S."""
        out = self.engine.outputs()
        out["t"], out["t_S"] = self.t, self.t_S
        return out

    def set_torque(self, u: float) -> None:
        """External hub torque u, N m."""
        self.engine.set_torque(u)

    @property
    def torque(self) -> float:
        """The torque in use, N m."""
        return self.engine.u
