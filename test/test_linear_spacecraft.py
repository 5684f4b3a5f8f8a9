"""The 3-axis export: it reduces to the planar one, its incidence Jacobians, and it follows the nonlinear engine."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy import signal

from procs import REPO_ROOT
from thermal_attitude.cli import main
from thermal_attitude.model import params as P
from thermal_attitude.model.linear import linearize, linearize_spacecraft
from thermal_attitude.model.spacecraft import config as SC
from thermal_attitude.model.spacecraft.incidence import dcm
from thermal_attitude.model.spacecraft.plant import build_model

CONFIG = REPO_ROOT / "config"
PAIRS = [("S", "phi_z", "S", "theta"), ("S", "wz", "S", "theta_dot"), ("S", "Tz", "S", "T_TID"),
         ("S", "boom.tip_y", "S", "tip"), ("S", "boom.dT_1", "S", "dT"), ("u_z", "phi_z", "u", "theta"),
         ("u_z", "wz", "u", "theta_dot"), ("u_z", "Tz", "u", "T_TID"), ("u_z", "boom.tip_y", "u", "tip")]


def spacecraft(name, **overrides):
    _, p = SC.load_yaml(CONFIG / f"{name}.yaml")
    return SC.validate(overrides, base=p)


def test_one_appendage_at_rest_reduces_to_the_planar_export():
    """boom_3axis.yaml is boom.yaml on a 3-axis hub with the sun fixed in B: every planar channel reappears."""
    lin3 = linearize_spacecraft(spacecraft("boom_3axis"))
    lin2 = linearize(P.load_yaml(CONFIG / "boom.yaml")[1])
    assert lin3.inertia[2, 2] == pytest.approx(lin2.I_sc, rel=1e-14)
    f = np.concatenate((np.geomspace(1e-4, 30.0, 60), lin2.f_system * 1.0005, lin2.f_fixed_base * 0.9995))
    for inp3, out3, inp2, out2 in PAIRS:
        G3 = lin3.frequency_response(inp3, out3, f)
        G2 = lin2.frequency_response(inp2, out2, f)
        assert_allclose(G3, G2, rtol=1e-9, atol=1e-12 * np.max(np.abs(G2)), err_msg=f"{inp3}->{out3}")
        i3, i2 = lin3.outputs.index(out3), lin2.outputs.index(out2)
        assert lin3.y_op[i3] == pytest.approx(lin2.y_op[i2], rel=1e-12, abs=1e-18)
    for out in ("phi_x", "phi_y", "wx", "wy", "Tx", "Ty", "boom.tip_z", "boom.dT_2"):  # the flux stays in-plane
        assert np.max(np.abs(lin3.frequency_response("S", out, f))) == 0.0, out
    poles3 = np.linalg.eigvals(lin3.A)
    scale = np.max(np.abs(poles3))
    for s in np.linalg.eigvals(lin2.A):
        assert np.min(np.abs(poles3 - s)) < 1e-9 * scale
    assert_allclose(lin3.f_fixed_base, lin2.f_fixed_base, rtol=1e-14)


def test_linearize_command_exports_a_3_axis_config(tmp_path, capsys):
    out = tmp_path / "two_wing.npz"
    assert main(["linearize", str(CONFIG / "two_wing.yaml"), "--set", "sim.dt=0.05", "--out", str(out)]) == 0
    assert "inputs S, u_x, u_y, u_z" in capsys.readouterr().out
    lin = linearize_spacecraft(spacecraft("two_wing", **{"sim.dt": 0.05}))
    with np.load(out) as d:
        for k in ("A", "B", "C", "D", "Ad", "Bd", "x_op", "y_op", "inertia"):
            assert_allclose(d[k], getattr(lin, k), rtol=0, atol=0, err_msg=k)
        assert list(d["outputs"]) == list(lin.outputs) and list(d["states"]) == list(lin.states)
        assert float(d["dt"]) == 0.05
    for name in ("phi_x", "phi_y", "phi_z", "wx", "wy", "wz", "Tx", "Ty", "Tz", "wing_pos.tip_z", "wing_neg.tip_x"):
        assert name in lin.outputs


def test_torque_changes_the_inertial_momentum_as_its_integral():
    """Euler at rest: dH/dt = u, so u_k → H_k is 1/s exactly, in every direction and for any spacecraft."""
    lin = linearize_spacecraft(spacecraft("two_wing"))
    f = np.array([1e-3, 0.1, 3.0])
    for k, ax in enumerate("xyz"):
        for j, bx in enumerate("xyz"):
            G = lin.frequency_response(f"u_{bx}", f"H{ax}", f)
            expected = (1.0 if j == k else 0.0) / (2j * math.pi * f)
            assert_allclose(G, expected, rtol=1e-9, atol=1e-12 * np.max(np.abs(1 / f))), (ax, bx)


def rotation(phi):
    """C(δq) of the quaternion (cos |φ|/2, sin |φ|/2 φ/|φ|)."""
    angle = np.linalg.norm(phi)
    axis = phi / angle
    return dcm(np.concatenate(([math.cos(angle / 2)], math.sin(angle / 2) * axis)))


@pytest.mark.parametrize("name", ["two_wing", "wings_and_boom"])
def test_flux_and_attitude_columns_are_derivatives_of_the_engines_incidence(name):
    """∂ΔT_target/∂S and ∂ΔT_target/∂φ (inertial sun, oblique) against central differences of the engine's
    own incidence law (ThermalTable.targets, compiled, sharing no code with the export's Jacobians)."""
    sun = np.array([0.3, 0.8, -0.52])
    p = spacecraft(name, **{"sun.frame": "inertial", "sun.direction": list(sun / np.linalg.norm(sun)),
                            "initial.quaternion": [math.cos(0.2), 0.0, math.sin(0.2), 0.0]})
    lin = linearize_spacecraft(p, S_op=1000.0)
    model = build_model(p)
    s_N = np.asarray(p["sun.direction"])
    C0 = dcm(np.asarray(p["initial.quaternion"]))
    dT_rows = [lin.states.index(n) for n in lin.states if ".dT" in n]
    tau = np.array([-1.0 / lin.A[i, i] for i in dT_rows])  # τ dΔT/dt = ΔT_target − ΔT

    def targets(phi, S):
        s_B = (C0 @ rotation(phi)).T @ s_N if np.any(phi) else C0.T @ s_N
        return model.table.targets(s_B, 1.0, S)[0]

    h = 1e-5
    dS = (targets(np.zeros(3), 1000.0 + h * 1000) - targets(np.zeros(3), 1000.0 - h * 1000)) / (2 * h * 1000)
    assert_allclose(lin.B[dT_rows, 0] * tau, dS, rtol=1e-7, atol=1e-12)
    phi_cols = [lin.states.index(f"phi_{ax}") for ax in "xyz"]
    for k, col in enumerate(phi_cols):
        e = np.eye(3)[k] * h
        d_phi = (targets(e, 1000.0) - targets(-e, 1000.0)) / (2 * h)
        assert_allclose(lin.A[dT_rows, col] * tau, d_phi, rtol=1e-6, atol=1e-9 * np.max(np.abs(d_phi)))
    assert np.max(np.abs(lin.A[np.ix_(dT_rows, phi_cols)])) > 0  # the oblique sun does couple the attitude in


def test_body_fixed_sun_discrete_pair_is_the_engines_linear_sub_flow():
    p = spacecraft("two_wing", **{"sun.frame": "body"})
    lin = linearize_spacecraft(p)
    Phi, Gamma, Phi_phi, Gamma_phi = build_model(p).discretise(lin.dt)
    n = Phi.shape[0]
    assert_allclose(lin.Ad[:n, :n], Phi, atol=1e-13)
    assert_allclose(lin.Ad[n:, :n], Phi_phi, atol=1e-13)


def rotation_vector(Q):
    """φ with q = (cos |φ|/2, sin |φ|/2 φ/|φ|), row-wise (scalar first)."""
    qv = Q[:, 1:]
    s = np.linalg.norm(qv, axis=1)
    angle = 2 * np.arctan2(s, Q[:, 0])
    return qv * np.where(s > 0, angle / np.where(s > 0, s, 1.0), 2.0)[:, None]


def torque_pulses(eps):
    """A torque history about an oblique axis: on for 10 s, reversed for 5 s, then off (N m, B)."""
    axis = np.array([0.6, -0.3, 0.74]) / np.linalg.norm([0.6, -0.3, 0.74])
    return lambda t: eps * np.outer(np.where(t < 10, 1.0, np.where(t < 15, -1.0, 0.0)), axis)


def test_follows_the_nonlinear_engine_to_first_order():
    """In the dark, torque pulses on the asymmetric wings + boom spacecraft: the export's response and the
    nonlinear engine's (ω × H, quaternion kinematics) differ at second order, so quartering the torque
    quarters their gap relative to each vector's scale."""
    from thermal_attitude.model.spacecraft import simulate

    p = spacecraft("wings_and_boom", **{"sun.mode": "dark", "sim.dt": 0.05})
    lin = linearize_spacecraft(p, S_op=0.0)
    t = np.arange(801) * lin.dt
    vectors = {v: [f"{v}{ax}" for ax in "xyz"] for v in ("w", "T", "H")}
    vectors |= {f"{a}.tip": [f"{a}.tip_{ax}" for ax in "xyz"] for a in p["appendages.names"]}
    gaps = []
    for eps in (0.2, 0.05):
        out = simulate(p, duration=40.0, torque=torque_pulses(eps))
        _, y, _ = signal.dlsim((lin.Ad, lin.Bd, lin.C, lin.D, lin.dt), np.column_stack((0 * t, torque_pulses(eps)(t))))
        ref = {v: np.column_stack([out[c] for c in cols]) for v, cols in vectors.items()}
        ref["phi"] = rotation_vector(np.column_stack([out[c] for c in ("qw", "qx", "qy", "qz")]))
        mine = {v: y[:, [lin.outputs.index(c) for c in cols]] for v, cols in vectors.items()}
        mine["phi"] = y[:, [lin.outputs.index(f"phi_{ax}") for ax in "xyz"]]
        gaps.append({v: np.max(np.abs(mine[v] - ref[v])) / np.max(np.abs(ref[v])) for v in ref})
    for v in gaps[0]:
        assert gaps[0][v] < 1e-2, v
        assert gaps[1][v] == pytest.approx(gaps[0][v] / 4, rel=0.2), v
