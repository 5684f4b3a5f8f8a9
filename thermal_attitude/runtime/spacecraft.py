"""The 3-axis plant as the runtime steps it: :class:`SpacecraftPlant` with the shared sun inputs.

Its setters: those of :class:`~.sunlit.Sunlit` (``set_sun_flux``,
``set_illumination``, ``set_eclipse``, ``set_sunlight``; the flux in use is
ν S0), ``set_torque(u)`` (3 components, N m, in B) and ``set_sun_vector(s)``
(towards the sun, in N, or in B when the config fixes the sun there).
"""

from __future__ import annotations

import numpy as np

from ..model.spacecraft.plant import SpacecraftPlant
from .sunlit import Sunlit


class SpacecraftRuntimePlant(Sunlit):
    """A :class:`SpacecraftPlant` with flux, illumination, eclipse, torque and sun-direction inputs."""

    def __init__(self, plant: SpacecraftPlant):
        super().__init__(plant, plant.S0)

    @property
    def plant(self) -> SpacecraftPlant:
        """The 3-axis engine."""
        return self.engine

    @property
    def names(self) -> tuple[str, ...]:
        """The appendages, in order."""
        return self.engine.names

    def outputs(self) -> dict:
        """The engine's output columns at the current time, t in sim time, the flux in use S and t_S."""
        out = self.engine.outputs()
        out["t"], out["S"], out["t_S"] = self.t, self.S, self.t_S
        return out

    def set_torque(self, u) -> None:
        """Control torque u (3 components, N m, in B)."""
        self.engine.set_torque(u)

    def set_sun_vector(self, s) -> None:
        """Direction towards the sun (normalised), in N."""
        self.engine.set_sun_vector(s)

    @property
    def torque(self) -> np.ndarray:
        """The torque in use, N m (B)."""
        return self.engine.u
