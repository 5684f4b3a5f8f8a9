"""The ``thermal-attitude`` command line run in this process or as a real process, with the same result type.

:func:`run_here` calls :func:`thermal_attitude.cli.main` with standard output
and standard error captured, and saves the interpreter start-up and the
imports of a new process (seconds per call on the shared cores).  It is for
tests of what a command computes and writes.  Exit status, "one line on
stderr" and "no traceback" are what a user sees of a real process: those
tests use :func:`run_process`, at least one per subcommand.
"""

from __future__ import annotations

import contextlib
import io
import subprocess

import procs


def run_here(*args, main=None) -> subprocess.CompletedProcess:
    """``thermal-attitude ARGS`` in this process: (args, returncode, stdout, stderr) as from subprocess.run.

    ``main`` is another console script's ``main(argv)`` (e.g. replay's), for what it does before starting a node.
    """
    if main is None:
        from thermal_attitude.cli import main

    argv = [str(a) for a in args]
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            status = main(argv)
        except SystemExit as exc:  # argparse's usage errors
            status = exc.code if isinstance(exc.code, int) else 1
    return subprocess.CompletedProcess(argv, status, out.getvalue(), err.getvalue())


def run_process(*args, timeout: float = 300) -> subprocess.CompletedProcess:
    """``python -m thermal_attitude.cli ARGS`` as a child process (the test's ROS environment)."""
    return subprocess.run([procs.PYTHON, "-m", "thermal_attitude.cli", *map(str, args)], env=procs.ros_env(),
                          capture_output=True, text=True, timeout=timeout)
