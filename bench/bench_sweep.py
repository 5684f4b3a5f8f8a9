"""Parameter-study throughput: the paper's Fig 6 sweep and a 10,000-sample boom Monte Carlo.

Fig 6: 15 points, I_hub 125–12,500 kg m², 600 s each at dt = 0.01 s (the
sweep default).  Monte Carlo: the boom with EI ~ normal(84, 4.2) N m²,
absorptivity ~ uniform(0.27, 0.33), I_hub ~ lognormal(median 1250, sigma 0.2),
600 s each at dt = 0.05 s (the exact propagator is exact at any step; at
0.05 s the sampled boom peaks are within 1.2e-4 of their true values).

Reported: points/s for the in-process loop, the local process pool with 1 and
2 workers (the speed-up on 2 cores against 1 is their ratio), a Dask
LocalCluster with 2 single-threaded worker processes on loopback (start-up
time in the note), and the pool with BLAS thread limits lifted (two BLAS
threads per worker on two cores: the oversubscription the default avoids).
Every run gives the same rows; that is checked here too.  The pool figures
are for later calls in a process; the first one also starts the fork server
(reported separately).

    python bench/bench_sweep.py [--quick]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from timing import best_of, row  # noqa: E402

from thermal_attitude.model.planar.presets import BOOM  # noqa: E402
from thermal_attitude.studies import sweep as S  # noqa: E402

MC = {
    "appendage.EI": S.Distribution("normal", 84.0, 4.2),
    "thermal.absorptivity": S.Distribution("uniform", 0.27, 0.33),
    "hub.I_hub": S.Distribution("lognormal", 1250.0, 0.2),
}
FIG6_GRID = S.PAPER_STUDIES["fig6"][1]


def same(a: list[dict], b: list[dict]) -> bool:
    """Rows identical, NaN equal to NaN; the first differences are printed to stderr."""
    try:
        np.testing.assert_equal(a, b)
        return True
    except AssertionError:
        shown = 0
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            diff = {k: (x[k], y[k]) for k in x if x[k] != y[k] and not (x[k] != x[k] and y[k] != y[k])}
            if diff and shown < 5:
                print(f"row {i} differs: {diff}", file=sys.stderr)
                shown += 1
        return False


def fig6(**kw) -> list[dict]:
    return S.run_grid(BOOM, FIG6_GRID, 600.0, 0.01, **kw)


def blas_unrestricted(fn):
    """Run fn with two BLAS threads per worker (the default limit of one lifted; spawned workers read it)."""
    saved_vars, saved_env = S.BLAS_THREAD_VARS, {k: os.environ.get(k) for k in S.BLAS_THREAD_VARS}
    saved_method = S.START_METHOD
    S.BLAS_THREAD_VARS, S.START_METHOD = (), "spawn"
    os.environ.update({k: "2" for k in saved_vars})
    try:
        return fn()
    finally:
        S.BLAS_THREAD_VARS, S.START_METHOD = saved_vars, saved_method
        for k, v in saved_env.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def rate_rows(label: str, n: int, timings: dict[str, dict], identical: dict[str, bool]) -> list[dict]:
    """points/s rows; ratios against the 1-worker pool."""
    one = timings["pool, 1 worker"]["min"]
    out = []
    for name, t in timings.items():
        note = f"min of {len(t['runs'])}, median {t['median']:.3g} s; {n} points"
        if name in identical:
            note += "; rows identical to the 1-worker pool" if identical[name] else "; ROWS DIFFER"
        if "startup" in t:
            note += f"; cluster start-up {t['startup']:.2f} s not included"
        out.append(row(f"{label}: {name}", n / t["min"], "points/s", baseline="pool, 1 worker",
                       baseline_value=n / one, ratio=one / t["min"],
                       goal="speed-up on 2 cores against 1" if name == "pool, 2 workers" else None, note=note))
    return out


def dask_timing(fn, repeats: int) -> tuple[dict, list[dict]]:
    from dask.distributed import LocalCluster

    t0 = time.perf_counter()
    with S.single_threaded_blas(), LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                                host="127.0.0.1", dashboard_address=None) as cluster:
        startup = time.perf_counter() - t0
        t = best_of(lambda: fn(scheduler=cluster.scheduler_address), repeats)
    t["startup"] = startup
    return t, t["value"]


def run(quick: bool = False) -> dict:
    repeats = 2 if quick else 3
    n_mc = 1000 if quick else 10000
    results = []

    timings, identical = {}, {}
    t0 = time.perf_counter()
    fig6(workers=1)
    first_pool = time.perf_counter() - t0  # includes starting the fork server (one import of numpy/scipy)
    timings["pool, 1 worker"] = best_of(lambda: fig6(workers=1), repeats)
    ref = timings["pool, 1 worker"]["value"]
    for name, fn in (("in-process loop", lambda: fig6(workers=0)), ("pool, 2 workers", lambda: fig6(workers=2)),
                     ("pool, 2 workers, 2 BLAS threads each", lambda: blas_unrestricted(lambda: fig6(workers=2)))):
        timings[name] = best_of(fn, repeats)
        identical[name] = same(timings[name]["value"], ref)
    timings["Dask LocalCluster, 2 workers"], rows = dask_timing(fig6, repeats)
    identical["Dask LocalCluster, 2 workers"] = same(rows, ref)
    results += rate_rows("Fig 6 sweep (15 points, 600 s, dt 0.01 s)", len(ref), timings, identical)
    results.append(row("Fig 6 sweep: first pool in a fresh process (fork-server start included)", first_pool, "s",
                       baseline="pool, 1 worker, later calls", baseline_value=timings["pool, 1 worker"]["min"],
                       ratio=timings["pool, 1 worker"]["min"] / first_pool))

    def mc(**kw):
        return S.run_samples(BOOM, MC, n_mc, 1, 600.0, 0.05, **kw)

    timings, identical = {}, {}
    timings["pool, 1 worker"] = best_of(lambda: mc(workers=1), 1)
    ref = timings["pool, 1 worker"]["value"]
    timings["pool, 2 workers"] = best_of(lambda: mc(workers=2), 1)
    identical["pool, 2 workers"] = same(timings["pool, 2 workers"]["value"], ref)
    timings["Dask LocalCluster, 2 workers"], rows = dask_timing(mc, 1)
    identical["Dask LocalCluster, 2 workers"] = same(rows, ref)
    results += rate_rows(f"boom Monte Carlo ({n_mc} samples, 600 s, dt 0.05 s)", n_mc, timings, identical)
    pct = S.percentiles(ref)
    summary = "; ".join(f"{k} p5/p50/p95/p99 = " + "/".join(f"{pct[k][q]:.4g}" for q in S.PERCENTILES)
                        for k in S.MC_REPORT)
    results.append(row("boom Monte Carlo: p95 pointing error theta_ss", pct["theta_ss_deg"][95], "deg",
                       note=summary))
    return {"name": "sweep", "scenario": f"Fig 6 grid (15 points) and a {n_mc}-sample boom Monte Carlo, "
                                         f"{os.cpu_count()} CPUs", "results": results}


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="1000 Monte Carlo samples, 2 repetitions")
    out = run(ap.parse_args().quick)
    for r in out["results"]:
        print(f"{r['metric']:<90} {r['value']:>10.4g} {r['unit']:<9} x{r['ratio'] or 0:>6.3g}  {r['note'] or ''}")
    print(json.dumps(out, indent=1), file=sys.stderr)
