"""Child processes for tests: an isolated ROS environment and process groups that never outlive a test.

``ros_env()`` is the environment a child gets: this process's environment
(which ``conftest.py`` has already given a random ``ROS_DOMAIN_ID``,
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and a temporary ``ROS_LOG_DIR``)
plus ``PYTHONPATH`` = repository root and ``PYTHONUNBUFFERED=1``.

``spawn(args, env)`` starts a child in its own session (so it leads a new
process group) with its output in a log file, and registers it; the autouse
fixture in ``conftest.py`` calls :func:`reap_all` after every test, which
stops each registered group: SIGINT (lets rclpy nodes shut down and close
their files), then SIGTERM, then SIGKILL.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent
PYTHON = sys.executable
"""The venv interpreter running the tests; children must use it (the ROS wheels re-exec it with LD_LIBRARY_PATH)."""

LOG_DIR: Path | None = None
"""Where child logs go; ``conftest.py`` points it at the session's pytest tmp dir (kept for the last runs)."""

_LIVE: list[subprocess.Popen] = []


def ros_env(overrides: dict[str, str] | None = None) -> dict[str, str]:
    """Environment for a child process: the isolated ROS settings, the repo on PYTHONPATH, unbuffered output."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(REPO_ROOT), env.get("PYTHONPATH", "")) if p)
    env["PYTHONUNBUFFERED"] = "1"
    for key, value in (overrides or {}).items():
        if not isinstance(value, str):
            raise TypeError(f"environment value for {key!r} must be a str, got {type(value).__name__}")
        env[key] = value
    return env


def spawn(args: list[str], env: dict[str, str], *, cwd: str | os.PathLike | None = None,
          stdout: int | None = None) -> subprocess.Popen:
    """Start ``args`` in a new session and register it for teardown.

    Output goes to a log file (``proc.log_path``, read with :func:`output`)
    unless ``stdout`` is given (e.g. ``subprocess.PIPE``; stderr then goes to
    the log file).  Standard input is /dev/null.
    """
    log = tempfile.NamedTemporaryFile(prefix="child-", suffix=".log", dir=LOG_DIR, delete=False)
    proc = subprocess.Popen(
        [str(a) for a in args],
        env=env,
        cwd=cwd,
        stdin=subprocess.DEVNULL,
        stdout=log if stdout is None else stdout,
        stderr=log if stdout is not None else subprocess.STDOUT,
        start_new_session=True,
    )
    log.close()
    proc.log_path = Path(log.name)
    _LIVE.append(proc)
    return proc


def output(proc: subprocess.Popen) -> str:
    """Everything the child has written to its log file so far."""
    return proc.log_path.read_text(errors="replace")


def stop(proc: subprocess.Popen, grace: float = 5.0) -> int:
    """Stop the child's whole process group (SIGINT, SIGTERM, SIGKILL, ``grace`` s apart); returns its exit code."""
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
        if proc.poll() is not None:
            break
        _signal_group(proc.pid, sig)
        try:
            proc.wait(timeout=grace)
        except subprocess.TimeoutExpired:
            continue
    _signal_group(proc.pid, signal.SIGKILL)  # grandchildren left in the group after the leader exited
    return proc.wait()


def _signal_group(pgid: int, sig: int) -> None:
    try:
        os.killpg(pgid, sig)
    except (ProcessLookupError, PermissionError):
        pass


def group_alive(pgid: int) -> bool:
    """True while a process of the group is still running (zombies waiting for init to reap them do not count)."""
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except (OSError, IndexError):
            continue  # the process ended while we looked
        state, pgrp = fields[0], int(fields[2])
        if pgrp == pgid and state not in ("Z", "X"):
            return True
    return False


def reap_all(grace: float = 5.0) -> list[int]:
    """Stop every registered child; returns the pids that were still running (a test that left them)."""
    leftovers = []
    while _LIVE:
        proc = _LIVE.pop()
        if proc.poll() is None:
            leftovers.append(proc.pid)
        stop(proc, grace)
        deadline = time.monotonic() + grace
        while group_alive(proc.pid) and time.monotonic() < deadline:
            time.sleep(0.05)
        if proc.stdout is not None:
            proc.stdout.close()
    return leftovers
