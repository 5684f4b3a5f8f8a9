"""The sun inputs every engine shares: the config's sun schedule, source flux, illumination, eclipse and sunlight.

The runtime holds any plant object with ``reset()``, ``t``, ``dt``,
``step(n)``, ``outputs()`` (a dict), ``start_at(t)`` (continue sim time from
t after a model rebuild) and input setters taking one value each.
:class:`Sunlit` gives an engine (anything with ``reset()``, ``k`` and ``t`` =
k dt, ``dt``, ``params``, ``step(n)`` and ``set_flux(S)``) the sun setters the
plant topics feed:

* ``set_sun_flux(S)``: the source flux, W/m²;
* ``set_illumination(x)``: the source flux as x × S0;
* ``set_eclipse(flag)``: true holds the flux in use at 0, whatever the source;
* ``set_sunlight(on)``: source flux S0 (or 0) and eclipse off.

**The config's sun schedule.**  From t = 0 (and after every reset) the source
flux follows the ``sun.*`` history of the parameter set, exactly as the batch
run does: its value at t_k held over step k.  The first ``sun_flux`` or
``illumination`` input (or ``set_sunlight``) ends it: from then on the source
flux is the input's.  ``eclipse`` holds the flux in use at 0 whatever its
source, the schedule running on underneath.  :meth:`configure` takes a new
``sun.*`` history, which applies from that instant (while the schedule is in
use).  Each engine says how its schedule is written (:meth:`_history_of`: the
planar one in W/m², the 3-axis one as ν) and how it is applied
(:meth:`_update_flux`).

The flux in use is 0 in eclipse, else the source flux; ``t_S`` is the sim
time at which it took its current value.  Subclasses add the engine's own
setters (torque, sun direction).  ``outputs()``, ``peek(n)`` and
``samples_ahead(n, count)`` pass the engine's on with t in sim time, the flux in
use S and t_S; :meth:`max_ahead` keeps a burst within a stretch where the
schedule is constant.
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np

from ..model.flux import FluxSchedule

SCHEDULE_LOOKAHEAD = 64
"""Most samples ahead over which :meth:`Sunlit.max_ahead` checks that the sun schedule is constant."""


class Sunlit:
    """An engine with the shared sun inputs, the config's sun schedule and a sim-time origin (see the module)."""

    RESET_STATE = "rest state, the sun as the config's schedule gives it"
    """What :meth:`reset` restores besides t = 0 and no torque (the ``~/reset`` reply)."""

    def __init__(self, engine, S0: float):
        self.engine = engine
        self.S0 = float(S0)
        self._history = self._history_of(engine.params)
        self.reset()

    # --- what each engine says --------------------------------------------------------------------------------------

    def _history_of(self, params: dict):
        """The schedule of a parameter set: a callable of an array of times (the batch run's history)."""
        raise NotImplementedError

    def _scheduled_source(self, value: float) -> float:
        """The source flux (W/m²) of a scheduled value."""
        return value

    def _engine_ahead(self, n: int) -> int:
        """How many samples n steps apart the engine gives from one product."""
        raise NotImplementedError

    # --- time -------------------------------------------------------------------------------------------------------

    @property
    def dt(self) -> float:
        """Physics step, s."""
        return self.engine.dt

    @property
    def t(self) -> float:
        """Sim time, s."""
        return self.t0 + self.engine.t

    def reset(self) -> None:
        """The engine's initial state, t = 0, no torque; the flux follows the config's sun schedule again."""
        self.engine.reset()
        self.t0 = self.t_S = 0.0
        self.S_src = self.S = 0.0
        self.eclipse = False
        self.scheduled, self._sched, self._flat_until = True, math.nan, -math.inf
        self._follow_schedule()

    def start_at(self, t: float) -> None:
        """Sim time continues from ``t`` (this plant replaces another at that instant); a scheduled flux takes the
        schedule's value there."""
        self.t0 = self.t_S = float(t) - self.engine.t
        self._sched, self._flat_until = math.nan, -math.inf
        self._follow_schedule()

    def configure(self, values: dict) -> None:
        """A new ``sun.*`` history (no rebuild): it applies from this instant while the schedule is in use."""
        self.engine.params.update({k: v for k, v in values.items() if k.startswith("sun.")})
        self._history = self._history_of(self.engine.params)
        self._sched, self._flat_until = math.nan, -math.inf
        self._follow_schedule()

    # --- the sun schedule ---------------------------------------------------------------------------------------------

    def _schedule(self, count: int) -> np.ndarray:
        """The schedule at the next ``count`` boundaries, this one first (at t0 + k dt, as the batch run)."""
        k = self.engine.k + np.arange(count)
        return np.asarray(self._history(self.t0 + k * self.dt), dtype=float)

    def _follow_schedule(self) -> None:
        """While scheduled: hold the schedule's value at this boundary from here on."""
        if self.scheduled and not self.t < self._flat_until:
            value = float(self._schedule(1)[0])
            self._flat_until = self._flat_end()
            if value != self._sched:
                self._sched, self.S_src = value, self._scheduled_source(value)
                self._update_flux()

    def _flat_end(self) -> float:
        """The sim time before which the schedule keeps its value at t: the next breakpoint of a flat stretch of a
        :class:`FluxSchedule`; −inf on a ramp or for an orbit (evaluated at every boundary)."""
        sched = self._history
        if not isinstance(sched, FluxSchedule):
            return -math.inf
        i = int(np.searchsorted(sched.t, self.t, side="right"))  # sched.t[i - 1] <= t < sched.t[i]
        if i == sched.t.size:
            return math.inf
        return float(sched.t[i]) if i == 0 or sched.s[i - 1] == sched.s[i] else -math.inf

    def _constant_steps(self, n: int) -> int:
        """How many of the next n boundaries (this one first) the schedule holds at its value here (≥ 1)."""
        if self.t0 + (self.engine.k + n - 1) * self.dt < self._flat_until:
            return n
        values = self._schedule(n)
        changed = np.flatnonzero(values != values[0])
        return n if changed.size == 0 else int(changed[0])

    # --- the inputs ---------------------------------------------------------------------------------------------------

    def set_sun_flux(self, S: float) -> None:
        """Source flux S, W/m² (ends the config's sun schedule)."""
        self.scheduled = False
        self.S_src = float(S)
        self._update_flux()

    def set_illumination(self, x: float) -> None:
        """Source flux x × S0 (ends the config's sun schedule)."""
        self.scheduled = False
        self.S_src = self.S0 * float(x)
        self._update_flux()

    def set_eclipse(self, eclipse: bool) -> None:
        """True holds the flux in use at 0 (the schedule, if in use, runs on underneath)."""
        self.eclipse = bool(eclipse)
        self._update_flux()

    def set_sunlight(self, on: bool) -> None:
        """Source flux S0 (on) or 0, eclipse off (ends the config's sun schedule)."""
        self.scheduled = False
        self.S_src, self.eclipse = (self.S0 if on else 0.0), False
        self._update_flux()

    def _update_flux(self) -> None:
        """The engine's flux: 0 in eclipse, else the source flux."""
        S = 0.0 if self.eclipse else self.S_src
        if S != self.S:
            self.engine.set_flux(S)
            self.S, self.t_S = S, self.t

    # --- stepping and outputs -----------------------------------------------------------------------------------------

    def step(self, n: int = 1) -> None:
        """Advance n physics steps with the held inputs; a scheduled flux changes at the boundaries it does."""
        while n > 0:
            self._follow_schedule()
            run = self._constant_steps(n) if self.scheduled else n
            self.engine.step(run)
            n -= run
        self._follow_schedule()

    def max_ahead(self, n: int) -> int:
        """How many samples n steps apart :meth:`samples_ahead` gives at once (the schedule constant over them)."""
        most = self._engine_ahead(n)
        if not self.scheduled or most == 0:
            return most
        count = min(most, SCHEDULE_LOOKAHEAD)
        return min(count, (self._constant_steps(count * n + 1) - 1) // n)

    def outputs(self) -> dict:
        """The engine's outputs at the current time, t in sim time, the flux in use S and t_S."""
        self._follow_schedule()
        return self._in_sim_time(self.engine.outputs(), self.t0, self.S, self.t_S)

    def peek(self, n: int) -> dict:
        """The outputs n steps on with the held inputs (the engine's ``peek``), as :meth:`outputs`; not moved.

        The caller checks :meth:`max_ahead` (n) ≥ 1 first.
        """
        self._follow_schedule()
        return self._in_sim_time(self.engine.peek(n), self.t0, self.S, self.t_S)

    def samples_ahead(self, n: int, count: int) -> Iterator[dict]:
        """The outputs n, 2n, … count·n steps ahead (the engine's ``samples_ahead``), as :meth:`outputs`; at most
        :meth:`max_ahead` (n) of them.

        The plant stands at each sample as it is yielded; stop iterating to stay at the last one.
        """
        self._follow_schedule()
        t0, S, t_S = self.t0, self.S, self.t_S
        return (self._in_sim_time(out, t0, S, t_S) for out in self.engine.samples_ahead(n, count))

    def _in_sim_time(self, out: dict, t0: float, S: float, t_S: float) -> dict:
        out["t"] += t0
        out["S"], out["t_S"] = S, t_S
        return out
