"""The shipped sample recordings are what their README command regenerates, byte for byte.

The message payloads depend only on the model and the CDR encoder; the container bytes also on the
pinned mcap and zstandard versions.
"""

from __future__ import annotations

import shlex
import subprocess

import pytest
from mcap.reader import make_reader

import procs

BAGS = procs.REPO_ROOT / "bags"


def readme_command(name: str) -> list[str]:
    """The regenerate command for ``bags/<name>`` as written in bags/README.md."""
    lines = [line.strip() for line in (BAGS / "README.md").read_text().splitlines()]
    (line,) = [x for x in lines if x.startswith("thermal-attitude simulate") and x.endswith(f"bags/{name}")]
    return shlex.split(line)


def messages(path) -> list[tuple]:
    with open(path, "rb") as f:
        reader = make_reader(f)
        schemas = {s.id: (s.name, s.encoding, s.data) for s in reader.get_summary().schemas.values()}
        channels = {c.id: (c.topic, schemas[c.schema_id], c.metadata) for c in reader.get_summary().channels.values()}
        return [(channels[m.channel_id], m.log_time, m.publish_time, m.sequence, m.data)
                for _, _, m in reader.iter_messages(log_time_order=False)]


@pytest.mark.slow
def test_regenerated_bag_matches_the_shipped_one(tmp_path):
    for name in ("boom_sunrise.mcap", "solar_panel_sunrise.mcap"):
        assert (BAGS / name).stat().st_size < 3_000_000  # "a few MB" at most
    cmd = readme_command("solar_panel_sunrise.mcap")
    out = tmp_path / "solar_panel_sunrise.mcap"
    args = [str(out) if a == "bags/solar_panel_sunrise.mcap" else a for a in cmd[1:]]
    done = subprocess.run([procs.PYTHON, "-m", "thermal_attitude.cli", *args], cwd=procs.REPO_ROOT,
                          capture_output=True, text=True, timeout=120, env=procs.ros_env())
    assert done.returncode == 0, done.stderr
    shipped, fresh = messages(BAGS / "solar_panel_sunrise.mcap"), messages(out)
    assert len(shipped) == 30010
    assert fresh == shipped  # same channels, schemas, QoS metadata, times, sequence numbers and payloads
    assert out.read_bytes() == (BAGS / "solar_panel_sunrise.mcap").read_bytes()
