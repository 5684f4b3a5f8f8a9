"""Basilisk peer of the two-wing spacecraft: hub + two hinged rigid panels on ±B2, a rigid slew about B1, timed.

Run INSIDE the Basilisk venv (see :mod:`basilisk_env`); it must not import thermal_attitude.  Usage::

    bsk-venv/bin/python bench/basilisk_two_panel.py '{"J_hub": [...9...], "L": 7.5, ...}'

and it prints one JSON object: timings, the equivalent panels, the frequency measured from the hub rate.

Each wing (ρA, L, root at R from the hub centre on ±B2, bending along B3) becomes one rigid panel hinged about
±B1 with the wing's mass, static moment and inertia about the hinge (:func:`basilisk_peer.equivalent_panel`).
A slew about B1 excites the antisymmetric motion, in which the two panels share the hub's inertia J_11: each
sees a hub of J_11/2, so the hinge springs are tuned with I_hub = J_11/2 to the coupled frequency ``f_system``.
A torque ``slew_torque`` about B1 acts on the hub for ``slew_time`` seconds (Basilisk's extForceTorque), then
the spacecraft moves freely; the frequency of the hub rate ω_1 after the slew is the measured one.
"""

from __future__ import annotations

import json
import sys
import time

import numpy as np
from basilisk_peer import equivalent_panel, measured_frequency

HINGE_FRAMES = {
    # rows are the hinge-frame axes in B: h1 points from the panel towards the hinge, h2 is the hinge axis
    +1: [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]],
    -1: [[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]],
}


def build(cfg: dict, panel: dict):
    """Spacecraft hub, two hinged panels, an external torque on the hub, recorders at every step."""
    from Basilisk.simulation import extForceTorque, hingedRigidBodyStateEffector, spacecraft
    from Basilisk.utilities import SimulationBaseClass, macros

    dt = cfg["dt"]
    sim = SimulationBaseClass.SimBaseClass()
    sim.SetProgressBar(False)
    proc = sim.CreateNewProcess("dyn")
    proc.addTask(sim.CreateNewTask("dynTask", macros.sec2nano(dt)))
    sc = spacecraft.Spacecraft()
    sc.ModelTag = "hub"
    sc.hub.mHub = cfg["m_hub"]
    sc.hub.r_BcB_B = [[0.0], [0.0], [0.0]]
    J = np.asarray(cfg["J_hub"], dtype=float).reshape(3, 3)
    sc.hub.IHubPntBc_B = J.tolist()
    panels = []
    for side in (+1, -1):
        hrb = hingedRigidBodyStateEffector.HingedRigidBodyStateEffector()
        hrb.ModelTag = f"panel{side:+d}"
        hrb.mass, hrb.d, hrb.k, hrb.c = panel["mass"], panel["d"], panel["k"], panel["c"]
        I_c = panel["I_c"]
        hrb.IPntS_S = [[1e-3 * I_c, 0.0, 0.0], [0.0, I_c, 0.0], [0.0, 0.0, I_c]]
        hrb.r_HB_B = [[0.0], [side * cfg["R"]], [0.0]]
        hrb.dcm_HB = HINGE_FRAMES[side]
        hrb.thetaInit = 0.0
        hrb.thetaDotInit = 0.0
        sc.addStateEffector(hrb)
        sim.AddModelToTask("dynTask", hrb)
        panels.append(hrb)
    ext = extForceTorque.ExtForceTorque()
    ext.ModelTag = "slew"
    ext.extTorquePntB_B = [[cfg["slew_torque"]], [0.0], [0.0]]
    sc.addDynamicEffector(ext)
    sim.AddModelToTask("dynTask", sc)
    sim.AddModelToTask("dynTask", ext)
    rec_sc = sc.scStateOutMsg.recorder(macros.sec2nano(dt))
    rec_panels = [p.hingedRigidBodyOutMsg.recorder(macros.sec2nano(dt)) for p in panels]
    for rec in (rec_sc, *rec_panels):
        sim.AddModelToTask("dynTask", rec)
    return sim, ext, rec_sc, rec_panels, panels


def run_once(cfg: dict, panel: dict) -> dict:
    """Build, initialise, slew, coast; wall times of each phase and the recorded hub rate and hinge angles."""
    from Basilisk.utilities import macros

    t0 = time.perf_counter()
    sim, ext, rec_sc, rec_panels, _keep = build(cfg, panel)
    sim.InitializeSimulation()
    t1 = time.perf_counter()
    sim.ConfigureStopTime(macros.sec2nano(cfg["slew_time"]))
    sim.ExecuteSimulation()
    ext.extTorquePntB_B = [[0.0], [0.0], [0.0]]
    sim.ConfigureStopTime(macros.sec2nano(cfg["duration"]))
    sim.ExecuteSimulation()
    t2 = time.perf_counter()
    return {"setup_s": t1 - t0, "execute_s": t2 - t1, "t": rec_sc.times() * 1e-9,
            "omega": np.asarray(rec_sc.omega_BN_B), "phi": [np.asarray(r.theta) for r in rec_panels]}


def main(argv: list[str]) -> int:
    """Entry point: argv[1] is a JSON object with the scenario; prints the JSON result."""
    from Basilisk import __version__ as bsk_version

    cfg = json.loads(argv[1])
    allowed = {"J_hub", "R", "L", "rhoA", "f_system", "zeta", "m_hub", "dt", "duration", "slew_torque",
               "slew_time", "repeats"}
    unknown = set(cfg) - allowed
    if unknown:
        raise ValueError(f"unknown keys {sorted(unknown)}")
    J11 = float(np.asarray(cfg["J_hub"]).reshape(3, 3)[0, 0])
    panel = equivalent_panel(0.5 * J11, cfg["R"], cfg["L"], cfg["rhoA"], 0.0, cfg["f_system"], cfg["zeta"],
                             cfg["m_hub"])
    runs = [run_once(cfg, panel) for _ in range(int(cfg["repeats"]))]
    last = runs[-1]
    free = last["t"] >= cfg["slew_time"] + 1.0
    result = {
        "basilisk_version": bsk_version,
        "integrator": "RK4 (Basilisk default, fixed step = task rate)",
        "panel": panel,
        "steps": int(round(cfg["duration"] / cfg["dt"])),
        "samples": int(last["t"].size),
        "execute_s": [r["execute_s"] for r in runs],
        "setup_s": [r["setup_s"] for r in runs],
        "f_measured_omega1": measured_frequency(last["t"][free], last["omega"][free, 0]),
        "f_measured_phi": measured_frequency(last["t"][free], last["phi"][0][free]),
        "omega1_mean": float(np.mean(last["omega"][free, 0])),
        "omega1_ptp": float(np.ptp(last["omega"][free, 0])),
        "phi_antisymmetry": float(np.max(np.abs(last["phi"][0] + last["phi"][1]))
                                  / max(np.max(np.abs(last["phi"][0])), 1e-300)),
    }
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
