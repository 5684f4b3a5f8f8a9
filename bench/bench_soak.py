"""Soak: 24 h of sim time through the plant's single-step path, as the node steps it.

The flux follows a 500 km, beta = 0 orbit with a conical shadow (about 16
eclipses a day), the torque is zero, and the boom preset steps at dt = 10 ms:
8.64 million steps.  Reported: max |H| (N m s; it must stay at rounding level,
the requirement is <= 1e-9), the growth of the resident set size over the run
(sampled every simulated hour), and the step rate against the batch path over
the same horizon (the baseline).
"""

from __future__ import annotations

import resource
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from thermal_attitude.model import params as P  # noqa: E402
from thermal_attitude.model.flux import OrbitSun  # noqa: E402
from thermal_attitude.model.planar.plant import Plant  # noqa: E402
from thermal_attitude.model.planar.presets import BOOM  # noqa: E402


def _rss_mb() -> float:
    """Current resident set size, MB (from /proc)."""
    with open("/proc/self/statm") as f:
        pages = int(f.read().split()[1])
    return pages * resource.getpagesize() / 1e6


def soak(hours: float, dt: float = 0.01) -> dict:
    """Step the plant for ``hours`` of sim time; returns H drift, RSS samples and the step rate."""
    plant = Plant(P.validate(dict(BOOM)), dt=dt)
    sun = OrbitSun(altitude=500e3, beta_deg=0.0, S0=plant.params["thermal.S0"], start_phase_deg=180.0)
    steps_per_hour = int(round(3600.0 / dt))
    steps_per_flux = int(round(1.0 / dt))  # the flux is refreshed once per simulated second
    H_max, rss = 0.0, [_rss_mb()]
    t0 = time.perf_counter()
    for _ in range(int(round(hours))):
        for _ in range(0, steps_per_hour, steps_per_flux):
            plant.set_flux(sun.flux(plant.t))
            plant.step(steps_per_flux)
            H_max = max(H_max, abs(plant.outputs()["H"]))
        rss.append(_rss_mb())
    wall = time.perf_counter() - t0
    return {"H_max": H_max, "rss_mb": rss, "steps": plant.k, "wall_s": wall, "theta_final": plant.outputs()["theta"]}


def batch_rate(hours: float, dt: float = 0.01) -> float:
    """Steps per second of the batch path (ExactPropagator.run) over one simulated hour, repeated."""
    plant = Plant(P.validate(dict(BOOM)), dt=dt)
    W = np.zeros((int(round(3600.0 / dt)), 2))
    W[:, 0] = plant.thermal.dT_steady(plant.params["thermal.S0"])
    t0 = time.perf_counter()
    z = plant.propagator.initial_state()
    for _ in range(int(round(hours))):
        z = plant.propagator.run(z, W)[-1]
    return W.shape[0] * int(round(hours)) / (time.perf_counter() - t0)


def run(quick: bool) -> dict:
    """Benchmark entry point (see bench/run_all.py)."""
    hours = 2.0 if quick else 24.0
    res = soak(hours)
    rate = res["steps"] / res["wall_s"]
    base = batch_rate(min(hours, 4.0))
    growth = res["rss_mb"][-1] - res["rss_mb"][1]
    stride = max(1, len(res["rss_mb"]) // 6)
    return {
        "name": "soak",
        "results": [
            {"metric": f"max |H| over {hours:g} h sim", "value": res["H_max"], "unit": "N m s", "baseline": None,
             "baseline_value": None, "ratio": None, "goal": "<= 1e-9", "note": "boom, orbit flux, single-step path"},
            {"metric": "RSS growth after the first hour", "value": growth, "unit": "MB", "baseline": None,
             "baseline_value": None, "ratio": None, "goal": "flat",
             "note": "samples (MB): " + ", ".join(f"{v:.1f}" for v in res["rss_mb"][::stride])},
            {"metric": "single-step rate", "value": rate, "unit": "steps/s", "baseline": "batch ExactPropagator.run",
             "baseline_value": base, "ratio": rate / base, "goal": None,
             "note": f"{res['steps']} steps in {res['wall_s']:.1f} s"},
        ],
    }


if __name__ == "__main__":
    import json

    print(json.dumps(run("--quick" in sys.argv), indent=2))
