"""The planar plant as the runtime steps it: the model's :class:`Plant` plus the sun inputs that set its flux.

The runtime holds any object with ``reset()``, ``t``, ``dt``, ``step(n)``,
``outputs()`` (a dict), ``start_at(t)`` (continue sim time from t after a
model rebuild) and input setters taking one value each.  :class:`PlanarPlant`
gives the planar engine that form.  Its inputs:

* ``set_sun_flux(S)``: the source flux, W/m²;
* ``set_illumination(x)``: the source flux as x × thermal.S0;
* ``set_eclipse(flag)``: true holds the flux in use at 0, whatever the source;
* ``set_sunlight(on)``: source flux thermal.S0 (or 0) and eclipse off;
* ``set_torque(u)``: the external hub torque, N m.

The flux in use is 0 in eclipse, else the source flux; ``outputs()["t_S"]``
is the sim time at which it took its current value.
"""

from __future__ import annotations

from ..model.plant import Plant


class PlanarPlant:
    """A :class:`Plant` with source flux, illumination and eclipse inputs (see the module docstring)."""

    def __init__(self, plant: Plant):
        self.plant = plant
        self.S0 = float(plant.params["thermal.S0"])
        self.reset()

    @property
    def dt(self) -> float:
        """Physics step, s."""
        return self.plant.dt

    @property
    def t(self) -> float:
        """Sim time, s."""
        return self.t0 + self.plant.t

    def reset(self) -> None:
        """Rest state, t = 0, dark, no torque."""
        self.plant.reset()
        self.t0 = self.t_S = 0.0
        self.S_src, self.eclipse = 0.0, False

    def start_at(self, t: float) -> None:
        """Sim time continues from ``t`` (this plant replaces another at that instant)."""
        self.t0 = self.t_S = float(t) - self.plant.t

    def step(self, n: int = 1) -> None:
        """Advance n physics steps with the held inputs."""
        self.plant.step(n)

    def outputs(self) -> dict:
        """The model's outputs at the current time (:meth:`Plant.outputs`), t in sim time, and t_S."""
        out = self.plant.outputs()
        out["t"], out["t_S"] = self.t, self.t_S
        return out

    def set_sun_flux(self, S: float) -> None:
        """Source flux S, W/m²."""
        self.S_src = float(S)
        self._update_flux()

    def set_illumination(self, x: float) -> None:
        """Source flux x × thermal.S0."""
        self.S_src = self.S0 * float(x)
        self._update_flux()

    def set_eclipse(self, eclipse: bool) -> None:
        """True holds the flux in use at 0."""
        self.eclipse = bool(eclipse)
        self._update_flux()

    def set_sunlight(self, on: bool) -> None:
        """Source flux thermal.S0 (on) or 0, eclipse off."""
        self.S_src, self.eclipse = (self.S0 if on else 0.0), False
        self._update_flux()

    def set_torque(self, u: float) -> None:
        """External hub torque u, N m."""
        self.plant.set_torque(u)

    @property
    def torque(self) -> float:
        """The torque in use, N m."""
        return self.plant.u

    def _update_flux(self) -> None:
        S = 0.0 if self.eclipse else self.S_src
        if S != self.plant.S:
            self.plant.set_flux(S)
            self.t_S = self.t
