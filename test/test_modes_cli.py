"""``thermal-attitude modes``: the report's frequencies against the FE beam, its ζ against measured decay rates.

* Frequencies: fixed-base (hub held) and coupled (hub free) against the independent FE hub + Hermite beam
  (test/fe_reference.py); the tip's share of each fixed-base modal mass against the FE eigenvectors.
* Damping ratios of the coupled modes: each mode is started alone in the exact propagator (an eigenvector of
  the full first-order system, hub included, solved here) and its decay rate σ and damped frequency ω_d are
  measured from the propagated history; ζ = σ/√(ω_d² + σ²) must match the report's.
"""

import json
import math

import numpy as np
import pytest
from cli_util import run_here, run_process
from fe_reference import FEReference
from scipy.linalg import eig, eigh
from test_damping import decay_rate

from thermal_attitude.model import loader
from thermal_attitude.model.planar.presets import coupled_model
from thermal_attitude.model.planar.propagate import ExactPropagator

CONFIG = "config/boom.yaml"


def report(tmp_path, *args, config=CONFIG):
    out = tmp_path / "modes.json"
    done = run_here("modes", config, *args, "--json", out)
    assert done.returncode == 0, done.stderr
    assert "fixed-base modes" in done.stdout and "coupled modes" in done.stdout
    return json.loads(out.read_text())


def fe_of(p):
    return FEReference.build(I_hub=p["hub.I_hub"], R_sc=p["hub.R_sc"], L=p["appendage.L"], rhoA=p["appendage.rhoA"],
                             EI=p["appendage.EI"], m_tip=p["appendage.m_tip"], n_el=40)


@pytest.mark.parametrize("config", ["config/boom.yaml", "config/solar_panel.yaml"])
def test_frequencies_and_tip_share_against_fe(tmp_path, config):
    rep = report(tmp_path, "--set", "appendage.N_modes=10", config=config)
    p = loader.load_config(config, ["appendage.N_modes=10"])
    fe = fe_of(p)
    fixed = np.array([m["f_hz"] for m in rep["fixed_base"]]) * 2 * math.pi
    coupled = np.array([m["f_hz"] for m in rep["coupled"]]) * 2 * math.pi
    # light damping: |λ| is the undamped frequency to O(ζ²) = 1e-6 for the coupled modes (modal ζ on M_qq)
    np.testing.assert_allclose(fixed[:3], fe.fixed_base_frequencies()[:3], rtol=3e-6)
    np.testing.assert_allclose(fixed[0], fe.fixed_base_frequencies()[0], rtol=1e-8)
    np.testing.assert_allclose(coupled[:3], fe.system_frequencies()[:3], rtol=3e-6)
    lam, Phi = eigh(fe.K[1:, 1:], fe.M[1:, 1:])
    share = p["appendage.m_tip"] * Phi[fe.tip - 1, :3] ** 2
    np.testing.assert_allclose([m["tip_mass_share"] for m in rep["fixed_base"][:3]], share, atol=1e-6)
    assert all(m["appendage"] == "appendage" and m["shares"] == {"appendage": pytest.approx(1.0, abs=1e-12)}
               for m in rep["coupled"])
    assert {m["zeta"] for m in rep["fixed_base"]} == {0.001}  # modal: every mode at the ζ typed


def coupled_decay(p):
    """ζ of each coupled mode, measured from the propagated free decay of that mode alone."""
    model = coupled_model(p)
    n = model.n_dof
    Minv = np.linalg.inv(model.M)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ model.K, -Minv @ model.C]])
    lam, vec = eig(A)
    zetas = []
    for k in np.argsort(np.abs(lam)):
        if lam[k].imag <= 1e-9:
            continue
        X0, Xd0 = np.real(vec[:n, k]), np.real(vec[n:, k])
        z0 = np.zeros(model.n_state)
        z0[:n], z0[n : 2 * n] = X0, model.M @ Xd0  # P = M Ẋ (no heating)
        period = 2 * math.pi / lam[k].imag
        prop = ExactPropagator(model, period / 200)
        Z = prop.run(z0, np.zeros((30 * 200, 2)))
        t = np.arange(Z.shape[0]) * prop.dt
        j = np.argmax(np.abs(X0))
        y = Z[:, j] * np.sign(X0[j])
        sigma = decay_rate(t, y)
        i = np.flatnonzero((y[:-1] < 0) & (y[1:] >= 0))  # upward zero crossings, linearly interpolated
        crossings = t[i] - y[i] * (t[i + 1] - t[i]) / (y[i + 1] - y[i])
        omega_d = 2 * math.pi * (len(crossings) - 1) / (crossings[-1] - crossings[0])
        zetas.append(sigma / math.hypot(omega_d, sigma))
    return np.array(zetas)


@pytest.mark.parametrize("damping", ["modal", "distributed"])
def test_coupled_zeta_against_decay(tmp_path, damping):
    sets = ["appendage.zeta_modes=[0.01, 0.02, 0.005, 0.015, 0.008]", f"appendage.damping={damping}"]
    rep = report(tmp_path, *[a for s in sets for a in ("--set", s)])
    measured = coupled_decay(loader.load_config(CONFIG, sets))
    reported = np.array([m["zeta"] for m in rep["coupled"]])
    np.testing.assert_allclose(reported, measured, rtol=1e-4)
    if damping == "distributed":  # the boom's first mode is damped at a tenth of the ratio typed
        assert rep["fixed_base"][0]["zeta"] < 0.1 * 0.01 and reported[0] < 0.1 * 0.01


def test_spacecraft_report(tmp_path):
    """The boom on a 3-axis hub: both bending directions; the in-plane modes are the planar ones (J_zz = I_hub)."""
    rep = report(tmp_path, config="config/boom_3axis.yaml")
    planar = report(tmp_path)
    assert [m["direction"] for m in rep["fixed_base"]] == ["b1"] * 5 + ["b2"] * 5
    assert all(m["appendage"] == "boom" for m in rep["coupled"]) and len(rep["coupled"]) == 10
    f3 = np.array([m["f_hz"] for m in rep["coupled"]])
    for m in planar["coupled"]:
        assert np.min(np.abs(f3 - m["f_hz"])) < 1e-9 * m["f_hz"]
    two = report(tmp_path, config="config/two_wing.yaml")
    assert {m["appendage"] for m in two["coupled"]} == {"wing_pos+wing_neg"}  # equal wings share every mode


@pytest.mark.parametrize("args", [
    ["--set", "appendage.zeta_modes=[0.01]"],
    ["--set", "appendage.damping=rayleigh"],
    ["--set", "appendage.zeta=nan"],
    ["--json", "/no/such/dir/modes.json"],
])
def test_bad_input_is_one_line(args):
    done = run_here("modes", CONFIG, *args)
    assert done.returncode == 2 and done.stderr.count("\n") == 1 and done.stdout == ""


def test_bad_input_from_a_real_process(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("plant:\n  ros__parameters:\n    appendage: {zeta: [1, 2\n")
    done = run_process("modes", bad)
    assert done.returncode == 2 and done.stderr.count("\n") == 1 and "Traceback" not in done.stderr
