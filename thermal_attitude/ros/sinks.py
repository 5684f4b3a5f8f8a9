"""The plant node's recording sinks: the MCAP writer process and the Rerun mirror process.

:class:`Sinks` opens what the parameters ask for (``log.mcap_path``: a
:class:`~thermal_attitude.io.mcap_process.McapWriterProcess`; ``rerun.mode``: a
:class:`~thermal_attitude.viz.mirror_process.MirrorProcess`; their modules are imported only then) and hands
each sample to them from the stepping thread.  Both are fed the same object, the sample's packed buffer
(:meth:`~thermal_attitude.ros.wire.SampleWire.encode_packed`): the MCAP recorder cuts it into topics at the
wire's spans, the mirror reads the outputs at the wire's offsets.  A sink that fails is reported in one line and
switched off; the plant carries on.
"""

from __future__ import annotations

import numpy as np
from rosgraph_msgs.msg import Clock

from ..topics import planar as M


class Sinks:
    """MCAP and Rerun for one plant node (see the module docstring).

    Parameters
    ----------
    values
        The node's start-up parameter values (``log.*``, ``rerun.*``).
    model
        The plant's model (the mirror's layout: planar or 3-axis).
    names
        {relative topic: resolved name}.
    topics
        The resolved names ``log.topics`` records (None: all).
    topic_qos
        {resolved name: QoS profile} for the MCAP channels' metadata.
    logger
        The node's logger (a failed sink's line).

    Raises
    ------
    ValueError
        A sink could not be opened (the parameter and the reason).
    """

    def __init__(self, values: dict, model, names: dict, topics, topic_qos: dict, logger):
        self._names, self._logger = names, logger
        self.mcap = self.rerun = None
        self._feeds: list = []  # (name, sink) of the open sinks, whose passes poll() makes
        self.errors = 0
        self._rows: tuple | None = None  # (wire, /clock on, the MCAP recorder of a sample's row)
        self._mirrored = None  # the wire whose row layout the mirror was given
        self._drawn = None  # the model the mirror's drawing frames were given
        if values["log.mcap_path"]:
            from ..io.mcap_process import McapWriterProcess

            try:
                # chunks bounded by 1 MiB and 0.5 s of wall time (a log-time bound would give chunks of a few ms
                # in fast mode)
                self.mcap = McapWriterProcess(values["log.mcap_path"], compression=values["log.compression"],
                                              topics=topics, qos=topic_qos, chunk_span=None)
            except (OSError, ValueError) as exc:
                raise ValueError(f"log.mcap_path {values['log.mcap_path']!r}: {exc}") from None
        if values["rerun.mode"] != "off":
            from ..viz.mirror_process import MirrorProcess

            try:
                self.rerun = MirrorProcess(
                    values["rerun.mode"], path=values["rerun.path"] or None, url=values["rerun.url"] or None,
                    grpc_port=values["rerun.grpc_port"], web_port=values["rerun.web_port"],
                    bind=values["rerun.bind"], model=model,
                )
            except (OSError, ValueError) as exc:
                self.close()
                raise ValueError(f"rerun.mode {values['rerun.mode']!r}: {exc}") from None
        self._feeds = [(name, feed) for name, feed in (("mcap", self.mcap), ("rerun", self.rerun)) if feed is not None]
        self.active = bool(self._feeds)
        """Whether any sink is open (the plant skips the calls otherwise)."""

    # -- the stepping thread
    def write(self, topic: str, msg, log_time: int, stamp: int) -> None:
        """Record one message on the resolved name of ``topic``."""
        if self.mcap is not None:
            try:
                self.mcap.write(self._names[topic], msg, log_time, stamp)
            except Exception as exc:  # a sink must never stop the plant
                self.failed("mcap", exc)

    def sample(self, t: float, out: dict, wire, clock: bytes | None, blob: bytes | None, data: dict,
               log_time: int, stamp: int, plant) -> None:
        """Queue the sample at sim time t: its MCAP row (/clock when published, every topic: the wire's buffer,
        unless it gave none) and its mirror row (the same buffer, or the outputs packed here), after its drawing
        frame when one is due.  The plant calls it before its sends: a sample received is a sample recorded, even
        when a signal ends the context mid-sample."""
        if self.mcap is not None:
            try:
                rows = self._rows
                if rows is None or rows[0] is not wire or rows[1] != (clock is not None):
                    rows = self._rows = (wire, clock is not None, self._recorder(wire, clock, blob, data))
                head = () if clock is None else (clock,)
                rows[2](log_time, stamp, (*head, *data.values()) if blob is None else (*head, blob))
            except Exception as exc:  # a sink must never stop the plant
                self.failed("mcap", exc)
        if self.rerun is not None:
            self._mirror(t, out, wire, blob, plant)

    def _recorder(self, wire, clock: bytes | None, blob: bytes | None, data: dict):
        """The MCAP recorder of this wire's rows: packed at the wire's spans when it gives a buffer."""
        names = [(self._names[M.CLOCK_TOPIC], Clock)] * (clock is not None)
        names += [(self._names[name], wire.types[name]) for name in data]
        if blob is None:
            return self.mcap.rows(names)
        head = 0 if clock is None else len(clock)
        spans = [(0, head)] * (clock is not None) + [(head + a, head + b) for a, b in wire.spans.values()]
        return self.mcap.packed(names, spans, head + len(blob))

    def poll(self) -> None:
        """The writer processes' passes, when due: after a sample's sends, never before."""
        for name, feed in self._feeds:
            try:
                feed.poll()
            except Exception as exc:  # a sink must never stop the plant
                self.failed(name, exc)

    def _mirror(self, t: float, out: dict, wire, blob: bytes | None, plant) -> None:
        try:
            mirror = self.rerun
            if blob is None:
                blob, offsets = _packed_outputs(out)
                if self._mirrored != offsets:
                    self._mirrored = offsets
                    mirror.rows(offsets, len(blob))
            elif self._mirrored is not wire:
                self._mirrored = wire
                mirror.rows(wire.offsets, len(blob))
            if mirror.wants_shape(t):
                self._frame(t, plant)
            mirror.log(t, blob)
        except Exception as exc:  # a sink must never stop the plant
            self.failed("rerun", exc)

    def _frame(self, t: float, p) -> None:
        """The drawing frame: the plant's state (the child samples the shape), and the sun when it is in N (a
        3-axis plant with sun.frame inertial); the model first when it is new (a rebuild)."""
        sun = hasattr(p, "body_frame") and not p.body_frame
        if self._drawn is not p.model:
            self._drawn = p.model
            self.rerun.model(p.model, sun)
        self.rerun.log_frame(t, p.z, p.sun_vector if sun else None)

    def failed(self, name: str, exc: Exception) -> None:
        """Report a failed sink and switch it off."""
        self.errors += 1
        self._logger.error(f"{name} output failed and is switched off: {type(exc).__name__}: {exc}")
        if name == "mcap":
            self.mcap = None
        else:
            self.rerun = None
        self._feeds = [(n, f) for n, f in self._feeds if n != name]

    # -- diagnostics
    def values(self) -> dict:
        """What the sinks delivered, held and dropped (the /diagnostics timing status's keys)."""
        out = {"sink_errors": self.errors}
        mirror, mcap = self.rerun, self.mcap
        if mirror is not None:
            out.update(rerun_sent_rows=mirror.sent_rows, rerun_dropped_rows=mirror.dropped,
                       rerun_error=mirror.rerun_error or mirror.error or "")
        if mcap is not None:
            out.update(mcap_written_messages=mcap.message_count, mcap_queued_rows=mcap.queued,
                       mcap_dropped_messages=mcap.dropped, mcap_error=mcap.error or "")
        return out

    def close(self) -> None:
        """Close the MCAP file and the Rerun mirror (each waits for its child to finish)."""
        for sink in (self.mcap, self.rerun):
            if sink is not None:
                try:
                    sink.close()
                except Exception as exc:  # report, but finish shutting down
                    self._logger.error(f"closing {type(sink).__name__} failed: {exc}")
        self.mcap = self.rerun = None
        self._feeds = []


def _packed_outputs(out: dict) -> tuple[bytes, dict[str, int]]:
    """A row of the scalar outputs as float64 (a wire without a buffer), and their offsets."""
    names = [k for k, v in out.items() if np.ndim(v) == 0]
    return np.array([out[k] for k in names], dtype="<f8").tobytes(), {k: 8 * i for i, k in enumerate(names)}
