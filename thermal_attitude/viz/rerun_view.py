"""Rerun mirror of the plant: live streaming, .rrd recordings, the blueprint and ``thermal-attitude view``.

:class:`RerunMirror` sends the plant's outputs to Rerun in one of four modes:

* ``spawn``   start a native Rerun viewer (bound to ``bind``, 127.0.0.1 by default) and stream to it;
* ``connect`` stream to a running viewer or server at ``url`` (``rerun+http://HOST:PORT/proxy``);
* ``serve``   host a gRPC server and the web viewer on loopback ports (``grpc_port``, ``web_port``);
* ``save``    write an .rrd file at ``path``.

Sim time goes on the duration timeline ``sim_time`` (nanoseconds, t rounded
to the nearest ns).  :meth:`RerunMirror.log` only appends one row to an
in-memory queue; a background thread drains the queue every
``flush_period`` seconds (0.1 s; 0.5 s while sim time runs faster than twice
real time) into micro batches: one Arrow record batch for the scalar series
and ``send_columns`` for the drawing and the events, so the physics loop never
waits for Rerun.  If the sink is gone or fails, rows are counted in
:attr:`RerunMirror.dropped` and never raise into the caller.

What is logged (SI units, except θ and θ_qs in degrees for readability):
``attitude/theta``, ``attitude/theta_qs`` (θ_qs = g M_T / I_sc, the
quasistatic pointing error), ``torque/T_TID`` (disturbance torque, Eq 10),
``tip/v_L`` (tip deflection v(L)), ``delta_T/dT`` (ΔT), ``thermal_moment/M_T``,
``sun/S`` (flux), eclipse markers ``sun/eclipse_entry`` / ``sun/eclipse_exit``
and the text log ``events``, and the 2-D drawing ``spacecraft/*``: the hub
and the appendage deflected by v(x, t) (Eq 17), both exaggerated (see
:class:`Drawing`).  An eclipse *entry* is the first sample with S = 0 after
light, an *exit* the first sample with S > 0 after darkness; the plant starts
dark (at rest, ΔT = 0), so a lit first sample is an exit (the paper's sunrise).
"""

from __future__ import annotations

import atexit
import collections
import ipaddress
import logging
import math
import operator
import os
import shutil
import socket
import subprocess
import sys
import threading
import time
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

APPLICATION_ID = "thermal_attitude"
TIMELINE = "sim_time"
MODES = ("spawn", "connect", "serve", "save")
DEFAULT_URL = "rerun+http://127.0.0.1:9876/proxy"
DEFAULT_GRPC_PORT = 9876
DEFAULT_WEB_PORT = 9090
DEFAULT_SCALE = 5.0
"""Exaggeration of the bending v(x, t) in the drawing (boom: 0.3 m tip deflection draws as 1.5 m on 7.5 m)."""
DEFAULT_THETA_SCALE = 50.0
"""Exaggeration of the hub rotation θ in the drawing (boom: θ_ss = 0.16 deg draws as 8 deg)."""
FAST_FACTOR = 2.0
FAST_FLUSH_FACTOR = 5.0
"""While sim time runs more than FAST_FACTOR × wall time (fast mode), the micro-batch period is
FAST_FLUSH_FACTOR × ``flush_period``: fewer, larger batches, fewer hand-overs of the GIL between the
physics loop and the sender thread; at real time the viewer keeps its short latency."""
SHAPE_PERIOD = 0.1
"""Sim seconds between drawing frames (the system modes have periods of 4-10 s: 40+ frames per cycle)."""
SHAPE_POINTS = 21
"""Stations along the appendage at which the drawing samples v(x) when the shape is reconstructed."""

if TYPE_CHECKING:
    import pyarrow as pa

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Series:
    """One plotted output: the key in the outputs dict, its entity, legend name, colour and unit factor."""

    key: str
    entity: str
    name: str
    color: tuple[int, int, int]
    factor: float = 1.0


SERIES = (
    Series("theta", "attitude/theta", "θ (deg)", (230, 25, 75), 180.0 / math.pi),
    Series("theta_qs", "attitude/theta_qs", "θ_qs (deg)", (0, 130, 200), 180.0 / math.pi),
    Series("T_TID", "torque/T_TID", "T_TID (N m)", (245, 130, 48)),
    Series("tip", "tip/v_L", "v(L) (m)", (60, 180, 75)),
    Series("dT", "delta_T/dT", "ΔT (K)", (145, 30, 180)),
    Series("M_T", "thermal_moment/M_T", "M_T (N m)", (128, 0, 0)),
    Series("S", "sun/S", "S (W/m²)", (200, 160, 0)),
)
"""The time series, in the order of :data:`OUTPUT_KEYS`."""
OUTPUT_KEYS = tuple(s.key for s in SERIES)
ECLIPSE_ENTRY, ECLIPSE_EXIT = "sun/eclipse_entry", "sun/eclipse_exit"
EVENTS = "events"
HUB, APPENDAGE, REFERENCE, SUN = "spacecraft/hub", "spacecraft/appendage", "spacecraft/reference", "spacecraft/sun"
HUB_COLOR, APPENDAGE_COLOR, SUN_COLOR = (90, 90, 200), (0, 170, 120), (200, 160, 0)


def to_ns(t) -> np.ndarray:
    """Seconds → integer nanoseconds, rounded to nearest (Rerun's own float path truncates)."""
    return np.rint(np.asarray(t, dtype=float) * 1e9).astype(np.int64)


# --- the drawing --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Drawing:
    """The planar spacecraft drawn in the inertial frame N: hub square and deflected appendage.

    Body frame B (REP-103): B1 along the undeformed appendage, rotation θ about
    B3.  The hub (a square of half-width R_sc) and the appendage root rotate
    by ``theta_scale`` × θ; the appendage point at x (0 ≤ x ≤ L from the root)
    sits at (R_sc + x, ``scale`` × v(x)) in B.  Rerun's 2-D view has y down,
    so N2 is drawn upward by negating y.
    """

    R_sc: float
    L: float
    scale: float = DEFAULT_SCALE
    theta_scale: float = DEFAULT_THETA_SCALE

    def _to_view(self, theta: np.ndarray, bx: np.ndarray, by: np.ndarray) -> np.ndarray:
        """Body points (K, n) rotated by theta_scale·θ (K,) → view coordinates (K, n, 2)."""
        phi = self.theta_scale * np.asarray(theta, dtype=float)[:, None]
        c, s = np.cos(phi), np.sin(phi)
        return np.stack((c * bx - s * by, -(s * bx + c * by)), axis=-1)

    def hub(self, theta) -> np.ndarray:
        """Closed outline of the hub for each θ: (K, 5, 2)."""
        R = self.R_sc
        bx = np.array([[R, -R, -R, R, R]])
        by = np.array([[R, R, -R, -R, R]])
        K = np.size(theta)
        return self._to_view(theta, np.broadcast_to(bx, (K, 5)), np.broadcast_to(by, (K, 5)))

    def appendage(self, theta, x, v) -> np.ndarray:
        """Deflected appendage for each θ and row of v(x): (K, n, 2)."""
        v = np.atleast_2d(np.asarray(v, dtype=float))
        bx = np.broadcast_to(self.R_sc + np.asarray(x, dtype=float), v.shape)
        return self._to_view(theta, bx, self.scale * v)

    def reference(self) -> np.ndarray:
        """The inertial N1 axis through the hub centre, undeformed length: (2, 2)."""
        return np.array([[-self.R_sc, 0.0], [self.R_sc + self.L, 0.0]])

    def sun_arrow(self) -> tuple[np.ndarray, np.ndarray]:
        """Origin and vector of the sunlight arrow (from +N2 onto the appendage), view coordinates."""
        span = self.R_sc + self.L
        return np.array([self.R_sc + 0.5 * self.L, -0.4 * span]), np.array([0.0, 0.2 * span])

    def bounds(self) -> tuple[list[float], list[float]]:
        """x and y ranges that frame the spacecraft."""
        span = self.R_sc + self.L
        return [-1.5 * self.R_sc, span + 0.1 * span], [-0.45 * span, 0.45 * span]

    def title(self) -> str:
        """View title that states the exaggeration."""
        return f"Spacecraft: bending ×{self.scale:g}, hub rotation ×{self.theta_scale:g}"


def drawing_for(model=None, L=None, *, scale=DEFAULT_SCALE, theta_scale=DEFAULT_THETA_SCALE) -> Drawing:
    """Drawing from a :class:`~thermal_attitude.model.coupled.CoupledModel` (R_sc, L), or from L alone."""
    for name, value in (("scale", scale), ("theta_scale", theta_scale)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    if model is not None:
        return Drawing(model.hub.R_sc, model.app.L, float(scale), float(theta_scale))
    L = 1.0 if L is None else float(L)
    return Drawing(L / 7.5, L, float(scale), float(theta_scale))


class ShapeSampler:
    """v(x) at fixed stations x as one matrix product with the state: v = z A (Eq 17 is linear in z).

    A is the model's own linear shape map (:meth:`CoupledModel.shape_map`),
    built once, so a call is a small matrix-vector product instead of
    re-evaluating the mode shapes.
    """

    def __init__(self, model, x):
        self.model = model
        self.x = np.asarray(x, dtype=float)
        self.A = model.shape_map(self.x).T

    def __call__(self, z) -> np.ndarray:
        """v(x) for state z (n_state,), m."""
        return np.asarray(z, dtype=float) @ self.A


def shape_from_stations(x_st, v_st, x_out, *, model=None, M_T=None) -> np.ndarray:
    """Deflected shape v(x_out) (K, n_out) from deflections v_st (K, m) at stations x_st (m,) > 0.

    With the model and M_T (K,): v = v_qs + Σ q_n φ_n (Eq 17), q fitted by
    least squares on the first min(N, m) fixed-base modes (exact whenever
    the shape lies in them).  Without: a cubic spline through (0, 0) and the
    stations, clamped at the root (v = v' = 0) and free at the tip (v'' = 0).
    """
    x_st = np.asarray(x_st, dtype=float)
    v_st = np.atleast_2d(np.asarray(v_st, dtype=float))
    x_out = np.asarray(x_out, dtype=float)
    if model is not None and M_T is not None:
        M_T = np.asarray(M_T, dtype=float)[:, None]
        qs = lambda x: -M_T * x**2 / (2.0 * model.app.EI)  # noqa: E731 (Eq 17, quasistatic part)
        n = min(model.modes.N, x_st.size)
        phi_st = model.modes.phi(x_st)[:n]  # (n, m)
        q = np.linalg.lstsq(phi_st.T, (v_st - qs(x_st)).T, rcond=None)[0]  # (n, K)
        return qs(x_out) + q.T @ model.modes.phi(x_out)[:n]
    from scipy.interpolate import CubicSpline

    zero = np.zeros(len(v_st))
    spline = CubicSpline(np.concatenate(([0.0], x_st)), np.hstack((zero[:, None], v_st)), axis=1,
                         bc_type=((1, zero), (2, zero)))
    return spline(x_out)


# --- blueprint ----------------------------------------------------------------------------------------------------


def blueprint(drawing: Drawing):
    """The default layout: spacecraft drawing and eclipse log left, six time-series views right.

    The plots show the whole run (time axis from −∞ to +∞); the time panel
    is collapsed to its slider.
    """
    import rerun.blueprint as rrb

    x_range, y_range = drawing.bounds()

    whole_run = rrb.TimeAxis(view_range=rrb.TimeRange(
        start=rrb.TimeRangeBoundary.infinite(), end=rrb.TimeRangeBoundary.infinite()))

    def plot(entities, name):
        return rrb.TimeSeriesView(origin="/", contents=[f"/{e}" for e in entities], name=name, axis_x=whole_run)

    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial2DView(origin="/spacecraft", name=drawing.title(),
                                  visual_bounds=rrb.VisualBounds2D(x_range=x_range, y_range=y_range)),
                rrb.TextLogView(origin=f"/{EVENTS}", name="Eclipse entry / exit"),
                row_shares=[3, 1],
            ),
            rrb.Grid(
                plot(["attitude/theta", "attitude/theta_qs"], "Attitude θ and quasistatic θ_qs (deg)"),
                plot(["torque/T_TID"], "Disturbance torque T_TID (N m)"),
                plot(["tip/v_L"], "Tip deflection v(L) (m)"),
                plot(["sun/S", ECLIPSE_ENTRY, ECLIPSE_EXIT], "Sun flux S (W/m²), eclipse entry ▼ / exit ▲"),
                plot(["delta_T/dT"], "Temperature difference ΔT (K)"),
                plot(["thermal_moment/M_T"], "Thermal moment M_T (N m)"),
                grid_columns=2,
            ),
            column_shares=[2, 3],
        ),
        rrb.TimePanel(timeline=TIMELINE, state="collapsed"),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
    )


# --- sending ------------------------------------------------------------------------------------------------------


@dataclass
class Batch:
    """Columns ready to send: per-output (t_ns, values) and the drawing frames (t_ns, θ, x, v (K, n), S)."""

    series: dict
    frames: tuple | None = None


class EclipseDetector:
    """Eclipse entry (S reaches 0) and exit (S leaves 0) across successive batches; starts dark."""

    def __init__(self):
        self.lit = False

    def update(self, t_ns: np.ndarray, S: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Indices of entries and of exits in this batch."""
        lit = np.asarray(S, dtype=float) > 0.0
        if lit.size == 0:
            return np.empty(0, int), np.empty(0, int)
        prev = np.concatenate(([self.lit], lit[:-1]))
        self.lit = bool(lit[-1])
        return np.flatnonzero(prev & ~lit), np.flatnonzero(~prev & lit)


def _time(t_ns):
    import rerun as rr

    return [rr.TimeColumn(TIMELINE, duration=np.asarray(t_ns, dtype=np.int64).astype("timedelta64[ns]"))]


def send_static(rec, drawing: Drawing) -> None:
    """Series styles, drawing colours and widths, event markers, the inertial reference line (static, sent once)."""
    import rerun as rr

    for s in SERIES:
        rec.log(s.entity, rr.SeriesLines(colors=[s.color], names=[s.name], widths=[1.5]), static=True)
    rec.log(ECLIPSE_ENTRY, rr.SeriesPoints(colors=[(40, 40, 40)], names=["eclipse entry"], markers=["down"],
                                           marker_sizes=[6.0]), static=True)
    rec.log(ECLIPSE_EXIT, rr.SeriesPoints(colors=[(255, 200, 0)], names=["eclipse exit"], markers=["up"],
                                          marker_sizes=[6.0]), static=True)
    span = drawing.R_sc + drawing.L
    for entity, color in ((HUB, HUB_COLOR), (APPENDAGE, APPENDAGE_COLOR)):
        rec.log(entity, rr.LineStrips2D.from_fields(colors=[color], radii=[0.005 * span]), static=True)
    rec.log(SUN, rr.Arrows2D.from_fields(colors=[SUN_COLOR], labels=["sunlight"], radii=[0.004 * span]), static=True)
    rec.log(REFERENCE, rr.LineStrips2D([drawing.reference()], colors=[(150, 150, 150)], radii=[0.002 * span],
                                       labels=["N1 (inertial)"]), static=True)


def send_batch(rec, batch: Batch, drawing: Drawing, eclipses: EclipseDetector) -> int:
    """Send one batch; returns rows sent.

    Series on a shared time index (the live rows, batch runs) go as one Arrow
    record batch; others (MCAP topics) with one ``send_columns`` each; the
    drawing frames and eclipse events with ``send_columns``.
    """
    import rerun as rr

    by_key = {s.key: s for s in SERIES}
    first = next(iter(batch.series.values()))[0] if batch.series else None
    shared = [k for k, (t_ns, _) in batch.series.items() if t_ns is first]
    if len(shared) > 1:
        rr.send_record_batch(_scalar_record_batch(first, {k: batch.series[k][1] for k in shared}), recording=rec)
    for key, (t_ns, values) in batch.series.items():
        if len(shared) < 2 or key not in shared:
            s = by_key[key]
            rec.send_columns(s.entity, indexes=_time(t_ns), columns=rr.Scalars.columns(scalars=values * s.factor))
    if "S" in batch.series:
        _send_events(rec, *batch.series["S"], eclipses)
    if batch.frames is not None:
        _send_frames(rec, drawing, *batch.frames)
    return max((len(t) for t, _ in batch.series.values()), default=0)


def _scalar_record_batch(t_ns: np.ndarray, values: dict) -> pa.RecordBatch:
    """Several scalar series on one time index as one Arrow record batch (one call into Rerun, not one per series).

    Columns carry Rerun's column metadata (entity path, Scalars archetype and
    component), so the data is the same as ``send_columns`` of each series.
    """
    import pyarrow as pa

    index = pa.field(TIMELINE, pa.duration("ns"), metadata={"rerun:kind": "index", "rerun:index_name": TIMELINE})
    fields, arrays = [index], [pa.array(np.asarray(t_ns, dtype=np.int64).astype("timedelta64[ns]"))]
    offsets = pa.array(np.arange(len(t_ns) + 1, dtype=np.int32))
    for s in SERIES:
        if s.key in values:
            arrays.append(pa.ListArray.from_arrays(offsets, pa.array(np.asarray(values[s.key]) * s.factor)))
            fields.append(pa.field(f"/{s.entity}:Scalars:scalars", pa.list_(pa.float64()), metadata={
                "rerun:kind": "data", "rerun:entity_path": f"/{s.entity}",
                "rerun:archetype": "rerun.archetypes.Scalars", "rerun:component": "Scalars:scalars",
                "rerun:component_type": "rerun.components.Scalar"}))
    return pa.RecordBatch.from_arrays(arrays, schema=pa.schema(fields))


def _send_events(rec, t_ns, S, eclipses: EclipseDetector) -> None:
    import rerun as rr

    entries, exits = eclipses.update(t_ns, S)
    for entity, idx, text in ((ECLIPSE_ENTRY, entries, "eclipse entry"), (ECLIPSE_EXIT, exits, "eclipse exit")):
        if idx.size:
            rec.send_columns(entity, indexes=_time(t_ns[idx]), columns=rr.Scalars.columns(scalars=S[idx]))
            labels = [f"{text} at t = {t * 1e-9:.3f} s (S = {s:.1f} W/m²)"
                      for t, s in zip(t_ns[idx], S[idx], strict=True)]
            rec.send_columns(EVENTS, indexes=_time(t_ns[idx]),
                             columns=rr.TextLog.columns(text=labels, level=["INFO"] * idx.size))


def _send_frames(rec, drawing: Drawing, t_ns, theta, x, v, S) -> None:
    import rerun as rr

    index = _time(t_ns)
    rec.send_columns(HUB, indexes=index, columns=rr.LineStrips2D.columns(strips=drawing.hub(theta)))
    rec.send_columns(APPENDAGE, indexes=index, columns=rr.LineStrips2D.columns(strips=drawing.appendage(theta, x, v)))
    lit = np.asarray(S) > 0.0
    origin, vector = drawing.sun_arrow()
    n_lit = int(lit.sum())
    cols = rr.Arrows2D.columns(origins=np.tile(origin, (n_lit, 1)), vectors=np.tile(vector, (n_lit, 1)))
    rec.send_columns(SUN, indexes=index, columns=cols.partition(lit.astype(np.int32)))


# --- sinks --------------------------------------------------------------------------------------------------------


def rerun_executable() -> str:
    """Path of the ``rerun`` binary shipped with rerun-sdk (the rerun_cli package), else ``rerun`` on PATH."""
    import rerun_cli

    exe = Path(rerun_cli.__file__).parent / "rerun"
    if exe.exists():
        return str(exe)
    found = shutil.which("rerun")
    if found is None:
        raise OSError("the rerun viewer executable was not found (rerun-sdk installs it)")
    return found


def free_port(bind: str) -> int:
    """A TCP port that is free on ``bind`` right now."""
    family = socket.AF_INET6 if ipaddress.ip_address(bind).version == 6 else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as s:
        s.bind((bind, 0))
        return s.getsockname()[1]


def wait_listening(host: str, port: int, timeout: float, proc: subprocess.Popen | None = None) -> None:
    """Return once something accepts TCP connections at host:port; OSError on timeout or if proc exited."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if proc is not None and proc.poll() is not None:
            raise OSError(f"rerun exited with status {proc.returncode} before listening on {host}:{port}")
        try:
            with socket.create_connection((host, port), timeout=0.5):
                return
        except OSError:
            time.sleep(0.1)
    raise OSError(f"nothing listening on {host}:{port} after {timeout:g} s")


def _connect_host(bind: str) -> str:
    """Address a client uses for a server bound to ``bind`` (the wildcard binds are reached via loopback)."""
    return {"0.0.0.0": "127.0.0.1", "::": "::1"}.get(bind, bind)  # noqa: S104


def _grpc_url(host: str, port: int) -> str:
    host = f"[{host}]" if ipaddress.ip_address(host).version == 6 else host
    return f"rerun+http://{host}:{port}/proxy"


def _child_env() -> dict:
    env = dict(os.environ)
    env.setdefault("RERUN_APP_ONLY", "true")  # a viewer started for us: no first-run analytics prompt
    return env


def _die_with_parent() -> None:
    """In the child before exec (Linux): SIGTERM when the thread that started it ends, e.g. the plant is killed."""
    import ctypes
    import signal

    PR_SET_PDEATHSIG = 1
    ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)


def _port(name: str, value) -> int | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= 65535:
        raise ValueError(f"{name} must be an int in 0..65535 (0 = pick a free port), got {value!r}")
    return value


# --- the mirror ---------------------------------------------------------------------------------------------------


class RerunMirror:
    """Mirror the plant to Rerun without ever blocking the caller (see the module docstring for the modes).

    ``model`` (a CoupledModel) sizes the drawing (R_sc, L); ``scale`` and
    ``theta_scale`` exaggerate bending and hub rotation (:class:`Drawing`).
    ``flush_period`` (s, wall) is the micro-batch period (×5 in fast mode), ``shape_period``
    (s, sim) the spacing of drawing frames, ``max_queue`` the most rows held
    while the sender is behind (more are dropped and counted).  ``headless``
    (spawn only) starts the viewer without a window.  Servers bind ``bind``
    (127.0.0.1 unless the user asks otherwise); port 0 picks a free port.
    """

    def __init__(self, mode: str, *, path=None, url: str | None = None, grpc_port: int | None = None,
                 web_port: int | None = None, bind: str = "127.0.0.1", model=None, scale: float = DEFAULT_SCALE,
                 theta_scale: float = DEFAULT_THETA_SCALE, flush_period: float = 0.1,
                 shape_period: float = SHAPE_PERIOD, max_queue: int = 200_000, headless: bool = False,
                 application_id: str = APPLICATION_ID):
        import rerun as rr

        self._check(mode, path, url, bind, flush_period, shape_period, max_queue)
        self.mode, self.bind = mode, bind
        self.path = None if path is None else Path(path)
        self.grpc_port = _port("grpc_port", grpc_port)
        self.web_port = _port("web_port", web_port)
        self.url = url if mode == "connect" else None
        self.web_url: str | None = None
        self.headless = bool(headless)
        self.drawing = drawing_for(model, scale=scale, theta_scale=theta_scale)
        self.flush_period, self.shape_period, self.max_queue = float(flush_period), float(shape_period), max_queue
        self.viewer_process: subprocess.Popen | None = None
        self.error: str | None = None
        self.sent_rows = 0
        self._dropped_full = self._dropped_bad = self._dropped_send = 0
        self._queue: collections.deque = collections.deque()
        self._values = operator.itemgetter(*OUTPUT_KEYS)
        self._next_shape_t = -math.inf
        self._last_t = 0.0  # sim time of the newest sample (the sender compares it with the wall clock)
        self._eclipses = EclipseDetector()
        self._rec = rr.RecordingStream(application_id=application_id, recording_id=uuid.uuid4())
        self.ready = threading.Event()
        self._stop = threading.Event()
        self._closed = False
        self._worker = threading.Thread(target=self._run, name=f"rerun-mirror-{mode}", daemon=True)
        self._worker.start()
        atexit.register(self.close)

    @staticmethod
    def _check(mode, path, url, bind, flush_period, shape_period, max_queue) -> None:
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
        if isinstance(max_queue, bool) or not isinstance(max_queue, int) or max_queue < 1:
            raise ValueError(f"max_queue must be an int >= 1, got {max_queue!r}")

    # -- caller side: cheap, never raises --

    def log(self, t: float, outputs: dict, shape_x=None, shape_v=None) -> bool:
        """Queue one sample (sim time t, s; the plant's outputs dict; optional shape v(shape_x)).

        Returns False (and counts the row as dropped) if the queue is full, the
        mirror is closed, or the sample is unusable; never raises.
        """
        try:
            if self._closed or len(self._queue) >= self.max_queue:
                self._dropped_full += 1
                return False
            t = float(t)
            if not math.isfinite(t):
                raise ValueError(t)
            shape = None
            if shape_v is not None and t >= self._next_shape_t - 1e-9:
                shape = (shape_x, np.array(shape_v, dtype=float))
                self._next_shape_t = t + self.shape_period
            try:
                values = self._values(outputs)
            except KeyError:
                values = tuple(outputs.get(k, math.nan) for k in OUTPUT_KEYS)
            self._queue.append((t, values, shape))
            self._last_t = t
            return True
        except Exception:  # noqa: BLE001 - a bad sample must never reach the physics loop
            self._dropped_bad += 1
            return False

    def wants_shape(self, t: float) -> bool:
        """True if a sample at sim time t would carry a drawing frame (one every ``shape_period``)."""
        return t >= self._next_shape_t - 1e-9  # 1 ns slack: k dt sums are not exact in binary

    def log_batch(self, batch: Batch) -> None:
        """Queue a whole :class:`Batch` (batch runs, converted logs)."""
        if self._closed:
            self._dropped_full += max((len(t) for t, _ in batch.series.values()), default=0)
            return
        self._queue.append(batch)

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
            send_static(self._rec, self.drawing)
        except Exception as exc:  # noqa: BLE001 - reported through .error, the queue is then discarded
            self.error = f"{type(exc).__name__}: {exc}"
            log.warning("rerun mirror (%s): %s; samples will be dropped", self.mode, self.error)
        self.ready.set()
        period, wall, sim = self.flush_period, time.monotonic(), self._last_t
        while not self._stop.wait(period):
            self._drain()
            now, t = time.monotonic(), self._last_t
            fast = t - sim > FAST_FACTOR * (now - wall)
            period, wall, sim = (FAST_FLUSH_FACTOR if fast else 1.0) * self.flush_period, now, t
        self._drain()
        self._finish()

    def _open_sink(self) -> None:
        bp = blueprint(self.drawing)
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
        port = self.grpc_port if self.grpc_port else (free_port(self.bind) if self.grpc_port == 0
                                                      else DEFAULT_GRPC_PORT)
        host = _connect_host(self.bind)
        args = [rerun_executable(), "--bind", self.bind, "--port", str(port), "--expect-data-soon"]
        if self.headless:
            args.append("--headless")
        self.viewer_process = subprocess.Popen(args, env=_child_env(), stdin=subprocess.DEVNULL,
                                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                               start_new_session=True)
        wait_listening(host, port, 30.0, self.viewer_process)
        self.grpc_port = port
        return _grpc_url(host, port)

    def _serve(self, bp) -> None:
        """gRPC server in this process plus the web viewer (a ``rerun`` child), both on ``bind``."""
        import rerun as rr

        grpc_port = DEFAULT_GRPC_PORT if self.grpc_port is None else (self.grpc_port or free_port(self.bind))
        web_port = DEFAULT_WEB_PORT if self.web_port is None else (self.web_port or free_port(self.bind))
        self._rec.set_sinks(rr.GrpcServerSink(bind_ip=self.bind, port=grpc_port), default_blueprint=bp)
        host = _connect_host(self.bind)
        wait_listening(host, grpc_port, 30.0)
        self.grpc_port, self.web_port = grpc_port, web_port
        self.url = _grpc_url(host, grpc_port)
        args = [rerun_executable(), "--serve-web", "--bind", self.bind, "--web-viewer-port", str(web_port), self.url]
        self.viewer_process = subprocess.Popen(args, env=_child_env(), stdin=subprocess.DEVNULL,
                                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                               start_new_session=True, preexec_fn=_die_with_parent)
        wait_listening(host, web_port, 30.0, self.viewer_process)
        web_host = f"[{host}]" if ":" in host else host
        from urllib.parse import quote

        self.web_url = f"http://{web_host}:{web_port}/?url={quote(self.url, safe='')}"

    def _drain(self) -> None:
        items = [self._queue.popleft() for _ in range(len(self._queue))]
        if not items:
            return
        rows = [it for it in items if isinstance(it, tuple)]
        batches = ([self._rows_to_batch(rows)] if rows else []) + [it for it in items if isinstance(it, Batch)]
        for batch in batches:
            n = max((len(t) for t, _ in batch.series.values()), default=0)
            if self.error is not None:
                self._dropped_send += n
                continue
            try:
                self.sent_rows += send_batch(self._rec, batch, self.drawing, self._eclipses)
            except Exception as exc:  # noqa: BLE001 - never into the caller; counted instead
                self._dropped_send += n
                self.error = self.error or f"{type(exc).__name__}: {exc}"
                log.warning("rerun mirror: send failed (%s); %d rows dropped", exc, n)

    @staticmethod
    def _rows_to_batch(rows: list) -> Batch:
        t_ns = to_ns([r[0] for r in rows])
        try:
            values = np.array([r[1] for r in rows], dtype=float)
        except (TypeError, ValueError):
            values = np.array([[_number(v) for v in r[1]] for r in rows], dtype=float)
        series = {k: (t_ns, values[:, i]) for i, k in enumerate(OUTPUT_KEYS)}
        shaped = [i for i, r in enumerate(rows) if r[2] is not None]
        if not shaped:
            return Batch(series)
        x = np.asarray(rows[shaped[0]][2][0], dtype=float)
        shaped = [i for i in shaped if rows[i][2][1].shape == x.shape and np.array_equal(rows[i][2][0], x)]
        if not shaped:
            return Batch(series)
        v = np.array([rows[i][2][1] for i in shaped])
        return Batch(series, (t_ns[shaped], values[shaped, 0], x, v, values[shaped, OUTPUT_KEYS.index("S")]))

    def _finish(self) -> None:
        try:
            self._rec.flush(timeout_sec=5.0)
        except Exception as exc:  # noqa: BLE001 - e.g. the viewer is gone
            log.warning("rerun mirror: final flush failed: %s", exc)
        try:
            self._rec.disconnect()
        finally:
            if self.mode == "serve" and self.viewer_process is not None:
                _stop_process(self.viewer_process)


def _number(value) -> float:
    """An output value as float; non-numeric → NaN (a gap in the plot)."""
    try:
        return float(value)
    except (TypeError, ValueError):
        return math.nan


def _stop_process(proc: subprocess.Popen) -> None:
    """Terminate a child we started (its own process group), then kill it if it lingers."""
    import signal

    for sig, wait in ((signal.SIGTERM, 5.0), (signal.SIGKILL, 5.0)):
        if proc.poll() is not None:
            return
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            return
        try:
            proc.wait(timeout=wait)
        except subprocess.TimeoutExpired:
            continue


# --- batch runs ---------------------------------------------------------------------------------------------------


def simulation_batch(out: dict, model=None, *, shape_period: float = SHAPE_PERIOD) -> Batch:
    """A :class:`Batch` from :func:`~thermal_attitude.model.simulate.simulate` output (or the same columns).

    The drawing frames are every ``shape_period`` s of sim time (0.1 s), their shape
    rebuilt from the reported stations v_0.25L, v_0.5L, v_0.75L and tip by
    :func:`shape_from_stations`.
    """
    t = np.asarray(out["t"], dtype=float)
    t_ns = to_ns(t)
    series = {k: (t_ns, np.asarray(out[k], dtype=float)) for k in OUTPUT_KEYS if k in out}
    L = model.app.L if model is not None else 1.0
    stations = [(float(k[2:-1]), k) for k in out if k.startswith("v_") and k.endswith("L")]
    stations = sorted(stations) + ([(1.0, "tip")] if "tip" in out else [])
    if not stations or "theta" not in out:
        return Batch(series)
    step = max(1, int(round(shape_period / (t[1] - t[0])))) if t.size > 1 else 1
    idx = np.arange(0, t.size, step)
    x_st = np.array([f for f, _ in stations]) * L
    v_st = np.column_stack([np.asarray(out[k], dtype=float)[idx] for _, k in stations])
    x = np.linspace(0.0, L, SHAPE_POINTS)
    M_T = np.asarray(out["M_T"], dtype=float)[idx] if "M_T" in out else None
    v = shape_from_stations(x_st, v_st, x, model=model, M_T=M_T)
    S = np.asarray(out["S"], dtype=float)[idx] if "S" in out else np.zeros(idx.size)
    return Batch(series, (t_ns[idx], np.asarray(out["theta"], dtype=float)[idx], x, v, S))


def log_simulation(out: dict, model=None, mode: str = "save", **mirror_kwargs) -> RerunMirror:
    """Send a batch run (the dict of :func:`simulate`) to Rerun with the same blueprint as the live mirror.

    ``mode`` and ``mirror_kwargs`` are those of :class:`RerunMirror` (e.g.
    ``path=`` for ``save``).  For ``save`` the file is complete on return
    and the mirror closed; for the live modes the open mirror is returned
    (close it when done; ``serve`` stops serving then).
    """
    mirror = RerunMirror(mode, model=model, **mirror_kwargs)
    mirror.log_batch(simulation_batch(out, model, shape_period=mirror.shape_period))
    if mode == "save":
        mirror.close()
        if mirror.error:
            raise OSError(f"could not write {mirror.path}: {mirror.error}")
    return mirror


def read_series(path, entity: str) -> tuple[np.ndarray, np.ndarray]:
    """(sim_time ns, values) of one scalar entity of an .rrd, in time order (read with rerun.chunk.RrdReader).

    Values are as logged (θ and θ_qs in degrees).  Works on files still
    being written or cut off (no footer).
    """
    import warnings

    import pyarrow as pa
    import pyarrow.compute as pc
    from rerun.chunk import RrdReader

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "no footer" on a file still being streamed
        store = RrdReader(path).stream().collect()
    table = store.reader(index=TIMELINE, contents=f"/{entity}").to_arrow_table()
    column = f"/{entity}:Scalars:scalars"
    if column not in table.column_names:
        return np.empty(0, np.int64), np.empty(0)
    table = table.filter(pc.is_valid(table[column])).sort_by(TIMELINE)
    t_ns = table[TIMELINE].cast(pa.int64()).to_numpy()
    values = pc.list_flatten(table[column]).to_numpy(zero_copy_only=False)
    if values.size != t_ns.size:
        raise ValueError(f"{path}: {entity} has {values.size} values for {t_ns.size} times")
    return t_ns, values


# --- `thermal-attitude view` --------------------------------------------------------------------------------------


def register(sub) -> None:
    """Add the ``view`` subcommand."""
    ap = sub.add_parser("view", help="convert a plant log (.mcap, rosbag2 dir, .csv/.parquet) to .rrd, or open it")
    ap.add_argument("log", help="MCAP log of the plant, a rosbag2 directory, or simulate's .csv/.parquet")
    ap.add_argument("-o", "--out", help="output .rrd (default: the log's name with .rrd)")
    ap.add_argument("--open", action="store_true", help="open the .rrd in a spawned native viewer")
    ap.add_argument("--config", help="parameter YAML of the run (sizes the drawing, gives θ_qs for MCAP logs)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a parameter")
    ap.add_argument("--scale", type=float, default=DEFAULT_SCALE, help="bending exaggeration in the drawing")
    ap.add_argument("--theta-scale", type=float, default=DEFAULT_THETA_SCALE,
                    help="hub rotation exaggeration in the drawing")
    ap.add_argument("--bind", default="127.0.0.1", help="address of the spawned viewer's server (--open)")
    ap.set_defaults(func=run_view)


def _load_model(config: str | None, overrides: list[str]):
    from ..model import params as P
    from ..model.presets import coupled_model

    if config is None:
        if overrides:
            raise ValueError("--set needs --config")
        return None
    _, values = P.load_yaml(config)
    return coupled_model(P.validate(dict(P.parse_override(o) for o in overrides), base=values))


def read_table(path: Path) -> dict:
    """Columns of a ``simulate --out`` table (.csv or .parquet)."""
    if path.suffix == ".parquet":
        import pyarrow.parquet as pq

        return {k: np.asarray(v) for k, v in pq.read_table(path).to_pydict().items()}
    with open(path) as f:
        names = f.readline().strip().split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    if data.shape[1] != len(names):
        raise ValueError(f"{path}: header has {len(names)} columns, rows have {data.shape[1]}")
    return {k: data[:, i] for i, k in enumerate(names)}


def mcap_files(path: Path) -> list[Path]:
    """The .mcap file itself, or the .mcap files of a rosbag2 directory (sorted)."""
    if path.is_dir():
        files = sorted(path.glob("*.mcap"))
        if not files:
            raise ValueError(f"{path}: no .mcap file in this directory")
        return files
    return [path]


MCAP_FIELDS = {
    "attitude": ("theta", lambda m: _theta_from_quaternion(m.quaternion)),
    "disturbance_torque": ("T_TID", lambda m: m.wrench.torque.z),
    "tip_deflection": ("tip", lambda m: m.vector.y),
    "delta_T": ("dT", lambda m: m.temperature),
    "thermal_moment": ("M_T", lambda m: m.wrench.torque.z),
    "sun_flux_applied": ("S", lambda m: m.vector.x),
}
"""Plant topic (last name component) → (output key, value from the message); stamps from the headers."""


def _theta_from_quaternion(q) -> float:
    return math.remainder(2.0 * math.atan2(q.z, q.w), 2.0 * math.pi)


def read_mcap(path: Path) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Plant outputs from an MCAP log (or rosbag2 directory): {key: (stamp_ns, values)}, sorted by stamp.

    Read with :class:`thermal_attitude.io.mcap_reader.McapReader` (so a log cut
    off by a killed plant reads up to the cut).  Topics are matched on their
    last name component, so a namespaced plant (``/sc1/attitude``) reads the
    same.  Values are the SI message fields; stamps are the header stamps.
    """
    from ..io.mcap_reader import McapReader

    cols: dict[str, list] = {key: [] for key, _ in MCAP_FIELDS.values()}
    for file in mcap_files(path):
        reader = McapReader(file)
        topics = [name for name in reader.topics if name.rsplit("/", 1)[-1] in MCAP_FIELDS]
        for rec, msg in reader.decoded(topics) if topics else ():
            key, value = MCAP_FIELDS[rec.topic.rsplit("/", 1)[-1]]
            cols[key].append((msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec, float(value(msg))))
    out = {}
    for key, rows in cols.items():
        if rows:
            rows.sort()
            out[key] = (np.array([r[0] for r in rows], dtype=np.int64), np.array([r[1] for r in rows]))
    if not out:
        raise ValueError(f"{path}: no plant telemetry topics ({', '.join(MCAP_FIELDS)}) in this log")
    return out


def mcap_batch(series: dict, model=None, *, shape_period: float = SHAPE_PERIOD) -> Batch:
    """A :class:`Batch` from MCAP series; θ_qs = g M_T / I_sc and the shape need the model (or tip only)."""
    series = dict(series)
    if model is not None and "M_T" in series:
        t_ns, M_T = series["M_T"]
        series["theta_qs"] = (t_ns, model.g * M_T / model.I_sc)
    if not {"theta", "tip"} <= series.keys():
        return Batch(series)
    t_th, theta = series["theta"]
    t_tip, tip = series["tip"]
    common, i_th, i_tip = np.intersect1d(t_th, t_tip, assume_unique=False, return_indices=True)
    keep = _decimate(common, shape_period)
    L = model.app.L if model is not None else 1.0
    M_T = None
    if model is not None and "M_T" in series:
        M_T = np.interp(common[keep], *series["M_T"])
    x = np.linspace(0.0, L, SHAPE_POINTS)
    v = shape_from_stations([L], tip[i_tip][keep, None], x, model=model, M_T=M_T)
    S = np.interp(common[keep], *series["S"]) if "S" in series else np.zeros(keep.size)
    return Batch(series, (common[keep], theta[i_th][keep], x, v, S))


def _decimate(t_ns: np.ndarray, period: float) -> np.ndarray:
    """Indices of samples at least ``period`` s apart (in whole nanoseconds)."""
    keep, next_ns, period_ns = [], None, int(round(period * 1e9))
    for i, t in enumerate(t_ns.tolist()):
        if next_ns is None or t >= next_ns:
            keep.append(i)
            next_ns = t + period_ns
    return np.array(keep, dtype=int)


def run_view(args) -> int:
    """Convert the log to .rrd (same blueprint as the live mirror) and optionally open it."""
    src = Path(args.log)
    if not src.exists():
        raise OSError(f"{src}: no such file or directory")
    model = _load_model(args.config, args.set)
    drawing_for(model, scale=args.scale, theta_scale=args.theta_scale)  # validates the scales
    if src.suffix in (".csv", ".parquet"):
        batch = simulation_batch(read_table(src), model)
    else:
        batch = mcap_batch(read_mcap(src), model)
    if model is None:
        print("view: no --config: the drawing assumes L = 1 m, R_sc = L/7.5" +
              (", and θ_qs is not shown" if "theta_qs" not in batch.series else ""), file=sys.stderr)
    out = Path(args.out) if args.out else src.with_suffix(".rrd")
    mirror = RerunMirror("save", path=out, model=model, scale=args.scale, theta_scale=args.theta_scale)
    mirror.log_batch(batch)
    mirror.close()
    if mirror.error:
        raise OSError(f"could not write {out}: {mirror.error}")
    rows = max(len(t) for t, _ in batch.series.values())
    print(f"wrote {out} ({rows} samples, {len(batch.series)} series)")
    if args.open:
        proc = subprocess.Popen([rerun_executable(), "--bind", args.bind, str(out)], env=_child_env(),
                                stdin=subprocess.DEVNULL, start_new_session=True)
        print(f"opened {out} in the Rerun viewer (pid {proc.pid})")
    return 0
