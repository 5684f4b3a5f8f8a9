"""`thermal-attitude linearize` and `bode`: the files, read back by numpy, scipy and json; bad input; the PSD."""

import json
import subprocess
import sys

import numpy as np
import pytest
import scipy.io as sio
from numpy.testing import assert_allclose
from PIL import Image
from scipy.linalg import expm

from procs import REPO_ROOT
from thermal_attitude.cli import main
from thermal_attitude.cli.bode import disturbance_psd
from thermal_attitude.model import params as P
from thermal_attitude.model.linear import linearize
from thermal_attitude.model.planar.simulate import simulate

BOOM = str(REPO_ROOT / "config" / "boom.yaml")
PANEL = str(REPO_ROOT / "config" / "solar_panel.yaml")
TWO_WING = str(REPO_ROOT / "config" / "two_wing.yaml")
MATRICES = ("A", "B", "C", "D", "Ad", "Bd", "x_op", "u_op", "y_op", "f_system", "f_fixed_base")
NAMES = ("states", "state_units", "inputs", "input_units", "outputs", "output_units")


def read_npz(path):
    with np.load(path) as d:  # no allow_pickle: names are plain string arrays
        return {k: d[k] for k in d.files}


def read_mat(path):
    m = sio.loadmat(path)
    out = {k: m[k] for k in MATRICES}
    out.update({k: np.array([str(c[0]) for c in m[k].ravel()]) for k in NAMES})  # MATLAB cell arrays of char
    out["dt"] = m["dt"].item()
    for k in ("x_op", "u_op", "y_op", "f_system", "f_fixed_base"):
        out[k] = out[k].ravel()
    return out


def read_json(path):
    d = json.loads(path.read_text())
    return {k: np.array(v) for k, v in d.items()}


READERS = {".npz": read_npz, ".mat": read_mat, ".json": read_json}


@pytest.mark.parametrize("suffix", list(READERS))
def test_export_round_trips_through_the_users_readers(tmp_path, suffix, capsys):
    out = tmp_path / f"plant{suffix}"
    assert main(["linearize", PANEL, "--set", "appendage.N_modes=3", "--flux", "900", "--out", str(out)]) == 0
    assert str(out) in capsys.readouterr().out
    d = READERS[suffix](out)
    p = P.validate({"appendage.N_modes": 3}, base=P.load_yaml(PANEL)[1])
    lin = linearize(p, S_op=900.0)
    for k in MATRICES:
        assert_allclose(d[k], getattr(lin, k), rtol=1e-15, atol=0, err_msg=k)
    for k in NAMES:
        assert list(d[k]) == list(getattr(lin, k)), k
    assert d["A"].shape == (9, 9) and list(d["u_op"]) == [900.0, 0.0]
    assert float(d["dt"]) == p["sim.dt"]
    # the discrete pair is the zero-order hold of the continuous one (computed here from the file alone)
    n, m = d["B"].shape
    aug = np.zeros((n + m, n + m))
    aug[:n, :n], aug[:n, n:] = d["A"], d["B"]
    E = expm(aug * float(d["dt"]))
    assert_allclose(d["Ad"], E[:n, :n], atol=1e-13)
    assert_allclose(d["Bd"], E[:n, n:], atol=1e-13 * np.max(np.abs(E[:n, n:])))


def test_exported_file_reproduces_the_batch_sunrise(tmp_path):
    """Someone with only numpy and the .npz steps the boom's sunrise and gets the simulator's attitude."""
    out = tmp_path / "boom.npz"
    assert main(["linearize", BOOM, "--set", "sim.dt=0.05", "--out", str(out)]) == 0
    d = read_npz(out)
    x, S0 = np.zeros(d["A"].shape[0]), d["u_op"][0]
    w = np.array([S0, 0.0])
    y = []
    for _ in range(801):
        y.append(d["C"] @ x + d["D"] @ w)
        x = d["Ad"] @ x + d["Bd"] @ w
    ref = simulate(P.validate({"sim.dt": 0.05}, base=P.load_yaml(BOOM)[1]), duration=40.0)
    k = list(d["outputs"]).index("theta")
    assert_allclose(np.array(y)[:, k], ref["theta"], atol=1e-10 * np.max(np.abs(ref["theta"])))


@pytest.mark.parametrize("argv, message", [
    (["linearize", BOOM, "--out", "plant.txt"], "--out must end in"),
    (["linearize", BOOM, "--flux", "nan", "--out", "plant.npz"], "S_OP must be finite"),
    (["linearize", BOOM, "--flux", "-5", "--out", "plant.npz"], "S_OP must be finite"),
    (["linearize", "missing.yaml", "--out", "plant.npz"], "cannot read parameter file"),
    (["linearize", "broken.yaml", "--out", "plant.npz"], "invalid YAML"),
    (["linearize", BOOM, "--set", "appendage.EI=-1", "--out", "plant.npz"], "appendage.EI"),
    (["linearize", BOOM, "--out", "no_such_dir/plant.json"], "No such file"),
    (["linearize", TWO_WING, "--flux", "nan", "--out", "plant.npz"], "S_OP must be finite"),
    (["linearize", TWO_WING, "--set", "sun.direction=[1, 1, 0]", "--out", "plant.npz"], "sun.direction"),
    (["linearize", TWO_WING, "--out", "plant.csv"], "--out must end in"),
    (["bode", BOOM, "--out", "bode.svg"], "--out must end in .png"),
    (["bode", TWO_WING, "--out", "bode.png"], "bode plots the planar engine"),
    (["bode", BOOM, "--flux", "inf", "--out", "bode.png"], "S_OP must be finite"),
    (["bode", BOOM, "--orbits", "0", "--out", "bode.png"], "--orbits must be >= 1"),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path, monkeypatch, capsys, argv, message):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "broken.yaml").write_text("plant:\n  ros__parameters: [unclosed\n")
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err and "Traceback" not in err
    assert not any(tmp_path.glob("plant*")) and not any(tmp_path.glob("bode*"))


@pytest.mark.slow
def test_console_entry_reports_bad_extension_without_a_traceback(tmp_path):
    argv = [sys.executable, "-m", "thermal_attitude.cli", "linearize", BOOM, "--out", str(tmp_path / "p.x")]
    r = subprocess.run(argv, capture_output=True, text=True, cwd=REPO_ROOT, check=False)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "Traceback" not in r.stderr


@pytest.mark.slow
def test_bode_writes_both_figures_and_the_psd_table(tmp_path, capsys):
    out = tmp_path / "bode.png"
    assert main(["bode", PANEL, "--set", "sim.dt=0.1", "--out", str(out)]) == 0
    for png in (out, tmp_path / "bode_psd.png"):
        with Image.open(png) as im:
            px = np.asarray(im.convert("L"), dtype=float)
        assert px.shape[0] > 400 and px.std() > 10  # a drawn figure, not a blank canvas
    f, Pxx = np.loadtxt(tmp_path / "bode_psd.csv", delimiter=",", skiprows=1, unpack=True)
    assert f.size > 100 and np.all(Pxx >= 0)


def test_disturbance_psd_peaks_at_the_coupled_mode():
    """Over an orbit the jitter after each sunrise and sunset rings at the coupled frequency f_system, not the
    fixed-base one."""
    p = P.validate({"sim.dt": 0.05}, base=P.load_yaml(PANEL)[1])
    f, Pxx, period = disturbance_psd(p, orbits=1)
    lin = linearize(p)
    df = f[1] - f[0]
    above = f > 0.05
    f_peak = f[above][np.argmax(Pxx[above])]
    assert abs(f_peak - lin.f_system[0]) <= df
    assert abs(f_peak - lin.f_fixed_base[0]) > 10 * df
    assert period == pytest.approx(2 * np.pi * np.sqrt((6378137.0 + p["sun.altitude"]) ** 3 / 3.986004418e14))
