"""``thermal-attitude view``: a plant log (MCAP, rosbag2 directory, simulate's CSV/Parquet) as an .rrd recording.

The recording has the same entities and blueprint as the live mirror
(:mod:`thermal_attitude.viz.blueprint`).  :func:`log_simulation` sends a batch
run the same way.  A truncated MCAP log (a killed recorder) is converted up
to the cut, with one warning line, as ``info`` and ``replay`` do.
"""

from __future__ import annotations

import math
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np

from . import servers
from .blueprint import fits_for
from .drawing import DEFAULT_SCALE, DEFAULT_THETA_SCALE, SHAPE_POINTS, drawing_for, shape_from_stations
from .mirror import DEFAULT_S0, SHAPE_PERIOD, RerunMirror
from .record import Batch, Frames, to_ns
from .record3d import columns_batch
from .spacecraft3d import DEFAULT_SCALE_3D

BATCH_SERVER_MEMORY_LIMIT = "1GiB"
"""The serve mode's history for a batch run: Rerun's own default, room for a whole run."""


def flux_scale(S) -> float:
    """S0 for the flux plot from the logged flux: its maximum, or the default S0 if the run stayed dark."""
    S = np.asarray(S, dtype=float)
    top = float(np.nanmax(S)) if S.size and np.isfinite(S).any() else 0.0
    return top if top > 0.0 else DEFAULT_S0


def simulation_batch(out: dict, model=None, *, shape_period: float = SHAPE_PERIOD) -> Batch:
    """A :class:`Batch` from :func:`~thermal_attitude.model.planar.simulate.simulate` output (or the same columns).

    The drawing frames are every ``shape_period`` s of sim time (0.1 s), their shape
    rebuilt from the reported stations v_0.25L, v_0.5L, v_0.75L and tip by
    :func:`shape_from_stations`.
    """
    from .blueprint import OUTPUT_KEYS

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
    at = lambda key: np.asarray(out[key], dtype=float)[idx] if key in out else np.full(idx.size, math.nan)  # noqa: E731
    return Batch(series, Frames(t_ns[idx], at("theta"), x, v, np.nan_to_num(at("S")), at("T_TID")))


def sun_in_N(params: dict, out: dict) -> np.ndarray:
    """The unit sun vector in N at every sample of a 3-axis run with a fixed ``sun.direction``.

    Fixed in N (``sun.frame`` inertial) it is the same at every sample; fixed in B it turns with the
    attitude, s_N = C(q) s_B.
    """
    from ..model.spacecraft.incidence import dcm

    s = np.asarray(params["sun.direction"], dtype=float)
    s = s / np.linalg.norm(s)
    if params["sun.frame"] != "body":
        return np.tile(s, (len(out["t"]), 1))
    q = np.column_stack([np.asarray(out[c], dtype=float) for c in ("qw", "qx", "qy", "qz")])
    return dcm(q) @ s


def is_3axis(columns) -> bool:
    """True for the output columns of a 3-axis run (they carry the full attitude quaternion)."""
    return {"qw", "qx", "qy", "qz"} <= set(columns)


def illumination(params: dict, t) -> np.ndarray:
    """ν(t) of a 3-axis config's ``sun.*`` schedule, as the batch run applies it."""
    from ..model.planar.presets import flux_history

    return np.asarray(flux_history({**params, "thermal.S0": 1.0})(np.asarray(t, dtype=float)), dtype=float)


def recorded_batch(out: dict, model=None, *, sun=None, nu=None, S0: float = DEFAULT_S0, scale=None,
                   theta_scale: float = DEFAULT_THETA_SCALE, shape_period: float = SHAPE_PERIOD, q_ref=None):
    """(batch, plot fits) of a whole run: its columns and drawing frames, and the plots' y ranges fitted to it.

    ``q_ref`` (3-axis): the controller's target attitude, from which the pointing error is measured (else q(0)).
    """
    from . import blueprint as B
    from . import blueprint3d as B3
    from .spacecraft3d import scene_for

    if is_3axis(out):
        scene = scene_for(model, DEFAULT_SCALE_3D if scale is None else scale, theta_scale, q_ref)
        batch = columns_batch(out, scene, shape_period=shape_period, sun_N=sun, nu=nu, S0=S0)
        return batch, B3.fits3d(scene, batch)
    batch = simulation_batch(out, model, shape_period=shape_period)
    return batch, B.fits_for(batch.series, S0)


def log_simulation(out: dict, model=None, mode: str = "save", sun=None, nu=None, **mirror_kwargs) -> RerunMirror:
    """Send a batch run (the dict of a planar or 3-axis ``simulate``) to Rerun, laid out as the live mirror.

    ``model`` is the run's CoupledModel or SpacecraftModel.  ``sun`` (3-axis
    runs): the unit sun vector in N, one (3,) or one per sample (K, 3), for
    the 3-D drawing (see :func:`sun_in_N`); ``nu`` the illumination per
    sample (see :func:`illumination`: the sun arrow is hidden in eclipse and
    entry and exit are marked).  ``q_ref=`` (w, x, y, z; a closed-loop 3-axis run) plots the pointing error
    relative to the controller's target attitude instead of q(0).  ``mode`` and ``mirror_kwargs``
    are those of :class:`RerunMirror` (e.g. ``path=`` for ``save``; ``S0``
    defaults to the run's largest flux).  The plots' y ranges are fitted
    to the run.  For ``save`` the file is complete
    on return and the mirror closed; for the live modes the open mirror is
    returned (close it when done; ``serve`` stops serving then).  ``serve``
    keeps the whole run for viewers that join later (``server_memory_limit``
    defaults to :data:`BATCH_SERVER_MEMORY_LIMIT`): the run arrives all at
    once, series after series, so a smaller limit would drop whole series.
    """
    mirror_kwargs.setdefault("S0", flux_scale(out.get("S", ())))
    mirror_kwargs.setdefault("server_memory_limit", BATCH_SERVER_MEMORY_LIMIT)
    batch, fits = recorded_batch(out, model, sun=sun, nu=nu, S0=mirror_kwargs["S0"], scale=mirror_kwargs.get("scale"),
                                 theta_scale=mirror_kwargs.get("theta_scale", DEFAULT_THETA_SCALE),
                                 shape_period=mirror_kwargs.get("shape_period", SHAPE_PERIOD),
                                 q_ref=mirror_kwargs.get("q_ref"))
    mirror = RerunMirror(mode, model=model, fits=fits, **mirror_kwargs)
    mirror.log_batch(batch)
    if mode == "save":
        mirror.close()
        if mirror.error:
            raise OSError(f"could not write {mirror.path}: {mirror.error}")
    return mirror


def register(sub) -> None:
    """Add the ``view`` subcommand."""
    ap = sub.add_parser("view", help="convert a plant log (.mcap, rosbag2 dir, .csv/.parquet) to .rrd, or open it")
    ap.add_argument("log", help="MCAP log of the plant, a rosbag2 directory, or simulate's .csv/.parquet")
    ap.add_argument("-o", "--out", help="output .rrd (default: the log's name with .rrd)")
    ap.add_argument("--open", action="store_true", help="open the .rrd in a spawned native viewer")
    ap.add_argument("--config", help="parameter YAML of the run (sizes the drawing, gives θ_qs for MCAP logs)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a parameter")
    ap.add_argument("--scale", type=float, default=None,
                    help=f"exaggeration of the displacements in the drawing (planar: rotation and bending, default "
                         f"{DEFAULT_SCALE:g}; 3-axis: the deflections, default {DEFAULT_SCALE_3D:g})")
    ap.add_argument("--theta-scale", type=float, default=DEFAULT_THETA_SCALE,
                    help="exaggeration of the attitude: θ on the planar needle, the rotation of the 3-axis ghost "
                         "body triad")
    ap.add_argument("--q-ref", type=float, nargs=4, default=None, metavar=("W", "X", "Y", "Z"),
                    help="3-axis: the controller's target attitude (pd_controller's q_ref, scalar first): the "
                         "pointing error is plotted relative to it (default: relative to the first attitude; a "
                         "log does not record q_ref)")
    ap.add_argument("--serve", action="store_true",
                    help="serve the recording to a browser (gRPC + web viewer on --bind) until Ctrl-C, printing the "
                         "URL, instead of writing an .rrd")
    ap.add_argument("--grpc-port", type=int, default=None, help="gRPC port of --serve (default 9876; 0: a free one)")
    ap.add_argument("--web-port", type=int, default=None, help="web viewer port of --serve (default 9090; 0: free)")
    ap.add_argument("--bind", default="127.0.0.1", help="address of the servers (--serve, --open)")
    ap.set_defaults(func=run_view)


def _config_and_model(config: str | None, overrides: list[str]):
    """(validated parameters, model) of ``--config`` with ``--set`` overrides, or (None, None).

    The parameters are :func:`~thermal_attitude.model.loader.load_config`'s; the model is a CoupledModel,
    or a SpacecraftModel for a config with an appendage list.
    """
    from ..model import spacecraft
    from ..model.loader import load_config
    from ..model.planar.presets import coupled_model

    if config is None:
        if overrides:
            raise ValueError("--set needs --config")
        return None, None
    params = load_config(config, overrides)
    return params, spacecraft.build_model(params) if spacecraft.is_spacecraft(params) else coupled_model(params)


def read_table(path: Path) -> dict:
    """Columns of a ``simulate --out`` table (.csv or .parquet)."""
    if path.suffix == ".parquet":
        import pyarrow.parquet as pq

        return {k: np.asarray(v) for k, v in pq.read_table(path).to_pydict().items()}
    with open(path) as f:
        names = f.readline().strip().split(",")
    try:
        with warnings.catch_warnings():  # numpy warns on a file without rows, which is said below in one line
            warnings.simplefilter("ignore", UserWarning)
            data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None
    if data.shape[0] == 0:
        raise ValueError(f"{path}: no rows under the header")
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


def _stamp_ns(msg) -> int:
    """The header stamp of a decoded message, ns."""
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def _readers(path: Path, warn):
    """An :class:`~thermal_attitude.io.mcap_reader.McapReader` per file of the log; ``warn(line)`` for each cut one."""
    from ..io.mcap_reader import McapReader

    for file in mcap_files(path):
        reader = McapReader(file)
        if reader.truncated and warn is not None:
            warn(f"{file} is truncated ({reader.problem}); {reader.message_count} messages recovered")
        yield reader


def read_mcap(path: Path, warn=None) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Plant outputs from an MCAP log (or rosbag2 directory): {key: (stamp_ns, values)}, sorted by stamp.

    Read with :class:`thermal_attitude.io.mcap_reader.McapReader` (so a log cut
    off by a killed plant reads up to the cut; ``warn(line)`` is called once
    for each such file).  Topics are matched on their last name component, so
    a namespaced plant (``/sc1/attitude``) reads the same.  Values are the SI
    message fields; stamps are the header stamps.
    """
    cols: dict[str, list] = {key: [] for key, _ in MCAP_FIELDS.values()}
    for reader in _readers(path, warn):
        topics = [name for name in reader.topics if name.rsplit("/", 1)[-1] in MCAP_FIELDS]
        for rec, msg in reader.decoded(topics) if topics else ():
            key, value = MCAP_FIELDS[rec.topic.rsplit("/", 1)[-1]]
            cols[key].append((_stamp_ns(msg), float(value(msg))))
    out = {}
    for key, rows in cols.items():
        if rows:
            rows.sort()
            out[key] = (np.array([r[0] for r in rows], dtype=np.int64), np.array([r[1] for r in rows]))
    if not out:
        raise ValueError(f"{path}: no plant telemetry topics ({', '.join(MCAP_FIELDS)}) in this log")
    return out


def read_mcap_3axis(path: Path, params: dict, warn=None) -> dict[str, np.ndarray]:
    """The 3-axis run columns from the 3-axis node's telemetry topics in an MCAP log (or rosbag2 directory).

    The fields are mapped back by :func:`thermal_attitude.io.spacecraft_log.telemetry_fields` (the
    appendages from ``params``); ``t`` (s) is the header stamps that every topic found holds.  Topics are
    matched on their trailing names, so a namespaced plant reads the same; a truncated file reads to the cut.
    ValueError unless the log holds ``attitude`` and every appendage's ``tip_deflection/<name>``.
    """
    from functools import reduce

    from ..io.spacecraft_log import telemetry_fields

    names = params["appendages.names"]
    fields = telemetry_fields(names, {n for n in names if params[f"appendages.{n}.kind"] == "boom"})
    rows: dict[str, dict[int, list[float]]] = {}
    for reader in _readers(path, warn):
        wanted = {name: topic for name in reader.topics for topic in fields
                  if name.lstrip("/") == topic or name.endswith("/" + topic)}
        for rec, msg in reader.decoded(list(wanted)) if wanted else ():
            values = [float(reduce(getattr, f.split("."), msg)) for f in fields[wanted[rec.topic]]]
            rows.setdefault(wanted[rec.topic], {})[_stamp_ns(msg)] = values
    missing = [t for t in ("attitude", *(f"tip_deflection/{n}" for n in names)) if t not in rows]
    if missing:
        raise ValueError(f"{path}: no {', '.join(missing)} in this log; it is not a run of this 3-axis config")
    stamps = sorted(set.intersection(*(set(r) for r in rows.values())))
    out = {"t": np.array(stamps, dtype=float) / 1e9}
    for topic, by_stamp in rows.items():
        values = np.array([by_stamp[s] for s in stamps]).reshape(len(stamps), -1)
        out.update({column: values[:, j] for j, column in enumerate(fields[topic].values())})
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
    t_keep = common[keep]
    L = model.app.L if model is not None else 1.0
    at = lambda key: np.interp(t_keep, *series[key]) if key in series else None  # noqa: E731
    x = np.linspace(0.0, L, SHAPE_POINTS)
    v = shape_from_stations([L], tip[i_tip][keep, None], x, model=model, M_T=at("M_T") if model is not None else None)
    S, T_TID = at("S"), at("T_TID")
    return Batch(series, Frames(t_keep, theta[i_th][keep], x, v, np.zeros(keep.size) if S is None else S,
                                np.full(keep.size, math.nan) if T_TID is None else T_TID))


def _decimate(t_ns: np.ndarray, period: float) -> np.ndarray:
    """Indices of samples at least ``period`` s apart (in whole nanoseconds)."""
    keep, next_ns, period_ns = [], None, int(round(period * 1e9))
    for i, t in enumerate(t_ns.tolist()):
        if next_ns is None or t >= next_ns:
            keep.append(i)
            next_ns = t + period_ns
    return np.array(keep, dtype=int)


def _warn(line: str) -> None:
    print(f"thermal-attitude view: warning: {line}", file=sys.stderr)


def run_view(args) -> int:
    """Convert the log to .rrd (same blueprint as the live mirror) and optionally open it."""
    src = Path(args.log)
    if not src.exists():
        raise OSError(f"{src}: no such file or directory")
    params, model = _config_and_model(args.config, args.set)
    if params is None and src.suffix not in (".csv", ".parquet"):
        params, model = _recorded_spacecraft(src)
    out = Path(args.out) if args.out else src.with_suffix(".rrd")
    if src.suffix in (".csv", ".parquet"):
        table = read_table(src)
        if is_3axis(table):
            return _view_3axis(args, src, out, table, params, model)
    if hasattr(model, "appendages"):
        if src.suffix in (".csv", ".parquet"):
            raise ValueError(f"--config {args.config} is a 3-axis spacecraft, but {src} holds a planar run")
        return _view_3axis(args, src, out, read_mcap_3axis(src, params, warn=_warn), params, model)
    scale = DEFAULT_SCALE if args.scale is None else args.scale
    drawing_for(model, scale=scale, theta_scale=args.theta_scale)  # validates the scales
    if src.suffix in (".csv", ".parquet"):
        batch = simulation_batch(table, model)
    else:
        batch = mcap_batch(read_mcap(src, warn=_warn), model)
    if model is None:
        print("view: no --config: the drawing assumes L = 1 m, R_sc = L/7.5" +
              (", and θ_qs is not shown" if "theta_qs" not in batch.series else ""), file=sys.stderr)
    S0 = params["thermal.S0"] if params is not None else flux_scale(batch.series.get("S", (None, ()))[1])
    return _finish(args, batch, out, model=model, scale=scale, theta_scale=args.theta_scale, S0=S0,
                   fits=fits_for(batch.series, S0))


def _recorded_spacecraft(src: Path):
    """A 3-axis MCAP without --config: (params, model) from its params metadata; ValueError if it has none."""
    from ..io.info import is_spacecraft_recording, recorded_params
    from ..model import spacecraft

    first = mcap_files(src)[0]
    if not is_spacecraft_recording(first):
        return None, None
    params = recorded_params(first)
    if params is None or not spacecraft.is_spacecraft(params):
        raise ValueError(f"{src} is a 3-axis run with no parameter set in the file: give its --config")
    params = spacecraft.config.validate(params)
    return params, spacecraft.build_model(params)


def _view_3axis(args, src: Path, out: Path, table: dict, params, model) -> int:
    """A 3-axis table: the drawing needs the appendages' geometry, which only the config holds."""
    if not hasattr(model, "appendages"):
        raise ValueError(f"{src} is a 3-axis run: give its --config (the appendages' geometry is not in the log)")
    S0 = params["sun.S0"]
    q_ref = getattr(args, "q_ref", None)
    batch, fits = recorded_batch(table, model, sun=sun_in_N(params, table), nu=illumination(params, table["t"]),
                                 S0=S0, scale=args.scale, theta_scale=args.theta_scale, q_ref=q_ref)
    return _finish(args, batch, out, model=model, scale=args.scale, theta_scale=args.theta_scale, S0=S0, fits=fits,
                   q_ref=q_ref)


def _finish(args, batch, out: Path, **mirror_kwargs) -> int:
    """Write the batch to ``out`` and report (``--open``: then open it in a viewer); or ``--serve`` it."""
    if args.serve:
        return _serve(args, batch, **mirror_kwargs)
    mirror = RerunMirror("save", path=out, **mirror_kwargs)
    mirror.log_batch(batch)
    mirror.close()
    if mirror.error:
        raise OSError(f"could not write {out}: {mirror.error}")
    print(f"wrote {out} ({batch.rows} samples, {len(batch.series)} series)")
    if args.open:
        proc = subprocess.Popen([servers.rerun_executable(), "--bind", args.bind, str(out)],
                                env=servers.child_env(), stdin=subprocess.DEVNULL, start_new_session=True)
        print(f"opened {out} in the Rerun viewer (pid {proc.pid})")
    return 0


def _serve(args, batch, **mirror_kwargs) -> int:
    """Serve the recording (gRPC and web viewer on ``--bind``, 127.0.0.1 by default) until interrupted.

    The mirror prints the web viewer's URL; SIGINT or SIGTERM stops the servers and returns 0.
    """
    import signal
    import threading

    mirror = RerunMirror("serve", bind=args.bind, grpc_port=args.grpc_port, web_port=args.web_port,
                         server_memory_limit=BATCH_SERVER_MEMORY_LIMIT, **mirror_kwargs)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    try:
        if not mirror.wait_ready(60.0) or mirror.error:
            raise OSError(f"could not serve: {mirror.error or 'the servers did not start in 60 s'}")
        mirror.log_batch(batch)
        mirror.send_now()
        print(f"serving {batch.rows} samples, {len(batch.series)} series; Ctrl-C stops", flush=True)
        stop.wait()
    finally:
        mirror.close()
    return 0
