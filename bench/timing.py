"""Shared helpers of the bench/ modules: best-of-N wall timing and result rows.

Timing uses :func:`time.perf_counter`; a figure is the minimum over the
repetitions (the least disturbed run on a shared machine), with the median
kept next to it.  A result row has the shape documented in ``run_all.py``.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable


def best_of(fn: Callable[[], object], repeats: int) -> dict:
    """Run fn() ``repeats`` times; {"min", "median", "runs"} wall seconds and the last return value."""
    if repeats < 1:
        raise ValueError(f"repeats must be >= 1, got {repeats}")
    runs, value = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        value = fn()
        runs.append(time.perf_counter() - t0)
    return {"min": min(runs), "median": statistics.median(runs), "runs": runs, "value": value}


def row(metric: str, value: float, unit: str, *, baseline: str | None = None, baseline_value: float | None = None,
        ratio: float | None = None, goal: str | None = None, goal_met: bool | None = None,
        note: str | None = None) -> dict:
    """One result row (see run_all.py for the meaning of each field)."""
    return {
        "metric": metric, "value": float(value), "unit": unit, "baseline": baseline,
        "baseline_value": None if baseline_value is None else float(baseline_value),
        "ratio": None if ratio is None else float(ratio), "goal": goal, "goal_met": goal_met, "note": note,
    }


def speedup(ours_s: float, peer_s: float) -> float:
    """How many times faster ours is than the peer (peer time / our time)."""
    return peer_s / ours_s
