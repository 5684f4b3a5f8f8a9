"""``sweep`` with a 3-axis config: the spacecraft metrics, checked against values computed here from batch runs."""

from __future__ import annotations

import math

import numpy as np
import pyarrow.parquet as pq
import pytest
from scipy.integrate import trapezoid
from scipy.spatial.transform import Rotation

from thermal_attitude import cli
from thermal_attitude.model import spacecraft
from thermal_attitude.studies import sweep as S
from thermal_attitude.studies.metrics import SETTLED_TAUS, SPACECRAFT_METRICS, pointing_error, spacecraft_metrics

CONFIG = "config/two_wing.yaml"
DURATION = 25.0  # past 10 tau (tau = 2.05 s for these wings)
TILT = {"initial.omega": [0.002, -0.001, 0.003]}  # a tumble, so that every axis moves


def _params(**values):
    return spacecraft.validate({**TILT, **values}, base=spacecraft.load_yaml(CONFIG)[1])


def _expected(p: dict) -> dict:
    """The metrics written out independently: scipy's rotations, numpy norms, scipy's trapezoid."""
    out = spacecraft.simulate(p, duration=DURATION)
    t = out["t"]
    R = Rotation.from_quat(np.column_stack([out["qx"], out["qy"], out["qz"], out["qw"]]))  # scalar last
    phi = np.degrees((R[0].inv() * R).magnitude())
    tau = max(spacecraft.build_model(p).tau)
    w = t >= SETTLED_TAUS * tau
    exp = {"dt_s": p["sim.dt"], "tau_max_s": tau, "pointing_peak_deg": phi.max(),
           "pointing_settled_deg": trapezoid(phi[w], t[w]) / (t[w][-1] - t[w][0])}
    for a in "xyz":
        exp[f"T{a}_peak_Nm"] = max(abs(out[f"T{a}"].max()), abs(out[f"T{a}"].min()))
    for n in p["appendages.names"]:
        exp[f"{n}.tip_peak_m"] = max(math.sqrt(x * x + y * y + z * z) for x, y, z in
                                     zip(out[f"{n}.tip_x"], out[f"{n}.tip_y"], out[f"{n}.tip_z"], strict=True))
    return out, exp


def _close(got: dict, exp: dict, rtol=1e-9):
    assert sorted(got) == sorted(exp)
    for k, v in exp.items():
        assert got[k] == pytest.approx(v, rel=rtol, abs=1e-15), k


def test_metrics_equal_the_independent_values():
    p = _params()
    out, exp = _expected(p)
    got = spacecraft_metrics(spacecraft.build_model(p).tau, p["appendages.names"], out)
    _close(got, exp)
    assert got["pointing_peak_deg"] > 0.1 and all(got[f"T{a}_peak_Nm"] > 0 for a in "xyz")
    assert got["wing_pos.tip_peak_m"] > 1e-4  # the wings bent under the sun
    documented = [k for k in SPACECRAFT_METRICS if not k.startswith("<name>")]
    assert list(got) == documented + [f"{n}.tip_peak_m" for n in p["appendages.names"]], "the documented keys, in order"


def test_pointing_error_is_the_rotation_angle_either_sign():
    q0 = Rotation.from_rotvec([0.3, -0.2, 0.5])
    angles = np.array([0.0, 1e-9, 0.01, 1.0, 3.0])
    axis = np.array([1.0, 2.0, -2.0]) / 3.0
    q = (q0 * Rotation.from_rotvec(np.outer(angles, axis))).as_quat()[:, [3, 0, 1, 2]]
    q[1::2] *= -1.0  # the same attitudes
    wxyz0 = q0.as_quat()[[3, 0, 1, 2]]
    np.testing.assert_allclose(pointing_error(q, wxyz0), angles, rtol=1e-12, atol=1e-15)


def test_settled_mean_is_nan_when_the_run_ends_before_10_tau():
    p = _params()
    out = spacecraft.simulate(p, duration=5.0)
    assert math.isnan(spacecraft_metrics(spacecraft.build_model(p).tau, p["appendages.names"], out)
                      ["pointing_settled_deg"])


def test_grid_through_the_worker_pool_equals_direct_runs():
    rows = S.run_grid(_params(), {"appendages.wing_pos.zeta": [0.001, 0.05]}, DURATION, 0.01, workers=1)
    for row, zeta in zip(rows, (0.001, 0.05), strict=True):
        assert row.pop("appendages.wing_pos.zeta") == zeta
        _close(row, _expected(_params(**{"appendages.wing_pos.zeta": zeta}))[1])
    assert rows[0]["wing_pos.tip_peak_m"] != rows[1]["wing_pos.tip_peak_m"]


def test_cli_sweep_end_to_end(tmp_path, capsys):
    out = tmp_path / "sc.parquet"
    args = ["sweep", CONFIG, "--vary", "appendages.wing_neg.L=6,8", "--duration", str(DURATION),
            "--workers", "0", "--out", str(out)]
    for key, value in TILT.items():
        args += ["--set", f"{key}={value}"]
    assert cli.main(args) == 0
    printed = capsys.readouterr().out
    assert "wrote 2 grid points" in printed and "pointing_peak_deg" in printed
    rows = pq.read_table(out).to_pylist()
    for row, L in zip(rows, (6, 8), strict=True):
        assert row.pop("appendages.wing_neg.L") == L
        _close(row, _expected(_params(**{"appendages.wing_neg.L": L}))[1])


def test_cli_monte_carlo_on_a_3axis_config(tmp_path, capsys):
    out = tmp_path / "mc.csv"
    assert cli.main(["sweep", CONFIG, "--sample", "appendages.wing_pos.zeta=uniform:0.001:0.01", "--samples", "2",
                     "--duration", str(DURATION), "--workers", "0", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "pointing_peak_deg" in printed and "Tz_peak_Nm" in printed


@pytest.mark.parametrize("args, message", [
    (["--vary", "hub.I_hub=100:200:2"], "unknown parameter 'hub.I_hub'"),
    (["--vary", "appendages.names=a,b"], "unknown parameter 'appendages.names'"),
    (["--vary", "appendages.wing_pos.kind=1:2:2"], "is a choice, not a real number"),
    (["--sample", "appendages.wing_pos.zeta=normal:0.001:1"], "appendages.wing_pos.zeta"),
    (["--vary", "sim.dt=0.01,0.02"], "set by --duration/--dt"),
])
def test_bad_keys_for_the_3axis_engine_are_one_line(tmp_path, capsys, args, message):
    status = cli.main(["sweep", CONFIG, *args, "--duration", "1", "--workers", "0", "--out", str(tmp_path / "x.csv")])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(err) == 1 and message in err[0], err
