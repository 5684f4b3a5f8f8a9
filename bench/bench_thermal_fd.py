"""Batch runs with the finite-difference thermal models against the lag models, in the same run.

Ours: :func:`thermal_attitude.model.planar.simulate.simulate` on the boom preset with
``thermal.model: boom_tube_fd`` (sunrise at t = 0, 600 s at dt = 10 ms, every output at 100 Hz, end to
end: modes, expm, the FD solve of ΔT(t), the first-order-hold propagation, outputs).  Baseline: the same
call on the boom preset as shipped (the first-order lag, ``boom_tube``).  The two are timed alternately,
best of N each, so a load change on the shared machine hits both.  The issue's goal is a cost of at most
2x the lag run.  The same pair for the solar panel is reported for information (its FD step is 0.06 s
against the boom's 0.73 s, from τ/30).  A ratio here is lag time / FD time (< 1: the FD run costs more;
the goal is ratio >= 0.5).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent))

from timing import row  # noqa: E402

from thermal_attitude.model import params as schema  # noqa: E402
from thermal_attitude.model.planar.presets import BOOM, SOLAR_PANEL  # noqa: E402
from thermal_attitude.model.planar.simulate import simulate  # noqa: E402

DT, DURATION = 0.01, 600.0


def alternate(fns: dict, repeats: int) -> dict[str, list[float]]:
    """Wall times of each callable, run in turn ``repeats`` times (after one warm-up each)."""
    for fn in fns.values():
        fn()
    times = {name: [] for name in fns}
    for _ in range(repeats):
        for name, fn in fns.items():
            t0 = time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - t0)
    return times


def pair(preset: dict, fd_model: str, duration: float, repeats: int) -> tuple[float, float, str]:
    lag = schema.validate(dict(preset))
    fd = schema.validate({"thermal.model": fd_model}, base=lag)
    times = alternate({"lag": lambda: simulate(lag, duration=duration, dt=DT),
                       "fd": lambda: simulate(fd, duration=duration, dt=DT)}, repeats)
    med = {k: sorted(v)[len(v) // 2] for k, v in times.items()}
    return min(times["fd"]), min(times["lag"]), f"medians: FD {med['fd']:.4g} s, lag {med['lag']:.4g} s"


def run(quick: bool) -> dict:
    duration = 60.0 if quick else DURATION
    repeats = 3 if quick else 9
    fd_s, lag_s, note = pair(BOOM, "boom_tube_fd", duration, repeats)
    panel_fd, panel_lag, panel_note = pair(SOLAR_PANEL, "honeycomb_panel_fd", duration, max(3, repeats // 3))
    ratio = lag_s / fd_s
    return {
        "name": "thermal_fd",
        "scenario": f"simulate(), sunrise, {duration:g} s at dt = {DT * 1e3:g} ms, all outputs; FD model vs the lag"
                    " model of the same preset, timed alternately, best of N",
        "results": [
            row("boom batch run, boom_tube_fd", fd_s, "s", baseline="boom_tube (first-order lag)",
                baseline_value=lag_s, ratio=ratio, goal="FD cost <= 2x the lag run (ratio >= 0.5)",
                goal_met=ratio >= 0.5, note=f"ratio = lag/FD; {note}"),
            row("panel batch run, honeycomb_panel_fd", panel_fd, "s", baseline="honeycomb_panel (first-order lag)",
                baseline_value=panel_lag, ratio=panel_lag / panel_fd, note=f"ratio = lag/FD; {panel_note}"),
        ],
    }


if __name__ == "__main__":
    import json

    print(json.dumps(run("--quick" in sys.argv), indent=1))
