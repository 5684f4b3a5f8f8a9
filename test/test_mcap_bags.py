"""The shipped sample recordings are what their README command regenerates, on any CPU.

The bags were made on one machine; a regeneration on another CPU (other BLAS kernels, another vector
width) gives the same container and the same values to round-off, not the same bytes (test/roundoff.py).
So the structure is compared exactly (topics, schemas, QoS metadata, counts, log and publish times,
sequence numbers, header stamps and frame ids) and every decoded float series to ``roundoff.ROUNDOFF``
of its scale.  Byte identity holds for the same inputs on the same machine:
``test_reliability_isolation.py::test_batch_simulate_mcap_is_byte_identical_across_runs``.
"""

from __future__ import annotations

import shlex

import numpy as np
import pytest
import yaml
from cli_util import run_here
from roundoff import ROUNDOFF, decoded, worst_gap

import procs

BAGS = procs.REPO_ROOT / "bags"
COUNTS = {"boom_sunrise.mcap": 60010, "solar_panel_sunrise.mcap": 30010}


def readme_command(name: str) -> list[str]:
    """The regenerate command for ``bags/<name>`` as written in bags/README.md."""
    lines = [line.strip() for line in (BAGS / "README.md").read_text().splitlines()]
    (line,) = [x for x in lines if x.startswith("thermal-attitude simulate") and x.endswith(f"bags/{name}")]
    return shlex.split(line)


def regenerate(name: str, out) -> None:
    """Run the README command for ``bags/<name>``, writing to ``out`` instead."""
    args = [str(out) if a == f"bags/{name}" else a for a in readme_command(name)[1:]]
    args = [str(procs.REPO_ROOT / a) if a.startswith("config/") else a for a in args]
    done = run_here(*args)
    assert done.returncode == 0, done.stderr


def hub_inertia(config) -> float:
    """I_hub of a planar config file, kg m² (an input, read from the file)."""
    return yaml.safe_load(config.read_text())["/**/plant"]["ros__parameters"]["hub"]["I_hub"]


def assert_same_recording(fresh, shipped, config) -> tuple[float, object]:
    """Structure equal, every float series within ROUNDOFF of its scale; returns the worst gap and its series."""
    s_fresh, v_fresh = decoded(fresh)
    s_shipped, v_shipped = decoded(shipped)
    assert len(s_fresh) == len(s_shipped)
    for k, (a, b) in enumerate(zip(s_fresh, s_shipped, strict=True)):
        assert a == b, f"message {k}: the structure differs"
    # H is zero in exact arithmetic (no external torque): round-off only, measured against I_hub·max|ω|
    omega = np.abs(v_shipped["/imu", "angular_velocity.z"]).max()
    gap, key = worst_gap(v_fresh, v_shipped, {"/angular_momentum": hub_inertia(config) * omega})
    assert gap <= ROUNDOFF, f"{key} differs by {gap:.3g} of its scale"
    return gap, key


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(COUNTS))
def test_regenerated_bag_matches_the_shipped_one_to_roundoff(tmp_path, name):
    assert (BAGS / name).stat().st_size < 3_000_000  # "a few MB" at most
    out = tmp_path / name
    regenerate(name, out)
    config = procs.REPO_ROOT / readme_command(name)[2]
    assert len(decoded(BAGS / name)[0]) == COUNTS[name]
    gap, key = assert_same_recording(out, BAGS / name, config)
    print(f"{name}: structure identical, worst float gap {gap:.2g} of scale ({key}), bound {ROUNDOFF:g}")
