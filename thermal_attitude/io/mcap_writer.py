"""Record ROS 2 messages to rosbag2-compatible MCAP files with ``mcap.writer.Writer`` (no rosbag2 needed).

The file layout follows rosbag2's MCAP storage plugin (Jazzy):

* header profile ``ros2``;
* one Schema per message type: name ``pkg/msg/Type``, encoding ``ros2msg``,
  data = the full concatenated ``.msg`` text with every dependency
  (:func:`~thermal_attitude.io.ros_types.message_definition`);
* one Channel per topic: message encoding ``cdr``, metadata
  ``offered_qos_profiles`` (rosbag2 v9 YAML) and ``topic_type_hash`` (RIHS01);
* Message records with ``log_time`` = the sim-time stamp (made increasing
  across resets by the node) and ``publish_time`` = the sim-time stamp too,
  for live and batch runs alike;
* zstd- or lz4-compressed chunks with message indexes, a ``rosbag2``
  Metadata record (``serialized_metadata``), and mcap's summary: Schemas,
  Channels, Statistics, chunk and metadata indexes, summary offsets, footer.

CDR payloads come from :mod:`thermal_attitude.io.cdr` (zero padding, so the
same inputs give the same bytes).

Data reaches the kernel one chunk at a time.  A chunk is finished (``Writer.flush``)
when it holds ``chunk_size`` bytes, spans ``chunk_span`` seconds of log time, or has
been open ``flush_interval`` seconds of wall time; a killed process therefore loses
at most the open chunk (<= 0.5 s of data by default), and
:mod:`thermal_attitude.io.mcap_reader` recovers everything before it.
"""

from __future__ import annotations

import json
import os
import signal
import threading
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from mcap.writer import CompressionType, Writer

from .cdr import serialize
from .ros_types import message_definition, ros_type_name, type_hash
from .rosbag2 import TopicRecord, bag_metadata_yaml, default_qos, qos_dict, qos_yaml
from .telemetry import flux_since, stamps_ns, telemetry_rows

LIBRARY = "thermal_attitude.io.mcap_writer"
COMPRESSIONS = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
DEFAULT_CHUNK_SIZE = 1 << 20  # bytes of uncompressed records per chunk
DEFAULT_CHUNK_SPAN = 0.5  # s of log (sim) time per chunk
DEFAULT_FLUSH_INTERVAL = 0.5  # s of wall time a chunk may stay open


def normalize_topic(topic: str) -> str:
    """Fully qualified topic name (rosbag2 stores ``/name``); ValueError if empty."""
    if not isinstance(topic, str) or not topic.strip("/"):
        raise ValueError(f"invalid topic name {topic!r}")
    return topic if topic.startswith("/") else "/" + topic


def _check_time(name: str, value) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not 0 <= value < 2**64:
        raise ValueError(f"{name} must be an integer number of ns in [0, 2^64), got {value!r}")
    return int(value)


@dataclass
class _Channel(TopicRecord):
    """A recorded topic: its bag-metadata record plus channel id, class and next sequence number."""

    cid: int = 0
    cls: type = object
    sequence: int = 0


class McapLogger:
    """Write ROS 2 messages to a rosbag2-compatible MCAP file.

    ``McapLogger(path, compression='zstd', chunk_size=1 MiB, topics=None)``; keyword options
    ``chunk_span`` (s of log time per chunk), ``flush_interval`` (s of wall time; None: never, for
    deterministic chunking), ``qos`` (topic -> rclpy QoSProfile or list of them) and ``metadata``
    (name -> {key: value}, extra MCAP Metadata records).  Channels are created on the first write of
    a topic, with that message's type.  ``topics`` limits recording to those names (relative or
    absolute); other writes return False.

    Thread safe; :func:`install_signal_close` closes the file from a signal handler.
    """

    def __init__(self, path, compression: str = "zstd", chunk_size: int = DEFAULT_CHUNK_SIZE, topics=None, *,
                 chunk_span: float = DEFAULT_CHUNK_SPAN, flush_interval: float | None = DEFAULT_FLUSH_INTERVAL,
                 qos: dict | None = None, metadata: dict[str, dict[str, str]] | None = None):
        if compression not in COMPRESSIONS:
            raise ValueError(f"compression must be one of {', '.join(COMPRESSIONS)}, got {compression!r}")
        if not (isinstance(chunk_size, int) and chunk_size > 0):
            raise ValueError(f"chunk_size must be a positive int (bytes), got {chunk_size!r}")
        if not chunk_span > 0:
            raise ValueError(f"chunk_span must be > 0 s, got {chunk_span!r}")
        if flush_interval is not None and not flush_interval > 0:
            raise ValueError(f"flush_interval must be > 0 s or None, got {flush_interval!r}")
        self.topics = None if topics is None else {normalize_topic(t) for t in topics}
        self.chunk_span_ns = int(chunk_span * 1e9)
        self.flush_interval = flush_interval
        self._qos_override = {normalize_topic(k): v for k, v in (qos or {}).items()}
        self._lock = threading.Lock()
        self._owner: int | None = None  # thread holding _lock inside a write
        self._pending_signal: int | None = None
        self._channels: dict[str, _Channel] = {}
        self._schema_ids: dict[str, int] = {}
        self._span: tuple[int, int] | None = None  # log-time range of the open chunk; None while it is empty
        self._opened = 0.0  # monotonic time of the open chunk's first message
        self._times: tuple[int, int] | None = None  # log-time range of the file
        self.closed = False
        self.path = Path(path)
        self._stream = open(self.path, "wb")  # noqa: SIM115 - closed in close()
        self._writer = Writer(self._stream, chunk_size=chunk_size, compression=COMPRESSIONS[compression])
        self._writer.start(profile="ros2", library=LIBRARY)
        for name, data in (metadata or {}).items():
            self._writer.add_metadata(name, {str(k): str(v) for k, v in data.items()})
        self._stream.flush()
        self._written = self._stream.tell()

    # -- context manager
    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- channels
    def _qos_entries(self, topic: str) -> list[dict]:
        q = self._qos_override.get(topic)
        if q is None:
            return [default_qos(topic)]
        return [qos_dict(p) for p in (q if isinstance(q, (list, tuple)) else [q])]

    def channel(self, topic: str, msg_type: type) -> _Channel:
        """The channel of ``topic`` (registered now if new, with schema and offered QoS); ValueError on a type clash."""
        topic = normalize_topic(topic)
        known = self._channels.get(topic)
        if known is not None:
            if known.cls is not msg_type:
                raise ValueError(f"topic {topic} is recorded as {known.type_name}, got a {ros_type_name(msg_type)}")
            return known
        type_name = ros_type_name(msg_type)
        sid = self._schema_ids.get(type_name)
        if sid is None:
            sid = self._schema_ids[type_name] = self._writer.register_schema(
                type_name, "ros2msg", message_definition(type_name).encode())
        entries = self._qos_entries(topic)
        record = dict(topic=topic, type_name=type_name, type_hash=type_hash(type_name), qos=entries)
        cid = self._writer.register_channel(topic, "cdr", sid, {
            "offered_qos_profiles": qos_yaml(entries), "topic_type_hash": record["type_hash"]})
        self._channels[topic] = ch = _Channel(**record, cid=cid, cls=msg_type)
        self._chunk_written_by_writer()
        return ch

    @property
    def message_count(self) -> int:
        """Messages written so far."""
        return sum(ch.count for ch in self._channels.values())

    def wants(self, topic: str) -> bool:
        """True if ``topic`` is recorded (no topic filter, or it is in the filter)."""
        return self.topics is None or normalize_topic(topic) in self.topics

    # -- chunks
    def _chunk_written_by_writer(self) -> bool:
        """True (and the open chunk is empty) if the Writer has just finished a chunk by its size bound."""
        if self._stream.tell() == self._written:
            return False
        self._stream.flush()
        self._written, self._span = self._stream.tell(), None
        return True

    def _finish_chunk(self) -> None:
        self._writer.flush()
        self._written, self._span = self._stream.tell(), None

    def _before(self, log_time: int) -> None:
        """Called with the log time of every message to come (once per row of equal times): widen the
        file's time range, and finish the open chunk before a message that would make it span
        ``chunk_span`` of log time."""
        t = self._times
        self._times = (log_time, log_time) if t is None else (min(t[0], log_time), max(t[1], log_time))
        span = self._span
        if span is not None and max(log_time, span[1]) - min(log_time, span[0]) >= self.chunk_span_ns:
            self._finish_chunk()

    def _add(self, ch: _Channel, log_time: int, publish_time: int, data: bytes) -> None:
        self._writer.add_message(ch.cid, log_time, data, publish_time, ch.sequence)
        ch.sequence = (ch.sequence + 1) & 0xFFFFFFFF
        ch.count += 1
        if self._stream.tell() != self._written:  # the Writer finished the chunk by its size bound
            self._chunk_written_by_writer()
            return
        span = self._span
        if span is None:
            self._span, self._opened = (log_time, log_time), time.monotonic()
        elif not span[0] <= log_time <= span[1]:
            self._span = (min(span[0], log_time), max(span[1], log_time))
        if self.flush_interval is not None and time.monotonic() - self._opened >= self.flush_interval:
            self._finish_chunk()

    # -- writing
    def write(self, topic: str, msg, log_time_ns: int, publish_time_ns: int | None = None) -> bool:
        """Record ``msg`` on ``topic``; returns False if the topic is filtered out.

        ``log_time_ns`` is the message's sim-time stamp (ns >= 0); ``publish_time_ns`` defaults to it.
        """
        if not self.wants(topic):
            return False
        return self._append(topic, type(msg), serialize(msg), log_time_ns, publish_time_ns)

    def write_serialized(self, topic: str, msg_type: type, data: bytes, log_time_ns: int,
                         publish_time_ns: int | None = None) -> bool:
        """Record already-serialized CDR ``data`` of type ``msg_type`` (e.g. taken from a raw subscription)."""
        if not self.wants(topic):
            return False
        return self._append(topic, msg_type, bytes(data), log_time_ns, publish_time_ns)

    def _append(self, topic, msg_type, data, log_time_ns, publish_time_ns) -> bool:
        log_time = _check_time("log_time_ns", log_time_ns)
        publish_time = log_time if publish_time_ns is None else _check_time("publish_time_ns", publish_time_ns)
        with self._locked():
            ch = self.channel(topic, msg_type)
            self._before(log_time)
            self._add(ch, log_time, publish_time, data)
        self._deliver_pending_signal()
        return True

    @contextmanager
    def _locked(self):
        """Hold the lock for a write (ValueError once closed); a signal meanwhile waits until it ends."""
        with self._lock:
            if self.closed:
                raise ValueError(f"MCAP file {self.path} is closed")
            self._owner = threading.get_ident()
            try:
                yield
            finally:
                self._owner = None

    def write_rows(self, columns, log_times, publish_times=None) -> int:
        """Record many samples at once: ``columns`` = [(topic, msg class, payloads (n, L) uint8 CDR)], one
        row per entry of ``log_times`` (ns, non-decreasing); row k's messages are written in column order.

        The same records, sequence numbers and chunks as ``write_serialized`` row by row, topic by topic.
        Returns the number of messages written.
        """
        log_times = np.asarray(log_times, dtype=np.int64)
        pub = log_times if publish_times is None else np.asarray(publish_times, dtype=np.int64)
        n = len(log_times)
        if log_times.ndim != 1 or pub.shape != log_times.shape:
            raise ValueError("log_times and publish_times must be 1-D and of equal length")
        if n and (log_times.min() < 0 or pub.min() < 0 or np.any(np.diff(log_times) < 0)):
            raise ValueError("log_times must be >= 0 and non-decreasing; publish_times >= 0")
        selected = [(normalize_topic(t), cls, np.asarray(p)) for t, cls, p in columns if self.wants(t)]
        for topic, _, p in selected:
            if p.dtype != np.uint8 or p.ndim != 2 or p.shape[0] != n:
                raise ValueError(f"payloads of {topic} must be a ({n}, L) uint8 array, got {p.dtype} {p.shape}")
        if not selected or n == 0:
            return 0
        payloads = [[row.tobytes() for row in p] for _, _, p in selected]
        times = list(zip(log_times.tolist(), pub.tolist(), strict=True))
        with self._locked():
            self._before(times[0][0])
            chans = []
            for (topic, cls, _), data in zip(selected, payloads, strict=True):  # row 0 registers new channels
                chans.append(self.channel(topic, cls))  # just before their first message, as write() does
                self._add(chans[-1], *times[0], data[0])
            before, add = self._before, self._add
            for k in range(1, n):
                t, tp = times[k]
                before(t)  # all messages of a row share its log time
                for ch, data in zip(chans, payloads, strict=True):
                    add(ch, t, tp, data[k])
        self._deliver_pending_signal()
        return n * len(selected)

    def flush(self) -> None:
        """Write the open chunk now (e.g. from a timer while no messages arrive)."""
        with self._lock:
            if not self.closed:
                self._finish_chunk()

    def poll(self) -> None:
        """Write the open chunk if it is older than ``flush_interval``; call it from a timer."""
        with self._lock:
            if not self.closed and self._span is not None and self.flush_interval is not None \
                    and time.monotonic() - self._opened >= self.flush_interval:
                self._finish_chunk()

    def close(self) -> None:
        """Finish the file: last chunk, rosbag2 metadata, summary, footer.  Idempotent."""
        with self._lock:
            if self.closed:
                return
            self.closed = True
            self._writer.flush()
            start, end = self._times or (0, 0)
            yaml = bag_metadata_yaml(self.path.name, list(self._channels.values()), start, end)
            self._writer.add_metadata("rosbag2", {"serialized_metadata": yaml})
            self._writer.finish()
            self._stream.flush()
            try:
                os.fsync(self._stream.fileno())
            except OSError:
                pass
            self._stream.close()

    # -- signals
    def _on_signal(self, signum: int) -> bool:
        """Close now, or after the write this thread is inside; returns True if closed now."""
        if self._owner == threading.get_ident():
            self._pending_signal = signum
            return False
        self.close()
        return True

    def _deliver_pending_signal(self) -> None:
        signum, self._pending_signal = self._pending_signal, None
        if signum is not None:
            self.close()
            _raise_for_signal(signum)


_SIGNAL_HANDLERS: dict[int, object] = {}


def _raise_for_signal(signum: int) -> None:
    """The usual effect of a signal whose handler closed the file: chain to the previous Python handler,
    else KeyboardInterrupt for SIGINT and SystemExit(128 + n) for the others."""
    previous = _SIGNAL_HANDLERS.get(signum)
    if callable(previous):
        previous(signum, None)
        return
    if previous == signal.SIG_IGN:
        return
    if signum == signal.SIGINT:
        raise KeyboardInterrupt
    raise SystemExit(128 + signum)


def install_signal_close(logger: McapLogger, signals=(signal.SIGINT, signal.SIGTERM)) -> None:
    """Close ``logger`` completely on SIGINT/SIGTERM, then let the signal act as before.

    Must be called from the main thread.  If the signal arrives while the main thread is inside
    ``logger.write``, the file is closed right after that write.  A previous Python handler (e.g.
    one installed before) is called afterwards; otherwise SIGINT raises KeyboardInterrupt and
    SIGTERM raises SystemExit(143), so the caller's shutdown path runs (its close() is a no-op then).
    """
    for signum in signals:
        previous = signal.getsignal(signum)
        if getattr(previous, "_mcap_logger_close", False):
            previous = _SIGNAL_HANDLERS.get(signum)
        _SIGNAL_HANDLERS[signum] = previous

        def handler(num, frame, _logger=logger):
            if _logger._on_signal(num):
                _raise_for_signal(num)

        handler._mcap_logger_close = True
        signal.signal(signum, handler)


def log_simulation(out: dict, path, params: dict, topics=None, compression: str = "zstd", *,
                   chunk_size: int = DEFAULT_CHUNK_SIZE, chunk_span: float = DEFAULT_CHUNK_SPAN,
                   block: int = 4096) -> dict:
    """Write a batch run (:func:`~thermal_attitude.model.planar.simulate.simulate` output) as the plant's telemetry.

    One message per telemetry topic per sample of ``out``, stamped with the sample's sim time (log and
    publish time alike), in the order the node publishes them; frames from ``node.frame_id`` and
    ``node.reference_frame_id``; QoS as the node offers it by default.  ``topics`` selects topic names
    (default: all of messages.OUTPUT_TOPICS).  ``out["t_S"]`` defaults to :func:`flux_since` of the
    samples.  Chunks are bounded by size and log time only, so the same inputs give the same file,
    byte for byte.  The parameter set is stored as the Metadata record ``thermal_attitude`` (key
    ``params``, JSON).  Returns {"messages": n, "bytes": file size}.
    """
    from ..topics import planar as M

    names = select_topics(topics, M.OUTPUT_TOPICS)

    def rows_of(part, stamps, frame, reference):
        return telemetry_rows(part, stamps, frame, reference, names)

    return write_run(out, path, params, rows_of, compression, chunk_size=chunk_size, chunk_span=chunk_span,
                     block=block)


def select_topics(topics, available) -> list[str]:
    """The telemetry topics to record, in publication order: all of ``available`` if ``topics`` is None,
    else those named (a leading ``/`` allowed); ValueError naming any unknown one."""
    names = list(available) if topics is None else [t.lstrip("/") for t in topics]
    unknown = [t for t in names if t not in available]
    if unknown:
        raise ValueError(f"unknown telemetry topic(s) {', '.join(unknown)}; choose from {', '.join(available)}")
    return [t for t in available if t in names]


def write_run(out: dict, path, params: dict, rows_of, compression: str = "zstd", *,
              chunk_size: int = DEFAULT_CHUNK_SIZE, chunk_span: float = DEFAULT_CHUNK_SPAN,
              block: int = 4096) -> dict:
    """Write the samples of ``out`` (columns, sim time ``t``, flux ``S``) as telemetry, ``block`` samples at a time.

    ``out["t_S"]`` defaults to :func:`flux_since` of the samples.  ``rows_of(part, stamps, frame, reference)``
    gives the [(topic, class, payloads)] of a block of samples (stamps in ns; the frames are
    ``node.frame_id`` and ``node.reference_frame_id``), as :func:`~thermal_attitude.io.telemetry.telemetry_rows`
    does.  Log and publish times are the stamps; chunks are bounded by size and log time only; the parameter
    set is stored as the Metadata record ``thermal_attitude`` (key ``params``, JSON).  Returns
    {"messages": n, "bytes": file size}.
    """
    if "t" not in out or len(out["t"]) == 0:
        raise ValueError("simulation output has no samples (key 't')")
    data = {k: np.asarray(v, dtype=float) for k, v in out.items()}
    data.setdefault("t_S", flux_since(data["t"], data["S"]))
    frames = params.get("node.frame_id", "body"), params.get("node.reference_frame_id", "inertial")
    stamps = stamps_ns(data["t"])
    meta = {"thermal_attitude": {"params": json.dumps(params, sort_keys=True, default=str), "source": "simulate"}}
    n_written = 0
    with McapLogger(path, compression, chunk_size, chunk_span=chunk_span, flush_interval=None,
                    metadata=meta) as logger:
        for a in range(0, len(stamps), block):
            part = {k: v[a:a + block] for k, v in data.items()}
            n_written += logger.write_rows(rows_of(part, stamps[a:a + block], *frames), stamps[a:a + block])
    return {"messages": n_written, "bytes": Path(path).stat().st_size}
