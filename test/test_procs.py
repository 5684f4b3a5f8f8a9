"""The test-suite isolation itself: ROS settings reach child processes and rclpy, children never outlive a test."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

import procs

pytestmark = pytest.mark.ros

CHILD_REPORT = """
import os, rclpy, thermal_attitude
from rclpy.utilities import get_default_context

rclpy.init()
node = rclpy.create_node("isolation_probe")
node.get_logger().info("isolation probe")
print(get_default_context().get_domain_id(), os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"], thermal_attitude.__file__)
node.destroy_node()
rclpy.shutdown()
"""


def test_session_has_a_private_ros_domain_and_temporary_ros_dirs(tmp_path_factory):
    base = tmp_path_factory.getbasetemp()
    assert 0 <= int(os.environ["ROS_DOMAIN_ID"]) <= 232  # 1..100 when conftest picked it
    assert os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert Path(os.environ["ROS_HOME"]).is_relative_to(base)
    assert Path(os.environ["ROS_LOG_DIR"]).is_relative_to(base)


def test_child_process_rclpy_uses_the_session_domain_and_log_dir(ros_env):
    log_dir = Path(ros_env["ROS_LOG_DIR"])
    before = set(log_dir.glob("*.log")) if log_dir.exists() else set()
    result = subprocess.run([procs.PYTHON, "-c", CHILD_REPORT], env=ros_env, cwd="/", capture_output=True,
                            text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    domain, discovery, module = result.stdout.split()
    assert int(domain) == int(os.environ["ROS_DOMAIN_ID"])
    assert discovery == "LOCALHOST"
    assert Path(module).is_relative_to(procs.REPO_ROOT)
    new_logs = set(log_dir.glob("*.log")) - before
    assert any("isolation probe" in p.read_text() for p in new_logs), sorted(new_logs)


def test_ros_env_rejects_non_string_values():
    try:
        procs.ros_env({"ROS_DOMAIN_ID": 7})
    except TypeError as exc:
        assert "ROS_DOMAIN_ID" in str(exc)
    else:
        raise AssertionError("a non-str environment value was accepted")


def test_reap_all_stops_the_whole_group_even_a_grandchild_that_ignores_signals(ros_env):
    # the grandchild ignores SIGINT and SIGTERM, so only the final SIGKILL of the group stops it
    script = "trap '' INT TERM; (trap '' INT TERM; sleep 300) & echo started; wait"
    proc = procs.spawn(["bash", "-c", script], ros_env)
    deadline_reads = 200
    while "started" not in procs.output(proc) and deadline_reads:
        deadline_reads -= 1
        subprocess.run(["sleep", "0.05"], check=True)
    assert "started" in procs.output(proc)
    assert os.getpgid(proc.pid) == proc.pid and os.getsid(proc.pid) == proc.pid
    assert procs.reap_all(grace=0.5) == [proc.pid]
    assert not procs.group_alive(proc.pid)
    assert proc.returncode == -9


def test_spawned_child_gets_the_given_environment_and_devnull_stdin(ros_env):
    proc = procs.spawn([sys.executable, "-c", "import os, sys; print(os.environ['PYTHONUNBUFFERED'], sys.stdin.read()"
                        " == '')"], ros_env)
    assert proc.wait(timeout=60) == 0
    assert procs.output(proc).split() == ["1", "True"]
