"""Parameter studies (grids and Monte Carlo) over any schema parameter.

The paper's two studies are grids of one parameter: Fig 6 varies I_hub from
125 to 12,500 kg m² (boom, reported against I_ratio = I_hub/(I_boom + I_tip))
and Fig 11 varies the solar-panel length from 1 to 30 m.  Here any schema
parameter can be varied on a cartesian grid (:func:`run_grid`) or drawn from a
distribution (:func:`run_samples`, Monte Carlo).  Every point is one run of
:func:`thermal_attitude.model.planar.simulate.simulate` reduced to scalars by
:func:`thermal_attitude.studies.metrics.run_metrics`, the one definition of the metrics.

Execution: the points go to a ``concurrent.futures.Executor`` in chunks.  By
default it is a pool of local worker processes, one per core
(``ProcessPoolExecutor`` started from a fork server, BLAS limited to one thread
per worker); ``scheduler=ADDRESS`` uses the executor of a Dask client
(``Client.get_executor``) on an existing cluster instead, with the same code
path.  Each point is a pure, deterministic function of its parameters, and
Monte Carlo draws are made up front in the calling process, so the result does
not depend on where or in which order points run.
"""

from __future__ import annotations

import atexit
import difflib
import itertools
import math
import os
import sys
import zlib
from collections.abc import Iterator, Sequence
from concurrent.futures import Executor, ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from dataclasses import dataclass
from multiprocessing import forkserver, get_all_start_methods, get_context

import numpy as np

from ..model import params as P
from ..model.planar.presets import PRESETS, coupled_model, thermal_model
from ..model.planar.simulate import simulate
from .metrics import run_metrics, spacecraft_metrics

SAMPLES_PER_PERIOD = 50
"""Default output samples per period of the system fundamental (see :func:`sampling_step`)."""

CHUNKS_PER_WORKER = 8
"""Target number of task chunks per worker (load balance against per-task overhead)."""

MAX_CHUNK = 64
"""Largest number of points in one task."""

PERCENTILES = (5, 50, 95, 99)
"""Percentiles printed for a Monte Carlo run."""

MC_REPORT = ("theta_ss_deg", "theta_peak_deg", "jitter_pp_deg")
"""Metrics summarised by percentiles for a Monte Carlo run."""

MC_REPORT_3AXIS = ("pointing_peak_deg", "pointing_settled_deg", "Tx_peak_Nm", "Ty_peak_Nm", "Tz_peak_Nm")
"""The same for a 3-axis spacecraft."""

BLAS_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
"""Set to 1 in local workers: one point per core, no thread oversubscription."""

DASK_CONNECT_TIMEOUT = "10s"
"""How long to try to reach a Dask scheduler before giving up."""

START_METHOD = "forkserver" if "forkserver" in get_all_start_methods() else "spawn"
"""How local workers start.  A fork server imports this module once (with the BLAS limits set) and forks
each worker from it, so a pool starts in milliseconds instead of re-importing numpy and scipy per worker.
It is stopped when this process exits (:func:`_stop_fork_server`)."""

NOT_VARIABLE = ("sim.dt", "sim.duration")
"""Set by the sweep's own duration and dt arguments, so they cannot be varied."""


# --- one point -----------------------------------------------------------------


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


def evaluate_point(params: dict, duration: float, dt_max: float,
                   samples_per_period: int = SAMPLES_PER_PERIOD) -> dict[str, float]:
    """:func:`~thermal_attitude.studies.metrics.run_metrics` of one run at the step :func:`sampling_step` chooses.

    A 3-axis set (an appendage list) runs :func:`thermal_attitude.model.spacecraft.simulate` at ``dt_max``
    and gives :func:`~thermal_attitude.studies.metrics.spacecraft_metrics`.
    """
    if "appendages.names" in params:
        from ..model import spacecraft

        out = spacecraft.simulate(params, duration=duration, dt=dt_max)
        return spacecraft_metrics(spacecraft.build_model(params).tau, params["appendages.names"], out)
    thermal = thermal_model(params)
    model = coupled_model(params, thermal)
    dt = sampling_step(model.f_system, dt_max, samples_per_period)
    return run_metrics(params, model, thermal, simulate(params, duration=duration, dt=dt))


def _evaluate_chunk(tasks: list[tuple]) -> list[dict[str, float]]:
    """Worker entry point: :func:`evaluate_point` for each (params, duration, dt_max, samples_per_period)."""
    return [evaluate_point(*task) for task in tasks]


# --- specifications ----------------------------------------------------------


def parameter_space(params: dict) -> tuple[dict[str, P.Param], object]:
    """(schema of the parameters that may be varied, ``validate(values, base=)``) of the engine a parameter
    set selects: an appendage list picks the 3-axis one (its list itself is not varied)."""
    from ..model import spacecraft

    if not spacecraft.is_spacecraft(params):
        return P.SCHEMA, P.validate
    from ..model.spacecraft.config import schema_for

    schema = schema_for(list(params.get("appendages.names", [])))
    return {k: v for k, v in schema.items() if k != "appendages.names"}, spacecraft.validate


def check_key(key: str, numeric: bool = False, schema: dict[str, P.Param] = P.SCHEMA) -> P.Param:
    """The ``schema`` entry of a parameter that may be varied; ValueError (with a suggestion) otherwise."""
    if key not in schema:
        near = difflib.get_close_matches(key, schema, n=1)
        hint = f" (did you mean {near[0]!r}?)" if near else ""
        raise ValueError(f"unknown parameter {key!r}{hint}")
    if key in NOT_VARIABLE:
        raise ValueError(f"{key!r} is set by --duration/--dt, not varied")
    param = schema[key]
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


def parse_vary(text: str, schema: dict[str, P.Param] = P.SCHEMA) -> tuple[str, list]:
    """``KEY=START:STOP:COUNT[:log]`` or ``KEY=V1,V2,...`` → (key, values)."""
    usage = f"--vary expects KEY=START:STOP:COUNT[:log] or KEY=V1,V2,..., got {text!r}"
    key, sep, spec = text.partition("=")
    key, spec = key.strip(), spec.strip()
    if not sep or not key or not spec:
        raise ValueError(usage)
    if ":" not in spec:
        check_key(key, schema=schema)
        return key, [P.parse_value(v) for v in spec.split(",") if v.strip()]
    check_key(key, numeric=True, schema=schema)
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


def parse_sample(text: str, schema: dict[str, P.Param] = P.SCHEMA) -> tuple[str, Distribution]:
    """``KEY=normal:MEAN:SD`` / ``uniform:LOW:HIGH`` / ``lognormal:MEDIAN:SIGMA`` → (key, distribution)."""
    usage = f"--sample expects KEY=normal:MEAN:SD, KEY=uniform:LOW:HIGH or KEY=lognormal:MEDIAN:SIGMA, got {text!r}"
    key, sep, spec = text.partition("=")
    key = key.strip()
    fields = spec.split(":")
    if not sep or not key or len(fields) != 3:
        raise ValueError(usage)
    check_key(key, numeric=True, schema=schema)
    a, b = (_real(f, key, usage) for f in fields[1:])
    try:
        return key, Distribution(fields[0].strip().lower(), a, b)
    except ValueError as exc:
        raise ValueError(f"--sample {key}: {exc}") from None


def draw_samples(distributions: dict[str, Distribution], n: int, seed: int,
                 schema: dict[str, P.Param] = P.SCHEMA) -> dict[str, np.ndarray]:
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
        check_key(key, numeric=True, schema=schema)
        seq = np.random.SeedSequence([seed, zlib.crc32(key.encode())])
        out[key] = dist.draw(np.random.Generator(np.random.PCG64(seq)), n)
    return out


# --- building the point list -------------------------------------------------


def grid_points(base: dict, vary: dict[str, Sequence]) -> tuple[list[dict], list[dict]]:
    """Cartesian grid (last key fastest) → (varied values per point, validated parameters per point)."""
    schema, validate = parameter_space(base)
    if not vary:
        raise ValueError("nothing to vary: give at least one parameter")
    for key, values in vary.items():
        check_key(key, schema=schema)
        if len(values) == 0:
            raise ValueError(f"--vary {key}: no values")
    keys = list(vary)
    labels, points = [], []
    for combo in itertools.product(*(vary[k] for k in keys)):
        values = {k: _plain(v) for k, v in zip(keys, combo, strict=True)}
        points.append(validate(values, base=base))
        labels.append(values)
    return labels, points


def sample_points(base: dict, samples: dict[str, np.ndarray]) -> tuple[list[dict], list[dict]]:
    """Monte Carlo draws → (sample index and drawn values per point, validated parameters per point)."""
    n = len(next(iter(samples.values())))
    validate = parameter_space(base)[1]
    labels, points = [], []
    for i in range(n):
        values = {k: float(v[i]) for k, v in samples.items()}
        try:
            points.append(validate(values, base=base))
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
        if not scheduler and workers == 0:
            results = []
            for task in tasks:
                results.append(evaluate_point(*task))
                bar.update(1)
            return results
        with _executor(scheduler, default_workers() if workers is None else workers) as (executor, parallel, died):
            return _run_chunks(executor, chunk(tasks, parallel), bar, died)


@contextmanager
def _executor(scheduler: str | None, workers: int) -> Iterator[tuple[Executor, int, tuple]]:
    """(executor, parallelism, (exception type of a dead worker, message)): a Dask client's or a local pool."""
    if scheduler:
        from dask.distributed import Client
        from distributed.scheduler import KilledWorker

        try:
            client = Client(scheduler, timeout=DASK_CONNECT_TIMEOUT, set_as_default=False)
        except (OSError, TimeoutError) as exc:
            raise OSError(f"cannot reach the Dask scheduler at {scheduler!r}: {exc}") from None
        with client:  # closes this client; the cluster is left running
            yield (client.get_executor(pure=False), max(1, sum(client.nthreads().values())),
                   (KilledWorker, "Dask workers died running the sweep"))
        return
    with single_threaded_blas():
        yield (ProcessPoolExecutor(workers, mp_context=_context()), workers,
               (BrokenProcessPool, "a sweep worker process died"))


def _run_chunks(executor: Executor, chunks: list[list], bar, died: tuple) -> list[dict]:
    """The chunks on the executor, results in order; on any error or interrupt the queued chunks are cancelled."""
    futures = {executor.submit(_evaluate_chunk, c): i for i, c in enumerate(chunks)}
    results: list = [None] * len(chunks)
    try:
        for fut in as_completed(futures):
            i = futures[fut]
            results[i] = fut.result()
            bar.update(len(chunks[i]))
    except BaseException as exc:
        for fut in futures:
            fut.cancel()
        executor.shutdown(wait=False)
        if isinstance(exc, died[0]):
            raise OSError(f"{died[1]} ({exc})") from None
        raise
    executor.shutdown()
    return [r for part in results for r in part]


def _context():
    """The multiprocessing context of :data:`START_METHOD`; a fork server preloads this module."""
    context = get_context(START_METHOD)
    if START_METHOD == "forkserver":
        context.set_forkserver_preload([__name__])
    return context


def _stop_fork_server() -> None:
    """Stop the fork server now rather than when the last inherited descriptor of its "alive" pipe closes.

    The standard library offers no public call for this; ``ForkServer._stop`` closes that pipe and reaps
    the server (what CPython's own tests use).  Registered with atexit; a no-op when no server runs.
    """
    forkserver._forkserver._stop()


if START_METHOD == "forkserver":
    atexit.register(_stop_fork_server)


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
    :func:`sampling_step` of its own f_system (a 3-axis point: ``dt`` itself).  Points are ordered as
    ``itertools.product`` over ``vary`` (last key fastest).
    """
    _check_run(duration, dt, samples_per_period)
    base = parameter_space(base_params)[1](base_params)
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
    base = parameter_space(base_params)[1](base_params)
    labels, points = sample_points(base, draw_samples(distributions, n, seed, parameter_space(base)[0]))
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


def paper_study(name: str, duration: float = 600.0, dt: float = 0.01, overrides: dict | None = None,
                **kwargs) -> list[dict]:
    """Run one of :data:`PAPER_STUDIES` through :func:`run_grid` (kwargs: scheduler, workers, progress).

    ``overrides`` (dotted names) are applied on top of the study's preset (e.g. ``appendage.damping``).
    """
    if name not in PAPER_STUDIES:
        raise ValueError(f"unknown study {name!r}; one of {', '.join(PAPER_STUDIES)}")
    preset, vary = PAPER_STUDIES[name]
    return run_grid({**PRESETS[preset], **(overrides or {})}, vary, duration, dt, **kwargs)
