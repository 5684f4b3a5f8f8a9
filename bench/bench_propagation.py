"""Batch propagation of the 600 s boom sunrise scenario against its peers.

Ours: :func:`thermal_attitude.model.planar.simulate.simulate` on the boom preset,
600 s at dt = 10 ms, every state output (100 Hz), end to end (model, modes,
expm, propagation, outputs); and :meth:`ExactPropagator.run` alone for the
propagated-states-per-second figure.  Peers, all in the same run:

- the paper's central difference method on the same Eq 20 (``simulate(...,
  method="central_difference")``);
- scipy ``solve_ivp`` (DOP853 and Radau, rtol = 1e-10, atol = 1e-14) on the
  same state-space model ż = A z + B_w w, evaluated on the same 100 Hz grid;
- Basilisk (``pip install bsk`` in its own venv, see basilisk_env.py): hub with
  I_zz = 1250 kg m² plus one hingedRigidBodyStateEffector panel with the
  boom's mass properties and a hinge spring tuned to the same first coupled
  frequency (derivation in basilisk_peer.py), RK4 at the 10 ms task rate,
  recorders at every step, driven by a hinge-torque step equal to the boom's
  steady thermal moment.  Its measured oscillation frequency is reported next
  to ours.

A ratio is peer time / our time (> 1: ours is faster), or our rate / peer rate.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent))

import basilisk_env  # noqa: E402
from basilisk_peer import measured_frequency  # noqa: E402
from timing import best_of, row, speedup  # noqa: E402

from thermal_attitude.model import params as schema  # noqa: E402
from thermal_attitude.model.planar.presets import BOOM, coupled_model, thermal_model  # noqa: E402
from thermal_attitude.model.planar.propagate import ExactPropagator  # noqa: E402
from thermal_attitude.model.planar.simulate import simulate  # noqa: E402

DT = 0.01
"""Physics step and output interval (100 Hz), s."""

BASILISK_HUB_MASS = 1.0e4
"""Hub mass of the Basilisk peer, kg: large, so the hub centre stays (nearly) fixed as in the paper's model."""


def settings(quick: bool) -> dict:
    """Horizon and repetitions: the full run is the issue's 600 s; quick is 60 s, fewer repeats, no Radau.

    Radau at rtol 1e-10 takes minutes on 600 s, so it runs once (it is not a
    close race) and only in the full run.
    """
    if quick:
        return {"duration": 60.0, "repeats": 2, "slow_repeats": 1, "ivp_methods": ("DOP853",)}
    return {"duration": 600.0, "repeats": 5, "slow_repeats": 3, "ivp_methods": ("DOP853", "Radau")}


def boom_params(duration: float) -> dict:
    """The boom preset with the sunrise at t = 0 over ``duration`` at dt = 10 ms."""
    return schema.validate(dict(BOOM, **{"sun.mode": "sunrise", "sun.sunrise_time": 0.0,
                                         "sim.dt": DT, "sim.duration": duration}))


def relative_error(theta: np.ndarray, theta_ref: np.ndarray) -> float:
    """max |θ − θ_ref| / max |θ_ref| over the run."""
    return float(np.max(np.abs(theta - theta_ref)) / np.max(np.abs(theta_ref)))


def time_ours(p: dict, repeats: int) -> dict:
    """End-to-end simulate() and propagation-only ExactPropagator.run (warm), with the reference θ."""
    full = best_of(lambda: simulate(p), repeats)
    out = full["value"]
    thermal = thermal_model(p)
    setup = best_of(lambda: ExactPropagator(coupled_model(p, thermal), DT), repeats)
    prop = setup["value"]
    K = out["t"].size - 1
    W = np.column_stack((np.full(K, thermal.dT_steady(p["thermal.S0"])), np.zeros(K)))
    prop.run(prop.initial_state(), W[:1])  # the block powers belong to set-up, not to propagation
    propagate = best_of(lambda: prop.run(prop.initial_state(), W), repeats)
    return {"full": full, "setup": setup, "propagate": propagate, "out": out, "K": K, "model": prop.model,
            "thermal": thermal, "prop": prop, "W": W}


def time_solve_ivp(ours: dict, method: str, repeats: int) -> dict:
    """solve_ivp on ż = A z + B_w w (the same model), t_eval on the 100 Hz grid."""
    A, Bw = ours["model"].state_space()
    b = Bw @ ours["W"][0]
    t = ours["out"]["t"]
    extra = {"jac": A} if method == "Radau" else {}

    def solve():
        sol = solve_ivp(lambda _t, z: A @ z + b, (0.0, t[-1]), np.zeros(A.shape[0]), method=method, t_eval=t,
                        rtol=1e-10, atol=1e-14, **extra)
        if sol.status != 0:
            raise RuntimeError(f"solve_ivp {method} failed: {sol.message}")
        return sol

    timed = best_of(solve, repeats)
    timed["error"] = relative_error(timed["value"].y[0], ours["out"]["theta"])
    timed["nfev"] = int(timed["value"].nfev)
    return timed


def time_central_difference(p: dict, ours: dict, repeats: int) -> dict:
    """The paper's central difference method through simulate()."""
    timed = best_of(lambda: simulate(p, method="central_difference"), repeats)
    timed["error"] = relative_error(timed["value"]["theta"], ours["out"]["theta"])
    return timed


def run_basilisk(ours: dict, p: dict, duration: float, repeats: int) -> dict:
    """Run basilisk_peer.py in the Basilisk venv; its JSON, or {"error": reason}."""
    python, why = basilisk_env.ensure()
    if python is None:
        return {"error": why}
    model = ours["model"]
    cfg = {"I_hub": p["hub.I_hub"], "R_sc": p["hub.R_sc"], "L": p["appendage.L"], "rhoA": p["appendage.rhoA"],
           "m_tip": p["appendage.m_tip"], "f_system": model.f_system, "zeta": p["appendage.zeta"],
           "m_hub": BASILISK_HUB_MASS, "dt": DT, "duration": duration,
           "hinge_torque": model.c_M * ours["thermal"].dT_steady(p["thermal.S0"]), "repeats": repeats}
    try:
        proc = subprocess.run([str(python), str(HERE / "basilisk_peer.py"), json.dumps(cfg)], capture_output=True,
                              text=True, timeout=600 + 60 * repeats)
    except subprocess.TimeoutExpired:
        return {"error": "basilisk_peer.py timed out"}
    if proc.returncode != 0:
        tail = proc.stderr.strip().splitlines()[-1:] or ["no output"]
        return {"error": f"basilisk_peer.py exited {proc.returncode}: {tail[0]}"}
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    result["description"] = why
    return result


def our_frequency(ours: dict) -> float:
    """Measured oscillation frequency of our jitter θ − θ_qs once ΔT has settled (t ≥ 5τ, or the second half), Hz."""
    out = ours["out"]
    t = out["t"]
    keep = t >= min(5.0 * ours["model"].tau, 0.5 * t[-1])
    return measured_frequency(t[keep], out["theta"][keep] - out["theta_qs"][keep])


def time_outputs(ours: dict, repeats: int) -> tuple[dict, dict, int]:
    """Vectorised CoupledModel.outputs over the run vs one call per sample (on the first n samples)."""
    model, W = ours["model"], np.vstack((ours["W"], ours["W"][-1:]))
    Z = ours["prop"].run(ours["prop"].initial_state(), ours["W"])
    vec = best_of(lambda: model.outputs(Z, W), repeats)
    n = min(2000, Z.shape[0])
    loop = best_of(lambda: [model.outputs(Z[k], W[k]) for k in range(n)], 1)
    return vec, loop, n


def basilisk_rows(ours: dict, bsk: dict, f_ours: float) -> list[dict]:
    """Rows against the Basilisk peer (or rows saying why it is missing)."""
    K = ours["K"]
    t_full, t_prop = ours["full"]["min"], ours["propagate"]["min"]
    goal = ">= 100x faster than Basilisk"
    if "error" in bsk:
        note = f"Basilisk peer unavailable: {bsk['error']}"
        return [row("batch run, end to end (simulate)", t_full, "s", baseline="Basilisk", goal=goal, note=note),
                row("first coupled frequency (measured, ours)", f_ours, "Hz", baseline="Basilisk", note=note)]
    b_exec = min(bsk["execute_s"])
    b_totals = [s + e for s, e in zip(bsk["setup_s"], bsk["execute_s"], strict=True)]
    b_total = min(b_totals)
    b_name = f"Basilisk {bsk['basilisk_version']} hub + hinged panel, {bsk['integrator'].split(' ')[0]}"
    panel = bsk["panel"]
    return [
        row("batch run, end to end (simulate: modes + expm + propagation + outputs)", t_full, "s",
            baseline=f"{b_name}, build + InitializeSimulation + ExecuteSimulation", baseline_value=b_total,
            ratio=speedup(t_full, b_total), goal=goal, goal_met=speedup(t_full, b_total) >= 100.0,
            note=f"min of {len(ours['full']['runs'])}, median {ours['full']['median']:.4g} s; Basilisk min of "
                 f"{len(b_totals)}, median {np.median(b_totals):.4g} s; {K} steps, {bsk['samples']} Basilisk "
                 f"samples"),
        row("batch propagation only (ExactPropagator.run)", t_prop, "s", baseline=f"{b_name}, ExecuteSimulation",
            baseline_value=b_exec, ratio=speedup(t_prop, b_exec), goal=goal,
            goal_met=speedup(t_prop, b_exec) >= 100.0,
            note=f"min of {len(ours['propagate']['runs'])}, median {ours['propagate']['median']:.4g} s; Basilisk "
                 f"min of {len(bsk['execute_s'])}, median {np.median(bsk['execute_s']):.4g} s"),
        row("set-up (modes + matrices + expm)", ours["setup"]["min"], "s",
            baseline=f"{b_name}, build + InitializeSimulation", baseline_value=min(bsk["setup_s"]),
            ratio=speedup(ours["setup"]["min"], min(bsk["setup_s"]))),
        row("first coupled frequency (measured from θ − θ_qs, ours)", f_ours, "Hz",
            baseline="Basilisk equivalent panel, measured from the hinge angle", baseline_value=bsk["f_measured_phi"],
            ratio=f_ours / bsk["f_measured_phi"],
            note=f"measured: ours {f_ours:.6g} Hz, Basilisk hinge angle {bsk['f_measured_phi']:.6g} Hz, hub angle "
                 f"{bsk['f_measured_theta']:.6g} Hz; ours f_system = {panel['f_predicted']:.6g} Hz (eigenvalue); "
                 f"panel m = {panel['mass']:.4g} kg, d = {panel['d']:.4g} m, "
                 f"I_c = {panel['I_c']:.4g} kg m², k = {panel['k']:.4g} N m/rad, c = {panel['c']:.3g} N m s/rad, "
                 f"hub mass {panel['m_hub']:.3g} kg; ratio = ours/Basilisk"),
    ]


def states_row(ours: dict, bsk: dict, cd: dict) -> dict:
    """Propagated states per second (issue 2 goal), against Basilisk or, without it, the central difference run."""
    K, t_prop = ours["K"], ours["propagate"]["min"]
    if "error" in bsk:
        base, base_rate = "central difference (paper), end to end", K / cd["min"]
    else:
        base, base_rate = f"Basilisk {bsk['basilisk_version']} ExecuteSimulation", K / min(bsk["execute_s"])
    return row("propagated states per second (N = 5, batch, ExactPropagator.run)", K / t_prop, "states/s",
               baseline=base, baseline_value=base_rate, ratio=(K / t_prop) / base_rate, goal=">= 1e6 states/s",
               goal_met=K / t_prop >= 1e6, note=f"min of {len(ours['propagate']['runs'])}, median "
                                                 f"{K / ours['propagate']['median']:.3g} states/s")


def peer_rows(ours: dict, cd: dict, ivp: dict) -> list[dict]:
    """Rows against the central difference method and solve_ivp."""
    t_full = ours["full"]["min"]
    rows = [row("batch run, end to end (simulate)", t_full, "s", baseline="central difference (paper), same Eq 20",
                baseline_value=cd["min"], ratio=speedup(t_full, cd["min"]),
                note=f"central difference max |Δθ|/max|θ| = {cd['error']:.2e} vs exact")]
    for method, timed in ivp.items():
        rows.append(row("batch run, end to end (simulate)", t_full, "s",
                        baseline=f"scipy solve_ivp {method}, rtol 1e-10, atol 1e-14, same model",
                        baseline_value=timed["min"], ratio=speedup(t_full, timed["min"]),
                        note=f"{len(timed['runs'])} run(s), {timed['nfev']} RHS evaluations; "
                             f"max |Δθ|/max|θ| = {timed['error']:.2e} vs exact"))
    return rows


def run(quick: bool) -> dict:
    """Every measurement of this module as result rows (see run_all.py)."""
    cfg = settings(quick)
    p = boom_params(cfg["duration"])
    ours = time_ours(p, cfg["repeats"])
    bsk = run_basilisk(ours, p, cfg["duration"], cfg["repeats"])
    cd = time_central_difference(p, ours, cfg["slow_repeats"])
    ivp = {m: time_solve_ivp(ours, m, 1 if m == "Radau" else cfg["slow_repeats"]) for m in cfg["ivp_methods"]}
    vec, loop, n = time_outputs(ours, cfg["repeats"])
    K = ours["K"]
    rows = basilisk_rows(ours, bsk, our_frequency(ours)) + peer_rows(ours, cd, ivp) + [
        states_row(ours, bsk, cd),
        row("batch run, end to end: steps per second (100 Hz output)", K / ours["full"]["min"], "steps/s",
            baseline="central difference (paper)", baseline_value=K / cd["min"],
            ratio=(K / ours["full"]["min"]) / (K / cd["min"])),
        row("vectorised outputs (CoupledModel.outputs over the run)", (K + 1) / vec["min"], "samples/s",
            baseline="one outputs() call per sample", baseline_value=n / loop["min"],
            ratio=((K + 1) / vec["min"]) / (n / loop["min"]),
            note=f"per-sample baseline over the first {n} samples"),
    ]
    return {"name": "propagation",
            "scenario": f"boom preset, sunrise at t = 0, {cfg['duration']:g} s at dt = {DT} s, output every step",
            "results": rows}


if __name__ == "__main__":
    json.dump(run("--quick" in sys.argv), sys.stdout, indent=1)
