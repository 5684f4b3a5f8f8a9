"""The 3-axis plant as the runtime steps it: :class:`SpacecraftPlant` with the shared sun inputs.

Its setters: those of :class:`~.sunlit.Sunlit` (``set_sun_flux``,
``set_illumination``, ``set_eclipse``, ``set_sunlight``; the flux in use is
ν S0), ``set_torque(u)`` (3 components, N m, in B) and ``set_sun_vector(s)``
(towards the sun, in N, or in B when the config fixes the sun there).
``outputs``, ``peek`` and ``samples_ahead`` are :class:`~.sunlit.Sunlit`'s,
over the engine's (:meth:`SpacecraftPlant.samples_ahead`).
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

    def max_ahead(self, n: int) -> int:
        """How many samples n steps apart :meth:`samples_ahead` gives at once."""
        return self.engine.max_ahead(n)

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
