"""Cost versus the number of retained modes N = 1, 2, 5, 10, 20, 50.

For each N, on the boom preset (sunrise at t = 0, dt = 10 ms):

- set-up: modes + matrices (``coupled_model``), the matrix exponential
  (``ExactPropagator``) and the propagator's first call (its block powers);
- batch per-step cost: ``ExactPropagator.run`` over the horizon, warm;
- single-step cost: ``Plant.step()`` called once per step, as the live node does.

The baseline of every row is the same quantity at N = 5 (the preset), measured
in the same run; the ratio is cost(N) / cost(N = 5), i.e. how the cost grows.
"""

from __future__ import annotations

import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent))

from timing import row  # noqa: E402

from thermal_attitude.model import params as schema  # noqa: E402
from thermal_attitude.model.planar.plant import Plant  # noqa: E402
from thermal_attitude.model.planar.presets import BOOM, coupled_model, thermal_model  # noqa: E402
from thermal_attitude.model.planar.propagate import ExactPropagator  # noqa: E402

N_MODES = (1, 2, 5, 10, 20, 50)
REFERENCE_N = 5
DT = 0.01


def settings(quick: bool) -> dict:
    """Steps per batch run and per single-step loop, and repetitions."""
    if quick:
        return {"batch_steps": 6000, "plant_steps": 2000, "repeats": 2}
    return {"batch_steps": 60000, "plant_steps": 20000, "repeats": 5}


def boom_with(N: int) -> dict:
    """The boom preset with N modes."""
    return schema.validate(dict(BOOM, **{"appendage.N_modes": N, "sim.dt": DT}))


def _one_round(p: dict, thermal, W: np.ndarray, n: int) -> dict:
    """One timing of each cost for one parameter set: set-up, one batch run, n Plant.step() calls (s)."""
    t0 = time.perf_counter()
    prop = ExactPropagator(coupled_model(p, thermal), DT)
    prop.run(prop.initial_state(), W[:1])
    t1 = time.perf_counter()
    prop.run(prop.initial_state(), W)
    t2 = time.perf_counter()
    plant = Plant(p)
    plant.set_flux(p["thermal.S0"])
    t3 = time.perf_counter()
    for _ in range(n):
        plant.step()
    t4 = time.perf_counter()
    return {"setup": t1 - t0, "batch": t2 - t1, "plant": t4 - t3, "n_state": prop.n_state}


def measure_all(cfg: dict) -> dict:
    """Rounds over every N in turn (so that load on a shared machine hits all N alike); min and median per N."""
    K, n = cfg["batch_steps"], cfg["plant_steps"]
    cases = {}
    for N in N_MODES:
        p = boom_with(N)
        thermal = thermal_model(p)
        W = np.column_stack((np.full(K, thermal.dT_steady(p["thermal.S0"])), np.zeros(K)))
        cases[N] = (p, thermal, W)
        _one_round(p, thermal, W[:10], 10)  # warm-up: imports, allocator, caches
    rounds = {N: [] for N in N_MODES}
    for _ in range(cfg["repeats"]):
        for N, (p, thermal, W) in cases.items():
            rounds[N].append(_one_round(p, thermal, W, n))
    out = {}
    for N, rs in rounds.items():
        per = {"setup": 1.0, "batch": 1.0 / K, "plant": 1.0 / n}
        out[N] = {key: {"min": min(r[key] for r in rs) * scale, "median": statistics.median(r[key] for r in rs) * scale}
                  for key, scale in per.items()}
        out[N].update(N=N, n_state=rs[0]["n_state"], K=K, n=n)
    return out


def rows_for(m: dict, ref: dict) -> list[dict]:
    """Result rows of one N against N = 5."""
    N, base = m["N"], f"same at N = {REFERENCE_N}"
    note = f"n_state = {m['n_state']}; ratio = cost(N)/cost(N={REFERENCE_N})"
    return [
        row(f"set-up (modes + expm + block powers), N = {N}", m["setup"]["min"], "s", baseline=base,
            baseline_value=ref["setup"]["min"], ratio=m["setup"]["min"] / ref["setup"]["min"],
            note=f"{note}; median {m['setup']['median']:.3g} s"),
        row(f"batch per-step cost (ExactPropagator.run), N = {N}", m["batch"]["min"] * 1e6, "us/step",
            baseline=base, baseline_value=ref["batch"]["min"] * 1e6,
            ratio=m["batch"]["min"] / ref["batch"]["min"],
            note=f"{note}; {1.0 / m['batch']['min']:.3g} states/s over {m['K']} steps"),
        row(f"single-step cost (Plant.step), N = {N}", m["plant"]["min"] * 1e6, "us/step", baseline=base,
            baseline_value=ref["plant"]["min"] * 1e6, ratio=m["plant"]["min"] / ref["plant"]["min"],
            note=f"{note}; {m['n']} calls"),
    ]


def run(quick: bool) -> dict:
    """Every N as result rows (see run_all.py)."""
    cfg = settings(quick)
    measured = measure_all(cfg)
    ref = measured[REFERENCE_N]
    rows = [r for N in N_MODES for r in rows_for(measured[N], ref)]
    return {"name": "modes", "scenario": f"boom preset, N = {', '.join(map(str, N_MODES))}, dt = {DT} s, "
                                         f"{cfg['batch_steps']} batch steps", "results": rows}


if __name__ == "__main__":
    json.dump(run("--quick" in sys.argv), sys.stdout, indent=1)
