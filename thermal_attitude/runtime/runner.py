"""The plant runtime: one stepping thread that owns the plant, its inputs, its pacing and its services.

The runtime steps a plant (:mod:`.sunlit` says what a plant must offer) in
whole steps of ``dt`` and calls ``on_sample(t, outputs)`` every ``n_pub``
steps (the sample at step k is computed after the inputs due at step k are
applied).  Everything that changes the plant goes through it:

* **Stepping by events.**  The stepping thread does not wake for every
  physics step.  It wakes at the next *event* (a telemetry instant, the
  ``node.stop_time`` boundary, a torque timeout) and when an input arrives,
  and advances the plant to the boundary it needs in one call
  (``plant.step(n)``: one product with Ψⁿ for the planar engine).  Every
  step is computed (sim time is always a whole number of steps); only the
  states between events are not materialised.  Unlimited, with nothing
  pending, the runtime computes up to :data:`BURST` samples ahead from one
  product (``plant.samples_ahead``, where the plant has it) and sends them
  one by one, the plant standing at each as it goes out; it stops at the
  first arrival, so the input timing below is unchanged.
* **Inputs** (:meth:`Runtime.offer`, any thread): checked on arrival
  (:mod:`.inbox`) and applied at a step boundary, so an input acts over whole
  steps exactly as in the batch :func:`~thermal_attitude.model.planar.simulate.simulate`.
  Which boundary (the *input-timing semantics*):

  - paced (real time or a factor of it): the first boundary whose wall-clock
    deadline is at or after the input's arrival (the instant the runtime
    queued it), i.e. an input arriving in (deadline(j−1), deadline(j)] acts
    from step j on and shows in the sample at j.  This holds whether or not
    the thread was awake at that instant, and while it catches up after a
    stall;
  - unlimited (``node.real_time_factor`` 0): wall time does not map to sim
    time, so an input acts from the first boundary the thread has not
    published yet when it takes the input; it takes inputs at every event,
    before and after publishing (with one step per sample: from the step
    after the last sample sent);
  - paused or held at ``stop_time``: from the boundary where the plant stands;
  - an input that would fall on a boundary already published (it was queued
    while the sample there was going out) acts from the next one.

  Inputs that fall on the same boundary act in arrival order; a parameter
  set waits for the first sample instant at or after its boundary.  The last
  value of each setter is held: it is applied again to a rebuilt model.
* **Lockstep** (``node.lockstep``): after each sample the runtime holds the
  next step until a stamped input (the control torque) stamped with that
  sample's time is in, or ``node.lockstep_timeout`` wall seconds pass.  Only
  stamped inputs act from the sample's own boundary; other inputs that came
  in meanwhile act from the next boundary, so every sample shows the flux
  that acts from its instant on.  Unlimited, the answer is served on the
  thread it arrives on (:meth:`Runtime.offer`, the node's executor): the
  torque applied, the plant stepped to the next sample instant and that
  sample sent before the offer returns, with no handoff to the stepping
  thread, whenever that is all the stepping thread would do (nothing else
  queued or pending, running, no stop or torque-timeout boundary before the
  next sample); otherwise the stepping thread serves it.  Either way the
  same steps, in the same order, give the same samples.
* **Torque timeout** (``node.torque_timeout`` > 0): a torque not refreshed
  within that much sim time is set to zero at the step boundary where it expires.
* **Services** (:meth:`Runtime.request`, blocking until the stepping thread has
  served it): ``reset`` (t = 0, no torque, the plant's ``reset()``), ``sunlight`` (on/off),
  ``run`` (step or pause).
* **Reconfiguration** (:meth:`Runtime.reconfigure`): a new parameter set, and possibly a new plant, applied at the
  next sample instant (the sample grid is kept).  A new plant goes on at the current sim time with the held inputs,
  from the old one's state if it has ``take_state`` (else from rest); a set without one goes to ``configure``.
* **Pacing** (:class:`.pacing.Pacer`): real time, a factor of it, or unlimited;
  ``node.stop_time`` holds the stepping at that sim time.  The lateness the
  pacer records is that of each wake for an event; ``Stats.overhead`` holds,
  per sample, the wall time from that wake to the end of ``on_sample`` (the
  plant's own work: stepping, inputs, outputs, publishing).

The runtime imports nothing of ROS: the node adapts it to topics and services.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .inbox import Inbox, Input
from .pacing import Pacer

IDLE_WAIT = 0.1
"""Wall seconds the stepping thread waits at most, while paused, held or in a lockstep wait, before ``on_tick``."""
SERVICE_TIMEOUT = 10.0
"""Wall seconds :meth:`Runtime.request` waits for the stepping thread to serve a request."""
STALL_WARNING = 0.5
"""Wall seconds of lag behind the real-time schedule that the runtime reports with a warning."""
BURST = 64
"""Most samples an unlimited runtime computes from one product and sends before it looks at its inbox again
(it also stops at the first arrival)."""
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
    answers_served_on_arrival: int = 0  # lockstep answers served on the offering thread (Runtime.offer)
    torque_timeouts: int = 0
    loop_errors: int = 0
    last_loop_error: str = ""
    control_latency: list = field(default_factory=list)  # sim s from a stamped input's stamp to its application
    overhead: list = field(default_factory=list)  # wall s per sample, from the wake for it to on_sample's return


def _ignore(*_args) -> None:
    """Default callback: nothing to do."""


class Runtime:
    """Steps ``plant`` under the ``node.*`` parameters of ``values`` (see the module docstring).

    Callbacks (all on the stepping thread unless said otherwise):

    * ``on_sample(t, outputs)``: one telemetry sample;
    * ``on_input(item)``: an accepted :class:`~.inbox.Input` was applied;
    * ``on_reject(topic, exc)``: an input was rejected (on the offering thread);
    * ``on_tick()``: once per pass of the loop, after the sample if there is one (the node's periodic
      diagnostics);
    * ``on_reset(t)``: a reset at sim time t (before the plant goes back to 0);
    * ``on_rebuild(t)``: a new plant took over at sim time t;
    * ``warn(text)``: something the user should hear of (a stall, a torque timeout);
    * ``on_error(text)``: the loop caught an exception and carries on;
    * ``on_prepare(t, outputs)``: optional, paced and not lockstep: the sample due at t, computed before its deadline
      (``plant.peek``); if nothing arrives before the deadline, the same ``outputs`` object then goes to
      ``on_sample`` as soon as the thread wakes, before the plant is stepped there, so work done
      ahead (serialising it) need not be done again;
    * ``lockstep_peers()``: in lockstep, whether the controller's endpoints are matched; the first sample of a run
      (and after a reset or rebuild) waits for it, at most ``node.lockstep_timeout``, so that it is not sent
      before the controller can receive it.
    """

    def __init__(self, plant, values: dict, n_pub: int, topics, *, on_sample: Callable, on_input=_ignore,
                 on_reject=None, on_tick=_ignore, on_reset=_ignore, on_rebuild=_ignore, warn=_ignore,
                 on_error=_ignore, on_prepare=None, lockstep_peers=None, clock=time.monotonic):
        self.plant, self.values, self.n_pub = plant, dict(values), n_pub
        self.inbox = Inbox(topics, on_reject, clock)
        self.stats = Stats()
        self.running = bool(values["node.autostart"])
        self.pacer = Pacer(plant.dt, values["node.real_time_factor"], values["node.max_lag"], clock=clock)
        self.k = 0  # steps since the plant's t = 0 (or its start_at)
        self._on_sample, self._on_input, self._on_tick = on_sample, on_input, on_tick
        self._on_reset, self._on_rebuild, self._warn, self._on_error = on_reset, on_rebuild, warn, on_error
        self._lockstep_peers = lockstep_peers
        self._peers_epoch: int | None = None  # the epoch whose first lockstep sample waited for the peers
        self._held: dict[str, object] = {}  # setter → last value applied, in order of application
        self._pending: list[tuple[int, int, int, object]] = []  # (boundary, arrival order, epoch, item) taken, not due
        self._order = 0  # arrival counter of taken items
        self._paced = False  # the pacing schedule maps arrivals to boundaries (running, scheduled this epoch)
        self._clock = clock
        self._on_prepare = on_prepare
        self._prepared: tuple[tuple[int, int], dict] | None = None  # ((epoch, k), outputs) handed to on_prepare
        self._t_torque: float | None = None  # sim time the torque was last refreshed (None: timeout disarmed)
        self._epoch = 0  # bumps at every reset and rebuild
        self._published: tuple[int, int] | None = None  # (epoch, k) of the last sample sent
        self._stop, self._wake = threading.Event(), threading.Event()
        self._lock = threading.Lock()  # lockstep: held by whichever thread touches the plant while an answer is due
        self._answerable: int | None = None  # lockstep: stamp (ns) of the sample whose answer is awaited
        self._sent_at = 0.0  # wall time that sample went out
        self._handed_back = False  # an answer served on arrival left the rest of the boundary to the stepping thread
        self._thread: threading.Thread | None = None

    # --- any thread ---------------------------------------------------------------------------------------------------

    @property
    def t(self) -> float:
        """Sim time, s."""
        return self.plant.t

    def offer(self, topic: str, setter: str, read: Callable[[], object], *, stamp: tuple[int, int] | None = None,
              tag=None) -> bool:
        """Check an input now and queue it for the next step boundary; False if it was rejected (see :mod:`.inbox`)."""
        lockstep, served = self.values["node.lockstep"], self.stats.answers_served_on_arrival
        item = self.inbox.offer(topic, setter, read, stamp=stamp, sim_time_ns=round(self.t * 1e9),
                                max_lead=self.values["node.max_stamp_lead"], tag=tag, answer=setter == TORQUE_SETTER,
                                direct=self._answer if lockstep and setter == TORQUE_SETTER else None)
        if item is not None and self.stats.answers_served_on_arrival != served:
            return True
        self._wake.set()  # after the stamp is recorded: the lockstep wait clears, checks, then waits
        if item is not None and item.setter == TORQUE_SETTER and item.stamp_ns is not None and lockstep:
            time.sleep(0)  # let the stepping thread, waiting for this input, take the GIL now (not in 0.5 ms)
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
        """Apply everything queued, and what else is due, at the boundary where the plant stands."""
        self._take(self.k)
        self._apply_due()

    def advance(self, n: int = 1) -> None:
        """n boundaries and steps without pacing or samples: drain, step (for tests that step the runtime)."""
        for _ in range(n):
            self.drain()
            self._step_to(self.k + 1)

    def sample(self) -> None:
        """Hand the sample at this instant to ``on_sample`` (once per instant)."""
        self._on_sample(self.t, self.plant.outputs())
        self.stats.samples += 1
        self._published = (self._epoch, self.k)

    def _step_to(self, k: int) -> None:
        """Advance the plant from boundary self.k to boundary k in one call."""
        n = k - self.k
        if n > 0:
            self.plant.step(n)
            self.k = k
            self.stats.steps += n

    def _earliest(self) -> int:
        """The first boundary an input may still act from: this one, or the next once its sample went out
        while the plant steps on (paused or held, inputs act where the plant stands)."""
        stepping = self.running and not self.held()
        return self.k + (stepping and self._published == (self._epoch, self.k))

    def _take(self, boundary: int | None = None) -> None:
        """Move what the inbox holds to the pending list, each at its boundary (see the module docstring)."""
        if self.inbox.empty():
            return
        self._prepared = None  # an input may act before the prepared sample
        earliest = self._earliest()
        for arrival, item in self.inbox.take():
            j = boundary if boundary is not None else self.pacer.boundary(arrival) if self._paced else None
            self._order += 1
            self._pending.append((max(earliest, earliest if j is None else j), self._order, self._epoch, item))

    def _apply_due(self) -> None:
        """Apply the pending items due at this boundary, in arrival order; then the torque timeout."""
        while self._pending:
            self._pending.sort(key=lambda p: (p[0] if p[2] == self._epoch else self.k, p[1]))
            j, order, epoch, item = self._pending[0]
            if epoch == self._epoch and j > self.k:
                break
            del self._pending[0]
            if isinstance(item, Reconfiguration) and self.k % self.n_pub != 0:
                grid = (self.k // self.n_pub + 1) * self.n_pub  # off the sample grid: the next sample instant
                self._pending.append((grid, order, self._epoch, item))
                continue
            if isinstance(item, Reconfiguration):
                self._reconfigure(item)
            else:
                self._apply(item)
        self._expire_torque()

    def _next_event(self) -> tuple[int, int | None, bool]:
        """The next boundary to stop at, the next that is not a sample instant (stop, timeout; or None), and
        whether the first is an event to wait for (else an input is due there now)."""
        k, n_pub = self.k, self.n_pub
        event, other = k + n_pub - k % n_pub, None
        stop, limit = self.values["node.stop_time"], self.values["node.torque_timeout"]
        if stop > 0.0 or (limit > 0.0 and self._t_torque is not None):
            dt, t, ends = self.plant.dt, self.t, []
            if stop > 0.0:
                ends.append(k + max(1, math.ceil((stop - 0.5 * dt - t) / dt)))
            if limit > 0.0 and self._t_torque is not None:
                ends.append(k + max(1, math.ceil((limit - 0.5 * dt - (t - self._t_torque)) / dt)))
            other = min(ends)
            event = min(event, other)
        if self._pending:
            due = [p[0] for p in self._pending if p[2] == self._epoch and p[0] < event]
            if due:
                return min(due), other, False
        return event, other, True

    def _burst(self, other: int | None) -> bool:
        """Unlimited, nothing pending, at a sample sent: run and send the next samples from one product.

        Up to :data:`BURST` samples (short of the next stop or timeout boundary ``other``); the plant stands at
        each as it goes out, and the burst ends early when anything arrives.  False if no burst applies.
        """
        n_pub, k = self.n_pub, self.k
        if self.pacer.period != 0.0 or self.values["node.lockstep"] or not hasattr(self.plant, "samples_ahead"):
            return False
        count = min(BURST, self.plant.max_ahead(n_pub), BURST if other is None else (other - 1 - k) // n_pub)
        if count < 2 or self._pending or k % n_pub != 0 or self._published != (self._epoch, k):
            return False
        woke = self._clock()
        for out in self.plant.samples_ahead(n_pub, count):
            self.k += n_pub
            self.stats.steps += n_pub
            self._on_sample(self.t, out)
            self.stats.samples += 1
            self._published = (self._epoch, self.k)
            now = self._clock()
            self.stats.overhead.append(now - woke)
            woke = now
            if not self.inbox.empty() or self._stop.is_set():
                break
        return True

    def _prepare(self, target: int, other: int | None) -> None:
        """Paced, not lockstep, a sample next with nothing pending: compute it before its deadline (``on_prepare``)."""
        if (self._on_prepare is None or not self._paced or self.values["node.lockstep"] or self._prepared is not None
                or self._pending
                or target % self.n_pub != 0 or (other is not None and other <= target)
                or not hasattr(self.plant, "peek") or self.plant.max_ahead(target - self.k) == 0):
            return
        out = self.plant.peek(target - self.k)
        self._on_prepare(out["t"], out)
        self._prepared = ((self._epoch, target), out)

    def _send_prepared(self, target: int, woke: float) -> bool:
        """At the deadline of a prepared sample with nothing arrived: send it first, then step the plant there."""
        prepared, self._prepared = self._prepared, None
        if prepared is None or prepared[0] != (self._epoch, target) or not self.inbox.empty():
            return False
        out = prepared[1]
        self._on_sample(out["t"], out)
        self._step_to(target)
        self.stats.samples += 1
        self._published = (self._epoch, target)
        self.stats.overhead.append(self._clock() - woke)
        return True

    def _apply(self, item) -> None:
        if isinstance(item, Request):
            self._serve(item)
            return
        self._set(item.setter, item.value)
        if item.setter == TORQUE_SETTER:
            if item.stamp_ns is not None:
                self.stats.control_latency.append(self.t - item.stamp_ns * 1e-9)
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
            self.inbox.reset_stamps()
            self._t_torque = None
            self._epoch += 1
            req.message = f"reset: t = 0 s, no torque, {getattr(self.plant, 'RESET_STATE', 'rest state, dark')}"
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
            getattr(new, "take_state", _ignore)(self.plant)  # the state carries over (3-axis); else it is at rest
            already_sent = self._published == (self._epoch, self.k)
            self.plant, self.k = new, 0
            self._epoch += 1
            if already_sent:  # paused or held: the sample at this instant went out before the rebuild
                self._published = (self._epoch, 0)
            self._on_rebuild(t)
        elif hasattr(self.plant, "configure"):
            self.plant.configure(self.values)
        if new is not None or any(old[k] != self.values[k] for k in ("node.real_time_factor", "node.max_lag")):
            self.pacer.configure(self.plant.dt, self.values["node.real_time_factor"], self.values["node.max_lag"])
            self.pacer.restart(self.k)
            self._paced = self.running and self.pacer.period > 0.0

    def _expire_torque(self) -> None:
        limit = self.values["node.torque_timeout"]
        if limit <= 0.0 or self._t_torque is None:
            return
        age = self.t - self._t_torque
        if age < limit - 0.5 * self.plant.dt:
            return
        self._t_torque = None
        self.stats.torque_timeouts += 1
        u = getattr(self.plant, "torque", self._held.get(TORQUE_SETTER, 0.0))  # in use (B), whatever frame it came in
        self._warn(f"control torque {u} N m not refreshed for {age:.6g} s (node.torque_timeout = {limit:g} s):"
                   f" set to 0 at t = {self.t:.9g} s")
        zero = np.zeros_like(u, dtype=float)
        self._set(TORQUE_SETTER, float(zero) if zero.ndim == 0 else zero)

    def _await_peers(self) -> None:
        """Lockstep, once per epoch: hold the first sample until ``lockstep_peers()`` (at most the lockstep timeout)."""
        if self._lockstep_peers is None or self._peers_epoch == self._epoch:
            return
        self._peers_epoch = self._epoch
        deadline = time.monotonic() + self.values["node.lockstep_timeout"]
        while not self._lockstep_peers() and time.monotonic() < deadline and not self._stop.is_set():
            self._stop.wait(0.005)

    def _await_control(self, stamp_ns: int) -> None:
        """Lockstep: hold the next step until a stamped input at ``stamp_ns`` or later is in, then apply it.

        Stamped inputs act from this boundary (the sample that they answer is
        out); everything else that came in meanwhile acts from the next one.
        Meanwhile answers may be served on arrival (:meth:`_answer`); each sample
        sent there restarts the wait, for the answer to that sample.
        """
        timeout = self.values["node.lockstep_timeout"]
        with self._lock:
            self._answerable, self._sent_at, self._handed_back = stamp_ns, self._clock(), False
        while True:
            with self._lock:
                self._wake.clear()
                if self._handed_back:
                    return  # the answer was applied on arrival; the loop goes on from this boundary
                answered = self.inbox.newest_stamp >= self._answerable
                remaining = self._sent_at + timeout - self._clock()
                if answered or remaining <= 0.0 or self._stop.is_set():
                    self._answerable = None
                    break
                self._on_tick()  # the wait may span many samples served on arrival
            self._wake.wait(min(remaining, IDLE_WAIT))
        if not answered:
            self.stats.lockstep_timeouts += 1
            return
        for _, item in self.inbox.take():
            if isinstance(item, Input) and item.stamp_ns is not None and item.setter == TORQUE_SETTER:
                self._apply(item)
            else:
                self._order += 1
                self._pending.append((self.k + 1, self._order, self._epoch, item))

    def _answer(self, item: Input) -> bool:
        """Lockstep, unlimited, on the offering thread: serve the answer to the sample last sent (see the module
        docstring); False, untouched, when the stepping thread must serve it (the caller queues it).

        Applied at that sample's boundary; then the plant steps to the next event, and if that is the next sample
        instant with nothing queued, that sample is sent and its answer awaited; else the stepping thread goes on
        from there.
        """
        if self._answerable is None:
            return False
        with self._lock:
            if (self._answerable is None or item.stamp_ns < self._answerable or self._stop.is_set() or self._pending
                    or not self.inbox.empty() or self.pacer.period != 0.0 or not self.running or self.held()):
                return False
            woke = self._clock()
            self.stats.answers_served_on_arrival += 1
            try:
                self._apply(item)
                self._apply_due()
                target, _, _ = self._next_event()  # nothing pending: the next sample instant, or a stop or timeout
                self._step_to(target)
                if target % self.n_pub == 0 and self.inbox.empty():
                    self._apply_due()
                    self.sample()
                    self.stats.overhead.append(self._clock() - woke)
                    self._answerable, self._sent_at = round(self.t * 1e9), self._clock()
                    return True
            except Exception as exc:  # as on the stepping thread: reported, and the plant carries on from there
                self._report(exc)
            self._answerable, self._handed_back = None, True
            self._wake.set()
            return True

    def _report(self, exc: Exception) -> None:
        self.stats.loop_errors += 1
        self.stats.last_loop_error = f"{type(exc).__name__}: {exc}"
        self._on_error(self.stats.last_loop_error)

    def _idle(self) -> None:
        """Wait for an input or request (at most :data:`IDLE_WAIT`, so that ``on_tick`` keeps its period) while paused
        or held."""
        self._wake.wait(IDLE_WAIT)
        self._wake.clear()

    def _wait_for(self, event: int) -> bool:
        """Wait until boundary ``event`` is due; False if an input (or the stop) came first.

        Reports a stall (catch-up or a resync of the schedule).
        """
        pacer = self.pacer
        if pacer.period == 0.0:
            return not self._wake.is_set()
        resyncs = pacer.resyncs
        if not pacer.wait(event, self._wake, event - self.k):
            return False
        late = pacer.last_late
        if pacer.resyncs != resyncs:
            self._warn(f"pacing: {late:.3g} s behind real time at t = {self.t:.9g} s > node.max_lag ="
                       f" {self.values['node.max_lag']:g} s: schedule restarted, sim time now trails the wall clock"
                       f" by {pacer.skipped:.3g} s more than at the start (no step skipped)")
        elif late > STALL_WARNING:
            self._warn(f"pacing: {late:.3g} s behind real time at t = {self.t:.9g} s: catching up"
                       " (node.max_lag = 0)")
        return True

    def _loop(self) -> None:
        paced = None  # the epoch the pacing schedule belongs to (None: restart it)
        woke = None  # wall time of the wake for the event at this boundary (the sample's overhead starts there)
        while not self._stop.is_set():
            try:
                if self._wake.is_set():
                    self._wake.clear()  # before taking: an input queued from now on wakes the next wait
                self._take()
                self._apply_due()
                if self.running and self.k % self.n_pub == 0 and self._published != (self._epoch, self.k):
                    if self.values["node.lockstep"]:
                        self._await_peers()
                    self.sample()
                    if woke is not None:
                        self.stats.overhead.append(self._clock() - woke)
                    if self.values["node.lockstep"]:
                        self._await_control(round(self.t * 1e9))
                woke = None
                self._on_tick()  # after the sample: periodic work never delays one
                if not self.running or self.held():
                    paced, self._paced = None, False
                    self._idle()
                    continue
                if paced != self._epoch:  # start, resume, reset or rebuild: step k is due now
                    self.pacer.restart(self.k)
                    paced, self._paced = self._epoch, self.pacer.period > 0.0
                target, other, wait = self._next_event()
                if wait and self._burst(other):
                    continue
                if wait:
                    self._prepare(target, other)
                if wait and not self._wait_for(target):
                    continue  # an input came first: take it, then wait again
                woke = self._clock()
                if self._send_prepared(target, woke):
                    continue
                self._step_to(target)
            except Exception as exc:  # the plant must keep running; report and carry on
                if self._stop.is_set():
                    return
                self._report(exc)
                self._stop.wait(0.1)
