"""The plant runtime: one stepping thread that owns the plant, its inputs, its pacing and its services.

The runtime steps a plant (:mod:`.sunlit` says what a plant must offer) in
whole steps of ``dt`` and calls ``on_sample(t, outputs)`` every ``n_pub``
steps (the sample at step k is computed after the inputs due at step k are
applied).  Everything that changes the plant goes through it:

* **Inputs** (:meth:`Runtime.offer`, any thread): checked on arrival
  (:mod:`.inbox`), applied at the next step boundary, so an input acts over
  step k exactly as in the batch :func:`~thermal_attitude.model.simulate.simulate`.
  The last value of each setter is held: it is applied again to a rebuilt model.
* **Lockstep** (``node.lockstep``): after each sample the runtime holds the
  next step until a stamped input (the control torque) stamped with that
  sample's time is in, or ``node.lockstep_timeout`` wall seconds pass.  Only
  stamped inputs act over that step; other inputs that came in meanwhile wait
  for the next boundary, so every sample shows the flux that acts from its
  instant on.
* **Torque timeout** (``node.torque_timeout`` > 0): a torque not refreshed
  within that much sim time is set to zero at the step boundary where it expires.
* **Services** (:meth:`Runtime.request`, blocking until the stepping thread has
  served it): ``reset`` (rest, t = 0, dark, no torque), ``sunlight`` (on/off),
  ``run`` (step or pause).
* **Reconfiguration** (:meth:`Runtime.reconfigure`): a new parameter set, and
  possibly a new plant, applied at the next sample instant (the sample grid
  is kept).  A new plant starts from rest at the current sim time with the
  held inputs.
* **Pacing** (:class:`.pacing.Pacer`): real time, a factor of it, or unlimited;
  ``node.stop_time`` holds the stepping at that sim time.

The runtime imports nothing of ROS: the node adapts it to topics and services.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .inbox import Inbox, Input
from .pacing import Pacer

SERVICE_TIMEOUT = 10.0
"""Wall seconds :meth:`Runtime.request` waits for the stepping thread to serve a request."""
STALL_WARNING = 0.5
"""Wall seconds of lag behind the real-time schedule that the runtime reports with a warning."""
TORQUE_SETTER = "set_torque"
"""The setter of the stamped control input (lockstep, torque timeout)."""


@dataclass
class Request:
    """A service request for the stepping thread; the caller waits on ``done``."""

    action: str
    value: bool = False
    done: threading.Event = field(default_factory=threading.Event)
    message: str = ""


@dataclass
class Reconfiguration:
    """A parameter set for the next sample instant: values, steps per sample, and a new plant or None."""

    values: dict
    n_pub: int
    plant: object = None


@dataclass
class Stats:
    """What the stepping thread counts (read by the node's diagnostics)."""

    steps: int = 0
    samples: int = 0
    lockstep_timeouts: int = 0
    torque_timeouts: int = 0
    loop_errors: int = 0
    last_loop_error: str = ""
    control_latency: list = field(default_factory=list)  # sim s from a stamped input's stamp to its application


def _ignore(*_args) -> None:
    """Default callback: nothing to do."""


class Runtime:
    """Steps ``plant`` under the ``node.*`` parameters of ``values`` (see the module docstring).

    Callbacks (all on the stepping thread unless said otherwise):

    * ``on_sample(t, outputs)``: one telemetry sample;
    * ``on_input(item)``: an accepted :class:`~.inbox.Input` was applied;
    * ``on_reject(topic, exc)``: an input was rejected (on the offering thread);
    * ``on_tick()``: once per pass of the loop (the node's periodic diagnostics);
    * ``on_reset(t)``: a reset at sim time t (before the plant goes back to 0);
    * ``on_rebuild(t)``: a new plant took over at sim time t;
    * ``warn(text)``: something the user should hear of (a stall, a torque timeout);
    * ``on_error(text)``: the loop caught an exception and carries on.
    """

    def __init__(self, plant, values: dict, n_pub: int, topics, *, on_sample: Callable, on_input=_ignore,
                 on_reject=None, on_tick=_ignore, on_reset=_ignore, on_rebuild=_ignore, warn=_ignore,
                 on_error=_ignore, clock=time.monotonic):
        self.plant, self.values, self.n_pub = plant, dict(values), n_pub
        self.inbox = Inbox(topics, on_reject)
        self.stats = Stats()
        self.running = bool(values["node.autostart"])
        self.pacer = Pacer(plant.dt, values["node.real_time_factor"], values["node.max_lag"], clock=clock)
        self.k = 0  # steps since the plant's t = 0 (or its start_at)
        self._on_sample, self._on_input, self._on_tick = on_sample, on_input, on_tick
        self._on_reset, self._on_rebuild, self._warn, self._on_error = on_reset, on_rebuild, warn, on_error
        self._held: dict[str, object] = {}  # setter → last value applied, in order of application
        self._deferred: list[Input] = []  # inputs that came in during a lockstep wait, for the next step
        self._t_torque: float | None = None  # sim time the torque was last refreshed (None: timeout disarmed)
        self._epoch = 0  # bumps at every reset and rebuild
        self._published: tuple[int, int] | None = None  # (epoch, k) of the last sample sent
        self._stop, self._wake = threading.Event(), threading.Event()
        self._thread: threading.Thread | None = None

    # --- any thread ---------------------------------------------------------------------------------------------------

    @property
    def t(self) -> float:
        """Sim time, s."""
        return self.plant.t

    def offer(self, topic: str, setter: str, read: Callable[[], object], *, stamp: tuple[int, int] | None = None,
              tag=None) -> bool:
        """Check an input now and queue it for the next step boundary; False if it was rejected (see :mod:`.inbox`)."""
        item = self.inbox.offer(topic, setter, read, stamp=stamp, sim_time_ns=round(self.t * 1e9),
                                max_lead=self.values["node.max_stamp_lead"], tag=tag)
        self._wake.set()  # after the stamp is recorded: the lockstep wait clears, checks, then waits
        return item is not None

    def request(self, action: str, value: bool = False, timeout: float = SERVICE_TIMEOUT) -> str:
        """Queue a service request (``reset``, ``sunlight``, ``run``) and wait until it is served; its message."""
        req = Request(action, value)
        self.inbox.put(req)
        self._wake.set()
        if not req.done.wait(timeout):
            return "queued; applies at the next step boundary"
        return req.message

    def reconfigure(self, values: dict, n_pub: int, plant=None) -> None:
        """Apply a new parameter set (and plant) at the next sample instant."""
        self.inbox.put(Reconfiguration(values, n_pub, plant))
        self._wake.set()

    def torque_age(self) -> float | None:
        """Sim seconds since the torque was last refreshed (None while the timeout is disarmed)."""
        return None if self._t_torque is None else self.t - self._t_torque

    def held(self) -> bool:
        """Whether the stepping holds at ``node.stop_time``."""
        stop = self.values["node.stop_time"]
        return stop > 0.0 and self.t >= stop - 0.5 * self.plant.dt

    def start(self) -> None:
        """Start the stepping thread."""
        self._thread = threading.Thread(target=self._loop, name="plant-loop", daemon=True)
        self._thread.start()

    def stop(self, timeout: float = 5.0) -> None:
        """Stop the stepping thread (a step in progress finishes)."""
        self._stop.set()
        self._wake.set()
        if self._thread is not None and self._thread.is_alive():
            self._thread.join(timeout=timeout)

    # --- the stepping thread (public for tests that step the runtime themselves) ----------------------------------

    def drain(self) -> None:
        """Apply what is due at this step boundary: queued inputs, requests, sample-grid reconfiguration, timeout."""
        items, self._deferred = self._deferred + self.inbox.take(), []
        pending = []
        for item in items:
            if isinstance(item, Reconfiguration):
                pending.append(item)
            else:
                self._apply(item)
        for i, item in enumerate(pending):
            if self.k % self.n_pub != 0:  # off the sample grid: wait for the next sample instant
                self._deferred.extend(pending[i:])
                break
            self._reconfigure(item)
        self._expire_torque()

    def advance(self, n: int = 1) -> None:
        """n boundaries and steps without pacing or samples: drain, step (what the loop does, for tests)."""
        for _ in range(n):
            self.drain()
            self._step()

    def sample(self) -> None:
        """Hand the sample at this instant to ``on_sample`` (once per instant)."""
        self._on_sample(self.t, self.plant.outputs())
        self.stats.samples += 1
        self._published = (self._epoch, self.k)

    def _step(self) -> None:
        self.plant.step(1)
        self.k += 1
        self.stats.steps += 1

    def _apply(self, item) -> None:
        if isinstance(item, Request):
            self._serve(item)
            return
        self._set(item.setter, item.value)
        if item.stamp_ns is not None:
            self.stats.control_latency.append(self.t - item.stamp_ns * 1e-9)
        if item.setter == TORQUE_SETTER:
            self._t_torque = self.t
        self._on_input(item)

    def _set(self, setter: str, value) -> None:
        getattr(self.plant, setter)(value)
        self._held.pop(setter, None)
        self._held[setter] = value

    def _serve(self, req: Request) -> None:
        t = self.t
        if req.action == "reset":
            self._on_reset(t)
            self.plant.reset()
            self.k = 0
            self._held.clear()
            self.inbox.newest_stamp, self._t_torque = -1, None
            self._epoch += 1
            req.message = "reset: rest state, t = 0 s, dark, no torque"
        elif req.action == "sunlight":
            self._set("set_sunlight", req.value)
            req.message = f"sunlight {'on' if req.value else 'off'} from t = {t:.9g} s"
        elif req.action == "run":
            self.running = bool(req.value)
            req.message = f"{'running' if req.value else 'paused'} at t = {t:.9g} s"
        else:
            req.message = f"unknown request {req.action!r}"
        req.done.set()

    def _reconfigure(self, change: Reconfiguration) -> None:
        old = self.values
        self.values, self.n_pub = dict(change.values), change.n_pub
        new = change.plant
        if new is not None:
            t = self.t
            new.start_at(t)
            for setter, value in self._held.items():
                getattr(new, setter)(value)
            already_sent = self._published == (self._epoch, self.k)
            self.plant, self.k = new, 0
            self._epoch += 1
            if already_sent:  # paused or held: the sample at this instant went out before the rebuild
                self._published = (self._epoch, 0)
            self._on_rebuild(t)
        if new is not None or any(old[k] != self.values[k] for k in ("node.real_time_factor", "node.max_lag")):
            self.pacer.configure(self.plant.dt, self.values["node.real_time_factor"], self.values["node.max_lag"])
            self.pacer.restart(self.k)

    def _expire_torque(self) -> None:
        limit = self.values["node.torque_timeout"]
        if limit <= 0.0 or self._t_torque is None:
            return
        age = self.t - self._t_torque
        if age < limit - 0.5 * self.plant.dt:
            return
        self._t_torque = None
        self.stats.torque_timeouts += 1
        u = self._held.get(TORQUE_SETTER, 0.0)
        self._warn(f"control torque {u} N m not refreshed for {age:.6g} s (node.torque_timeout = {limit:g} s):"
                   f" set to 0 at t = {self.t:.9g} s")
        zero = np.zeros_like(u, dtype=float)
        self._set(TORQUE_SETTER, float(zero) if zero.ndim == 0 else zero)

    def _await_control(self, stamp_ns: int) -> None:
        """Lockstep: hold the next step until a stamped input at ``stamp_ns`` or later is in, then apply it."""
        deadline = time.monotonic() + self.values["node.lockstep_timeout"]
        while True:
            self._wake.clear()
            if self.inbox.newest_stamp >= stamp_ns:
                break
            remaining = deadline - time.monotonic()
            if remaining <= 0.0 or self._stop.is_set():
                self.stats.lockstep_timeouts += 1
                return
            self._wake.wait(remaining)
        for item in self.inbox.take():  # only stamped inputs act now; the rest waits for the next step
            if isinstance(item, Input) and item.stamp_ns is not None:
                self._apply(item)
            else:
                self._deferred.append(item)

    def _idle(self) -> None:
        """Wait for an input or request (at most 0.1 s, so that ``on_tick`` keeps its period) while paused or held."""
        self._wake.wait(0.1)
        self._wake.clear()

    def _pace(self) -> None:
        """Wait until step k is due; report a stall (catch-up or a resync of the schedule)."""
        pacer = self.pacer
        resyncs = pacer.resyncs
        pacer.wait(self.k, self._stop)
        late = pacer.last_late
        if pacer.resyncs != resyncs:
            self._warn(f"pacing: {late:.3g} s behind real time at t = {self.t:.9g} s > node.max_lag ="
                       f" {self.values['node.max_lag']:g} s: schedule restarted, sim time now trails the wall clock"
                       f" by {pacer.skipped:.3g} s more than at the start (no step skipped)")
        elif late > STALL_WARNING:
            self._warn(f"pacing: {late:.3g} s behind real time at t = {self.t:.9g} s: catching up"
                       " (node.max_lag = 0)")

    def _loop(self) -> None:
        paced = None  # the epoch the pacing schedule belongs to (None: restart it)
        while not self._stop.is_set():
            try:
                self.drain()
                self._on_tick()
                if self.running and self.k % self.n_pub == 0 and self._published != (self._epoch, self.k):
                    self.sample()
                    if self.values["node.lockstep"]:
                        self._await_control(round(self.t * 1e9))
                if not self.running or self.held():
                    paced = None
                    self._idle()
                    continue
                if paced != self._epoch:  # start, resume, reset or rebuild: step k is due now
                    self.pacer.restart(self.k)
                    paced = self._epoch
                self._step()
                self._pace()
            except Exception as exc:  # the plant must keep running; report and carry on
                if self._stop.is_set():
                    return
                self.stats.loop_errors += 1
                self.stats.last_loop_error = f"{type(exc).__name__}: {exc}"
                self._on_error(self.stats.last_loop_error)
                self._stop.wait(0.1)
