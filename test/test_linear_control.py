"""python-control (the optional dependency): the control.StateSpace export and the PD + notch example."""

import importlib.util
import math
import sys

import control  # noqa: F401  (pinned in requirements.txt: a missing package fails here, never skips)
import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy import signal

from procs import REPO_ROOT
from thermal_attitude.model import params as P
from thermal_attitude.model.linear import linearize, to_control
from thermal_attitude.model.planar.presets import PRESETS


def load_example():
    """docs/examples/pd_notch.py as a module (registered first: its dataclass looks itself up in sys.modules)."""
    if "pd_notch" not in sys.modules:
        spec = importlib.util.spec_from_file_location("pd_notch", REPO_ROOT / "docs" / "examples" / "pd_notch.py")
        sys.modules["pd_notch"] = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(sys.modules["pd_notch"])
    return sys.modules["pd_notch"]


def boom(**overrides):
    return P.validate({k.replace("__", "."): v for k, v in overrides.items()}, base=P.validate(PRESETS["boom"]))


def test_control_state_space_has_the_names_and_matrices():
    lin = linearize(boom())
    sys_c, sys_d = to_control(lin), to_control(lin, discrete=True)
    assert sys_c.input_labels == ["S", "u"] and sys_c.output_labels == list(lin.outputs)
    assert sys_c.state_labels == list(lin.states)
    assert sys_c.isctime() and sys_d.dt == lin.dt
    assert_allclose(sys_c.A, lin.A, rtol=0, atol=0)
    assert_allclose(sys_d.B, lin.Bd, rtol=0, atol=0)


def test_control_state_space_of_the_3_axis_engine():
    from thermal_attitude.model.linear import linearize_spacecraft
    from thermal_attitude.model.spacecraft import config as SC

    lin = linearize_spacecraft(SC.load_yaml(REPO_ROOT / "config" / "wings_and_boom.yaml")[1])
    sys_c = to_control(lin)
    assert sys_c.input_labels == ["S", "u_x", "u_y", "u_z"]
    assert "mag_boom_tip_y" in sys_c.output_labels and "phi_z" in sys_c.output_labels  # python-control forbids "."
    f = 0.37
    G = sys_c["wing_pos_tip_z", "u_x"](2j * math.pi * f)
    assert G == pytest.approx(lin.frequency_response("u_x", "wing_pos.tip_z", [f])[0], rel=1e-9)


def test_quasistatic_attitude_per_unit_flux_is_eq16():
    """S → θ at a frequency far below the thermal corner: θ_ss/S = g c_M (dΔT_ss/dS)/I_sc, g of Eq 16."""
    p = boom()
    lin = linearize(p)
    R, L, rhoA, EI, m = (p[k] for k in ("hub.R_sc", "appendage.L", "appendage.rhoA", "appendage.EI",
                                         "appendage.m_tip"))
    g = (rhoA * (R * L**3 / 3 + L**4 / 4) + m * (R * L**2 + L**3)) / (2 * EI)
    M_T_per_S = lin.y_op[lin.outputs.index("M_T")] / lin.u_op[0]
    G = to_control(lin)["theta", "S"](1e-7j)
    assert G.real == pytest.approx(g * M_T_per_S / lin.I_sc, rel=1e-6)


def closed_loop_lti(lin, ctrl, S):
    """θ_k of the exported discrete plant with u_k = −ctrl(θ_k, θ̇_k), as one LTI system driven by S_k (dlsim)."""
    Ac, Bc, Cc, Dc = (np.asarray(m, dtype=float) for m in (ctrl.A, ctrl.B, ctrl.C, ctrl.D))
    rows = [lin.outputs.index("theta"), lin.outputs.index("theta_dot")]
    Ce, De = lin.C[rows], lin.D[rows]
    assert np.all(De[:, 1] == 0.0)  # no torque feedthrough to the sensors: no algebraic loop
    Bs, Bu = lin.Bd[:, [0]], lin.Bd[:, [1]]
    A = np.block([[lin.Ad - Bu @ Dc @ Ce, -Bu @ Cc], [Bc @ Ce, Ac]])
    B = np.vstack((Bs - Bu @ Dc @ De[:, [0]], Bc @ De[:, [0]]))
    C = np.hstack((Ce[[0]], np.zeros((1, Ac.shape[0]))))
    _, y, _ = signal.dlsim((A, B, C, De[[0], [0]].reshape(1, 1), lin.dt), S[:, None])
    return y[:, 0]


def reported_table(text):
    """{(controller, scenario): (peak, rms)} from the example's printed table."""
    table = {}
    for line in text.splitlines():
        *label, scenario, peak, rms = line.split()
        if scenario in ("sunrise", "orbit"):
            table[(" ".join(label), scenario)] = (float(peak), float(rms))
    return table


@pytest.mark.slow
def test_example_reports_the_pointing_errors_of_the_closed_loop_lti_of_the_export(capsys):
    """The example closes the loop by stepping the Plant; the same loop as one discrete LTI system from the
    exported (Ad, Bd, C, D) gives the numbers it prints (the boom's ΔT_ss ∝ S, so the export is exact)."""
    ex = load_example()
    assert ex.main([str(REPO_ROOT / "config" / "boom.yaml"), "--set", "sim.dt=0.2", "--sunrise-duration", "300"]) == 0
    table = reported_table(capsys.readouterr().out)
    assert len(table) == 6
    p = boom(sim__dt=0.2)
    lin = linearize(p)
    controllers = {"PD": ex.design(p, with_notch=False), "PD + notch": ex.design(p, with_notch=True)}
    for (label, scenario), (peak, rms) in table.items():
        flux, duration = ex.scenarios(p, 300.0)[scenario]
        t = np.arange(int(round(duration / lin.dt)) + 1) * lin.dt
        if label == "none":
            _, y, _ = signal.dlsim((lin.Ad, lin.Bd, lin.C, lin.D, lin.dt), np.column_stack((flux(t), 0 * t)))
            theta = y[:, lin.outputs.index("theta")]
        else:
            theta = closed_loop_lti(lin, controllers[label].controller, flux(t))
        assert peak == pytest.approx(np.max(np.abs(theta)), rel=1e-8), (label, scenario)  # printed to 10 digits
        assert rms == pytest.approx(np.sqrt(np.mean(theta**2)), rel=1e-8), (label, scenario)
    for scenario in ("sunrise", "orbit"):  # control cuts the thermal pointing error; the notch changes it
        assert table[("PD", scenario)][0] < 0.5 * table[("none", scenario)][0]
        assert table[("PD + notch", scenario)][1] != pytest.approx(table[("PD", scenario)][1], rel=1e-3)
    for d in controllers.values():
        assert d.closed_loop_radius < 1.0


def test_notch_removes_the_controller_gain_at_the_mode():
    """Tustin prewarped at the notch: the discrete notch's gain there is ζ_z/ζ_p = 0.04 of the plain PD's."""
    ex = load_example()
    p = boom(sim__dt=0.05)
    lin = linearize(p)
    plain, notched = ex.design(p, with_notch=False), ex.design(p, with_notch=True)
    z = np.exp(2j * math.pi * lin.f_system[0] * lin.dt)
    ratio = np.abs(notched.controller(z)) / np.abs(plain.controller(z))
    assert_allclose(ratio, 0.02 / 0.5, rtol=1e-9)
    far = np.exp(2j * math.pi * lin.f_system[0] * 0.01 * lin.dt)
    assert_allclose(np.abs(notched.controller(far)) / np.abs(plain.controller(far)), 1.0, rtol=1e-3)
