"""Another CPU emulated in CI: a bag regeneration and a 3-axis run under another OpenBLAS kernel.

OpenBLAS picks its kernels for the CPU it runs on; ``OPENBLAS_CORETYPE`` forces another set (only in the
child's environment here).  The child reports the kernel its numpy and SciPy OpenBLAS libraries use, so the
test knows the variable took effect, and the 3-axis run shows that it changes the arithmetic (some series
differ in their last bits).  Both recordings must still agree with this process's to ``roundoff.ROUNDOFF``
of each series' scale, with the structure identical (the cross-CPU rule of docs/testing.md).
"""

from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest
from cli_util import run_here
from roundoff import ROUNDOFF, decoded, openblas_cores, worst_gap

import procs

CONFIG = procs.REPO_ROOT / "config"
OTHER_KERNELS = ("Sandybridge", "Nehalem")
"""Kernels every x86-64 CPU with AVX (Sandybridge) or SSE4.2 (Nehalem) runs; the first not already in use."""

CHILD = """
import json, sys
from roundoff import openblas_cores
from thermal_attitude.cli import main
runs = json.loads(sys.argv[1])
for args in runs:
    assert main(args) == 0, args
print(json.dumps(openblas_cores()))
"""

RUNS = {  # name: simulate arguments (the planar bag's README command, shortened; a two-wing 3-axis run)
    "solar_panel": [str(CONFIG / "solar_panel.yaml"), "--duration", "20", "--dt", "0.02"],
    "two_wing": [str(CONFIG / "two_wing.yaml"), "--duration", "10"],
}


@pytest.mark.slow
def test_bag_and_3axis_run_agree_under_another_openblas_kernel(tmp_path):
    here = openblas_cores()
    other = next(k for k in OTHER_KERNELS if k not in here)
    mine, theirs = tmp_path / "default", tmp_path / other
    mine.mkdir(), theirs.mkdir()
    args = {name: ["simulate", *a, "--mcap", str(theirs / f"{name}.mcap")] for name, a in RUNS.items()}
    env = procs.ros_env({"OPENBLAS_CORETYPE": other,
                         "PYTHONPATH": f"{procs.REPO_ROOT / 'test'}:{procs.ros_env()['PYTHONPATH']}"})
    child = subprocess.Popen([procs.PYTHON, "-c", CHILD, json.dumps(list(args.values()))], env=env,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    for name, a in RUNS.items():  # this process's kernel, meanwhile
        assert run_here("simulate", *a, "--mcap", mine / f"{name}.mcap").returncode == 0
    out, err = child.communicate(timeout=600)
    assert child.returncode == 0, err
    assert json.loads(out.splitlines()[-1]) == [other, other], f"OPENBLAS_CORETYPE={other} took effect"
    assert here != [other, other]

    differing = {}
    for name in RUNS:
        s_mine, v_mine = decoded(mine / f"{name}.mcap")
        s_theirs, v_theirs = decoded(theirs / f"{name}.mcap")
        assert s_theirs == s_mine, f"{name}: the structure is the same on every kernel"
        # the planar H is round-off only: measured against I_hub·max|ω| (hub.I_hub = 1250 in solar_panel.yaml)
        floors = {"/angular_momentum": 1250.0 * np.abs(v_mine["/imu", "angular_velocity.z"]).max()}
        gap, key = worst_gap(v_theirs, v_mine, floors if name == "solar_panel" else None)
        differing[name] = sum(not np.array_equal(v_theirs[k], v_mine[k]) for k in v_mine)
        print(f"{name}: {here} vs {other}: {differing[name]} of {len(v_mine)} series differ, worst {gap:.2g} "
              f"({key}), bound {ROUNDOFF:g}")
        assert gap <= ROUNDOFF, f"{name}: {key} differs by {gap:.3g} of its scale under {other}"
    assert differing["two_wing"] > 0, "the other kernel changed the arithmetic (else this test emulates nothing)"
