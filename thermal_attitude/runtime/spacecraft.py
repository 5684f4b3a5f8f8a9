"""The 3-axis plant as the runtime steps it: :class:`SpacecraftPlant` with the shared sun inputs.

Its setters: those of :class:`~.sunlit.Sunlit` (``set_sun_flux``,
``set_illumination``, ``set_eclipse``, ``set_sunlight``; the flux in use is
ν S0), ``set_torque(u)`` (3 components, N m, in B) and ``set_sun_vector(s)``
(towards the sun, in N, or in B when the config fixes the sun there).
``samples_ahead``, ``peek`` and ``max_ahead`` are those of the planar
runtime plant (:class:`~.planar.PlanarPlant`), from the engine's
(:meth:`SpacecraftPlant.samples_ahead`).
"""

from __future__ import annotations

from collections.abc import Iterator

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

    def samples_ahead(self, n: int, count: int) -> Iterator[dict]:
        """The outputs n, 2n, … count·n steps ahead (:meth:`SpacecraftPlant.samples_ahead`), as :meth:`outputs`.

        The plant stands at each sample as it is yielded; stop iterating to stay at the last one.  Bad n or
        count: ValueError at the call.
        """
        return self._in_sim_time(self.engine.samples_ahead(n, count), self.t0, self.S, self.t_S)

    @staticmethod
    def _in_sim_time(samples: Iterator[dict], t0: float, S: float, t_S: float) -> Iterator[dict]:
        for out in samples:
            out["t"] += t0
            out["S"], out["t_S"] = S, t_S
            yield out

    def peek(self, n: int) -> dict:
        """The outputs n steps on (:meth:`SpacecraftPlant.peek`), as :meth:`outputs`; the plant not moved."""
        out = self.engine.peek(n)
        out["t"] += self.t0
        out["S"], out["t_S"] = self.S, self.t_S
        return out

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
