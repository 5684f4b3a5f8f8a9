"""Basilisk peer of the boom scenario: hub + one hinged rigid panel, timed.

Run INSIDE the Basilisk venv (see :mod:`basilisk_env`); it must not import
thermal_attitude.  Usage::

    bsk-venv/bin/python bench/basilisk_peer.py '{"I_hub": 1250, ...}'

and it prints one JSON object (timings, the equivalent panel, the measured
frequency).  The module-level helpers (:func:`equivalent_panel`,
:func:`measured_frequency`) use only the standard library and numpy, so
bench_propagation imports them too.

Equivalent panel.  The boom (ρA, L, tip mass m_tip, root at R_sc from the hub
centre) is replaced by one rigid panel with the same mass m, the same static
moment S_1 = m d about the hinge and the same inertia about the hinge
I_h = I_c + m d², so the rigid-body inertia about the hub centre is the I_sc
of Eq 9.  Linearised about the undeformed state, with the hub angle θ, the
hinge angle φ and the hub's tangential translation eliminated through
conservation of linear momentum (m → μ = m m_hub/(m + m_hub)):

    T = ½ [θ̇ φ̇] [[a11, a12], [a12, a22]] [θ̇ φ̇]ᵀ,   V = ½ k φ²,
    a11 = I_hub + μ(R+d)² + I_c,  a12 = μ d(R+d) + I_c,  a22 = μ d² + I_c.

The free-free (H = 0) frequency is ω² = k a11/(a11 a22 − a12²), so the hinge
spring is k = ω_sys² I_eff with I_eff = a22 − a12²/a11, and c = 2 ζ ω_sys I_eff
gives the 1-DOF damping ratio ζ.
"""

from __future__ import annotations

import json
import math
import sys
import time

import numpy as np


def equivalent_panel(I_hub: float, R_sc: float, L: float, rhoA: float, m_tip: float, f_system: float,
                     zeta: float, m_hub: float) -> dict:
    """Rigid hinged panel with the boom's mass properties and first coupled frequency f_system (Hz)."""
    m = rhoA * L + m_tip
    S1 = rhoA * L**2 / 2.0 + m_tip * L  # static moment about the hinge
    I_hinge = rhoA * L**3 / 3.0 + m_tip * L**2
    d = S1 / m
    I_c = I_hinge - m * d * d
    mu = m * m_hub / (m + m_hub)
    a11 = I_hub + mu * (R_sc + d) ** 2 + I_c
    a12 = mu * d * (R_sc + d) + I_c
    a22 = mu * d * d + I_c
    I_eff = a22 - a12 * a12 / a11
    omega = 2.0 * math.pi * f_system
    return {
        "mass": m, "d": d, "I_c": I_c, "I_hinge": I_hinge, "I_total": a11, "I_eff": I_eff,
        "k": omega**2 * I_eff, "c": 2.0 * zeta * omega * I_eff, "m_hub": m_hub, "r_hinge": R_sc,
        "f_predicted": f_system,
    }


def measured_frequency(t: np.ndarray, y: np.ndarray) -> float:
    """Mean oscillation frequency (Hz) of y about its mean, from its first and last upward zero crossings."""
    y = np.asarray(y, dtype=float) - np.mean(y)
    up = np.flatnonzero((y[:-1] < 0.0) & (y[1:] >= 0.0))
    if up.size < 2:
        raise ValueError("fewer than two upward zero crossings: cannot measure a frequency")
    crossings = t[up] - y[up] * (t[up + 1] - t[up]) / (y[up + 1] - y[up])
    return (up.size - 1) / (crossings[-1] - crossings[0])


def build(panel: dict, I_hub: float, dt: float, hinge_torque: float):
    """Basilisk simulation: spacecraft hub + hinged panel rotating about b3, recorders at every step."""
    from Basilisk.architecture import messaging
    from Basilisk.simulation import hingedRigidBodyStateEffector, spacecraft
    from Basilisk.utilities import SimulationBaseClass, macros

    sim = SimulationBaseClass.SimBaseClass()
    sim.SetProgressBar(False)
    proc = sim.CreateNewProcess("dyn")
    proc.addTask(sim.CreateNewTask("dynTask", macros.sec2nano(dt)))

    sc = spacecraft.Spacecraft()
    sc.ModelTag = "hub"
    sc.hub.mHub = panel["m_hub"]
    sc.hub.r_BcB_B = [[0.0], [0.0], [0.0]]
    sc.hub.IHubPntBc_B = [[I_hub, 0.0, 0.0], [0.0, I_hub, 0.0], [0.0, 0.0, I_hub]]

    hrb = hingedRigidBodyStateEffector.HingedRigidBodyStateEffector()
    hrb.ModelTag = "panel"
    hrb.mass = panel["mass"]
    hrb.d = panel["d"]
    hrb.k = panel["k"]
    hrb.c = panel["c"]
    I_c = panel["I_c"]
    hrb.IPntS_S = [[1e-3 * I_c, 0.0, 0.0], [0.0, I_c, 0.0], [0.0, 0.0, I_c]]  # thin panel along s1
    hrb.r_HB_B = [[panel["r_hinge"]], [0.0], [0.0]]
    # s1 = -b1 (the panel extends along +b1 from the hinge), s2 = b3 (hinge axis), s3 = b2
    hrb.dcm_HB = [[-1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]]
    hrb.thetaInit = 0.0
    hrb.thetaDotInit = 0.0
    payload = messaging.ArrayMotorTorqueMsgPayload()
    payload.motorTorque = [hinge_torque]
    torque_msg = messaging.ArrayMotorTorqueMsg().write(payload)
    hrb.motorTorqueInMsg.subscribeTo(torque_msg)
    sc.addStateEffector(hrb)
    sim.AddModelToTask("dynTask", sc)
    sim.AddModelToTask("dynTask", hrb)

    rec_sc = sc.scStateOutMsg.recorder(macros.sec2nano(dt))
    rec_hrb = hrb.hingedRigidBodyOutMsg.recorder(macros.sec2nano(dt))
    sim.AddModelToTask("dynTask", rec_sc)
    sim.AddModelToTask("dynTask", rec_hrb)
    return sim, rec_sc, rec_hrb, torque_msg


def run_once(panel: dict, I_hub: float, dt: float, duration: float, hinge_torque: float) -> dict:
    """Build, initialise and run once; wall times of each phase and the recorded hub/hinge angles."""
    from Basilisk.utilities import macros

    t0 = time.perf_counter()
    sim, rec_sc, rec_hrb, _keep = build(panel, I_hub, dt, hinge_torque)
    sim.InitializeSimulation()
    t1 = time.perf_counter()
    sim.ConfigureStopTime(macros.sec2nano(duration))
    sim.ExecuteSimulation()
    t2 = time.perf_counter()
    t = rec_sc.times() * 1e-9
    sigma = np.asarray(rec_sc.sigma_BN)
    theta_hub = 4.0 * np.arctan(sigma[:, 2])  # rotation about b3 from MRPs
    phi = np.asarray(rec_hrb.theta)
    return {"setup_s": t1 - t0, "execute_s": t2 - t1, "t": t, "theta_hub": theta_hub, "phi": phi}


def main(argv: list[str]) -> int:
    """Entry point: argv[1] is a JSON object with the scenario; prints the JSON result."""
    from Basilisk import __version__ as bsk_version

    cfg = json.loads(argv[1])
    allowed = {"I_hub", "R_sc", "L", "rhoA", "m_tip", "f_system", "zeta", "m_hub", "dt", "duration",
               "hinge_torque", "repeats"}
    unknown = set(cfg) - allowed
    if unknown:
        raise ValueError(f"unknown keys {sorted(unknown)}")
    panel = equivalent_panel(cfg["I_hub"], cfg["R_sc"], cfg["L"], cfg["rhoA"], cfg["m_tip"], cfg["f_system"],
                             cfg["zeta"], cfg["m_hub"])
    runs = [run_once(panel, cfg["I_hub"], cfg["dt"], cfg["duration"], cfg["hinge_torque"])
            for _ in range(int(cfg["repeats"]))]
    last = runs[-1]
    steps = int(round(cfg["duration"] / cfg["dt"]))
    result = {
        "basilisk_version": bsk_version,
        "integrator": "RK4 (Basilisk default, fixed step = task rate)",
        "panel": panel,
        "steps": steps,
        "samples": int(last["t"].size),
        "execute_s": [r["execute_s"] for r in runs],
        "setup_s": [r["setup_s"] for r in runs],
        "f_measured_phi": measured_frequency(last["t"], last["phi"]),
        "f_measured_theta": measured_frequency(last["t"], last["theta_hub"]),
        "theta_hub_peak": float(np.max(np.abs(last["theta_hub"]))),
        "phi_peak": float(np.max(np.abs(last["phi"]))),
    }
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
