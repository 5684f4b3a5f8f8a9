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

import collections
import json
import os
import signal
import threading
import time
from contextlib import contextmanager
from dataclasses import dataclass
from itertools import chain
from pathlib import Path

import numpy as np

from .cdr import serialize
from .mcap_file import McapFile
from .ros_types import message_definition, ros_type_name, type_hash
from .rosbag2 import TopicRecord, bag_metadata_yaml, default_qos, qos_dict, qos_yaml
from .telemetry import flux_since, stamps_ns, telemetry_rows

LIBRARY = "thermal_attitude.io.mcap_writer"
COMPRESSIONS = ("zstd", "lz4", "none")
DEFAULT_CHUNK_SIZE = 1 << 20  # bytes of uncompressed records per chunk
DEFAULT_CHUNK_SPAN = 0.5  # s of log (sim) time per chunk
DEFAULT_FLUSH_INTERVAL = 0.5  # s of wall time a chunk may stay open
WRITER_PERIOD = 0.05
"""s of wall time between the background writer thread's passes over its queue; it finishes a chunk open
longer than ``flush_interval - 2 WRITER_PERIOD``, so that a row reaches the disk within ``flush_interval``."""
MAX_QUEUE_ROWS = 16384
"""Most rows a background logger holds for its writer thread (about 1 s of the plant in fast mode, 25 MB)."""


def normalize_topic(topic: str) -> str:
    """Fully qualified topic name (rosbag2 stores ``/name``); ValueError if empty."""
    if not isinstance(topic, str) or not topic.strip("/"):
        raise ValueError(f"invalid topic name {topic!r}")
    return topic if topic.startswith("/") else "/" + topic


def _check_time(name: str, value) -> int:
    if type(value) is int and 0 <= value < 2**64:  # the common case, first: this runs twice per recorded row
        return value
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not 0 <= value < 2**64:
        raise ValueError(f"{name} must be an integer number of ns in [0, 2^64), got {value!r}")
    return int(value)


@dataclass
class _Channel(TopicRecord):
    """A recorded topic: its bag-metadata record plus channel id and class."""

    cid: int = 0
    cls: type = object


class Rows:
    """A fixed list of topics recorded together, one message each per row (:meth:`McapLogger.rows`).

    ``rows(log_time_ns, publish_time_ns, payloads)`` records one row: ``payloads`` are the CDR bytes of the
    topics in the order given, the filtered-out ones included; returns False if the row was dropped (a full
    queue: see :class:`McapLogger`).
    """

    def __init__(self, logger: McapLogger, channels: tuple, picked: tuple[int, ...] | None):
        self._logger, self.channels, self._picked = logger, channels, picked
        self.dropped = 0  # rows dropped (counted by the callers)
        self.skipped = 0  # of those, rows whose sequence numbers the writer has skipped
        logger._recorders.append(self)

    def __call__(self, log_time_ns: int, publish_time_ns: int, payloads) -> bool:
        if self._picked is not None:
            payloads = [payloads[j] for j in self._picked]
        return self._logger._put(self, _check_time("log_time_ns", log_time_ns),
                                 _check_time("publish_time_ns", publish_time_ns), payloads)


class PackedRows:
    """Rows handed over as one buffer each (:meth:`RowRecording.packed`): ``rec(log_time_ns, publish_time_ns,
    parts)`` records the row whose topic ``j`` is ``b"".join(parts)[start_j:end_j]``; returns False if the row
    was dropped.  This one joins and slices, and records through :class:`Rows`."""

    def __init__(self, rows: Rows, spans):
        self._rows, self.spans = rows, tuple(spans)

    def __call__(self, log_time_ns: int, publish_time_ns: int, parts) -> bool:
        data = b"".join(parts)
        return self._rows(log_time_ns, publish_time_ns, [data[a:b] for a, b in self.spans])


def check_spans(spans, size: int, n: int) -> tuple[tuple[int, int], ...]:
    """``spans`` as n (start, end) int pairs within a row of ``size`` bytes; ValueError otherwise."""
    spans = tuple((int(a), int(b)) for a, b in spans)
    if len(spans) != n or any(not 0 <= a <= b <= size for a, b in spans):
        raise ValueError(f"spans must be {n} (start, end) pairs within the {size} bytes of a row, got {spans!r}")
    return spans


class RowRecording:
    """The recording interface both MCAP loggers share (this module's :class:`McapLogger` and
    :class:`~thermal_attitude.io.mcap_process.McapWriterProcess`): topic filter, row recorders, single messages,
    drop counts.  A logger gives ``channel(topic, msg_type)``, ``_recorder(channels, picked)`` (a :class:`Rows`)
    and ``_put(rows, log_time, publish_time, payloads)``, and holds ``topics``, ``_singles``, ``_recorders`` and
    ``_queue``."""

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def wants(self, topic: str) -> bool:
        """True if ``topic`` is recorded (no topic filter, or it is in the filter)."""
        return self.topics is None or normalize_topic(topic) in self.topics

    def rows(self, topics_types) -> Rows:
        """A :class:`Rows` recorder of [(topic, message class)]: one call records a row of them (filtered topics
        are left out).  Channels are registered now, in this order."""
        picked, channels = self._channels_of(topics_types)
        return self._recorder(channels, None if len(picked) == len(topics_types) else picked)

    def _channels_of(self, topics_types) -> tuple[tuple[int, ...], tuple]:
        """(indices of the recorded topics of [(topic, message class)], their channels, registered now in order)."""
        listed = [(normalize_topic(t), cls) for t, cls in topics_types]
        picked = tuple(j for j, (t, _) in enumerate(listed) if self.wants(t))
        return picked, tuple(self.channel(*listed[j]) for j in picked)

    def packed(self, topics_types, spans, size: int):
        """A recorder of rows of [(topic, message class)] handed over as one buffer: ``rec(log_time_ns,
        publish_time_ns, parts)``, where the bytes ``b"".join(parts)`` (``size`` of them in every row) hold topic
        ``j`` at ``spans[j]`` = (start, end).  The messages recorded are those of :meth:`rows`; handing one buffer
        over costs the caller one object per row, not one per topic."""
        spans = check_spans(spans, size, len(topics_types))
        return PackedRows(self.rows(topics_types), spans)

    def write(self, topic: str, msg, log_time_ns: int, publish_time_ns: int | None = None) -> bool:
        """Record ``msg`` on ``topic``; returns False if the topic is filtered out (or the row dropped).

        ``log_time_ns`` is the message's sim-time stamp (ns >= 0); ``publish_time_ns`` defaults to it.
        """
        if not self.wants(topic):
            return False
        return self._single(topic, type(msg), serialize(msg), log_time_ns, publish_time_ns)

    def write_serialized(self, topic: str, msg_type: type, data: bytes, log_time_ns: int,
                         publish_time_ns: int | None = None) -> bool:
        """Record already-serialized CDR ``data`` of type ``msg_type`` (e.g. taken from a raw subscription)."""
        return self._single(topic, msg_type, bytes(data), log_time_ns, publish_time_ns)

    def _single(self, topic, msg_type, payload, log_time_ns, publish_time_ns) -> bool:
        if not self.wants(topic):
            return False
        log_time = _check_time("log_time_ns", log_time_ns)
        publish_time = log_time if publish_time_ns is None else _check_time("publish_time_ns", publish_time_ns)
        known = self._singles.get(topic)
        if known is None or known[0] is not msg_type:
            known = self._singles[topic] = (msg_type, self._recorder((self.channel(topic, msg_type),), None))
        return self._put(known[1], log_time, publish_time, (payload,))

    @property
    def dropped_rows(self) -> int:
        """Rows dropped because the queue was full."""
        return sum(r.dropped for r in list(self._recorders))

    @property
    def dropped(self) -> int:
        """Messages dropped because the queue was full."""
        return sum(r.dropped * len(r.channels) for r in list(self._recorders))

    @property
    def queued(self) -> int:
        """Rows waiting for the writer."""
        return len(self._queue)


class McapLogger(RowRecording):
    """Write ROS 2 messages to a rosbag2-compatible MCAP file.

    ``McapLogger(path, compression='zstd', chunk_size=1 MiB, topics=None)``; keyword options
    ``chunk_span`` (s of log time per chunk; None: no bound), ``flush_interval`` (s of wall time; None: never, for
    deterministic chunking), ``qos`` (topic -> rclpy QoSProfile or list of them), ``metadata``
    (name -> {key: value}, extra MCAP Metadata records), ``background`` and ``max_queue``.  Channels are
    created on the first write of a topic, with that message's type.  ``topics`` limits recording to
    those names (relative or absolute); other writes return False.

    ``background=True`` (the plant node): a write only appends the row to a queue, and a writer thread
    (:data:`WRITER_PERIOD`) turns what is queued into records, chunks and file writes; the chunk's
    compression, crc and write release the GIL.  The queue holds at most ``max_queue`` rows: a row beyond
    it (a disk too slow, a writer starved of CPU) is dropped and counted in :attr:`dropped` (messages) and
    :attr:`dropped_rows`, and its sequence numbers are skipped, so a reader sees the gap; the caller never
    waits for the disk.  Otherwise every write is written to the open chunk before it returns.

    ``fd``: write to this open file descriptor (``path`` then only names the file), as the writer process of
    :mod:`~thermal_attitude.io.mcap_process` does.  Thread safe; :func:`install_signal_close` closes the file
    from a signal handler.
    """

    def __init__(self, path, compression: str = "zstd", chunk_size: int = DEFAULT_CHUNK_SIZE, topics=None, *,
                 chunk_span: float | None = DEFAULT_CHUNK_SPAN, flush_interval: float | None = DEFAULT_FLUSH_INTERVAL,
                 qos: dict | None = None, metadata: dict[str, dict[str, str]] | None = None,
                 background: bool = False, max_queue: int = MAX_QUEUE_ROWS, fd: int | None = None):
        if compression not in COMPRESSIONS:
            raise ValueError(f"compression must be one of {', '.join(COMPRESSIONS)}, got {compression!r}")
        if not (isinstance(chunk_size, int) and chunk_size > 0):
            raise ValueError(f"chunk_size must be a positive int (bytes), got {chunk_size!r}")
        if chunk_span is not None and not chunk_span > 0:
            raise ValueError(f"chunk_span must be > 0 s or None, got {chunk_span!r}")
        if flush_interval is not None and not flush_interval > 0:
            raise ValueError(f"flush_interval must be > 0 s or None, got {flush_interval!r}")
        if isinstance(max_queue, bool) or not isinstance(max_queue, int) or max_queue < 1:
            raise ValueError(f"max_queue must be an int >= 1, got {max_queue!r}")
        self.topics = None if topics is None else {normalize_topic(t) for t in topics}
        self.flush_interval = flush_interval
        self.max_queue = max_queue
        self._qos_override = {normalize_topic(k): v for k, v in (qos or {}).items()}
        self._lock = threading.Lock()  # the file
        self._names = threading.Lock()  # channel registration
        self._owner: int | None = None  # thread holding _lock inside a write
        self._pending_signal: int | None = None
        self._channels: dict[str, _Channel] = {}
        self._schema_ids: dict[str, int] = {}
        self._singles: dict[str, tuple[type, Rows]] = {}
        self._recorders: list[Rows] = []
        self._queue: collections.deque = collections.deque()
        self.error: str | None = None
        self.closed = False
        self.path = Path(path)
        self._stream = open(self.path if fd is None else fd, "wb")  # noqa: SIM115 - closed in close()
        span = None if chunk_span is None else int(chunk_span * 1e9)
        self._file = McapFile(self._stream, compression, chunk_size, span, profile="ros2",
                              library=LIBRARY)
        for name, data in (metadata or {}).items():
            self._file.add_metadata(name, {str(k): str(v) for k, v in data.items()})
        self._stream.flush()
        self._stop = threading.Event()
        self._writer = None
        if background:
            self._writer = threading.Thread(target=self._run, name="mcap-writer", daemon=True)
            self._writer.start()

    # -- channels
    def _qos_entries(self, topic: str) -> list[dict]:
        q = self._qos_override.get(topic)
        if q is None:
            return [default_qos(topic)]
        return [p if isinstance(p, dict) else qos_dict(p) for p in (q if isinstance(q, (list, tuple)) else [q])]

    def channel(self, topic: str, msg_type: type) -> _Channel:
        """The channel of ``topic`` (registered now if new, with schema and offered QoS); ValueError on a type clash.

        A new channel's Schema and Channel records go into the chunk of its first message.  Registration takes
        a lock of its own, never the file's: a writer thread blocked on a slow disk does not hold it up."""
        topic = normalize_topic(topic)
        known = self._channels.get(topic)
        if known is not None:
            if known.cls is not msg_type:
                raise ValueError(f"topic {topic} is recorded as {known.type_name}, got a {ros_type_name(msg_type)}")
            return known
        with self._names:
            if self.closed:
                raise ValueError(f"MCAP file {self.path} is closed")
            if topic in self._channels:
                return self._channels[topic]
            type_name = ros_type_name(msg_type)
            sid = self._schema_ids.get(type_name)
            if sid is None:
                sid = self._schema_ids[type_name] = len(self._schema_ids) + 1
                self._file.add_schema(sid, type_name, "ros2msg", message_definition(type_name).encode())
            entries = self._qos_entries(topic)
            record = dict(topic=topic, type_name=type_name, type_hash=type_hash(type_name), qos=entries)
            cid = len(self._channels) + 1
            self._file.add_channel(cid, topic, "cdr", sid, {
                "offered_qos_profiles": qos_yaml(entries), "topic_type_hash": record["type_hash"]})
            self._channels[topic] = ch = _Channel(**record, cid=cid, cls=msg_type)
        return ch

    @property
    def message_count(self) -> int:
        """Messages written so far (queued ones not included)."""
        return sum(ch.count for ch in list(self._channels.values()))

    def _recorder(self, channels: tuple, picked) -> Rows:
        return Rows(self, channels, picked)

    def _put(self, rows: Rows, log_time: int, publish_time: int, payloads) -> bool:
        if self.closed:
            raise ValueError(f"MCAP file {self.path} is closed")
        if self._writer is None:
            with self._locked():
                self._write_rows([(rows, log_time, publish_time, payloads)])
            self._deliver_pending_signal()
            return True
        if self.error is not None:
            raise OSError(self.error)
        if len(self._queue) >= self.max_queue:
            rows.dropped += 1
            return False
        self._queue.append((rows, log_time, publish_time, payloads))
        return True

    def _write_rows(self, items) -> None:
        """Write queued rows (the file lock held): runs of rows of one recorder with equal payload sizes in one go."""
        start, n = 0, len(items)
        while start < n:
            rows, _, _, data = items[start]
            sizes = tuple(map(len, data))
            end = start + 1
            while end < n and items[end][0] is rows and tuple(map(len, items[end][3])) == sizes:
                end += 1
            run = items[start:end]
            flat = np.frombuffer(b"".join(chain.from_iterable(it[3] for it in run)), dtype=np.uint8)
            flat = flat.reshape(len(run), -1)
            bounds = np.concatenate(([0], np.cumsum(sizes)))
            times = np.array([it[1:3] for it in run], dtype=np.uint64)
            self._add(rows.channels, times[:, 0], times[:, 1],
                      [flat[:, bounds[j]:bounds[j + 1]] for j in range(len(sizes))])
            start = end

    def _add(self, channels, log_times, publish_times, payloads) -> None:
        self._file.add_rows(tuple(ch.cid for ch in channels), log_times, publish_times, payloads,
                            self.flush_interval)
        for ch in channels:
            ch.count += len(log_times)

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

        The same records, sequence numbers and chunks as ``write_serialized`` row by row, topic by topic,
        written before this returns (after anything queued).  Returns the number of messages written.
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
        channels = [self.channel(topic, cls) for topic, cls, _ in selected]
        with self._locked():
            self._drain()
            self._add(channels, log_times.astype(np.uint64), pub.astype(np.uint64), [p for _, _, p in selected])
        self._deliver_pending_signal()
        return n * len(selected)

    # -- the writer thread
    def _drain(self) -> None:
        """Everything queued to the file, then the sequence numbers of the rows dropped meanwhile (the lock held)."""
        queue = self._queue
        items = [queue.popleft() for _ in range(len(queue))]
        if items:
            self._write_rows(items)
        for rows in self._recorders:  # rows dropped while the queue was full come after everything it held
            gap = rows.dropped - rows.skipped
            if gap:
                rows.skipped += gap
                for ch in rows.channels:
                    self._file.skip(ch.cid, gap)

    def _run(self) -> None:
        while True:
            stopping = self._stop.wait(WRITER_PERIOD)
            try:
                with self._lock:
                    if self.closed:
                        return
                    self._drain()
                    self._poll_locked(self.flush_interval and self.flush_interval - 2 * WRITER_PERIOD)
                    self._stream.flush()
            except Exception as exc:  # noqa: BLE001 - reported to the caller's next write, and kept in .error
                self.error = f"{type(exc).__name__}: {exc}"
                return
            if stopping:
                return

    def _poll_locked(self, age: float | None) -> None:
        opened = self._file.chunk_open_since
        if opened is not None and age is not None and time.monotonic() - opened >= age:
            self._file.finish_chunk()

    def flush(self) -> None:
        """Write what is queued and the open chunk now (e.g. from a timer while no messages arrive)."""
        with self._lock:
            if not self.closed:
                self._drain()
                self._file.finish_chunk()
                self._stream.flush()

    def poll(self) -> None:
        """Write the open chunk if it is older than ``flush_interval``; call it from a timer (the writer thread
        of a background logger does it itself)."""
        with self._lock:
            if not self.closed:
                self._poll_locked(self.flush_interval)
                self._stream.flush()

    def close(self) -> None:
        """Finish the file: what is queued, the last chunk, rosbag2 metadata, summary, footer.  Idempotent."""
        if self._writer is not None and self._writer is not threading.current_thread():
            self._stop.set()
            self._writer.join()
        with self._lock:
            if self.closed:
                return
            self.closed = True
            try:
                self._drain()
            finally:
                start, end = self._file.time_range or (0, 0)
                yaml = bag_metadata_yaml(self.path.name, list(self._channels.values()), start, end)
                self._file.add_metadata("rosbag2", {"serialized_metadata": yaml})
                self._file.finish()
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
