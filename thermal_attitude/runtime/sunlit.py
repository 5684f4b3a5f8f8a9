"""The sun inputs every engine shares: source flux, illumination, eclipse and sunlight, combined into one flux.

The runtime holds any plant object with ``reset()``, ``t``, ``dt``,
``step(n)``, ``outputs()`` (a dict), ``start_at(t)`` (continue sim time from
t after a model rebuild) and input setters taking one value each.
:class:`Sunlit` gives an engine (anything with ``reset()``, ``t`` = k dt,
``dt``, ``step(n)`` and ``set_flux(S)``) the sun setters the plant topics feed:

* ``set_sun_flux(S)``: the source flux, W/m²;
* ``set_illumination(x)``: the source flux as x × S0;
* ``set_eclipse(flag)``: true holds the flux in use at 0, whatever the source;
* ``set_sunlight(on)``: source flux S0 (or 0) and eclipse off.

The flux in use is 0 in eclipse, else the source flux; ``t_S`` is the sim
time at which it took its current value.  Subclasses add the engine's own
setters (torque, sun direction).  ``outputs()``, ``peek(n)`` and
``samples_ahead(n, count)`` pass the engine's on with t in sim time, the flux in
use S and t_S.
"""

from __future__ import annotations

from collections.abc import Iterator


class Sunlit:
    """An engine with the shared sun inputs and a sim-time origin (see the module docstring)."""

    RESET_STATE = "rest state, dark"
    """What :meth:`reset` restores besides t = 0 and no torque (the ``~/reset`` reply)."""

    def __init__(self, engine, S0: float):
        self.engine = engine
        self.S0 = float(S0)
        self.reset()

    @property
    def dt(self) -> float:
        """Physics step, s."""
        return self.engine.dt

    @property
    def t(self) -> float:
        """Sim time, s."""
        return self.t0 + self.engine.t

    def reset(self) -> None:
        """Rest state, t = 0, dark, no torque."""
        self.engine.reset()
        self.t0 = self.t_S = 0.0
        self.S_src = self.S = 0.0
        self.eclipse = False

    def start_at(self, t: float) -> None:
        """Sim time continues from ``t`` (this plant replaces another at that instant)."""
        self.t0 = self.t_S = float(t) - self.engine.t

    def step(self, n: int = 1) -> None:
        """Advance n physics steps with the held inputs."""
        self.engine.step(n)

    def set_sun_flux(self, S: float) -> None:
        """Source flux S, W/m²."""
        self.S_src = float(S)
        self._update_flux()

    def set_illumination(self, x: float) -> None:
        """Source flux x × S0."""
        self.S_src = self.S0 * float(x)
        self._update_flux()

    def set_eclipse(self, eclipse: bool) -> None:
        """True holds the flux in use at 0."""
        self.eclipse = bool(eclipse)
        self._update_flux()

    def set_sunlight(self, on: bool) -> None:
        """Source flux S0 (on) or 0, eclipse off."""
        self.S_src, self.eclipse = (self.S0 if on else 0.0), False
        self._update_flux()

    def outputs(self) -> dict:
        """The engine's outputs at the current time, t in sim time, the flux in use S and t_S."""
        return self._in_sim_time(self.engine.outputs(), self.t0, self.S, self.t_S)

    def peek(self, n: int) -> dict:
        """The outputs n steps on with the held inputs (the engine's ``peek``), as :meth:`outputs`; not moved."""
        return self._in_sim_time(self.engine.peek(n), self.t0, self.S, self.t_S)

    def samples_ahead(self, n: int, count: int) -> Iterator[dict]:
        """The outputs n, 2n, … count·n steps ahead (the engine's ``samples_ahead``), as :meth:`outputs`.

        The plant stands at each sample as it is yielded; stop iterating to stay at the last one.
        """
        t0, S, t_S = self.t0, self.S, self.t_S
        return (self._in_sim_time(out, t0, S, t_S) for out in self.engine.samples_ahead(n, count))

    @staticmethod
    def _in_sim_time(out: dict, t0: float, S: float, t_S: float) -> dict:
        out["t"] += t0
        out["S"], out["t_S"] = S, t_S
        return out

    def _update_flux(self) -> None:
        S = 0.0 if self.eclipse else self.S_src
        if S != self.S:
            self.engine.set_flux(S)
            self.S, self.t_S = S, self.t
