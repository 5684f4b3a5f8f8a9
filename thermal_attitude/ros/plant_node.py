"""``plant``: the thermally disturbed spacecraft as a ROS 2 node, the time source of a GNC loop.

The node is a thin adapter over the ROS-free :class:`~thermal_attitude.runtime.runner.Runtime`,
whose stepping thread (not an rclpy timer) owns the plant: it steps the physics
at ``sim.dt``, applies inputs at step boundaries, serves the services and hands
every ``round(1/(rate dt))``-th step to the node, which publishes it.  It is
paced by absolute deadlines (:mod:`~thermal_attitude.runtime.pacing`): real time
(``node.real_time_factor`` = 1), a factor faster or slower, or unlimited (0).
The node keeps the publishers, subscriptions, services, parameters,
diagnostics and the recording sinks.
Sim time is exactly k dt; every header stamp, /clock and /diagnostics carry it.
/clock is published at each telemetry sample unless ``node.publish_clock``
says otherwise.  What a /clock subscriber is guaranteed: the ticks it
receives are strictly increasing multiples of the sample period (until a
``~/reset``, which restarts at 0), and, the writer being reliable with
history max(10, node.telemetry_depth), the last tick before the plant pauses
or holds always arrives.  In unlimited mode a subscriber whose callback
falls more than its own queue depth behind the plant loses the oldest ticks
of its queue: DDS reliability holds between the writer's and the reader's
histories, not up to the application, so no publisher setting can prevent
it.  Every tick arrives when the subscriber keeps up: at a finite
``node.real_time_factor`` it can follow, or in ``node.lockstep``, where the
plant waits for the controller's answer to each sample.

Inputs arrive on executor callbacks.  They are checked on arrival (a NaN,
±inf, negative or absurd value is rejected with a throttled warning and
counted in /diagnostics; the state is not touched) and queued in the
runtime's inbox, which applies them at the next step boundary, before the
sample of that step is computed, so the input acts over that step exactly as
in the batch :func:`simulate` (docs/ros_node.md, "Input timing").  The sim
time at which the flux took its current value is published as
``sun_flux_applied.vector.y``.  The flux in use is 0 while ``eclipse`` is true,
else the last ``sun_flux`` (or ``illumination`` × thermal.S0).

Policies (reliability):

* Control-torque stamps are sim time (:func:`thermal_attitude.runtime.inbox.checked_stamp`): a stamp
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
/diagnostics, or only the names in ``log.topics``.  The stepping thread only
queues each sample's bytes (one row: /clock and the telemetry); a writer
process (:mod:`thermal_attitude.io.mcap_process`) builds the records, chunks
and file writes, and closes a chunk within the flush interval (0.5 s of wall
time), so a paused plant's data reaches the disk too; it finishes the file
when its input closes, even after a SIGKILL of the plant.  A full queue drops rows, counted in /diagnostics
(``mcap_dropped_messages``): the plant never waits for the disk.  Log time is sim
time plus an offset that grows at each ``~/reset`` by the sim time reached
plus one step, so it keeps increasing across resets; header stamps (and
publish_time) restart at 0.  The Rerun mirror (``rerun.mode``) is a child
process too (:mod:`thermal_attitude.viz.mirror_process`), fed the same
buffer; both are the :class:`~.sinks.Sinks` of the node.

Parameters are the whole :data:`thermal_attitude.model.params.SCHEMA` (every rejected set is
counted and logged; whole numbers are accepted for floats: :mod:`.parameters`).  A change of
any physics parameter (hub.*, appendage.*, thermal.*, sim.dt; for the 3-axis
plant hub.*, appendages.*, sun.frame, sun.direction, sun.S0, sim.dt) rebuilds
the model at the next telemetry sample (so the sample grid is kept), while
sim time and the held inputs carry on, and so does the state.  The planar
plant keeps θ, θ̇, ΔT and the modal coordinates and rates where the modes
are unchanged (L, rhoA, EI, m_tip, N_modes); where they change, the appendage
restarts at its quasistatic shape (q = 0, q̇ = 0)
(:meth:`~thermal_attitude.runtime.planar.PlanarPlant.take_state`).  The
3-axis plant keeps the attitude, ω, ΔT, and the modal state of every
appendage whose modes are unchanged
(:meth:`~thermal_attitude.runtime.spacecraft.SpacecraftRuntimePlant.take_state`).
A change that cannot carry the state (another N_modes, a 3-axis kind,
a finite-difference thermal model) is rejected with the reason.  The 3-axis
``initial.*`` only changes what ``~/reset`` restores.
Other node.* changes apply at the next sample as well; node.telemetry_*,
log.* and rerun.* are start-up only (read-only).  sim.duration is for batch
runs.  Both plants follow the config's sun.* schedule from t = 0 and after
every ``~/reset`` until a flux input replaces it (:mod:`thermal_attitude.runtime.sunlit`);
a sun.* change applies from that instant.

Services: ``~/reset`` (std_srvs/Trigger): t = 0, no torque, the planar
plant at rest, the 3-axis one at ``initial.*``, both under the config's sun
schedule again (/clock jumps back to 0); ``~/set_sunlight`` (std_srvs/SetBool): flux thermal.S0
and eclipse off, or flux 0 (either ends the schedule); ``~/run`` (std_srvs/SetBool): step or pause.
"""

from __future__ import annotations

import math
import sys
import time
from functools import partial

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from std_srvs.srv import SetBool, Trigger

from ..runtime.planar import publish_every
from ..runtime.runner import Runtime
from ..topics import planar as M
from . import engines
from . import parameters as ros_params
from .qos import qos
from .sinks import Sinks
from .spin import run
from .wire import MessageWire, SampleWire, clock_bytes

NODE_NAME = "plant"
USAGE = """\
usage: plant [--help] [--ros-args --params-file FILE [-p NAME:=VALUE ...] [-r __ns:=/NS]]

The thermally disturbed spacecraft plant, the time source of a GNC loop.

  --params-file FILE   a parameter file: config/boom.yaml, config/solar_panel.yaml (planar, the paper's model),
                       or one with an appendage list, e.g. config/boom_3axis.yaml (3-axis)
                       (share/thermal_attitude/config/ after colcon build; key '/**/plant:' applies in any namespace)
key parameters:
  sim.dt                  physics step [s]
  node.publish_rate       telemetry rate [Hz]; 1/(rate dt) must be a whole number
  node.real_time_factor   1 = real time, 0 = unlimited (fast mode, publishes /clock)
  node.lockstep           after each sample, wait for the control_torque stamped with it
  appendage.*, hub.*, thermal.*   the planar spacecraft (a change rebuilds the model, the state carried over)
  sun.mode                the flux from t = 0 until an input: sunrise, eclipses, orbit, or dark (inputs only)
  hub.J_hub, appendages.*         the 3-axis spacecraft (docs/spacecraft.md)
reference: docs/parameters.md (every parameter, unit and range), docs/ros_node.md;
topics: thermal_attitude/topics/planar.py (planar), thermal_attitude/topics/spacecraft.py (3-axis)
"""


def clock_enabled(values: dict) -> bool:
    """Whether /clock is published: 'always', 'never', or 'auto' = unless running at real time."""
    mode = values["node.publish_clock"]
    return mode == "always" or (mode == "auto" and values["node.real_time_factor"] != 1.0)


class PlantNode(ros_params.GatedParameters, Node):
    """The ``plant`` node (see the module docstring)."""

    def __init__(self, *, context=None):
        super().__init__(NODE_NAME, context=context)
        self._engine = engine = engines.select(ros_params.overrides(self))
        values = ros_params.startup_values(self, engine.schema, engine.validate)
        n_pub = publish_every(values)
        plant = engine.build(values)
        ros_params.declare(self, engine.schema, values, read_only=engine.start_only)
        self._log_t0 = 0  # ns added to sim time for MCAP log time (grows at each reset)
        self._window = (time.monotonic(), 0, 0, 0.0)  # diagnostics window start: wall, steps, samples, sim time
        self._overruns_reported = 0
        self._range_warned: set[str] = set()  # range notes already logged (per plant: a rebuild checks afresh)
        self._wire: tuple[tuple, SampleWire] | None = None  # (frame ids, output names) and their skeletons
        self._prepared: tuple | None = None  # (outputs, their bytes, wire) of the sample computed ahead
        self._names = {name: self.resolve_topic_name(name)
                       for name in (*engine.outputs, *engine.inputs, M.CLOCK_TOPIC, M.DIAGNOSTICS_TOPIC)}
        self._sinks = Sinks(values, plant.plant.model, self._names, self._recorded_topics(values),
                            self._topic_qos(values), self.get_logger())
        self._sample_wire(values, plant.outputs())  # the skeletons now, not at the first sample
        logger = self.get_logger()
        self._rt = Runtime(
            plant, values, n_pub, tuple(engine.inputs), on_sample=self._publish, on_input=self._log_input,
            on_reject=self._reject, on_tick=self._maybe_diagnostics, on_reset=self._on_reset,
            on_rebuild=self._on_rebuild, warn=partial(logger.warning, throttle_duration_sec=5.0),
            on_error=self._loop_error,
            on_prepare=self._prepare_sample if self._sinks.rerun is None else None,
            lockstep_peers=self._lockstep_peers,
        )
        self._make_interfaces(values)
        self._gate = ros_params.ParameterGate(self, engine.schema, values, self._prepare, self._apply_params,
                                              read_only=engine.start_only, validate=engine.validate)
        self._rt.start()
        mode = "unlimited" if values["node.real_time_factor"] == 0 else f"x{values['node.real_time_factor']:g}"
        logger.info(f"{engine.name} engine: {engine.summary(plant)}")
        logger.info(
            f"plant ready: dt = {values['sim.dt']:g} s, telemetry every {n_pub} steps, pacing {mode},"
            f" /clock {'on' if clock_enabled(values) else 'off'}, {'running' if self._rt.running else 'paused'}"
        )

    # --- set-up -----------------------------------------------------------------------------------------------------

    def _clock_qos(self, values: dict):
        return qos(M.TELEMETRY, "reliable", max(10, values["node.telemetry_depth"]))

    def _make_interfaces(self, values: dict) -> None:
        telemetry = qos(M.TELEMETRY, values["node.telemetry_reliability"], values["node.telemetry_depth"])
        # No QoS event handlers (rclpy's default ones log an incompatible QoS or type between a writer and a reader,
        # which the other end's node logs too): each is a waitable the executor polls at every wake, and the 34 of
        # them cost each lockstep answer more than the plant's own work for it (docs/live.md)
        quiet = PublisherEventCallbacks(use_default_callbacks=False)
        self._pubs = {name: self.create_publisher(cls, name, telemetry, event_callbacks=quiet)
                      for name, cls in self._engine.outputs.items()}
        self._clock_pub = self.create_publisher(Clock, M.CLOCK_TOPIC, self._clock_qos(values), event_callbacks=quiet)
        # rclpy's serialized publish without Publisher.publish's per-call guard against a concurrent destroy: these
        # publishers live as long as the node, and the runtime stops before the node is destroyed (close)
        self._send = {name: pub.handle.publish_raw for name, pub in self._pubs.items()}
        self._send_clock = self._clock_pub.handle.publish_raw
        self._diag_pub = self.create_publisher(DiagnosticArray, M.DIAGNOSTICS_TOPIC, qos(M.COMMAND),
                                               event_callbacks=quiet)
        command = qos(M.COMMAND)
        deaf = SubscriptionEventCallbacks(use_default_callbacks=False)
        self._subs = [self.create_subscription(cls, name, partial(self._on_input, name), command, event_callbacks=deaf)
                      for name, cls in self._engine.inputs.items()]
        self.create_service(Trigger, "~/reset", self._srv_reset)
        self.create_service(SetBool, "~/set_sunlight", partial(self._srv_bool, "sunlight"))
        self.create_service(SetBool, "~/run", partial(self._srv_bool, "run"))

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
        out = {self._names[name]: telemetry for name in self._engine.outputs}
        out.update({self._names[name]: qos(M.COMMAND) for name in self._engine.inputs})
        out[self._names[M.CLOCK_TOPIC]] = self._clock_qos(values)
        out[self._names[M.DIAGNOSTICS_TOPIC]] = qos(M.COMMAND)
        return out

    # --- inputs and services (executor thread) ----------------------------------------------------------------------

    def _reject(self, topic: str, exc: ValueError) -> None:
        self.get_logger().warning(f"input rejected, state unchanged: {exc}", throttle_duration_sec=5.0)

    def _on_input(self, topic: str, msg) -> None:
        e = self._engine
        stamp = (msg.header.stamp.sec, msg.header.stamp.nanosec) if topic in e.stamped else None
        self._rt.offer(topic, e.setters[topic], partial(e.read_input, topic, msg, self._rt.values), stamp=stamp,
                       tag=msg)

    def _srv_reset(self, request, response):
        response.message, response.success = self._rt.request("reset"), True
        return response

    def _srv_bool(self, action: str, request, response):
        response.message, response.success = self._rt.request(action, bool(request.data)), True
        return response

    def _prepare(self, values: dict, changed: frozenset):
        """Check a complete new set; build the new plant if physics changed (ValueError rejects the set)."""
        n_pub = publish_every(values)
        rebuild = bool(changed & self._engine.rebuild)
        if rebuild:
            self._engine.check_rebuild(self._gate.values, values)
        return values, n_pub, self._engine.build(values) if rebuild else None

    def _apply_params(self, prepared) -> None:
        self._rt.reconfigure(*prepared)

    # --- runtime callbacks (stepping thread) --------------------------------------------------------------------------

    def _loop_error(self, text: str) -> None:
        """A failed step, reported (throttled) unless a signal shut the context down (publishes fail till close)."""
        if self.context.ok():
            self.get_logger().error(f"plant loop error: {text}", throttle_duration_sec=5.0)

    def _on_reset(self, t: float) -> None:
        self._log_t0 = self._log_time() + round(self._rt.plant.dt * 1e9)

    def _on_rebuild(self, t: float) -> None:
        self._range_warned = set()
        summary = self._engine.summary(self._rt.plant)
        state = "state carried over" if hasattr(self._rt.plant, "take_state") else "state reset to rest"
        self.get_logger().info(f"model rebuilt at t = {t:.9g} s; {state}; {summary}")

    def _log_time(self, stamp: int | None = None) -> int:
        """MCAP log time (ns) of sim time ``stamp`` (ns; default now): increasing across resets."""
        return self._log_t0 + (round(self._rt.t * 1e9) if stamp is None else stamp)

    def _log(self, topic: str, msg, stamp: int | None = None) -> None:
        """Record ``msg`` on the resolved name of ``topic`` (publish_time = the sim-time stamp)."""
        if self._sinks.mcap is not None:
            stamp = round(self._rt.t * 1e9) if stamp is None else stamp
            self._sinks.write(topic, msg, self._log_time(stamp), stamp)

    def _log_input(self, item) -> None:
        if item.tag is not None:
            self._log(item.topic, item.tag)

    def _sample_wire(self, values: dict, out: dict) -> SampleWire | MessageWire:
        """The telemetry skeletons for these frame ids and outputs (found again when either changes)."""
        frames = (values["node.frame_id"], values["node.reference_frame_id"])
        key = (frames, tuple(out))
        if self._wire is None or self._wire[0] != key:
            build = partial(_engine_messages, self._engine, dict(values))
            try:
                wire = SampleWire(build, out, _derived)
            except Exception as exc:  # outputs the probe cannot imitate: serialise every message instead
                self.get_logger().warning(f"telemetry serialised from messages: no skeletons ({exc})")
                wire = MessageWire(build, out)
            if wire.fallback and isinstance(wire, SampleWire):
                self.get_logger().warning(f"telemetry serialised from messages (no skeleton): {wire.fallback}")
            self._wire = (key, wire)
        return self._wire[1]

    def _prepare_sample(self, t: float, out: dict) -> None:
        """Serialise the sample due at t ahead of its deadline (the runtime's ``on_prepare``)."""
        wire = self._sample_wire(self._rt.values, out)
        self._prepared = (out, wire.encode_packed(out, round(t * 1e9)), wire)

    def _publish(self, t: float, out: dict) -> None:
        """One sample: serialised once (:mod:`.wire`), ahead when prepared; the same bytes to DDS and MCAP."""
        values = self._rt.values
        stamp = round(t * 1e9)
        prepared, self._prepared = self._prepared, None
        if prepared is not None and prepared[0] is out:
            (blob, data), wire = prepared[1], prepared[2]
        else:
            wire = self._sample_wire(values, out)
            blob, data = wire.encode_packed(out, stamp)
        clock = clock_bytes(stamp) if clock_enabled(values) else None
        sinks = self._sinks
        if sinks.active:  # queued before any send (Sinks.sample)
            sinks.sample(t, out, wire, clock, blob, data, self._log_t0 + stamp, stamp, self._rt.plant.plant)
        send = self._send
        first = data.get("imu")
        if first is not None:
            send["imu"](first)  # the controller's input leaves first
        if clock is not None:
            self._send_clock(clock)
        for name, payload in data.items():
            if name != "imu":
                send[name](payload)
        if sinks.active:
            sinks.poll()  # the writer processes' passes, when due: after the sends, never before

    def _lockstep_peers(self) -> bool:
        """A controller is matched both ways: it publishes control_torque to us and reads our imu."""
        torque = next((s for s in self._subs if s.topic_name.rsplit("/", 1)[-1] == "control_torque"), None)
        imu = self._pubs.get("imu")
        return ((torque is None or torque.get_publisher_count() > 0)
                and (imu is None or imu.get_subscription_count() > 0))

    # --- diagnostics (stepping thread) --------------------------------------------------------------------------------

    def _maybe_diagnostics(self) -> None:
        self._warn_range()
        now = time.monotonic()
        wall0, steps0, samples0, sim0 = self._window
        span = now - wall0
        if span < self._rt.values["node.diagnostics_period"]:
            return
        s = self._rt.stats
        sim = self._rt.t
        self._window = (now, s.steps, s.samples, sim)
        pacer = self._rt.pacer
        lateness = pacer.take_lateness()
        new_overruns, self._overruns_reported = pacer.overruns - self._overruns_reported, pacer.overruns
        array = DiagnosticArray(status=[
            self._timing_status(span, s.steps - steps0, s.samples - samples0, sim - sim0, lateness, new_overruns),
            self._inputs_status(), self._range_status(),
        ])
        array.header = M.header(round(sim * 1e9), "")
        self._diag_pub.publish(array)
        self._log(M.DIAGNOSTICS_TOPIC, array)

    def _status(self, part: str) -> DiagnosticStatus:
        return DiagnosticStatus(name=f"{self.get_name()}: {part}", hardware_id=self.get_fully_qualified_name())

    def _timing_status(self, span, steps, samples, sim_span, lateness, new_overruns) -> DiagnosticStatus:
        rt, s, v = self._rt, self._rt.stats, self._rt.values
        rtf = v["node.real_time_factor"]
        state = ("held at stop_time" if rt.held() else "running") if rt.running else "paused"
        n_late, p50, p99, worst = lateness
        overhead, s.overhead = np.asarray(s.overhead) * 1e6, []
        o50, o99, omax = np.percentile(overhead, [50.0, 99.0, 100.0]) if overhead.size else (math.nan,) * 3
        timing = self._status("timing")
        timing.level = DiagnosticStatus.ERROR if s.loop_errors else (
            DiagnosticStatus.WARN if new_overruns else DiagnosticStatus.OK)
        timing.message = f"{state}; achieved x{sim_span / span:.3g} of " + ("unlimited" if rtf == 0 else f"x{rtf:g}")
        timing.values = _key_values(
            sim_time_s=f"{rt.t:.9g}", state=state, target_real_time_factor=f"{rtf:g}",
            achieved_real_time_factor=f"{sim_span / span:.6g}", achieved_step_rate_hz=f"{steps / span:.6g}",
            achieved_publish_rate_hz=f"{samples / span:.6g}", publish_rate_sim_hz=f"{v['node.publish_rate']:g}",
            lateness_samples=n_late, lateness_p50_ms=f"{p50 * 1e3:.4g}", lateness_p99_ms=f"{p99 * 1e3:.4g}",
            lateness_max_ms=f"{worst * 1e3:.4g}", overhead_per_sample_p50_us=f"{o50:.4g}",
            overhead_per_sample_p99_us=f"{o99:.4g}", overhead_per_sample_max_us=f"{omax:.4g}",
            overruns_total=rt.pacer.overruns,
            overruns_in_window=new_overruns, max_lag_s=f"{v['node.max_lag']:g}", resyncs_total=rt.pacer.resyncs,
            resync_skipped_s=f"{rt.pacer.skipped:.6g}", samples_total=s.samples, loop_errors=s.loop_errors,
            last_loop_error=s.last_loop_error, **self._sinks.values(),
        )
        return timing

    def _warn_range(self) -> None:
        """Log each new note of the plant's range check once (the 3-axis plant's ``range_notes``)."""
        notes = getattr(self._rt.plant, "range_notes", {})
        for key in notes.keys() - self._range_warned:
            self._range_warned.add(key)
            self.get_logger().warning(f"model range: {notes[key]}")

    def _range_status(self) -> DiagnosticStatus:
        notes = getattr(self._rt.plant, "range_notes", {})
        status = self._status("model range")
        status.level = DiagnosticStatus.WARN if notes else DiagnosticStatus.OK
        status.message = f"{len(notes)} range warning(s)" if notes else "within the model's range"
        status.values = _key_values(**{key.replace("/", "_"): text for key, text in notes.items()})
        return status

    def _inputs_status(self) -> DiagnosticStatus:
        rt, s = self._rt, self._rt.stats
        counts, p = rt.inbox.counts, rt.plant
        latency, s.control_latency = s.control_latency, []
        lat = np.percentile(latency, [50.0, 99.0]) if latency else (math.nan, math.nan)
        rejected = sum(counts.rejected.values())
        age = rt.torque_age()
        inputs = self._status("inputs")
        inputs.level = DiagnosticStatus.WARN if rejected or s.torque_timeouts else DiagnosticStatus.OK
        inputs.message = (f"{rejected} input(s) rejected" if rejected else "all inputs accepted") + (
            f"; {s.torque_timeouts} torque timeout(s)" if s.torque_timeouts else "")
        inputs.values = _key_values(
            rejected_total=rejected, **{f"rejected_{k}": n for k, n in counts.rejected.items()},
            **{f"accepted_{k}": n for k, n in counts.accepted.items()}, last_rejection=counts.last_rejection,
            parameter_sets_rejected=self._gate.rejected, last_parameter_rejection=self._gate.last_rejection,
            flux_w_m2=f"{p.S:.9g}", flux_since_s=f"{p.t_S:.9g}", eclipse=p.eclipse,
            control_torque_n_m=" ".join(f"{u:.9g}" for u in np.atleast_1d(p.torque)),
            control_latency_samples=len(latency),
            control_latency_p50_s=f"{lat[0]:.6g}", control_latency_p99_s=f"{lat[1]:.6g}",
            control_latency_max_s=f"{max(latency) if latency else math.nan:.6g}",
            lockstep_timeouts=s.lockstep_timeouts, lockstep_answers_on_arrival=s.answers_served_on_arrival,
            torque_timeouts=s.torque_timeouts,
            torque_age_s="" if age is None else f"{age:.6g}",
        )
        return inputs

    # --- shutdown -----------------------------------------------------------------------------------------------------

    def close(self) -> None:
        """Stop the stepping thread, then close the MCAP file and the Rerun mirror."""
        self._rt.stop()
        self._sinks.close()


def _engine_messages(engine, values: dict, out: dict, stamp: int) -> dict:
    return engine.to_messages(out, stamp, values)


def _derived(out: dict) -> dict:
    """What the telemetry computes from the outputs rather than copies: the quaternion of θ about B3."""
    if "theta" not in out:
        return {}
    _, _, qz, qw = M.quaternion_z(out["theta"])
    return {"quaternion.z": qz, "quaternion.w": qw}


def _key_values(**items) -> list[KeyValue]:
    return [KeyValue(key=k, value=str(v)) for k, v in items.items()]


GIL_SWITCH_INTERVAL = 0.0005
"""s; the stepping thread and the executor thread share the GIL.  Python's default 5 ms lets a busy executor
delay a due step by up to 5 ms; 0.5 ms halved the p99 step lateness at 100 Hz (bench/bench_pacing.py)."""


def main(args=None) -> int:
    """Console script ``plant``."""
    sys.setswitchinterval(GIL_SWITCH_INTERVAL)
    return run(PlantNode, args, prog=NODE_NAME, usage=USAGE)


if __name__ == "__main__":
    sys.exit(main())
