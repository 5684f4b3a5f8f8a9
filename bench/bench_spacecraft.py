"""The 3-axis engine against Basilisk: a two-wing spacecraft, 600 s at dt = 10 ms, and its free response to a slew.

Ours: :func:`thermal_attitude.model.spacecraft.simulate` end to end (modes, matrices, matrix exponential, the
compiled split step, every output column at 100 Hz) on

- the peer scenario: ``config/two_wing.yaml`` with both wing normals along +B3 (so that each wing bends about
  a hinge axis ±B1, as Basilisk's hinged panels do), no heating, and a rigid slew: a torque ``SLEW_TORQUE``
  about B1 for ``SLEW_TIME`` seconds, then free motion;
- the shipped ``config/two_wing.yaml`` (canted wings, sun fixed in N, sunrise at t = 0), for the cost of the
  incidence and honeycomb thermal model.

Peer, in the same run: Basilisk (``pip install bsk`` in its own venv, see basilisk_env.py) with the hub and two
hingedRigidBodyStateEffector panels, each with its wing's mass properties and a hinge spring tuned so that the
antisymmetric hub-panel mode has our coupled frequency (basilisk_two_panel.py), RK4 at the 10 ms task rate,
recorders at every step, the same slew.  Both free responses are measured for their frequency (zero crossings of
ω_1 after the slew) and compared with our eigenvalue.

Also: the one-off cost of compiling the step (numba, empty cache, fresh process), the first run in a fresh
process with the cache warm, the live plant's cost per ``step()`` call, and the split step alone, compiled
against the same source run as plain Python (why the step is compiled).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent))

import basilisk_env  # noqa: E402
from basilisk_peer import measured_frequency  # noqa: E402
from timing import best_of, row, speedup  # noqa: E402

from thermal_attitude.model.spacecraft import SpacecraftPlant, build_model, config, simulate  # noqa: E402

DT = 0.01
"""Physics step and output interval (100 Hz), s."""
SLEW_TORQUE = 1.0
"""Slew torque about B1, N m: small, so that the spin it leaves (~5 mrad/s) adds no measurable stiffening."""
SLEW_TIME = 5.0
"""Duration of the slew torque, s."""
BASILISK_HUB_MASS = 1.0e4
"""Hub mass of the Basilisk peer, kg (the antisymmetric mode does not move the hub centre anyway)."""


def settings(quick: bool) -> dict:
    """The issue's 600 s, or 60 s with fewer repetitions."""
    return {"duration": 60.0 if quick else 600.0, "repeats": 2 if quick else 5}


def peer_params(duration: float) -> dict:
    """two_wing.yaml with uncanted wings (normals +B3), dark, over ``duration`` at DT."""
    _, p = config.load_yaml(HERE.parent / "config" / "two_wing.yaml")
    return config.validate({"appendages.wing_pos.normal": [0.0, 0.0, 1.0],
                            "appendages.wing_neg.normal": [0.0, 0.0, 1.0], "sun.mode": "dark",
                            "sim.dt": DT, "sim.duration": duration}, base=p)


def slew(t: np.ndarray) -> np.ndarray:
    """The slew torque history (len(t), 3), N m in B."""
    u = np.zeros((np.size(t), 3))
    u[:, 0] = np.where(np.asarray(t) < SLEW_TIME - 0.5 * DT, SLEW_TORQUE, 0.0)
    return u


def coupled_frequency(p: dict) -> float:
    """Lowest coupled frequency whose mode moves ω_1 (the antisymmetric wing mode), Hz, from (𝕄, K)."""
    model = build_model(p)
    lam, vec = np.linalg.eig(np.linalg.solve(model.M, model.K))
    order = np.argsort(lam.real)
    for i in order[3:]:
        v = vec[:, i].real
        if abs(v[0]) > 1e-6 * np.max(np.abs(v)):
            return float(np.sqrt(lam[i].real) / (2.0 * np.pi))
    raise RuntimeError("no flexible mode couples to omega_1")


def time_ours(p: dict, preset: dict, repeats: int) -> dict:
    """End-to-end simulate() on the peer scenario and the preset (warm: compiled step already loaded)."""
    simulate(p, duration=1.0, torque=slew)  # load the compiled step
    peer = best_of(lambda: simulate(p, torque=slew), repeats)
    shipped = best_of(lambda: simulate(preset), repeats)
    setup = best_of(lambda: build_model(p).discretise(DT), repeats)
    return {"peer": peer, "preset": shipped, "setup": setup}


def merge_timings(a: dict, b: dict) -> dict:
    """Pool two time_ours() results: min and median over all their runs (the machine's load drifts)."""
    out = {}
    for key in a:
        runs = a[key]["runs"] + b[key]["runs"]
        out[key] = {"min": min(runs), "median": float(np.median(runs)), "runs": runs, "value": b[key]["value"]}
    return out


def fresh_process(code: str, env: dict) -> float:
    """Wall time of ``python -c code`` in a new process (its own measurement, printed last)."""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=1800,
                         cwd=HERE.parent)
    if out.returncode != 0:
        raise RuntimeError(out.stderr.strip().splitlines()[-1])
    return float(out.stdout.strip().splitlines()[-1])


def time_cold_and_first(duration: float) -> dict:
    """Compile cost (empty numba cache) and a fresh process's first run with the cache warm."""
    code = ("import time; t0 = time.perf_counter(); "
            "from thermal_attitude.model.spacecraft import config, simulate; "
            "p = config.load_yaml('config/two_wing.yaml')[1]; "
            f"simulate(p, duration={duration}); print(time.perf_counter() - t0)")
    env = dict(os.environ, PYTHONPATH=str(HERE.parent))
    with tempfile.TemporaryDirectory() as cache:
        cold = fresh_process(code, dict(env, NUMBA_CACHE_DIR=cache))
        warm = fresh_process(code, dict(env, NUMBA_CACHE_DIR=cache))
    return {"cold": cold, "warm": warm}


STEP_CODE = """
import time, numpy as np
from thermal_attitude.model.spacecraft import config, build_model
from thermal_attitude.model.spacecraft.stepper import Stepper
p = config.load_yaml('config/two_wing.yaml')[1]
model = build_model(p)
stepper = Stepper(model, {dt}, p['sun.S0'], False)
K = {steps}
rec = (np.empty((K + 1, model.n_state)), np.empty((K + 1, 4)), np.empty((K + 1, model.n_input)), np.empty((K + 1, 2)))
args = (np.ones(1), np.array([p['sun.direction']]), np.zeros((1, 3)))
stepper.advance(model.initial_state(), np.array([1.0, 0, 0, 0]), 1, *args)
best = 1e9
for _ in range({repeats}):
    t0 = time.perf_counter()
    stepper.advance(model.initial_state(), np.array([1.0, 0, 0, 0]), K, *args, rec)
    best = min(best, time.perf_counter() - t0)
print(best / K * 1e6)
"""


def time_step_alone(steps: int, repeats: int, jit: bool) -> float:
    """µs per step of the split step alone (recording every sample), compiled or as plain Python (numba off)."""
    env = dict(os.environ, PYTHONPATH=str(HERE.parent), NUMBA_DISABLE_JIT="0" if jit else "1")
    return fresh_process(STEP_CODE.format(dt=DT, steps=steps, repeats=repeats), env)


def time_live_step(p: dict, n: int = 20000) -> float:
    """Mean wall time of one SpacecraftPlant.step() call (the live node's per-step cost), µs."""
    plant = SpacecraftPlant(p)
    plant.set_illumination(1.0)
    plant.step()
    t0 = time.perf_counter()
    for _ in range(n):
        plant.step()
    return (time.perf_counter() - t0) / n * 1e6


def run_basilisk(p: dict, f_system: float, duration: float, repeats: int) -> dict:
    """basilisk_two_panel.py in the Basilisk venv; its JSON, or {"error": reason}."""
    python, why = basilisk_env.ensure()
    if python is None:
        return {"error": why}
    g = "appendages.wing_pos."
    cfg = {"J_hub": p["hub.J_hub"], "R": p[g + "root"][1], "L": p[g + "L"], "rhoA": p[g + "rhoA"],
           "f_system": f_system, "zeta": p[g + "zeta"], "m_hub": BASILISK_HUB_MASS, "dt": DT, "duration": duration,
           "slew_torque": SLEW_TORQUE, "slew_time": SLEW_TIME, "repeats": repeats}
    try:
        proc = subprocess.run([str(python), str(HERE / "basilisk_two_panel.py"), json.dumps(cfg)],
                              capture_output=True, text=True, timeout=600 + 60 * repeats, cwd=HERE)
    except subprocess.TimeoutExpired:
        return {"error": "basilisk_two_panel.py timed out"}
    if proc.returncode != 0:
        tail = proc.stderr.strip().splitlines()[-1:] or ["no output"]
        return {"error": f"basilisk_two_panel.py exited {proc.returncode}: {tail[0]}"}
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    result["description"] = why
    return result


def our_free_response(out: dict) -> dict:
    """Frequency and size of ω_1's oscillation after the slew."""
    free = out["t"] >= SLEW_TIME + 1.0
    w1 = out["wx"][free]
    return {"f": measured_frequency(out["t"][free], w1), "mean": float(np.mean(w1)), "ptp": float(np.ptp(w1))}


def rows_for(ours: dict, bsk: dict, f_eig: float, resp: dict, extra: dict, K: int) -> list[dict]:
    """Result rows; without Basilisk, our figures with the reason in the note."""
    t_peer, t_pre = ours["peer"]["min"], ours["preset"]["min"]
    goal = ">= 10x faster than Basilisk"
    med = f"min of {len(ours['peer']['runs'])}, median {ours['peer']['median']:.4g} s; {K} steps"
    rows = []
    if "error" in bsk:
        note = f"Basilisk peer unavailable: {bsk['error']}"
        rows += [row("two-wing run, end to end (simulate)", t_peer, "s", baseline="Basilisk", goal=goal, note=note),
                 row("coupled frequency, free response after the slew (ours)", resp["f"], "Hz",
                     baseline="our eigenvalue", baseline_value=f_eig, ratio=resp["f"] / f_eig, note=note)]
    else:
        b_total = min(s + e for s, e in zip(bsk["setup_s"], bsk["execute_s"], strict=True))
        b_exec = min(bsk["execute_s"])
        name = f"Basilisk {bsk['basilisk_version']} hub + 2 hinged panels, RK4"
        panel = bsk["panel"]
        rows += [
            row("two-wing run, end to end (simulate: modes + expm + split step + all columns)", t_peer, "s",
                baseline=f"{name}, build + InitializeSimulation + ExecuteSimulation", baseline_value=b_total,
                ratio=speedup(t_peer, b_total), goal=goal, goal_met=speedup(t_peer, b_total) >= 10.0,
                note=f"{med}; Basilisk min of {len(bsk['execute_s'])}; ours 2 wings x 5 modes (25 states), "
                     f"Basilisk 2 rigid panels"),
            row("two-wing preset (canted wings, inertial sun, honeycomb thermal), end to end", t_pre, "s",
                baseline=f"{name}, ExecuteSimulation only", baseline_value=b_exec, ratio=speedup(t_pre, b_exec),
                goal=goal, goal_met=speedup(t_pre, b_exec) >= 10.0,
                note=f"min of {len(ours['preset']['runs'])}, median {ours['preset']['median']:.4g} s"),
            row("coupled frequency, free response after the slew (ours, measured from ω_1)", resp["f"], "Hz",
                baseline="Basilisk, measured from ω_1 the same way", baseline_value=bsk["f_measured_omega1"],
                ratio=resp["f"] / bsk["f_measured_omega1"],
                note=f"our eigenvalue {f_eig:.6g} Hz (antisymmetric wing mode); Basilisk hinge angle "
                     f"{bsk['f_measured_phi']:.6g} Hz; hinge angles antisymmetric to {bsk['phi_antisymmetry']:.1e}; "
                     f"after the slew mean ω_1 ours {resp['mean']:.5g}, Basilisk {bsk['omega1_mean']:.5g} rad/s; "
                     f"ω_1 peak-to-peak ours {resp['ptp']:.3g}, Basilisk {bsk['omega1_ptp']:.3g} rad/s; "
                     f"panel m = {panel['mass']:.4g} kg, d = {panel['d']:.4g} m, k = {panel['k']:.4g} N m/rad; "
                     "ratio = ours/Basilisk"),
        ]
    rows += [
        row("coupled frequency: measured from our free response / our eigenvalue", resp["f"], "Hz",
            baseline="eigenvalue of (𝕄, K)", baseline_value=f_eig, ratio=resp["f"] / f_eig),
        row("set-up (modes + matrices + expm)", ours["setup"]["min"], "s", baseline="two-wing run, end to end",
            baseline_value=t_peer, ratio=ours["setup"]["min"] / t_peer, note="ratio = share of the run"),
        row("first run in a fresh process, numba cache warm (import + load + run)", extra["warm"], "s",
            baseline="warm in-process run", baseline_value=t_pre, ratio=extra["warm"] / t_pre,
            note="ratio = fresh / warm (> 1 is the import and cache-load cost)"),
        row("one-off compile of the step (fresh process, empty numba cache)", extra["cold"], "s",
            baseline="first run with the cache warm", baseline_value=extra["warm"],
            ratio=extra["cold"] / extra["warm"], note="paid once per installation; ratio = cold / warm"),
        row("live plant: one SpacecraftPlant.step() call", extra["step_us"], "us/step",
            baseline="1 kHz real-time budget", baseline_value=1000.0, ratio=1000.0 / extra["step_us"]),
        row("split step alone, compiled (two-wing preset, every sample recorded)", extra["kernel_us"], "us/step",
            baseline="the same step as plain Python (NUMBA_DISABLE_JIT=1)", baseline_value=extra["python_us"],
            ratio=extra["python_us"] / extra["kernel_us"],
            note=f"Basilisk's ExecuteSimulation per step: {extra['bsk_us']:.3g} us" if extra["bsk_us"] else None),
    ]
    return rows


def run(quick: bool) -> dict:
    """Every measurement of this module as result rows (see run_all.py)."""
    cfg = settings(quick)
    p = peer_params(cfg["duration"])
    _, preset = config.load_yaml(HERE.parent / "config" / "two_wing.yaml")
    preset = config.validate({"sim.duration": cfg["duration"]}, base=preset)
    f_eig = coupled_frequency(p)
    extra = time_cold_and_first(cfg["duration"])
    before = time_ours(p, preset, cfg["repeats"])
    extra["step_us"] = time_live_step(preset)
    K = int(round(cfg["duration"] / DT))
    extra["kernel_us"] = time_step_alone(K, cfg["repeats"], jit=True)
    extra["python_us"] = time_step_alone(200 if quick else 1000, 1, jit=False)
    bsk = run_basilisk(p, f_eig, cfg["duration"], cfg["repeats"])
    ours = merge_timings(before, time_ours(p, preset, cfg["repeats"]))  # before and after the peer: shared load
    extra["bsk_us"] = None if "error" in bsk else min(bsk["execute_s"]) / K * 1e6
    resp = our_free_response(ours["peer"]["value"])
    return {"name": "spacecraft",
            "scenario": f"two-wing spacecraft (2 x honeycomb panel, 5 modes each), {cfg['duration']:g} s at dt = "
                        f"{DT} s, output every step; slew {SLEW_TORQUE} N m about B1 for {SLEW_TIME} s",
            "results": rows_for(ours, bsk, f_eig, resp, extra, K)}


if __name__ == "__main__":
    json.dump(run("--quick" in sys.argv), sys.stdout, indent=1, default=float)
