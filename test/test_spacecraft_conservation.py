"""Check 3: torque-free tumbling with ζ = 0 and no heat conserves |H| in N and the mechanical energy over 600 s.

wings_and_boom.yaml (two canted wings and a two-direction boom, 5 modes each, full inertia coupling) starts at
ω0 = (0.01, 0.02, 0.005) rad/s with its appendages at rest in B, so the tumble itself excites them.
H_N = C(q) H_B and E = ½ Vᵀ𝕄V + ½ qᵀKq are evaluated from the recorded states.

What this proves, and what it does not:
* |H| is held by the rotation split by construction, so the |H_N| check guards that bookkeeping (a step that
  drops or double-counts a momentum term breaks it), not the physics of the coupling;
* the direction of H_N in N is not held by construction: it checks the attitude integration (second order);
* E is evaluated with the dynamics' own mass and stiffness matrices: it proves that the integrator conserves
  the model's energy, not that the matrices are the right ones.  Those are checked against formulations that
  share none of them: the planar limit against the paper's engine (test_spacecraft_planar::test_planar_limit)
  and a tumbling run against an independent nonlinear solve_ivp reference (test_spacecraft_crosscheck).
"""

import numpy as np
import pytest

from thermal_attitude.model.spacecraft import build_model, columns, config
from thermal_attitude.model.spacecraft.stepper import Stepper


@pytest.mark.slow
def test_torque_free_tumble_keeps_the_models_own_momentum_and_energy():
    _, p = config.load_yaml("config/wings_and_boom.yaml")
    values = {"initial.omega": [0.01, 0.02, 0.005], "sun.mode": "dark",
              **{f"appendages.{n}.zeta": 0.0 for n in p["appendages.names"]}}
    p = config.validate(values, base=p)
    model = build_model(p)
    K, dt = 60000, 0.01
    stepper = Stepper(model, dt, p["sun.S0"], False)
    z, q = model.initial_state(p["initial.omega"]), np.array(p["initial.quaternion"])
    rec = (np.empty((K + 1, model.n_state)), np.empty((K + 1, 4)), np.empty((K + 1, model.n_input)),
           np.empty((K + 1, len(model.appendages))))
    stepper.advance(z, q, K, np.zeros(1), np.array([[0.6, 0.0, 0.8]]), np.zeros((1, 3)), rec)
    Z, Q, W, S = rec
    out = columns(model, np.arange(K + 1) * dt, Z, Q, W, S)
    H_N = np.column_stack([out[c] for c in ("Hx", "Hy", "Hz")])
    norm = np.linalg.norm(H_N, axis=1)
    assert np.max(np.abs(norm - norm[0])) / norm[0] <= 1e-9
    # the direction of H_N is held by the attitude integration (second order): a looser check of the quaternion
    assert np.max(np.linalg.norm(H_N - H_N[0], axis=1)) / norm[0] <= 1e-6
    E = model.mechanical_energy(Z, W)
    assert np.max(np.abs(E - E[0])) / E[0] <= 1e-8
    # the appendages flex: their momentum departs from that of rigid appendages turning at ω
    omega = np.column_stack([out[c] for c in ("wx", "wy", "wz")])
    h_app = sum(np.column_stack([out[f"{n}.h{c}"] for c in "xyz"]) for n in p["appendages.names"])
    flex = h_app - omega @ (model.J_sc - model.J_hub).T
    assert np.max(np.linalg.norm(flex, axis=1)) > 1e-4 * norm[0]
    # and the hub plus appendage momenta add up to H
    total_B = omega @ model.J_hub.T + h_app
    assert np.max(np.abs(np.linalg.norm(total_B, axis=1) - norm)) <= 1e-12 * norm[0]
    assert np.max(2.0 * np.arccos(np.clip(np.abs(out["qw"]), 0.0, 1.0))) > 3.0  # it tumbled
