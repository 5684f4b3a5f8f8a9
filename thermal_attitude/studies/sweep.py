"""``thermal-attitude sweep``: parameter studies (grids and Monte Carlo) over any schema parameter.

The paper's two studies are grids of one parameter: Fig 6 varies I_hub from
125 to 12,500 kg m² (boom, reported against I_ratio = I_hub/(I_boom + I_tip))
and Fig 11 varies the solar-panel length from 1 to 30 m.  Here any schema
parameter can be varied on a cartesian grid (``--vary``) or drawn from a
distribution (``--sample``, Monte Carlo).  Every point is one run of
:func:`thermal_attitude.model.simulate.simulate` reduced to scalars by
:func:`point_metrics`, the one definition of the metrics.

Execution: by default the points are spread over local worker processes, one
per core (``concurrent.futures.ProcessPoolExecutor`` started from a fork
server, BLAS limited to one thread per worker); ``scheduler=ADDRESS`` sends the same
per-point function to an existing Dask distributed cluster.  Each point is a
pure, deterministic function of its parameters, and Monte Carlo draws are made
up front in the calling process, so the result does not depend on where or in
which order points run.
"""

from __future__ import annotations

import difflib
import itertools
import math
import os
import sys
import zlib
from collections.abc import Sequence
from concurrent.futures import FIRST_EXCEPTION, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from dataclasses import dataclass
from multiprocessing import get_all_start_methods, get_context
from pathlib import Path

import numpy as np
import yaml

from ..model import params as P
from ..model.coupled import appendage_inertia, dynamic_amplification
from ..model.presets import coupled_model, thermal_model
from ..model.simulate import simulate

SAMPLES_PER_PERIOD = 50
"""Default output samples per period of the system fundamental (see :func:`sampling_step`)."""

MEASURE_CYCLES = 20
"""Cycles of the system mode over which ``f_measured_Hz`` is counted (after 5 τ)."""

CHUNKS_PER_WORKER = 8
"""Target number of task chunks per worker (load balance against per-task overhead)."""

MAX_CHUNK = 64
"""Largest number of points in one task."""

PERCENTILES = (5, 50, 95, 99)
"""Percentiles printed for a Monte Carlo run."""

MC_REPORT = ("theta_ss_deg", "theta_peak_deg", "jitter_pp_deg")
"""Metrics summarised by percentiles for a Monte Carlo run."""

BLAS_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
"""Set to 1 in local workers: one point per core, no thread oversubscription."""

DASK_CONNECT_TIMEOUT = "10s"
"""How long to try to reach a Dask scheduler before giving up."""

START_METHOD = "forkserver" if "forkserver" in get_all_start_methods() else "spawn"
"""How local workers start.  A fork server imports this module once (with the BLAS limits set) and forks
each worker from it, so a pool starts in milliseconds instead of re-importing numpy and scipy per worker."""

NOT_VARIABLE = ("sim.dt", "sim.duration")
"""Set by the sweep's own duration and dt arguments, so they cannot be varied."""

METRICS = {
    "dt_s": "output and physics step used for this point, s (see sampling_step)",
    "f_system_Hz": "fundamental frequency of the coupled hub + appendage system (eigenvalues of M, K), Hz",
    "f_fixed_Hz": "fixed-base (cantilever) fundamental frequency, Hz",
    "f_measured_Hz": "frequency counted from upward crossings of theta - theta_qs, 20 cycles after 5 tau, Hz",
    "B": "Boley parameter sqrt(tau f_fixed) (Eq 21)",
    "tau_s": "thermal time constant tau, s",
    "I_ratio": "inertia ratio I_hub / (I_boom + I_tip) (Fig 6)",
    "I_sc": "composite moment of inertia (Eq 9), kg m^2",
    "theta_ss_deg": "steady quasistatic attitude angle (Eq 16) at flux S0, deg",
    "theta_peak_deg": "max |theta| over the run, deg",
    "jitter_pp_deg": "largest peak-to-peak of theta - theta_qs within one system period, deg",
    "T_TID_peak_Nm": "max |T_TID| over the output samples (finite part, Eq 10), N m",
    "tip_qs_m": "steady quasistatic tip displacement (Eq 14 at M_Tss), m",
    "tip_pp_m": "largest peak-to-peak of tip - tip_qs(t) within one system period, m",
    "theta_peak_over_qs": "theta_peak / |theta_ss|",
    "tip_peak_over_qs": "max |tip| / |tip_qs|",
    "amplification_eq22": "Boley's dynamic amplification 1 + 1/sqrt(1 + B^2) (Eq 22) at this B",
}
"""Every column :func:`point_metrics` returns, with its definition."""


# --- the metrics -------------------------------------------------------------


def sampling_step(f_system: float, dt_max: float, samples_per_period: int = SAMPLES_PER_PERIOD) -> float:
    """The step for one point: the largest dt_max/k (k = 1, 2, …) with at least ``samples_per_period`` per period.

    The exact propagator is exact at any step for held inputs, so dt only sets
    how finely the output is sampled.  A sampled sinusoid of frequency f
    misses its true peak by at most a fraction 1 − cos(π f dt); with
    50 samples per period of the fundamental that is 0.2 %, and for the
    presets (f ≈ 0.1–0.24 Hz, dt = 0.01 s) 3e-5 or less.  Dividing dt_max by
    an integer keeps every point's time grid on the coarse grid, so a flux
    step at a multiple of dt_max stays on the grid.
    """
    k = max(1, math.ceil(dt_max * samples_per_period * f_system - 1e-9))
    return dt_max / k


def running_max(x: np.ndarray, window: int) -> np.ndarray:
    """max(x[i : i + window]) for i = 0 … len(x) − window, in O(len(x)) (van Herk / Gil–Werman blocks)."""
    n = x.size
    blocks = np.full(-(-n // window) * window, -np.inf)
    blocks[:n] = x
    blocks = blocks.reshape(-1, window)
    prefix = np.maximum.accumulate(blocks, axis=1).ravel()
    suffix = np.maximum.accumulate(blocks[:, ::-1], axis=1)[:, ::-1].ravel()
    return np.maximum(suffix[: n - window + 1], prefix[window - 1 : n])


def max_peak_to_peak(x: np.ndarray, window: int) -> float:
    """Largest max − min of ``x`` over any ``window`` consecutive samples (the whole run if shorter)."""
    x = np.asarray(x, dtype=float)
    if window >= x.size:
        return float(np.ptp(x))
    return float(np.max(running_max(x, window) + running_max(-x, window)))


def measured_frequency(t: np.ndarray, x: np.ndarray, t_start: float, f_expected: float,
                       cycles: int = MEASURE_CYCLES) -> float:
    """Frequency of ``x``, an oscillation about zero, from its upward zero crossings, Hz.

    The window is [t_start, t_start + cycles/f_expected].  Crossing times are
    interpolated linearly between samples; the frequency is the number of
    periods between the first and last upward crossing over their time span.
    Zero crossings of A(t) sin(ωt) are exact for any amplitude envelope, so a
    decaying oscillation is measured without bias (removing a window mean
    would bias it).  NaN when the window holds fewer than two upward crossings.
    """
    mask = (t >= t_start) & (t <= t_start + cycles / f_expected)
    seg, ts = x[mask], t[mask]
    up = np.flatnonzero((seg[:-1] < 0.0) & (seg[1:] >= 0.0))
    if up.size < 2:
        return math.nan
    tc = ts[up] - seg[up] * (ts[up + 1] - ts[up]) / (seg[up + 1] - seg[up])
    return float((up.size - 1) / (tc[-1] - tc[0]))


def point_metrics(params: dict, duration: float, dt: float) -> dict[str, float]:
    """Scalar response of one parameter set: one ``simulate(params, duration, dt)`` run reduced (see :data:`METRICS`).

    Definitions (θ is the hub attitude, θ_qs = g M_T(t)/I_sc its quasistatic
    part, Eq 15):

    * ``theta_ss_deg`` — Eq 16, θ_ss = g M_Tss / I_sc with M_Tss = c_M ΔT_ss(S0):
      the steady pointing error, from the model, not from the run.
    * ``theta_peak_deg`` — max |θ| over the run; ``theta_peak_over_qs`` =
      max |θ| / |θ_ss| (the "peak/quasistatic" ratio of the Fig 11 discussion,
      which tends to 2 as B → 0).
    * ``jitter_pp_deg`` — the largest peak-to-peak of θ − θ_qs within any
      window of one system period 1/f_system.  The paper's jitter is the
      "maximum peak-to-peak amplitude" of the oscillation about the
      quasistatic response (Figs 5, 10); a one-period window measures exactly
      that for decaying oscillations (the panel's decay within 600 s) and
      keeps the slow, non-oscillatory lag of θ behind θ_qs (of order
      θ_ss/(ωτ)², decaying with τ) out of the jitter figure.  No start-up
      interval is excluded: the largest swing is the first one.
    * ``tip_qs_m`` — Eq 14 at M_Tss, −M_Tss L²/(2EI); ``tip_pp_m`` as the
      jitter, on tip − v_qs(L, t); ``tip_peak_over_qs`` = max |tip| / |tip_qs|
      (Boley's ratio of Eq 22).
    * ``T_TID_peak_Nm`` — max |T_TID| (Eq 10) over the output samples.  When
      the flux steps, Ṁ_T jumps and M̈_T carries an impulse: the hub receives
      an angular impulse in zero time.  The outputs are the finite part of
      T_TID between jumps, so that impulse is excluded by construction; the
      sample at the step instant is the right limit.  T_TID includes the
      higher modes, so its peak converges with dt more slowly than θ: for the
      panel, against dt = 0.5 ms, −0.9 % at dt = 0.05 s and −3e-5 at
      0.02–0.005 s.
    * ``f_measured_Hz`` — upward zero crossings of θ − θ_qs counted over
      20 system periods starting at 5τ, when the lag of θ behind θ_qs has
      decayed (:func:`measured_frequency`): the
      disturbance frequency, to be compared with ``f_system_Hz``; NaN if the
      run is too short.
    """
    thermal = thermal_model(params)
    model = coupled_model(params, thermal)
    return _metrics(params, model, thermal, duration, dt)


def _metrics(params: dict, model, thermal, duration: float, dt: float) -> dict[str, float]:
    """:func:`point_metrics` for an already built model and thermal model."""
    out = simulate(params, duration=duration, dt=dt)
    M_Tss = thermal.c_M * thermal.dT_steady(params["thermal.S0"])
    theta_ss, tip_qs = float(model.theta_ss(M_Tss)), float(model.tip_qs(M_Tss))
    f_system = model.f_system
    window = max(2, int(round(1.0 / (f_system * dt))))
    jitter = out["theta"] - out["theta_qs"]
    tip_dyn = out["tip"] - model.tip_qs(out["M_T"])
    I_boom, I_tip = appendage_inertia(model.hub, model.app)
    theta_peak = float(np.max(np.abs(out["theta"])))
    tip_peak = float(np.max(np.abs(out["tip"])))
    return {
        "dt_s": float(dt),
        "f_system_Hz": float(f_system),
        "f_fixed_Hz": float(model.f_fixed_base),
        "f_measured_Hz": measured_frequency(out["t"], jitter, 5.0 * model.tau, f_system),
        "B": float(model.boley),
        "tau_s": float(model.tau),
        "I_ratio": float(model.hub.I_hub / (I_boom + I_tip)),
        "I_sc": float(model.I_sc),
        "theta_ss_deg": math.degrees(theta_ss),
        "theta_peak_deg": math.degrees(theta_peak),
        "jitter_pp_deg": math.degrees(max_peak_to_peak(jitter, window)),
        "T_TID_peak_Nm": float(np.max(np.abs(out["T_TID"]))),
        "tip_qs_m": tip_qs,
        "tip_pp_m": max_peak_to_peak(tip_dyn, window),
        "theta_peak_over_qs": theta_peak / abs(theta_ss),
        "tip_peak_over_qs": tip_peak / abs(tip_qs),
        "amplification_eq22": float(dynamic_amplification(model.boley)),
    }


def evaluate_point(params: dict, duration: float, dt_max: float,
                   samples_per_period: int = SAMPLES_PER_PERIOD) -> dict[str, float]:
    """:func:`point_metrics` at the step :func:`sampling_step` chooses for this point's f_system."""
    thermal = thermal_model(params)
    model = coupled_model(params, thermal)
    dt = sampling_step(model.f_system, dt_max, samples_per_period)
    return _metrics(params, model, thermal, duration, dt)


def _evaluate_chunk(tasks: list[tuple]) -> list[dict[str, float]]:
    """Worker entry point: :func:`evaluate_point` for each (params, duration, dt_max, samples_per_period)."""
    return [evaluate_point(*task) for task in tasks]


# --- specifications ----------------------------------------------------------


def check_key(key: str, numeric: bool = False) -> P.Param:
    """The schema entry of a parameter that may be varied; ValueError (with a suggestion) otherwise."""
    if key not in P.SCHEMA:
        near = difflib.get_close_matches(key, P.SCHEMA, n=1)
        hint = f" (did you mean {near[0]!r}?)" if near else ""
        raise ValueError(f"unknown parameter {key!r}{hint}")
    if key in NOT_VARIABLE:
        raise ValueError(f"{key!r} is set by --duration/--dt, not varied")
    param = P.SCHEMA[key]
    if numeric and param.kind is not float:
        kind = "a choice" if param.kind is str else param.kind.__name__
        raise ValueError(f"parameter {key!r} is {kind}, not a real number: give its values as a list V1,V2,...")
    return param


def grid_values(start: float, stop: float, count: int, log: bool = False) -> np.ndarray:
    """``count`` values from start to stop, evenly spaced, or evenly in log if ``log``."""
    if isinstance(count, bool) or not isinstance(count, int) or count < 1:
        raise ValueError(f"count must be an integer >= 1, got {count!r}")
    if not (math.isfinite(start) and math.isfinite(stop)):
        raise ValueError(f"start and stop must be finite, got {start!r}, {stop!r}")
    if log:
        if start <= 0 or stop <= 0:
            raise ValueError(f"a log grid needs start and stop > 0, got {start!r}, {stop!r}")
        return np.geomspace(start, stop, count)
    return np.linspace(start, stop, count)


def parse_vary(text: str) -> tuple[str, list]:
    """``KEY=START:STOP:COUNT[:log]`` or ``KEY=V1,V2,...`` → (key, values)."""
    usage = f"--vary expects KEY=START:STOP:COUNT[:log] or KEY=V1,V2,..., got {text!r}"
    key, sep, spec = text.partition("=")
    key, spec = key.strip(), spec.strip()
    if not sep or not key or not spec:
        raise ValueError(usage)
    if ":" not in spec:
        check_key(key)
        return key, [yaml.safe_load(v) for v in spec.split(",") if v.strip()]
    check_key(key, numeric=True)
    fields = spec.split(":")
    log = len(fields) == 4 and fields[3].strip().lower() == "log"
    if len(fields) not in (3, 4) or (len(fields) == 4 and not log):
        raise ValueError(usage)
    start, stop = (_real(f, key, usage) for f in fields[:2])
    count = _real(fields[2], key, usage)
    if not float(count).is_integer():
        raise ValueError(f"--vary {key}: count must be an integer >= 1, got {fields[2].strip()!r}")
    try:
        return key, list(grid_values(start, stop, int(count), log))
    except ValueError as exc:
        raise ValueError(f"--vary {key}: {exc}") from None


def _real(text: str, key: str, usage: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise ValueError(f"{usage} ({key}: {text.strip()!r} is not a number)") from None


@dataclass(frozen=True)
class Distribution:
    """A Monte Carlo distribution of one parameter.

    ``normal:mean:sd`` (sd > 0), ``uniform:low:high`` (low < high),
    ``lognormal:median:sigma`` (median > 0, sigma > 0: X = median·exp(sigma·Z),
    Z standard normal, so sigma is the sd of ln X).
    """

    kind: str
    a: float
    b: float

    KINDS = ("normal", "uniform", "lognormal")

    def __post_init__(self):
        kind, a, b = self.kind, self.a, self.b
        if kind not in self.KINDS:
            raise ValueError(f"unknown distribution {kind!r}; use one of {', '.join(self.KINDS)}")
        if not (math.isfinite(a) and math.isfinite(b)):
            raise ValueError(f"{kind}: parameters must be finite, got {a!r}, {b!r}")
        if kind == "normal" and b <= 0:
            raise ValueError(f"normal: sd must be > 0, got {b!r}")
        if kind == "uniform" and not a < b:
            raise ValueError(f"uniform: low must be < high, got {a!r}, {b!r}")
        if kind == "lognormal" and (a <= 0 or b <= 0):
            raise ValueError(f"lognormal: median and sigma must be > 0, got {a!r}, {b!r}")

    def draw(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """``n`` independent draws."""
        if self.kind == "normal":
            return rng.normal(self.a, self.b, n)
        if self.kind == "uniform":
            return rng.uniform(self.a, self.b, n)
        return self.a * np.exp(self.b * rng.standard_normal(n))


def parse_sample(text: str) -> tuple[str, Distribution]:
    """``KEY=normal:MEAN:SD`` / ``uniform:LOW:HIGH`` / ``lognormal:MEDIAN:SIGMA`` → (key, distribution)."""
    usage = f"--sample expects KEY=normal:MEAN:SD, KEY=uniform:LOW:HIGH or KEY=lognormal:MEDIAN:SIGMA, got {text!r}"
    key, sep, spec = text.partition("=")
    key = key.strip()
    fields = spec.split(":")
    if not sep or not key or len(fields) != 3:
        raise ValueError(usage)
    check_key(key, numeric=True)
    a, b = (_real(f, key, usage) for f in fields[1:])
    try:
        return key, Distribution(fields[0].strip().lower(), a, b)
    except ValueError as exc:
        raise ValueError(f"--sample {key}: {exc}") from None


def draw_samples(distributions: dict[str, Distribution], n: int, seed: int) -> dict[str, np.ndarray]:
    """``n`` draws of every parameter, reproducible from ``seed``.

    Each parameter has its own stream, ``Generator(PCG64(SeedSequence([seed,
    crc32(key)])))``, so its draws do not depend on which other parameters are
    sampled or in which order they are given.
    """
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ValueError(f"the number of samples must be an integer >= 1, got {n!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
    out = {}
    for key, dist in distributions.items():
        check_key(key, numeric=True)
        seq = np.random.SeedSequence([seed, zlib.crc32(key.encode())])
        out[key] = dist.draw(np.random.Generator(np.random.PCG64(seq)), n)
    return out


# --- building the point list -------------------------------------------------


def grid_points(base: dict, vary: dict[str, Sequence]) -> tuple[list[dict], list[dict]]:
    """Cartesian grid (last key fastest) → (varied values per point, validated parameters per point)."""
    if not vary:
        raise ValueError("nothing to vary: give at least one parameter")
    for key, values in vary.items():
        check_key(key)
        if len(values) == 0:
            raise ValueError(f"--vary {key}: no values")
    keys = list(vary)
    labels, points = [], []
    for combo in itertools.product(*(vary[k] for k in keys)):
        values = {k: _plain(v) for k, v in zip(keys, combo, strict=True)}
        points.append(P.validate(values, base=base))
        labels.append(values)
    return labels, points


def sample_points(base: dict, samples: dict[str, np.ndarray]) -> tuple[list[dict], list[dict]]:
    """Monte Carlo draws → (sample index and drawn values per point, validated parameters per point)."""
    n = len(next(iter(samples.values())))
    labels, points = [], []
    for i in range(n):
        values = {k: float(v[i]) for k, v in samples.items()}
        try:
            points.append(P.validate(values, base=base))
        except ValueError as exc:
            raise ValueError(f"sample {i}: {exc} (narrow the distribution, or use lognormal for a positive one)") \
                from None
        labels.append({"sample": i, **values})
    return labels, points


def _plain(value):
    """numpy scalars → Python scalars (for validation and output)."""
    return value.item() if isinstance(value, np.generic) else value


# --- execution -----------------------------------------------------------------


def default_workers() -> int:
    """Cores available to this process."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - non-Linux
        return os.cpu_count() or 1


def chunk(tasks: list, parallel: int) -> list[list]:
    """Split tasks into consecutive chunks: about CHUNKS_PER_WORKER per worker, at most MAX_CHUNK long."""
    size = max(1, min(MAX_CHUNK, math.ceil(len(tasks) / (max(1, parallel) * CHUNKS_PER_WORKER))))
    return [tasks[i : i + size] for i in range(0, len(tasks), size)]


@contextmanager
def single_threaded_blas():
    """Set the BLAS/OpenMP thread variables to 1 for processes started inside the block; restore after."""
    saved = {k: os.environ.get(k) for k in BLAS_THREAD_VARS}
    os.environ.update({k: "1" for k in BLAS_THREAD_VARS})
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def execute(tasks: list[tuple], scheduler: str | None = None, workers: int | None = None,
            progress: bool = False) -> list[dict]:
    """Evaluate (params, duration, dt_max, samples_per_period) tasks; results in task order.

    ``scheduler`` (a Dask scheduler address such as ``tcp://host:8786``) runs
    the tasks on that cluster; otherwise ``workers`` local processes
    (default: every core; 0 = in this process, no pool).
    """
    from tqdm import tqdm

    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 0):
        raise ValueError(f"workers must be an integer >= 0, got {workers!r}")
    with tqdm(total=len(tasks), disable=not progress, file=sys.stderr, unit="pt", desc="sweep") as bar:
        if scheduler:
            return _run_dask(tasks, scheduler, bar)
        n = default_workers() if workers is None else workers
        if n == 0:
            results = []
            for task in tasks:
                results.append(evaluate_point(*task))
                bar.update(1)
            return results
        return _run_local(tasks, n, bar)


def _context():
    """The multiprocessing context of :data:`START_METHOD`; a fork server preloads this module."""
    context = get_context(START_METHOD)
    if START_METHOD == "forkserver":
        context.set_forkserver_preload([__name__])
    return context


def _run_local(tasks: list[tuple], workers: int, bar) -> list[dict]:
    """The chunks on a pool of spawned processes; on any error or interrupt the queued chunks are cancelled."""
    chunks = chunk(tasks, workers)
    results: list = [None] * len(chunks)
    with single_threaded_blas():
        pool = ProcessPoolExecutor(min(workers, len(chunks)), mp_context=_context())
        try:
            pending = {pool.submit(_evaluate_chunk, c): i for i, c in enumerate(chunks)}
            todo = set(pending)
            while todo:
                done, todo = wait(todo, return_when=FIRST_EXCEPTION)
                for fut in done:
                    results[pending[fut]] = fut.result()
                    bar.update(len(chunks[pending[fut]]))
        except BrokenProcessPool as exc:
            pool.shutdown(wait=False, cancel_futures=True)
            raise OSError(f"a sweep worker process died ({exc})") from None
        except BaseException:
            pool.shutdown(wait=False, cancel_futures=True)
            raise
        pool.shutdown()
    return [r for part in results for r in part]


def _run_dask(tasks: list[tuple], address: str, bar) -> list[dict]:
    """The chunks on an existing Dask cluster (this client is closed after; the cluster is left running)."""
    from dask.distributed import Client, as_completed
    from distributed.scheduler import KilledWorker

    try:
        client = Client(address, timeout=DASK_CONNECT_TIMEOUT, set_as_default=False)
    except (OSError, TimeoutError) as exc:
        raise OSError(f"cannot reach the Dask scheduler at {address!r}: {exc}") from None
    with client:
        parallel = max(1, sum(client.nthreads().values()))
        chunks = chunk(tasks, parallel)
        futures = client.map(_evaluate_chunk, chunks, pure=False)
        index = {f.key: i for i, f in enumerate(futures)}
        results: list = [None] * len(chunks)
        try:
            for fut in as_completed(futures, loop=client.loop):
                results[index[fut.key]] = fut.result()
                bar.update(len(chunks[index[fut.key]]))
        except KilledWorker as exc:
            raise OSError(f"Dask workers died running the sweep ({exc})") from None
    return [r for part in results for r in part]


def _check_run(duration: float, dt: float, samples_per_period: int) -> None:
    for name, value in (("duration", duration), ("dt", dt)):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
            raise ValueError(f"{name} must be a finite number > 0 s, got {value!r}")
    if isinstance(samples_per_period, bool) or not isinstance(samples_per_period, int) or samples_per_period < 4:
        raise ValueError(f"samples_per_period must be an integer >= 4, got {samples_per_period!r}")


def run_grid(base_params: dict, vary: dict[str, Sequence], duration: float, dt: float, scheduler: str | None = None,
             workers: int | None = None, progress: bool = False,
             samples_per_period: int = SAMPLES_PER_PERIOD) -> list[dict]:
    """Cartesian grid sweep: one dict per point with the varied values and every :data:`METRICS` column.

    ``base_params`` is a (partial or complete) parameter set, completed by
    :func:`thermal_attitude.model.params.validate`; ``vary`` maps schema names to
    value sequences.  ``dt`` is the largest step; each point uses
    :func:`sampling_step` of its own f_system.  Points are ordered as
    ``itertools.product`` over ``vary`` (last key fastest).
    """
    _check_run(duration, dt, samples_per_period)
    base = P.validate(base_params)
    labels, points = grid_points(base, vary)
    tasks = [(p, float(duration), float(dt), samples_per_period) for p in points]
    return [{**lab, **res} for lab, res in zip(labels, execute(tasks, scheduler, workers, progress), strict=True)]


def run_samples(base_params: dict, distributions: dict[str, Distribution], n: int, seed: int, duration: float,
                dt: float, scheduler: str | None = None, workers: int | None = None, progress: bool = False,
                samples_per_period: int = SAMPLES_PER_PERIOD) -> list[dict]:
    """Monte Carlo: ``n`` points drawn by :func:`draw_samples`; one dict per sample (index, drawn values, metrics)."""
    _check_run(duration, dt, samples_per_period)
    if not distributions:
        raise ValueError("nothing to sample: give at least one distribution")
    base = P.validate(base_params)
    labels, points = sample_points(base, draw_samples(distributions, n, seed))
    tasks = [(p, float(duration), float(dt), samples_per_period) for p in points]
    return [{**lab, **res} for lab, res in zip(labels, execute(tasks, scheduler, workers, progress), strict=True)]


def percentiles(rows: list[dict], keys: Sequence[str] = MC_REPORT, q: Sequence[float] = PERCENTILES) -> dict:
    """{key: {q: value}} percentiles (linear interpolation, NaN ignored) of the given columns."""
    return {k: dict(zip(q, np.nanpercentile([r[k] for r in rows], q).tolist(), strict=True)) for k in keys}


# --- the paper's studies ---------------------------------------------------------

PAPER_STUDIES = {
    "fig6": ("boom", {"hub.I_hub": np.geomspace(125.0, 12500.0, 15)}),
    "fig11": ("solar_panel", {"appendage.L": np.linspace(1.0, 30.0, 30)}),
}
"""The paper's parameter studies: (preset name, grid).  Fig 6: I_hub 125–12,500 kg m² (boom);
Fig 11: panel length 1–30 m."""


def paper_study(name: str, duration: float = 600.0, dt: float = 0.01, **kwargs) -> list[dict]:
    """Run one of :data:`PAPER_STUDIES` through :func:`run_grid` (kwargs: scheduler, workers, progress)."""
    from ..model.presets import PRESETS

    if name not in PAPER_STUDIES:
        raise ValueError(f"unknown study {name!r}; one of {', '.join(PAPER_STUDIES)}")
    preset, vary = PAPER_STUDIES[name]
    return run_grid(PRESETS[preset], vary, duration, dt, **kwargs)


# --- output and command line -------------------------------------------------------


def output_path(out: str) -> Path:
    """The output path, checked before any work: .csv or .parquet, in an existing directory."""
    path = Path(out)
    if path.suffix not in (".csv", ".parquet"):
        raise ValueError(f"--out must end in .csv or .parquet, got {out!r}")
    if not path.parent.is_dir():
        raise ValueError(f"--out: directory {str(path.parent)!r} does not exist")
    return path


def write_rows(rows: list[dict], out: str) -> None:
    """Write the rows as CSV or Parquet (by suffix), one column per key."""
    import pyarrow as pa

    path = output_path(out)
    table = pa.Table.from_pylist(rows)
    if path.suffix == ".parquet":
        import pyarrow.parquet as pq

        pq.write_table(table, path)
    else:
        import pyarrow.csv as pacsv

        pacsv.write_csv(table, path)


def register(sub) -> None:
    """Add the ``sweep`` subcommand."""
    ap = sub.add_parser("sweep", help="parameter grid sweep or Monte Carlo study to CSV or Parquet",
                        description="Grid sweep (--vary) or Monte Carlo study (--sample) of the dynamic response.")
    ap.add_argument("config", help="parameter YAML (node_name: ros__parameters: layout)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a base parameter")
    ap.add_argument("--vary", action="append", default=[], metavar="KEY=START:STOP:COUNT[:log]",
                    help="grid axis (repeat for a cartesian grid); or KEY=V1,V2,...")
    ap.add_argument("--sample", action="append", default=[], metavar="KEY=DIST:A:B",
                    help="Monte Carlo: normal:MEAN:SD, uniform:LOW:HIGH, lognormal:MEDIAN:SIGMA (repeatable)")
    ap.add_argument("--samples", type=int, default=1000, help="Monte Carlo sample count (default 1000)")
    ap.add_argument("--seed", type=int, default=0, help="Monte Carlo seed (default 0)")
    ap.add_argument("--duration", type=float, help="seconds of sim time per point (default: sim.duration)")
    ap.add_argument("--dt", type=float, help="largest output step, s (default: sim.dt)")
    ap.add_argument("--samples-per-period", type=int, default=SAMPLES_PER_PERIOD,
                    help=f"min samples per system period; sets dt per point (default {SAMPLES_PER_PERIOD})")
    ap.add_argument("--workers", type=int, help="local worker processes (default: all cores; 0: this process)")
    ap.add_argument("--scheduler", metavar="ADDRESS", help="run on an existing Dask cluster, e.g. tcp://host:8786")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar (it is off when stderr is not a TTY)")
    ap.add_argument("--out", required=True, help="output .csv or .parquet")
    ap.set_defaults(func=run)


def run(args) -> int:
    """Run the sweep or Monte Carlo study, write the table, print a summary."""
    from ..cli.simulate import load_config

    output_path(args.out)
    if bool(args.vary) == bool(args.sample):
        raise ValueError("give either --vary (grid) or --sample (Monte Carlo), not both or neither")
    base = load_config(args.config, args.set)
    duration = base["sim.duration"] if args.duration is None else args.duration
    dt = base["sim.dt"] if args.dt is None else args.dt
    common = dict(scheduler=args.scheduler, workers=args.workers, samples_per_period=args.samples_per_period,
                  progress=sys.stderr.isatty() and not args.no_progress)
    if args.vary:
        vary = _unique(parse_vary(v) for v in args.vary)
        rows = run_grid(base, vary, duration, dt, **common)
        write_rows(rows, args.out)
        print(f"wrote {len(rows)} grid points x {len(rows[0])} columns to {args.out}")
        _print_table(rows, list(vary))
    else:
        dists = _unique(parse_sample(s) for s in args.sample)
        rows = run_samples(base, dists, args.samples, args.seed, duration, dt, **common)
        write_rows(rows, args.out)
        print(f"wrote {len(rows)} samples x {len(rows[0])} columns to {args.out} (seed {args.seed})")
        _print_percentiles(percentiles(rows))
    return 0


def _unique(pairs) -> dict:
    out = {}
    for key, value in pairs:
        if key in out:
            raise ValueError(f"parameter {key!r} given twice")
        out[key] = value
    return out


SUMMARY = ("f_system_Hz", "B", "theta_ss_deg", "theta_peak_deg", "jitter_pp_deg", "theta_peak_over_qs")
"""Columns printed for a grid of at most 60 points."""


def _print_table(rows: list[dict], keys: list[str]) -> None:
    if len(rows) > 60:
        return
    cols = keys + list(SUMMARY)
    print("  ".join(f"{c:>14}" for c in cols))
    for r in rows:
        print("  ".join(f"{r[c]:>14.6g}" if isinstance(r[c], float) else f"{r[c]!s:>14}" for c in cols))


def _print_percentiles(table: dict) -> None:
    print(f"{'':>16}" + "".join(f"{'p' + format(q, 'g'):>12}" for q in PERCENTILES))
    for key, row in table.items():
        print(f"{key:>16}" + "".join(f"{row[q]:>12.6g}" for q in PERCENTILES))
