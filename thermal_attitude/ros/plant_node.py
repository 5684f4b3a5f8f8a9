"""``plant``: the thermally disturbed spacecraft as a ROS 2 node, the time source of a GNC loop.

A loop thread (not an rclpy timer) owns the :class:`~thermal_attitude.model.plant.Plant`.
It steps the physics at ``sim.dt`` and publishes every ``round(1/(rate dt))``
steps.  It is paced by absolute deadlines (:mod:`.pacing`): real time
(``node.real_time_factor`` = 1), a factor faster or slower, or unlimited (0).
Sim time is exactly k dt; every header stamp and /clock carry it.  /clock is
published at each telemetry sample unless ``node.publish_clock`` says otherwise.

Inputs arrive on executor callbacks.  They are checked (a NaN, ±inf,
negative or absurd value is rejected with a throttled warning and counted in
/diagnostics; the state is not touched) and queued.  The loop applies them
at the next step boundary, before the sample of that step is computed, so
the input acts over step k exactly as in the batch :func:`simulate`.  The sim
time at which the flux took its current value is published as
``sun_flux_applied.vector.y``.  The flux in use is 0 while ``eclipse`` is true,
else the last ``sun_flux`` (or ``illumination`` × thermal.S0).

Policies (reliability):

* Control-torque stamps are sim time (:func:`messages.torque_stamp`): a stamp
  older than the newest accepted one (out of order), more than
  ``node.max_stamp_lead`` ahead of the plant's sim time (far future: a
  wall-clock stamp, or a command from before a ``~/reset``), negative, or
  with nanosec ≥ 1e9 is rejected like a bad value.  Equal stamps are accepted.
* ``node.torque_timeout`` > 0: a torque not refreshed by an accepted
  ``control_torque`` within that much sim time is set to 0 (the safe value:
  no actuation) at the step boundary where it expires, with a throttled
  warning and the ``torque_timeouts`` counter; it is armed again by the next
  accepted torque.  0 holds the last torque for ever.
* A stall of the loop (the process stopped, the machine overloaded) at real
  time: with ``node.max_lag`` = 0 the plant catches up, stepping without
  sleeping until sim time is back on the wall-clock schedule (counted in
  ``overruns_total``, the lag in ``lateness_max_ms``); with ``node.max_lag`` > 0
  a lag larger than that restarts the schedule from now (``resyncs_total``,
  ``resync_skipped_s``, a warning).  Either way every step is computed: sim time
  never jumps and the trajectory is the batch one.

Names: all topics are relative (a namespace moves them) except /clock and
/diagnostics, which are domain-wide by ROS convention.  Two plants in one
domain that both publish /clock (fast mode) are two time sources: run each
with ``-r /clock:=clock`` (its /clock moves into its namespace) or give them
separate domains.

Recording (``log.mcap_path``): every output and applied input under its
resolved name (``/sc1/attitude`` in namespace ``/sc1``), /clock and
/diagnostics, or only the names in ``log.topics``.  An executor timer (every
0.25 s) closes a chunk open longer than the logger's flush interval (0.5 s of
wall time), so a paused plant's data reaches the disk too.  Log time is sim
time plus an offset that grows at each ``~/reset`` by the sim time reached
plus one step, so it keeps increasing across resets; header stamps (and
publish_time) restart at 0.

Parameters are the whole :data:`thermal_attitude.model.params.SCHEMA`.  A change of
any physics parameter (hub.*, appendage.*, thermal.*, sim.dt) rebuilds the
model at the next telemetry sample (so the sample grid is kept); the state
goes back to rest (θ = 0, q = 0, ΔT = 0, H = 0) while sim time and the held
inputs carry on, so the current flux acts from that instant as a new step.
Other node.* changes apply at the next sample as well; node.telemetry_*,
log.* and rerun.* are start-up only (read-only).  sun.* and sim.duration are
for batch runs and do nothing here.

Services: ``~/reset`` (std_srvs/Trigger): rest state, t = 0, dark, no torque
(/clock jumps back to 0); ``~/set_sunlight`` (std_srvs/SetBool): flux thermal.S0
and eclipse off, or flux 0; ``~/run`` (std_srvs/SetBool): step or pause.
"""

from __future__ import annotations

import collections
import math
import queue
import sys
import threading
import time
from dataclasses import dataclass, field

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from std_srvs.srv import SetBool, Trigger

from ..model import params as P
from ..model.plant import Plant
from ..runtime.pacing import Pacer
from . import messages as M
from . import parameters as ros_params
from .qos import qos
from .spin import run

NODE_NAME = "plant"
START_ONLY = frozenset(
    ["node.telemetry_reliability", "node.telemetry_depth", "log.mcap_path", "log.compression", "log.topics"]
    + [name for name in P.SCHEMA if name.startswith("rerun.")]
)
"""Parameters read at start-up only (declared read-only)."""
PHYSICS = frozenset(name for name in P.SCHEMA if name.split(".")[0] in ("hub", "appendage", "thermal")) | {"sim.dt"}
"""Parameters that rebuild the model."""
SERVICE_TIMEOUT = 10.0
"""Wall seconds a service waits for the loop to apply its request."""
SHAPE_POINTS = 33
"""Stations of the deflected shape sent to the Rerun mirror."""
MCAP_POLL_PERIOD = 0.25
"""Wall seconds between checks that close an MCAP chunk open longer than its flush interval."""
STALL_WARNING = 0.5
"""Wall seconds of lag behind the real-time schedule that the plant reports with a warning."""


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


def build_plant(values: dict) -> Plant:
    """The model for a validated set; ValueError if it cannot be built or its propagator is not finite."""
    try:
        plant = Plant(values)
    except (ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
        raise ValueError(f"cannot build the model: {exc}") from None
    if not (np.all(np.isfinite(plant.propagator.Phi)) and np.all(np.isfinite(plant.propagator.Gamma))):
        raise ValueError("cannot build the model: the discrete propagator is not finite for these parameters")
    return plant


def clock_enabled(values: dict) -> bool:
    """Whether /clock is published: 'always', 'never', or 'auto' = unless running at real time."""
    mode = values["node.publish_clock"]
    return mode == "always" or (mode == "auto" and values["node.real_time_factor"] != 1.0)


@dataclass
class _Request:
    """A service request handed to the loop; the executor thread waits on ``done``."""

    action: str
    value: bool = False
    done: threading.Event = field(default_factory=threading.Event)
    message: str = ""


@dataclass
class _Counters:
    """What /diagnostics reports; written by the loop and the executor, read by the loop."""

    steps: int = 0
    samples: int = 0
    accepted: dict = field(default_factory=lambda: dict.fromkeys(M.INPUT_TOPICS, 0))
    rejected: dict = field(default_factory=lambda: dict.fromkeys(M.INPUT_TOPICS, 0))
    last_rejection: str = ""
    lockstep_timeouts: int = 0
    torque_timeouts: int = 0
    loop_errors: int = 0
    last_loop_error: str = ""
    sink_errors: int = 0


class PlantNode(Node):
    """The ``plant`` node (see the module docstring)."""

    def __init__(self, *, context=None):
        super().__init__(NODE_NAME, context=context)
        values = ros_params.startup_values(self, P.SCHEMA)
        self._n_pub = publish_every(values)
        self._plant = build_plant(values)
        ros_params.declare(self, P.SCHEMA, values, read_only=START_ONLY)
        self._values = values
        self._count = _Counters()
        self._inbox: queue.SimpleQueue = queue.SimpleQueue()
        self._param_sets: collections.deque = collections.deque()  # accepted sets, applied at a sample boundary
        self._deferred: list = []  # inputs that arrived during a lockstep wait, for the next step
        self._published = None  # (epoch, k) of the last sample sent
        self._stop, self._wake = threading.Event(), threading.Event()
        self._t_offset = 0.0  # sim time of plant.k = 0 (moves on at a model rebuild)
        self._epoch = 0  # bumps at every reset / rebuild
        self._S_src, self._eclipse, self._t_S = 0.0, False, 0.0
        self._torque_stamp = -1  # newest accepted control_torque stamp, ns (order check, lockstep)
        self._t_torque: float | None = None  # sim time the torque was last refreshed (None: timeout disarmed)
        self._log_t0 = 0  # ns added to sim time for MCAP log time (grows at each reset)
        self._control_latency: list[float] = []  # sim s from a torque's stamp to its application
        self._running = values["node.autostart"]
        self._pacer = Pacer(values["sim.dt"], values["node.real_time_factor"], values["node.max_lag"])
        self._window = (time.monotonic(), 0, 0, 0.0)  # diagnostics window start: wall, steps, samples, sim time
        self._mcap = self._rerun = None
        self._shape_sampler = None
        self._names = {name: self.resolve_topic_name(name) for name in (*M.TOPICS, M.CLOCK_TOPIC, M.DIAGNOSTICS_TOPIC)}
        self._open_sinks(values)
        self._make_interfaces(values)
        self._gate = ros_params.ParameterGate(self, P.SCHEMA, values, self._prepare, self._apply_params)
        self._thread = threading.Thread(target=self._loop, name="plant-loop", daemon=True)
        self._thread.start()
        mode = "unlimited" if values["node.real_time_factor"] == 0 else f"x{values['node.real_time_factor']:g}"
        self.get_logger().info(
            f"plant ready: dt = {values['sim.dt']:g} s, telemetry every {self._n_pub} steps, pacing {mode},"
            f" /clock {'on' if clock_enabled(values) else 'off'}, {'running' if self._running else 'paused'}"
        )

    # --- set-up -----------------------------------------------------------------------------------------------------

    def _make_interfaces(self, values: dict) -> None:
        telemetry = qos(M.TELEMETRY, values["node.telemetry_reliability"], values["node.telemetry_depth"])
        self._pubs = {name: self.create_publisher(M.TOPICS[name][0], name, telemetry) for name in M.OUTPUT_TOPICS}
        clock_depth = max(10, values["node.telemetry_depth"])
        self._clock_pub = self.create_publisher(Clock, M.CLOCK_TOPIC, qos(M.TELEMETRY, "reliable", clock_depth))
        self._diag_pub = self.create_publisher(DiagnosticArray, M.DIAGNOSTICS_TOPIC, qos(M.COMMAND))
        command = qos(M.COMMAND)
        handlers = {"sun_flux": self._on_sun_flux, "illumination": self._on_illumination,
                    "eclipse": self._on_eclipse, "control_torque": self._on_control_torque}
        self._subs = [self.create_subscription(M.TOPICS[name][0], name, handlers[name], command)
                      for name in M.INPUT_TOPICS]
        self.create_service(Trigger, "~/reset", self._srv_reset)
        self.create_service(SetBool, "~/set_sunlight", self._srv_set_sunlight)
        self.create_service(SetBool, "~/run", self._srv_run)
        if self._mcap is not None:
            self.create_timer(MCAP_POLL_PERIOD, self._poll_mcap)

    def _recorded_topics(self, values: dict) -> list[str] | None:
        """Resolved names of ``log.topics`` (None: all); ValueError naming any topic the plant does not have."""
        wanted = values["log.topics"]
        if not wanted:
            return None
        known = set(self._names) | set(self._names.values())
        unknown = [t for t in wanted if t not in known]
        if unknown:
            raise ValueError(f"log.topics: unknown topic(s) {', '.join(unknown)}; allowed: "
                             f"{', '.join(self._names)} (relative, or resolved as {self._names['attitude']})")
        return [self._names.get(t, t) for t in wanted]

    def _topic_qos(self, values: dict) -> dict:
        """Resolved topic name → the QoS the plant offers or subscribes with (for the MCAP channel metadata)."""
        telemetry = qos(M.TELEMETRY, values["node.telemetry_reliability"], values["node.telemetry_depth"])
        out = {self._names[name]: telemetry for name in M.OUTPUT_TOPICS}
        out.update({self._names[name]: qos(M.COMMAND) for name in M.INPUT_TOPICS})
        out[self._names[M.CLOCK_TOPIC]] = qos(M.TELEMETRY, "reliable", max(10, values["node.telemetry_depth"]))
        out[self._names[M.DIAGNOSTICS_TOPIC]] = qos(M.COMMAND)
        return out

    def _open_sinks(self, values: dict) -> None:
        """MCAP logger and Rerun mirror, when configured (their modules are imported only then)."""
        topics = self._recorded_topics(values)
        if values["log.mcap_path"]:
            from ..io.mcap_writer import McapLogger

            try:
                self._mcap = McapLogger(values["log.mcap_path"], compression=values["log.compression"],
                                        topics=topics, qos=self._topic_qos(values))
            except (OSError, ValueError) as exc:
                raise ValueError(f"log.mcap_path {values['log.mcap_path']!r}: {exc}") from None
        if values["rerun.mode"] != "off":
            from ..viz.mirror import RerunMirror

            try:
                self._rerun = RerunMirror(
                    values["rerun.mode"], path=values["rerun.path"] or None, url=values["rerun.url"] or None,
                    grpc_port=values["rerun.grpc_port"], web_port=values["rerun.web_port"],
                    bind=values["rerun.bind"], model=self._plant.model,
                )
            except (OSError, ValueError) as exc:
                if self._mcap is not None:
                    self._mcap.close()
                raise ValueError(f"rerun.mode {values['rerun.mode']!r}: {exc}") from None

    # --- inputs (executor thread) -------------------------------------------------------------------------------------

    def _reject(self, topic: str, exc: Exception) -> None:
        self._count.rejected[topic] += 1
        self._count.last_rejection = str(exc)
        self.get_logger().warning(f"input rejected, state unchanged: {exc}", throttle_duration_sec=5.0)

    def _accept(self, topic: str, action, *args) -> None:
        self._count.accepted[topic] += 1
        self._inbox.put((action, args))
        self._wake.set()

    def _on_sun_flux(self, msg) -> None:
        try:
            S = M.flux_value(msg, self._values["node.max_flux"])
        except ValueError as exc:
            return self._reject("sun_flux", exc)
        self._accept("sun_flux", self._set_source_flux, S, "sun_flux", msg)

    def _on_illumination(self, msg) -> None:
        try:
            x = M.illumination_value(msg)
        except ValueError as exc:
            return self._reject("illumination", exc)
        self._accept("illumination", self._set_source_flux, None, "illumination", msg, x)

    def _on_eclipse(self, msg) -> None:
        self._accept("eclipse", self._set_eclipse, M.eclipse_value(msg), msg)

    def _on_control_torque(self, msg) -> None:
        try:
            u = M.torque_value(msg, self._values["node.max_torque"])
            stamp = M.torque_stamp(msg, self._torque_stamp, round(self._sim_time() * 1e9),
                                   self._values["node.max_stamp_lead"])
        except ValueError as exc:
            return self._reject("control_torque", exc)
        self._accept("control_torque", self._set_torque, u, msg)
        self._torque_stamp = stamp
        self._wake.set()  # after the stamp: _await_control clears, checks, then waits

    # --- services (executor thread) -----------------------------------------------------------------------------------

    def _request(self, action: str, value: bool = False) -> _Request:
        req = _Request(action, value)
        self._inbox.put((self._serve, (req,)))
        self._wake.set()
        if not req.done.wait(SERVICE_TIMEOUT):
            req.message = "queued; applies at the next step boundary"
        return req

    def _srv_reset(self, request, response):
        response.message = self._request("reset").message
        response.success = True
        return response

    def _srv_set_sunlight(self, request, response):
        response.message = self._request("sunlight", bool(request.data)).message
        response.success = True
        return response

    def _srv_run(self, request, response):
        response.message = self._request("run", bool(request.data)).message
        response.success = True
        return response

    # --- parameters (executor thread) ---------------------------------------------------------------------------------

    def _prepare(self, values: dict, changed: frozenset):
        """Check a complete new set; build the new model if physics changed (ValueError rejects the set)."""
        n_pub = publish_every(values)
        plant = build_plant(values) if changed & PHYSICS else None
        return values, n_pub, plant

    def _apply_params(self, prepared) -> None:
        self._param_sets.append(prepared)
        self._wake.set()

    # --- the loop (loop thread) ---------------------------------------------------------------------------------------

    def _loop(self) -> None:
        self._published = None
        paced = None  # the epoch the pacing schedule belongs to (None: restart it)
        while not self._stop.is_set():
            try:
                self._drain()
                self._maybe_diagnostics()
                p = self._plant
                if self._running and p.k % self._n_pub == 0 and self._published != (self._epoch, p.k):
                    stamp = self._publish()
                    self._published = (self._epoch, p.k)
                    if self._values["node.lockstep"]:
                        self._await_control(stamp)
                if not self._running or self._held():
                    paced = None
                    self._idle()
                    continue
                if paced != self._epoch:  # start, resume, reset or rebuild: step k is due now
                    self._pacer.restart(p.k)
                    paced = self._epoch
                p.step()
                self._count.steps += 1
                self._pace(p.k)
            except Exception as exc:  # the plant must keep running; report and carry on
                if not rclpy.ok(context=self.context):
                    return
                self._count.loop_errors += 1
                self._count.last_loop_error = f"{type(exc).__name__}: {exc}"
                self.get_logger().error(f"plant loop error: {self._count.last_loop_error}", throttle_duration_sec=5.0)
                self._stop.wait(0.1)

    def _pace(self, k: int) -> None:
        """Wait until step k is due; report a stall (catch-up or resync, see the module docstring)."""
        resyncs = self._pacer.resyncs
        self._pacer.wait(k, self._stop)
        late = self._pacer.last_late
        if self._pacer.resyncs != resyncs:
            self.get_logger().warning(
                f"pacing: {late:.3g} s behind real time at t = {self._sim_time():.9g} s > node.max_lag ="
                f" {self._values['node.max_lag']:g} s: schedule restarted, sim time now trails the wall clock by"
                f" {self._pacer.skipped:.3g} s more than at the start (no step skipped)", throttle_duration_sec=5.0)
        elif late > STALL_WARNING:
            self.get_logger().warning(
                f"pacing: {late:.3g} s behind real time at t = {self._sim_time():.9g} s: catching up"
                " (node.max_lag = 0)", throttle_duration_sec=5.0)

    def _await_control(self, stamp: int) -> None:
        """Lockstep: hold step k until the control torque computed from sample k is in, then apply it.

        Only control torques act over step k (their sample is already out);
        other inputs that came in meanwhile wait for the next step boundary,
        so that every sample shows the flux that acts from its instant on.
        """
        deadline = time.monotonic() + self._values["node.lockstep_timeout"]
        while True:
            self._wake.clear()
            if self._torque_stamp >= stamp:
                break
            remaining = deadline - time.monotonic()
            if remaining <= 0.0 or self._stop.is_set():
                self._count.lockstep_timeouts += 1
                return
            self._wake.wait(remaining)
        for action, args in self._take_inbox():  # only the torque acts now; the rest waits for the next step
            if action == self._set_torque:
                action(*args)
            else:
                self._deferred.append((action, args))

    def _idle(self) -> None:
        """Wait for a command (or the next diagnostics time) while paused or held."""
        due = self._window[0] + self._values["node.diagnostics_period"]
        self._wake.wait(max(0.0, min(0.1, due - time.monotonic())))
        self._wake.clear()

    def _held(self) -> bool:
        stop = self._values["node.stop_time"]
        return stop > 0.0 and self._sim_time() >= stop - 0.5 * self._plant.dt

    def _sim_time(self) -> float:
        return self._t_offset + self._plant.t

    def _drain(self) -> None:
        """Apply queued inputs, service requests and parameter sets; then the flux they imply."""
        deferred, self._deferred = self._deferred, []
        for action, args in deferred + self._take_inbox():
            action(*args)
        while self._param_sets and self._plant.k % self._n_pub == 0:  # on the sample grid only
            self._reconfigure(*self._param_sets.popleft())
        self._expire_torque()
        S = self._flux_in_use()
        if S != self._plant.S:
            self._plant.set_flux(S)
            self._t_S = self._sim_time()

    def _expire_torque(self) -> None:
        """node.torque_timeout: zero a torque that was not refreshed within that much sim time."""
        limit = self._values["node.torque_timeout"]
        if limit <= 0.0 or self._t_torque is None:
            return
        age = self._sim_time() - self._t_torque
        if age < limit - 0.5 * self._plant.dt:
            return
        self._t_torque = None
        self._count.torque_timeouts += 1
        self.get_logger().warning(
            f"control torque {self._plant.u:g} N m not refreshed for {age:.6g} s (node.torque_timeout ="
            f" {limit:g} s): set to 0 at t = {self._sim_time():.9g} s", throttle_duration_sec=5.0)
        self._plant.set_torque(0.0)

    def _take_inbox(self) -> list:
        items = []
        while True:
            try:
                items.append(self._inbox.get_nowait())
            except queue.Empty:
                return items

    def _flux_in_use(self) -> float:
        return 0.0 if self._eclipse else self._S_src

    def _log_time(self, stamp: int | None = None) -> int:
        """MCAP log time (ns) of sim time ``stamp`` (ns; default now): increasing across resets."""
        return self._log_t0 + (round(self._sim_time() * 1e9) if stamp is None else stamp)

    def _log(self, topic: str, msg, stamp: int | None = None) -> None:
        """Record ``msg`` on the resolved name of ``topic`` (publish_time = the sim-time stamp)."""
        if self._mcap is not None:
            stamp = round(self._sim_time() * 1e9) if stamp is None else stamp
            self._sink("mcap", self._mcap.write, self._names[topic], msg, self._log_time(stamp), stamp)

    def _poll_mcap(self) -> None:
        """Executor timer: let the open chunk reach the disk while the loop is idle (paused, held)."""
        mcap = self._mcap
        if mcap is not None:
            self._sink("mcap", mcap.poll)

    def _log_input(self, topic: str, msg) -> None:
        self._log(topic, msg)

    def _set_source_flux(self, S, topic: str, msg, illumination: float | None = None) -> None:
        self._S_src = self._values["thermal.S0"] * illumination if S is None else S
        self._log_input(topic, msg)

    def _set_eclipse(self, eclipse: bool, msg) -> None:
        self._eclipse = eclipse
        self._log_input("eclipse", msg)

    def _set_torque(self, u: float, msg) -> None:
        self._plant.set_torque(u)
        self._t_torque = self._sim_time()
        self._control_latency.append(self._sim_time() - M.stamp_ns(msg.header) * 1e-9)
        self._log_input("control_torque", msg)

    def _serve(self, req: _Request) -> None:
        if req.action == "reset":
            self._log_t0 = self._log_time() + round(self._plant.dt * 1e9)
            self._plant.reset()
            self._t_offset, self._t_S = 0.0, 0.0
            self._torque_stamp, self._t_torque = -1, None
            self._S_src, self._eclipse = 0.0, False
            self._epoch += 1
            req.message = "reset: rest state, t = 0 s, dark, no torque"
        elif req.action == "sunlight":
            self._S_src = self._values["thermal.S0"] if req.value else 0.0
            self._eclipse = False
            req.message = f"sunlight {'on' if req.value else 'off'}: S = {self._S_src:g} W/m^2 from t = " \
                          f"{self._sim_time():.9g} s"
        elif req.action == "run":
            self._running = req.value
            req.message = f"{'running' if req.value else 'paused'} at t = {self._sim_time():.9g} s"
        req.done.set()

    def _reconfigure(self, values: dict, n_pub: int, plant: Plant | None) -> None:
        old = self._values
        self._values, self._n_pub = values, n_pub
        if plant is not None:
            self._t_offset = self._sim_time()
            plant.set_torque(self._plant.u)
            plant.set_flux(self._flux_in_use())
            already_sent = self._published == (self._epoch, self._plant.k)
            self._plant, self._t_S = plant, self._t_offset
            self._epoch += 1
            if already_sent:  # paused or held: the sample at this instant went out before the rebuild
                self._published = (self._epoch, 0)
            self.get_logger().info(f"model rebuilt at t = {self._t_offset:.9g} s; state reset to rest")
        if plant is not None or any(old[k] != values[k] for k in ("node.real_time_factor", "node.max_lag")):
            self._pacer.configure(values["sim.dt"], values["node.real_time_factor"], values["node.max_lag"])
            self._pacer.restart(self._plant.k)

    def _publish(self) -> int:
        p = self._plant
        t = self._sim_time()
        stamp = round(t * 1e9)
        out = p.outputs()
        out["t"], out["t_S"] = t, self._t_S
        msgs = M.to_messages(out, stamp, self._values["node.frame_id"], self._values["node.reference_frame_id"])
        if clock_enabled(self._values):
            clock = Clock()
            clock.clock.sec, clock.clock.nanosec = divmod(stamp, 1_000_000_000)
            self._clock_pub.publish(clock)
            self._log(M.CLOCK_TOPIC, clock, stamp)
        for name, msg in msgs.items():
            self._pubs[name].publish(msg)
        self._count.samples += 1
        for name, msg in msgs.items():
            self._log(name, msg, stamp)
        if self._rerun is not None:
            sampler = self._shape_sampler
            if sampler is None or sampler.model is not p.model:
                from ..viz.drawing import ShapeSampler

                sampler = self._shape_sampler = ShapeSampler(p.model, np.linspace(0.0, p.model.app.L, SHAPE_POINTS))
            shape = sampler(p.z) if self._rerun.wants_shape(t) else None
            self._sink("rerun", self._rerun.log, t, out, sampler.x, shape)
        return stamp

    def _sink(self, name: str, call, *args) -> None:
        """Call a logging sink; a failing sink is reported and switched off, the plant carries on."""
        try:
            call(*args)
        except Exception as exc:  # a sink must never stop the plant
            self._count.sink_errors += 1
            self.get_logger().error(f"{name} output failed and is switched off: {type(exc).__name__}: {exc}")
            if name == "mcap":
                self._mcap = None
            else:
                self._rerun = None

    # --- diagnostics (loop thread) ------------------------------------------------------------------------------------

    def _maybe_diagnostics(self) -> None:
        now = time.monotonic()
        wall0, steps0, samples0, sim0 = self._window
        span = now - wall0
        if span < self._values["node.diagnostics_period"]:
            return
        c = self._count
        sim = self._sim_time()
        self._window = (now, c.steps, c.samples, sim)
        n_late, p50, p99, worst = self._pacer.take_lateness()
        overruns_before = getattr(self, "_overruns_reported", 0)
        self._overruns_reported = self._pacer.overruns
        array = self._diagnostics(
            span=span, steps=c.steps - steps0, samples=c.samples - samples0, sim_span=sim - sim0,
            lateness=(n_late, p50, p99, worst), new_overruns=self._pacer.overruns - overruns_before,
        )
        self._diag_pub.publish(array)
        self._log(M.DIAGNOSTICS_TOPIC, array)

    def _rerun_values(self) -> dict:
        """What the Rerun mirror delivered (empty without one)."""
        mirror = self._rerun
        if mirror is None:
            return {}
        return {"rerun_sent_rows": mirror.sent_rows, "rerun_dropped_rows": mirror.dropped,
                "rerun_error": mirror.error or ""}

    def _diagnostics(self, *, span, steps, samples, sim_span, lateness, new_overruns) -> DiagnosticArray:
        c, v = self._count, self._values
        rtf = v["node.real_time_factor"]
        state = ("held at stop_time" if self._held() else "running") if self._running else "paused"
        n_late, p50, p99, worst = lateness
        timing = DiagnosticStatus(name=f"{self.get_name()}: timing", hardware_id=self.get_fully_qualified_name())
        timing.level = DiagnosticStatus.ERROR if c.loop_errors else (
            DiagnosticStatus.WARN if new_overruns else DiagnosticStatus.OK)
        timing.message = f"{state}; achieved x{sim_span / span:.3g} of " + ("unlimited" if rtf == 0 else f"x{rtf:g}")
        timing.values = _key_values(
            sim_time_s=f"{self._sim_time():.9g}", state=state, target_real_time_factor=f"{rtf:g}",
            achieved_real_time_factor=f"{sim_span / span:.6g}", achieved_step_rate_hz=f"{steps / span:.6g}",
            achieved_publish_rate_hz=f"{samples / span:.6g}", publish_rate_sim_hz=f"{v['node.publish_rate']:g}",
            lateness_samples=n_late, lateness_p50_ms=f"{p50 * 1e3:.4g}", lateness_p99_ms=f"{p99 * 1e3:.4g}",
            lateness_max_ms=f"{worst * 1e3:.4g}", overruns_total=self._pacer.overruns,
            overruns_in_window=new_overruns, max_lag_s=f"{v['node.max_lag']:g}", resyncs_total=self._pacer.resyncs,
            resync_skipped_s=f"{self._pacer.skipped:.6g}", samples_total=c.samples, loop_errors=c.loop_errors,
            last_loop_error=c.last_loop_error, sink_errors=c.sink_errors, **self._rerun_values(),
        )
        latency, self._control_latency = self._control_latency, []
        lat = np.percentile(latency, [50.0, 99.0]) if latency else (math.nan, math.nan)
        rejected = sum(c.rejected.values())
        inputs = DiagnosticStatus(name=f"{self.get_name()}: inputs", hardware_id=self.get_fully_qualified_name())
        inputs.level = DiagnosticStatus.WARN if rejected or c.torque_timeouts else DiagnosticStatus.OK
        inputs.message = (f"{rejected} input(s) rejected" if rejected else "all inputs accepted") + (
            f"; {c.torque_timeouts} torque timeout(s)" if c.torque_timeouts else "")
        inputs.values = _key_values(
            rejected_total=rejected, **{f"rejected_{k}": n for k, n in c.rejected.items()},
            **{f"accepted_{k}": n for k, n in c.accepted.items()}, last_rejection=c.last_rejection,
            parameter_sets_rejected=self._gate.rejected, last_parameter_rejection=self._gate.last_rejection,
            flux_w_m2=f"{self._plant.S:.9g}", flux_since_s=f"{self._t_S:.9g}", eclipse=self._eclipse,
            control_torque_n_m=f"{self._plant.u:.9g}", control_latency_samples=len(latency),
            control_latency_p50_s=f"{lat[0]:.6g}", control_latency_p99_s=f"{lat[1]:.6g}",
            control_latency_max_s=f"{max(latency) if latency else math.nan:.6g}",
            lockstep_timeouts=c.lockstep_timeouts, torque_timeouts=c.torque_timeouts,
            torque_age_s=f"{self._sim_time() - self._t_torque:.6g}" if self._t_torque is not None else "",
        )
        array = DiagnosticArray(status=[timing, inputs])
        array.header.stamp = self.get_clock().now().to_msg()
        return array

    # --- shutdown -----------------------------------------------------------------------------------------------------

    def close(self) -> None:
        """Stop the loop thread, then close the MCAP file and the Rerun mirror."""
        self._stop.set()
        self._wake.set()
        if self._thread.is_alive():
            self._thread.join(timeout=5.0)
        for sink in (self._mcap, self._rerun):
            if sink is not None:
                try:
                    sink.close()
                except Exception as exc:  # report, but finish shutting down
                    print(f"plant: closing {type(sink).__name__} failed: {exc}", file=sys.stderr)
        self._mcap = self._rerun = None


def _key_values(**items) -> list[KeyValue]:
    return [KeyValue(key=k, value=str(v)) for k, v in items.items()]


GIL_SWITCH_INTERVAL = 0.0005
"""s; the loop thread and the executor thread share the GIL.  Python's default 5 ms lets a busy executor
delay a due step by up to 5 ms; 0.5 ms halved the p99 step lateness at 100 Hz (bench/bench_pacing.py)."""


def main(args=None) -> int:
    """Console script ``plant``."""
    sys.setswitchinterval(GIL_SWITCH_INTERVAL)
    return run(PlantNode, args, prog=NODE_NAME)


if __name__ == "__main__":
    sys.exit(main())
