"""Helpers for the DDS-free runtime tests: run the stepping thread until a condition holds."""

from __future__ import annotations

import time

from thermal_attitude.runtime.runner import Runtime


def run_until(rt: Runtime, until, timeout: float = 120.0) -> None:
    """Start the stepping thread, poll ``until()`` (a condition), stop it; no loop error may occur meanwhile."""
    rt.start()
    try:
        deadline = time.monotonic() + timeout
        while not until():
            assert rt.stats.loop_errors == 0, rt.stats.last_loop_error
            assert time.monotonic() < deadline, "timed out"
            time.sleep(0.005)
    finally:
        rt.stop()
