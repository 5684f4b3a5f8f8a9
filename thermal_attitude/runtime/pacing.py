"""Pacing fixed sim steps against the wall clock by absolute deadlines (no ROS import).

Step k is due at ``anchor + (k − k_anchor) dt / rtf`` on ``time.monotonic``.
Deadlines are absolute, so sleep overshoot never accumulates: sim time and
wall time do not drift apart.  A late step is not skipped; the loop runs the
following steps without sleeping until it is back on schedule (catch-up).
With ``max_lag`` > 0 a lag larger than that restarts the schedule from now
instead (counted as a resync, the dropped lag summed in ``skipped``: a
deliberate, reported drift of sim time behind the wall clock; no sim step is
skipped, so the physics stays continuous).
``rtf = 0`` means unlimited: no deadlines at all.
"""

from __future__ import annotations

import math
import threading
import time

import numpy as np


class Pacer:
    """Absolute-deadline pacing of steps of ``dt`` sim seconds at ``rtf`` sim seconds per wall second."""

    def __init__(self, dt: float, rtf: float, max_lag: float = 0.0, clock=time.monotonic):
        self.clock = clock
        self.overruns = 0
        self.resyncs = 0
        self.skipped = 0.0  # wall seconds of lag dropped by resyncs
        self.last_late = 0.0  # lateness of the last step waited for, s
        self._late: list[float] = []
        self.configure(dt, rtf, max_lag)

    def configure(self, dt: float, rtf: float, max_lag: float) -> None:
        """New step, real-time factor or lag limit; the schedule restarts at the next :meth:`restart`."""
        if not (dt > 0.0 and rtf >= 0.0 and max_lag >= 0.0):
            raise ValueError(f"pacing needs dt > 0, rtf >= 0, max_lag >= 0; got {dt}, {rtf}, {max_lag}")
        self.dt, self.rtf, self.max_lag = float(dt), float(rtf), float(max_lag)
        self.period = self.dt / self.rtf if self.rtf > 0.0 else 0.0
        self._anchor: float | None = None
        self._k0 = 0

    def restart(self, k: int) -> None:
        """Step k is due now (after a start, a pause, a reset or a new configuration)."""
        self._anchor = self.clock()
        self._k0 = k

    def deadline(self, k: int) -> float:
        """Wall time (monotonic s) at which step k is due."""
        if self._anchor is None:
            self.restart(k)
        return self._anchor + (k - self._k0) * self.period

    def boundary(self, t: float) -> int | None:
        """The first step due at or after wall time ``t`` (monotonic s); None when unlimited or not yet scheduled."""
        if self.period == 0.0 or self._anchor is None:
            return None
        return self._k0 + max(0, math.ceil((t - self._anchor) / self.period))

    def wait(self, k: int, stop: threading.Event, steps: int = 1) -> bool:
        """Sleep until step k is due; returns False if ``stop`` was set meanwhile.

        Records the lateness (now − deadline, ≥ 0) and counts ``steps``
        overruns when step k starts more than one period late (its slot was
        missed): the steps that lead up to k, which an event-stepping loop
        computes only then.
        """
        if self.period == 0.0:
            return not stop.is_set()
        due = self.deadline(k)
        remaining = due - self.clock()
        if remaining > 0.0 and stop.wait(remaining):
            return False
        late = max(0.0, self.clock() - due)
        self._late.append(late)
        self.last_late = late
        if late > self.period:
            self.overruns += steps
        if self.max_lag > 0.0 and late > self.max_lag:
            self.resyncs += 1
            self.skipped += late
            self.restart(k)
        return True

    def lag(self, k: int) -> float:
        """How far step k is behind its deadline now, s (negative: ahead)."""
        return self.clock() - self.deadline(k) if self.period > 0.0 else 0.0

    def take_lateness(self) -> tuple[int, float, float, float]:
        """(count, p50, p99, max) of the lateness since the last call, s; clears the record."""
        late, self._late = self._late, []
        if not late:
            return 0, 0.0, 0.0, 0.0
        p50, p99 = np.percentile(late, [50.0, 99.0])
        return len(late), float(p50), float(p99), float(max(late))
