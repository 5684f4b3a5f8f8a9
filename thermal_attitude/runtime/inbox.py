"""Inputs between arrival and the step boundary: checked on arrival, applied by the stepping thread.

Every queued item carries its arrival time (the inbox's clock when it was
queued), from which the runtime finds the step boundary it applies at.

An input is offered as ``(topic, setter, read)``: ``read()`` returns the
checked value or raises ValueError (the input is rejected, counted, and
nothing is queued).  An accepted input is queued as ``(setter, value)`` and
applied by :meth:`Inbox.take`'s caller at the next step boundary, as
``getattr(plant, setter)(value)``.  A stamped input (the control torque, the
3-axis sun vector) also carries its stamp, checked here against the newest
stamp accepted so far on its topic and the plant's sim time
(:func:`checked_stamp`).  Only the *answer* topic (the control torque) sets
:attr:`Inbox.newest_stamp`, the stamp a lockstep wait looks for.

Thread-safety: :meth:`Inbox.offer` runs on the thread that receives the inputs
and :meth:`Inbox.take` on the stepping thread; the queue is the only shared
structure besides the counters, which only the offering thread writes.
"""

from __future__ import annotations

import queue
import time
from collections.abc import Callable
from dataclasses import dataclass, field


@dataclass(frozen=True)
class Input:
    """One accepted input: ``plant.<setter>(value)`` at the next step boundary.

    ``stamp_ns`` is the stamp of a stamped input (None otherwise); ``tag`` is
    handed back to the runtime's ``on_input`` when the input is applied (the
    node records the message then).
    """

    topic: str
    setter: str
    value: object
    stamp_ns: int | None = None
    tag: object = None


def checked_stamp(sec: int, nanosec: int, newest_ns: int, sim_time_ns: int, max_lead: float, topic: str) -> int:
    """A stamp (sec, nanosec) in ns, checked against the plant's clock (sim time).

    Raises ValueError for a malformed stamp (sec < 0 or nanosec >= 1e9), a
    stamp older than ``newest_ns``, the newest one accepted so far (out of
    order; an equal stamp is accepted: a later command for the same sample
    replaces the earlier one), or a stamp more than ``max_lead`` seconds ahead
    of ``sim_time_ns`` (far future: a command from another clock or another run).
    """
    if sec < 0 or not 0 <= nanosec < 1_000_000_000:
        raise ValueError(f"{topic}: malformed stamp sec = {sec}, nanosec = {nanosec}")
    t = sec * 1_000_000_000 + nanosec
    if t < newest_ns:
        raise ValueError(f"{topic}: stamp {t * 1e-9:.9f} s is older than the last accepted one, "
                         f"{newest_ns * 1e-9:.9f} s (out of order)")
    if t > sim_time_ns + round(max_lead * 1e9):
        raise ValueError(f"{topic}: stamp {t * 1e-9:.9g} s is more than node.max_stamp_lead = {max_lead:g} s "
                         f"ahead of the plant's sim time {sim_time_ns * 1e-9:.9g} s; stamp commands with sim time")
    return t


@dataclass
class Counts:
    """Accepted and rejected inputs per topic, and the reason of the last rejection."""

    accepted: dict = field(default_factory=dict)
    rejected: dict = field(default_factory=dict)
    last_rejection: str = ""


class Inbox:
    """The queue of accepted inputs, with the verdict counts and the newest accepted stamp."""

    def __init__(self, topics, on_reject: Callable[[str, ValueError], None] | None = None, clock=time.monotonic):
        self.clock = clock
        self.counts = Counts(dict.fromkeys(topics, 0), dict.fromkeys(topics, 0))
        self.newest_stamp = -1  # ns of the newest accepted answer (control torque); -1 before any (and after a reset)
        self._newest: dict[str, int] = {}  # topic → ns of its newest accepted stamp
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self._on_reject = on_reject

    def offer(self, topic: str, setter: str, read: Callable[[], object], *, stamp: tuple[int, int] | None = None,
              sim_time_ns: int = 0, max_lead: float = 0.0, tag=None,
              direct: Callable[[Input], bool] | None = None, answer: bool = False) -> Input | None:
        """Check and queue one input; returns it, or None if it was rejected (counted, state untouched).

        ``direct(item)``, if given, is offered a stamped input first: True means it was applied there and is not
        queued.  The newest stamp of the topic (and, for an ``answer``, :attr:`newest_stamp`) is recorded only
        after the item is queued or applied.
        """
        try:
            value = read()
            stamp_ns = None if stamp is None else checked_stamp(*stamp, self._newest.get(topic, -1), sim_time_ns,
                                                                max_lead, topic)
        except ValueError as exc:
            self.counts.rejected[topic] += 1
            self.counts.last_rejection = str(exc)
            if self._on_reject is not None:
                self._on_reject(topic, exc)
            return None
        item = Input(topic, setter, value, stamp_ns, tag)
        self.counts.accepted[topic] += 1
        if stamp_ns is None or direct is None or not direct(item):
            self._queue.put((self.clock(), item))
        if stamp_ns is not None:
            self._newest[topic] = stamp_ns
            if answer:
                self.newest_stamp = stamp_ns
        return item

    def reset_stamps(self) -> None:
        """Forget the accepted stamps (a reset: sim time starts again at 0)."""
        self.newest_stamp = -1
        self._newest.clear()

    def put(self, item) -> None:
        """Queue an item that needs no check (a service request, a parameter set)."""
        self._queue.put((self.clock(), item))

    def empty(self) -> bool:
        """Nothing queued."""
        return self._queue.empty()

    def take(self) -> list[tuple[float, object]]:
        """(arrival time, item) of everything queued so far, in arrival order."""
        items = []
        while True:
            try:
                items.append(self._queue.get_nowait())
            except queue.Empty:
                return items
