"""The main job (`make run`): its numbers against closed forms and the CSV it writes read back independently."""

from __future__ import annotations

import math
import re
import subprocess

import numpy as np
import pytest

import procs
from thermal_attitude.cli import demo
from thermal_attitude.io.mcap_reader import McapReader
from thermal_attitude.model import params as P
from thermal_attitude.model.planar.presets import BOOM, SOLAR_PANEL, thermal_model
from thermal_attitude.model.planar.simulate import simulate
from thermal_attitude.viz.record import read_series


def eq16_by_hand(p: dict, M_Tss: float) -> float:
    """Eq 16 written out from the paper, with I_sc from Eq 9: θ_ss in rad."""
    R, L, rhoA, EI, m_tip = (p["hub.R_sc"], p["appendage.L"], p["appendage.rhoA"], p["appendage.EI"],
                             p["appendage.m_tip"])
    I_sc = p["hub.I_hub"] + rhoA * ((R + L) ** 3 - R**3) / 3.0 + m_tip * (R + L) ** 2
    return M_Tss / (2.0 * EI * I_sc) * (rhoA * (R * L**3 / 3.0 + L**4 / 4.0) + m_tip * (R * L**2 + L**3))


@pytest.mark.parametrize("preset", [BOOM, SOLAR_PANEL], ids=["boom", "solar_panel"])
def test_summary_matches_eq16_and_the_eigenfrequency(preset):
    p = P.validate({"sim.duration": 600.0}, base=P.validate(preset))
    s = demo.summarize(p, simulate(p))
    thermal = thermal_model(p)
    M_Tss = thermal.c_M * thermal.dT_steady(p["thermal.S0"])
    assert s["theta_ss_deg"] == pytest.approx(math.degrees(eq16_by_hand(p, M_Tss)), rel=1e-12)
    assert s["theta_ss_run_deg"] == pytest.approx(s["theta_ss_deg"], rel=1e-3)
    assert s["f_measured_Hz"] == pytest.approx(s["f_system_Hz"], rel=1e-4)
    assert 0.0 < s["jitter_pp_deg"] < s["theta_ss_deg"]


@pytest.mark.slow
def test_main_job_writes_the_csv_and_prints_a_summary_that_matches_it(ros_env, tmp_path):
    result = subprocess.run([procs.PYTHON, "-m", "thermal_attitude.cli.demo", "--out-dir", str(tmp_path)], env=ros_env,
                            cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    csv = tmp_path / "boom_run.csv"
    assert str(csv) in result.stdout
    table = np.genfromtxt(csv, delimiter=",", names=True)
    assert table.shape == (60_001,)
    assert table["t"][-1] == pytest.approx(600.0)
    assert {"theta", "theta_qs", "tip", "M_T", "H"} <= set(table.dtype.names)
    numbers = {name: float(re.search(rf"{name}\s+(-?[0-9.]+)", result.stdout).group(1))
               for name in ("theta_ss", "jitter", "frequency")}
    jitter = np.degrees(table["theta"] - table["theta_qs"])
    assert numbers["jitter"] == pytest.approx(jitter.max() - jitter.min(), abs=1e-4)
    settled = table["t"] > 300.0
    assert numbers["theta_ss"] == pytest.approx(np.degrees(table["theta"][settled]).mean(), abs=2e-3)
    assert numbers["frequency"] == pytest.approx(0.1003, abs=1e-4)  # f_system of the boom preset
    # the MCAP and the Rerun recording hold the same θ(t) as the CSV
    theta_msgs = list(McapReader(tmp_path / "boom_run.mcap").decoded(topics=["/theta"]))
    np.testing.assert_array_equal([m.log_time for m, _ in theta_msgs], np.round(table["t"] * 1e9).astype(np.int64))
    np.testing.assert_array_equal([d.data for _, d in theta_msgs], table["theta"])
    t_ns, theta_deg = read_series(tmp_path / "boom_run.rrd", "attitude/theta")
    np.testing.assert_array_equal(t_ns, np.round(table["t"] * 1e9).astype(np.int64))
    np.testing.assert_allclose(theta_deg, np.degrees(table["theta"]), rtol=1e-15, atol=0)


@pytest.mark.parametrize(("args", "message"), [
    (["--duration", "100"], "run too short"),
    (["--dt", "-1"], "'sim.dt'"),
])
def test_bad_arguments_are_one_clear_line(tmp_path, capsys, args, message):
    assert demo.main(["--out-dir", str(tmp_path / "out"), *args]) == 2
    err = capsys.readouterr().err
    assert message in err
    assert len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "out").exists()  # nothing written
