"""The live Rerun mirror of the plant: streaming without ever blocking the physics loop.

:class:`RerunMirror` sends the plant's outputs to Rerun in one of four modes:

* ``spawn``   start a native Rerun viewer (bound to ``bind``, 127.0.0.1 by default) and stream to it;
* ``connect`` stream to a running viewer or server at ``url`` (``rerun+http://HOST:PORT/proxy``);
* ``serve``   host a gRPC server and the web viewer on loopback ports (``grpc_port``, ``web_port``), and
  print the web viewer's full URL (with its ``?url=`` part) on standard output;
* ``save``    write an .rrd file at ``path``.

:meth:`RerunMirror.log` only appends one row to an in-memory queue; a
background thread drains the queue every ``flush_period`` seconds (0.1 s;
0.5 s while sim time runs faster than twice real time) into micro batches
sent with ``send_columns`` (:mod:`thermal_attitude.viz.record`), so the
physics loop never waits for Rerun.  If the sink is gone or fails, rows are
counted in :attr:`RerunMirror.dropped` and never raise into the caller.

The ``serve`` mode's gRPC server keeps at most ``server_memory_limit`` of
history for viewers that join late (oldest data dropped first, static data
kept), so a late joiner replays a bounded backlog and is live within seconds
instead of replaying the whole run.  There, micro batches hold at most
:data:`BATCH_ROWS` rows, so that the bounded history holds every series up
to the newest sample even when rows arrive far faster than real time.
"""

from __future__ import annotations

import atexit
import collections
import ipaddress
import logging
import math
import operator
import subprocess
import sys
import threading
import time
import uuid
from pathlib import Path
from urllib.parse import quote

import numpy as np

from . import blueprint as B
from . import servers
from .drawing import DEFAULT_THETA_SCALE
from .layouts import layout_for
from .record import Batch
from .record3d import Batch3D

MODES = ("spawn", "connect", "serve", "save")
DEFAULT_URL = "rerun+http://127.0.0.1:9876/proxy"
DEFAULT_GRPC_PORT = 9876
DEFAULT_WEB_PORT = 9090
SERVER_MEMORY_LIMIT = "4MiB"
"""History the ``serve`` gRPC server keeps for late joiners (Rerun's ``server_memory_limit``; its default is 1 GiB).
Measured: about 6.6 KiB per sim second at 50 Hz telemetry with drawing frames, so about 10 minutes of sim time
(docs/rerun.md)."""
DEFAULT_S0 = 1367.0
"""Solar constant (W/m²) that scales the flux plot when the caller does not give one (the parameter default)."""
FAST_FACTOR = 2.0
FAST_FLUSH_FACTOR = 5.0
"""While sim time runs more than FAST_FACTOR × wall time (fast mode), the micro-batch period is
FAST_FLUSH_FACTOR × ``flush_period``: fewer, larger batches, fewer hand-overs of the GIL between the
physics loop and the sender thread; at real time the viewer keeps its short latency."""
SHAPE_PERIOD = 0.1
"""Sim seconds between drawing frames (the system modes have periods of 4-10 s: 40+ frames per cycle)."""
BATCH_ROWS = 500
"""Most rows per micro batch in ``serve`` mode (10 s of sim time at 50 Hz). The served history drops whole
messages, oldest first, and each batch is one message per entity sent series first, drawing last: a batch much
smaller than the history means a late joiner gets every series up to the newest sample, however fast the rows
arrived. The other modes have no bounded history here and send each drain as one batch (half the mirror's CPU
in fast mode, bench/bench_rerun.py)."""

FIT_PERIOD = 2.0
"""A live run's fitted y ranges (ΔT, M_T: :class:`~thermal_attitude.viz.blueprint.LiveFit`) are sent, as a new
blueprint, at most every FIT_PERIOD s of wall time: each one resets the viewer's layout to the default (tab, zoom,
camera), so they come rarely, and only while the data outgrows its range."""

log = logging.getLogger(__name__)


class RerunMirror:
    """Mirror the plant to Rerun without ever blocking the caller (see the module docstring for the modes).

    ``model`` picks the engine's layout (:mod:`thermal_attitude.viz.layouts`):
    a CoupledModel sizes the planar drawing (R_sc, L), whose ``scale`` and
    ``theta_scale`` exaggerate the displacements and the attitude needle
    (:class:`~thermal_attitude.viz.drawing.Drawing`), and ``S0`` (W/m²) scales
    the flux plot; a SpacecraftModel gets the 3-D view, whose ``scale``
    exaggerates the appendage deflections
    (:class:`~thermal_attitude.viz.spacecraft3d.Scene3D`).  ``flush_period`` (s, wall) is the micro-batch period (×5 in
    fast mode), ``shape_period`` (s, sim) the spacing of drawing frames,
    ``max_queue`` the most rows held while the sender is behind (more are
    dropped and counted).  ``headless`` (spawn only) starts the viewer without
    a window.  Servers bind ``bind`` (127.0.0.1 unless the user asks
    otherwise); port 0 picks a free port; ``server_memory_limit`` bounds the
    serve mode's history (Rerun's size syntax, e.g. ``"4MiB"`` or ``"5%"``).
    ``fits`` (a recorded run's, see :func:`thermal_attitude.viz.view.recorded_batch`) fits the plots' y ranges
    and the 3-D camera to the data; without ``fits`` (a live run) the ΔT (and planar M_T) plots are fitted as
    their data grows, the blueprint sent again at most every ``fit_period`` s (wall) when the data outgrows its
    range (:data:`FIT_PERIOD`).  ``q_ref`` (3-axis; w, x, y, z): a controller's target attitude, from which
    the pointing error is plotted (the pd_controller's ``q_ref``); without it, from the first attitude.
    """

    def __init__(self, mode: str, *, path=None, url: str | None = None, grpc_port: int | None = None,
                 web_port: int | None = None, bind: str = "127.0.0.1", model=None, scale: float | None = None,
                 theta_scale: float = DEFAULT_THETA_SCALE, S0: float = DEFAULT_S0, flush_period: float = 0.1,
                 shape_period: float = SHAPE_PERIOD, max_queue: int = 200_000, headless: bool = False,
                 server_memory_limit: str = SERVER_MEMORY_LIMIT, application_id: str = B.APPLICATION_ID, fits=None,
                 q_ref=None, fit_period: float = FIT_PERIOD):
        import rerun as rr

        self._check(mode, path, url, bind, flush_period, shape_period, max_queue, S0, server_memory_limit)
        if not (isinstance(fit_period, (int, float)) and math.isfinite(fit_period) and fit_period >= 0):
            raise ValueError(f"fit_period must be a finite number >= 0, got {fit_period!r}")
        self.mode, self.bind = mode, bind
        self.path = None if path is None else Path(path)
        self.grpc_port = servers.check_port("grpc_port", grpc_port)
        self.web_port = servers.check_port("web_port", web_port)
        self.url = url if mode == "connect" else None
        self.web_url: str | None = None
        self.headless = bool(headless)
        self.server_memory_limit = server_memory_limit
        self.layout = layout_for(model, scale=scale, theta_scale=theta_scale, S0=float(S0), fits=fits, q_ref=q_ref)
        self.flush_period, self.shape_period, self.max_queue = float(flush_period), float(shape_period), max_queue
        self.fit_period = float(fit_period)
        self._refit_pending, self._fit_sent = False, -math.inf
        self.viewer_process: subprocess.Popen | None = None
        self.error: str | None = None
        self.sent_rows = 0
        self._dropped_full = self._dropped_bad = self._dropped_send = 0
        self._queue: collections.deque = collections.deque()
        self._keys = self.layout.keys
        self._values = operator.itemgetter(*self._keys)
        self._next_shape_t = -math.inf
        self._last_t = 0.0  # sim time of the newest sample (the sender compares it with the wall clock)
        self._rec = rr.RecordingStream(application_id=application_id, recording_id=uuid.uuid4())
        self._blueprint = self.layout.blueprint()  # here, not in the sender: see _open_sink
        self.ready = threading.Event()
        self._stop = threading.Event()
        self._wake = threading.Event()  # set: drain now (send_now, close)
        self._closed = False
        self._worker = threading.Thread(target=self._run, name=f"rerun-mirror-{mode}", daemon=True)
        self._worker.start()
        atexit.register(self.close)

    @staticmethod
    def _check(mode, path, url, bind, flush_period, shape_period, max_queue, S0, server_memory_limit) -> None:
        if mode not in MODES:
            raise ValueError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
        if mode == "save" and path is None:
            raise ValueError("mode 'save' needs path=FILE.rrd")
        if url is not None and not (isinstance(url, str) and url.startswith(("rerun://", "rerun+http://",
                                                                             "rerun+https://"))):
            raise ValueError(f"url must be rerun+http://HOST:PORT/proxy, got {url!r}")
        try:
            ipaddress.ip_address(bind)
        except (TypeError, ValueError):
            raise ValueError(f"bind must be an IP address such as 127.0.0.1, got {bind!r}") from None
        for name, value in (("flush_period", flush_period), ("shape_period", shape_period)):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
        if not (isinstance(S0, (int, float)) and math.isfinite(S0) and S0 > 0):
            raise ValueError(f"S0 must be a finite number > 0, got {S0!r}")
        if isinstance(max_queue, bool) or not isinstance(max_queue, int) or max_queue < 1:
            raise ValueError(f"max_queue must be an int >= 1, got {max_queue!r}")
        if not (isinstance(server_memory_limit, str) and server_memory_limit.strip()):
            raise ValueError(f"server_memory_limit must be a size such as '4MiB', got {server_memory_limit!r}")

    # -- caller side: cheap, never raises --

    def log(self, t: float, outputs: dict, shape_x=None, shape_v=None, sun=None) -> bool:
        """Queue one sample (sim time t, s; the plant's outputs dict; optional drawing frame).

        The frame is v(shape_x) for the planar plant; for the 3-axis
        spacecraft ``shape_v`` is {name: w (n, 3)} in B at the stations of
        :class:`~thermal_attitude.viz.spacecraft3d.ShapeSampler3D`, and ``sun``
        the unit sun vector in N (None: not drawn).

        Returns False (and counts the row as dropped) if the queue is full, the
        mirror is closed, or the sample is unusable; never raises.
        """
        try:
            try:
                values = self._values(outputs)
            except KeyError:
                values = tuple(outputs.get(k, math.nan) for k in self._keys)
        except Exception:  # noqa: BLE001 - a bad sample must never reach the physics loop
            self._dropped_bad += 1
            return False
        return self.log_values(t, values, shape_x, shape_v, sun)

    def log_values(self, t: float, values, shape_x=None, shape_v=None, sun=None) -> bool:
        """:meth:`log` of a sample whose outputs are already ``values``, in the order of :attr:`keys`."""
        try:
            if self._closed or len(self._queue) >= self.max_queue:
                self._dropped_full += 1
                return False
            t = float(t)
            if not math.isfinite(t):
                raise ValueError(t)
            shape = None
            if shape_v is not None and t >= self._next_shape_t - 1e-9:
                shape = self.layout.shape(shape_x, shape_v)
                self._next_shape_t = t + self.shape_period
            self._queue.append((t, values, shape, None if sun is None else np.array(sun, dtype=float)))
            self._last_t = t
            return True
        except Exception:  # noqa: BLE001 - a bad sample must never reach the physics loop
            self._dropped_bad += 1
            return False

    @property
    def keys(self) -> tuple[str, ...]:
        """The outputs a row carries, in the order :meth:`log_values` takes them."""
        return self._keys

    def wants_shape(self, t: float) -> bool:
        """True if a sample at sim time t would carry a drawing frame (one every ``shape_period``)."""
        return t >= self._next_shape_t - 1e-9  # 1 ns slack: k dt sums are not exact in binary

    def log_batch(self, batch: Batch | Batch3D) -> None:
        """Queue a whole :class:`~thermal_attitude.viz.record.Batch` or ``Batch3D`` (batch runs, converted logs)."""
        if self._closed:
            self._dropped_full += batch.rows
            return
        self._queue.append(batch)

    def send_now(self) -> None:
        """Wake the sender: what is queued goes out now, not at the end of the micro-batch period; returns at once."""
        self._wake.set()

    @property
    def dropped(self) -> int:
        """Rows not delivered to Rerun: queue full or closed, unusable sample, or a failed send."""
        return self._dropped_full + self._dropped_bad + self._dropped_send

    def wait_ready(self, timeout: float = 30.0) -> bool:
        """Block until the sink is set up (or failed: see :attr:`error`); True if it is usable."""
        return self.ready.wait(timeout) and self.error is None

    def close(self, timeout: float = 15.0) -> None:
        """Send what is queued, flush, and close the sink (the web viewer of ``serve`` is stopped).

        A spawned viewer keeps running for the user (:attr:`viewer_process`).
        Waits at most ``timeout`` seconds.
        """
        if self._closed:
            return
        self._closed = True
        atexit.unregister(self.close)
        self._stop.set()
        self._wake.set()
        self._worker.join(timeout)
        if self._worker.is_alive():
            log.warning("rerun mirror: sender still busy after %.0f s; %d rows may be lost", timeout,
                        len(self._queue))

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # -- worker side --

    def _run(self) -> None:
        try:
            self._open_sink()
            self.layout.send_static(self._rec)
        except Exception as exc:  # noqa: BLE001 - reported through .error, the queue is then discarded
            self.error = f"{type(exc).__name__}: {exc}"
            log.warning("rerun mirror (%s): %s; samples will be dropped", self.mode, self.error)
        self.ready.set()
        period, wall, sim = self.flush_period, time.monotonic(), self._last_t
        while not self._stop.is_set():
            self._wake.wait(period)
            self._wake.clear()
            if self._stop.is_set():
                break
            self._drain()
            now, t = time.monotonic(), self._last_t
            fast = t - sim > FAST_FACTOR * (now - wall)
            period, wall, sim = (FAST_FLUSH_FACTOR if fast else 1.0) * self.flush_period, now, t
        self._drain()
        self._refit(force=True)
        self._finish()

    def _open_sink(self) -> None:
        """The sink, with the blueprint the constructor built: built here, its imports and thousands of small
        steps each wait for the GIL behind a fast-mode plant (at Python's 5 ms switch interval the sender had
        not started after 15 s, its queue full and dropping)."""
        bp = self._blueprint
        if self.mode == "save":
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._rec.save(self.path, default_blueprint=bp)
        elif self.mode == "connect":
            self.url = self.url or DEFAULT_URL
            self._rec.connect_grpc(self.url, default_blueprint=bp)
            self._rec.send_blueprint(bp, make_active=True, make_default=True)
        elif self.mode == "spawn":
            self.url = self._spawn_viewer()
            self._rec.connect_grpc(self.url, default_blueprint=bp)
            self._rec.send_blueprint(bp, make_active=True, make_default=True)
        else:
            self._serve(bp)

    def _spawn_viewer(self) -> str:
        """Start a native viewer bound to ``bind`` (detached: it outlives the plant); returns its gRPC URL."""
        port = self.grpc_port if self.grpc_port else (servers.free_port(self.bind) if self.grpc_port == 0
                                                      else DEFAULT_GRPC_PORT)
        host = servers.connect_host(self.bind)
        args = [servers.rerun_executable(), "--bind", self.bind, "--port", str(port), "--expect-data-soon"]
        if self.headless:
            args.append("--headless")
        self.viewer_process = subprocess.Popen(args, env=servers.child_env(), stdin=subprocess.DEVNULL,
                                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                               start_new_session=True)
        servers.wait_listening(host, port, 30.0, self.viewer_process)
        self.grpc_port = port
        return servers.grpc_url(host, port)

    def _serve(self, bp) -> None:
        """gRPC server in this process (bounded history) plus the web viewer (a ``rerun`` child), both on ``bind``."""
        import rerun as rr

        free = servers.free_port
        grpc_port = DEFAULT_GRPC_PORT if self.grpc_port is None else (self.grpc_port or free(self.bind))
        web_port = DEFAULT_WEB_PORT if self.web_port is None else (self.web_port or free(self.bind))
        self._rec.set_sinks(rr.GrpcServerSink(bind_ip=self.bind, port=grpc_port,
                                              server_memory_limit=self.server_memory_limit), default_blueprint=bp)
        host = servers.connect_host(self.bind)
        servers.wait_listening(host, grpc_port, 30.0)
        self.grpc_port, self.web_port = grpc_port, web_port
        self.url = servers.grpc_url(host, grpc_port)
        args = [servers.rerun_executable(), "--serve-web", "--bind", self.bind, "--web-viewer-port", str(web_port),
                self.url]
        self.viewer_process = subprocess.Popen(args, env=servers.child_env(), stdin=subprocess.DEVNULL,
                                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                               start_new_session=True, preexec_fn=servers.die_with_parent)
        servers.wait_listening(host, web_port, 30.0, self.viewer_process)
        web_host = f"[{host}]" if ":" in host else host
        self.web_url = f"http://{web_host}:{web_port}/?url={quote(self.url, safe='')}"
        print(f"Rerun web viewer: {self.web_url}", file=sys.stdout, flush=True)

    def _refit(self, force: bool = False) -> None:
        """A live run whose fitted ranges grew: send the blueprint again, at most every ``fit_period`` s (wall)."""
        now = time.monotonic()
        if not self._refit_pending or self.error is not None or (not force and now - self._fit_sent < self.fit_period):
            return
        self._refit_pending, self._fit_sent = False, now
        try:
            self._rec.send_blueprint(self.layout.blueprint(), make_active=True, make_default=True)
        except Exception as exc:  # noqa: BLE001 - a layout update is not worth stopping the mirror
            log.warning("rerun mirror: blueprint update failed: %s", exc)

    def _drain(self) -> None:
        items = [self._queue.popleft() for _ in range(len(self._queue))]
        if not items:
            self._refit()
            return
        rows = [it for it in items if isinstance(it, tuple)]
        size = BATCH_ROWS if self.mode == "serve" else max(1, len(rows))
        batches = [self.layout.rows_to_batch(rows[i:i + size]) for i in range(0, len(rows), size)]
        batches += [it for it in items if not isinstance(it, tuple)]
        for batch in batches:
            if self.error is not None:
                self._dropped_send += batch.rows
                continue
            try:
                self.sent_rows += self.layout.send(self._rec, batch)
                self._refit_pending |= self.layout.refit(batch)
            except Exception as exc:  # noqa: BLE001 - never into the caller; counted instead
                self._dropped_send += batch.rows
                self.error = self.error or f"{type(exc).__name__}: {exc}"
                log.warning("rerun mirror: send failed (%s); %d rows dropped", exc, batch.rows)
        self._refit()

    def _finish(self) -> None:
        try:
            self._rec.flush(timeout_sec=5.0)
        except Exception as exc:  # noqa: BLE001 - e.g. the viewer is gone
            log.warning("rerun mirror: final flush failed: %s", exc)
        try:
            self._rec.disconnect()
        finally:
            if self.mode == "serve" and self.viewer_process is not None:
                servers.stop_process(self.viewer_process)

