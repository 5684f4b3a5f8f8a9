"""A child process fed through a pipe that never makes its feeder wait: the transport of the MCAP writer
process (:mod:`.mcap_process`) and of the Rerun mirror process (:mod:`thermal_attitude.viz.mirror_process`).

:class:`ChildFeed` starts ``python -m MODULE ARGS... STATUS_FD`` in a session of its own, its stdin a pipe from
this process and ``STATUS_FD`` a second pipe back, on which the child reports in lines (``ready`` once it is set
up, ``error TEXT`` when it fails, anything else for the subclass: :meth:`ChildFeed._status_line`).  Its stdout and
stderr are this process's.  The feeder appends items to a bounded deque (:attr:`ChildFeed.max_queue`); passes
turn the queue into frames (the subclass's :meth:`ChildFeed._take`) and write them with ``os.writev`` (the
kernel gathers the buffers; the GIL is released), never waiting: what the pipe has no room for waits for the next
pass, and the queue meanwhile.  The thread that queues makes the passes itself, calling :meth:`ChildFeed.poll`
(a pass every :data:`FLUSH_ROWS` items or :data:`PASS_PERIOD`; no thread woken, so no hand-over of the GIL); a
pump thread wakes every :data:`PUMP_PERIOD` for items nobody passed on (no ``poll``, a paused plant), and makes
the last pass, which waits for the child, at :meth:`ChildFeed.close`.  The child ends when its stdin closes: at
``close``, or when this process dies, even by SIGKILL.
"""

from __future__ import annotations

import collections
import fcntl
import os
import select
import signal
import struct
import subprocess
import sys
import threading
import time
from collections.abc import Callable

PASS_PERIOD = 0.02
"""s after a pass when :meth:`ChildFeed.poll` makes the next (or at the :data:`FLUSH_ROWS`-th item)."""
FLUSH_ROWS = 256
"""Items queued at which :meth:`ChildFeed.poll` makes a pass (in fast mode, every few ms)."""
PUMP_PERIOD = 0.1
"""s between the pump thread's wake-ups: it makes a pass only if none was made for :data:`PASS_PERIOD` (items
queued and then no more, a paused plant).  Rare on purpose: each wake-up takes the GIL from the stepping
thread, and each hand-over of the GIL stalls it."""
START_TIMEOUT = 60.0
"""s the constructor waits for the child to say it is ready."""
PIPE_SIZE = 1 << 20
"""Bytes asked for the pipe to the child (Linux F_SETPIPE_SZ; the default 64 KiB is 40 rows of the plant)."""
_IOV_MAX = os.sysconf("SC_IOV_MAX") if "SC_IOV_MAX" in os.sysconf_names else 16
_monotonic = time.monotonic


def report(fd: int, line: str) -> None:
    """The child's side: one status line to the parent (lost, never raised, if the parent is not reading)."""
    try:
        os.write(fd, (line + "\n").encode())
    except OSError:  # not read (BlockingIOError) or the parent is gone: the child carries on
        pass


class Refused(Exception):
    """The child refuses its options: the message is the parent's error (a status line, nothing on stderr)."""


def serve(name: str, status: int, start: Callable[[bytes], object], period: float) -> int:
    """The child's side, whole: its exit status.

    Reads the options frame (``O``, u32 length, body) from stdin and builds the child with ``start(body)``, then
    hands everything stdin brings to ``child.feed(buf)`` (which returns the bytes it used) and calls
    ``child.tick()`` at least every ``period`` s; ``child.finish()`` when stdin closes.  SIGINT and SIGTERM are
    ignored: the parent decides the end by closing the input.  An error is one line to the parent (``error
    TEXT``) and to stderr (``NAME: error: TEXT``), never a traceback; then the child finishes what it holds.
    """
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, signal.SIG_IGN)
    child = None
    try:
        body, buf = _first_frame()
        if body is None:
            return 0
        try:
            child = start(body)
        except Refused as exc:
            report(status, f"error {' '.join(str(exc).split())}")
            return 1
        os.set_blocking(status, False)
        report(status, "ready")
        while True:
            if select.select([0], [], [], period)[0]:
                chunk = os.read(0, PIPE_SIZE)
                if not chunk:
                    break
                buf = buf + chunk if buf else chunk
                buf = buf[child.feed(buf):]
            child.tick()
        if buf:
            raise ValueError(f"the input ended inside a frame ({len(buf)} bytes left)")
    except Exception as exc:  # noqa: BLE001 - one line to the parent and to stderr, never a traceback
        text = " ".join(f"{type(exc).__name__}: {exc}".split())
        report(status, f"error {text}")
        print(f"{name}: error: {text}", file=sys.stderr)
        if child is not None:
            child.finish()
        return 1
    child.finish()
    return 0


def _first_frame() -> tuple[bytes | None, bytes]:
    """The options frame's body, and what followed it in the input (None: the input ended first)."""
    buf = b""
    while len(buf) < 5 or len(buf) < 5 + struct.unpack_from("<I", buf, 1)[0]:
        chunk = os.read(0, 1 << 16)
        if not chunk:
            return None, b""
        buf += chunk
        if buf[:1] != b"O":
            raise ValueError("the first frame is not the options")
    size = struct.unpack_from("<I", buf, 1)[0]
    return buf[5:5 + size], buf[5 + size:]


class ChildFeed:
    """A child process fed through a non-blocking pipe (see the module docstring).

    Parameters
    ----------
    module
        The child's module, run as ``python -m module *args STATUS_FD``.
    args
        Its arguments before the status pipe's descriptor.
    first
        The first frame (the child's options), written before the child says it is ready.
    what
        How errors name the child ("the MCAP writer process").
    max_queue
        The most items queued; the subclass counts what it drops beyond.
    pass_fds
        More descriptors the child inherits.
    """

    def __init__(self, module: str, args: tuple, first: bytes, *, what: str, max_queue: int, pass_fds=()):
        self.what, self.max_queue = what, max_queue
        self._queue: collections.deque = collections.deque()
        self._state = threading.Lock()  # closed and the subclass's registrations
        self.error: str | None = None
        self.closed = False
        self._open = True  # neither closed nor failed
        status, status_w = os.pipe()
        try:
            self._proc = subprocess.Popen([sys.executable, "-m", module, *args, str(status_w)],
                                          stdin=subprocess.PIPE, pass_fds=(status_w, *pass_fds),
                                          start_new_session=True)
        finally:
            os.close(status_w)
        self._fd, self._status = self._proc.stdin.fileno(), status
        try:
            fcntl.fcntl(self._fd, fcntl.F_SETPIPE_SZ, PIPE_SIZE)
        except OSError:  # a smaller pipe only means more, smaller writes
            pass
        self._status_buf = b""
        try:
            self._send(first)
            line = self._first_line()
        except OSError as exc:
            line = f"error {self.what} stopped ({exc})"
        if line != "ready":
            self._proc.stdin.close()
            self._proc.wait()
            os.close(self._status)
            raise OSError(line.removeprefix("error ") or f"{self.what} exited ({self._proc.returncode})")
        os.set_blocking(self._status, False)
        os.set_blocking(self._fd, False)  # passes never wait for the child; the last one, at close, does
        self._passing = threading.Lock()  # one pass at a time: the pump's or a feeding thread's
        self._unsent: list = []  # buffers of a pass the pipe had no room for: they go first, nothing else meanwhile
        self._due = 0.0  # time.monotonic() from which poll() makes a pass
        self._stop = threading.Event()
        self._pump_thread = threading.Thread(target=self._pump, name=f"{module.rsplit('.', 1)[-1]}-pump",
                                             daemon=True)
        self._pump_thread.start()

    def _first_line(self) -> str:
        deadline = _monotonic() + START_TIMEOUT
        while b"\n" not in self._status_buf:
            left = deadline - _monotonic()
            if left <= 0 or not select.select([self._status], [], [], left)[0]:
                return f"error {self.what} did not start"
            chunk = os.read(self._status, 4096)
            if not chunk:
                return f"error {self.what} exited"
            self._status_buf += chunk
        line, self._status_buf = self._status_buf.split(b"\n", 1)
        return line.decode(errors="replace")

    # -- what the child reports
    def _read_status(self, final: bool = False) -> None:
        try:
            while chunk := os.read(self._status, 1 << 16):
                self._status_buf += chunk
        except BlockingIOError:
            pass
        *lines, self._status_buf = self._status_buf.split(b"\n")
        if final and self._status_buf:
            lines.append(self._status_buf)
        for line in lines:
            kind, _, value = line.decode(errors="replace").partition(" ")
            if kind == "error":
                self.error, self._open = value, False
            else:
                self._status_line(kind, value)

    def _status_line(self, kind: str, value: str) -> None:
        """A status line of the child other than ``error`` (the subclass's)."""

    # -- the passes
    def _take(self) -> list:
        """Everything queued, as buffers to write in order (the subclass's frames)."""
        raise NotImplementedError

    def _send(self, data) -> None:
        view = memoryview(data)
        while view:  # a write cut short (a signal): go on from where it stopped
            view = view[os.write(self._fd, view):]

    def _write(self, buffers: list) -> list:
        """Write the buffers, in order, with ``os.writev`` (IOV_MAX at a time: the kernel gathers them, the GIL
        released) until the pipe is full; returns the rest, the first one cut where the write stopped."""
        at = 0
        while at < len(buffers):
            chunk = buffers[at:at + _IOV_MAX]
            try:
                done = os.writev(self._fd, chunk)
            except BlockingIOError:
                return buffers[at:]
            if done == sum(map(len, chunk)):
                at += len(chunk)
                continue
            for buf in chunk:  # cut short: skip what went out
                if done < len(buf):
                    rest = buffers[at:]
                    rest[0] = memoryview(buf)[done:]
                    return rest
                done -= len(buf)
                at += 1
        return []

    def _pass(self) -> None:
        """Pass the queue on to the child without waiting (``_passing`` held): what the pipe had no room for
        last time first, and the queue only once that has gone."""
        self._due = _monotonic() + PASS_PERIOD
        if not self._unsent:
            self._unsent = self._take()
        if self._unsent:
            self._unsent = self._write(self._unsent)

    def _pass_now(self) -> None:
        """A pass from the feeding thread itself (:meth:`poll`): no other thread woken for it, so no hand-over
        of the GIL; skipped if the pump is in a pass."""
        if self._passing.acquire(blocking=False):
            try:
                self._pass()
            except OSError as exc:
                self._failed(exc)
            finally:
                self._passing.release()

    def _failed(self, exc: OSError) -> None:
        """The child is gone: its own error line, if it gave one."""
        self._read_status(final=True)
        self.error = self.error or f"{self.what} stopped ({type(exc).__name__}: {exc})"
        self._open = False

    def _pump(self) -> None:
        while not self._stop.wait(PUMP_PERIOD):
            self._read_status()
            if _monotonic() < self._due:
                continue
            with self._passing:
                try:
                    self._pass()
                except OSError as exc:
                    self._failed(exc)
                    return
        with self._passing:  # the last pass (close): everything, waiting for the child as long as it takes
            try:
                os.set_blocking(self._fd, True)
                rest = self._unsent + self._take()
                self._unsent = []
                for buf in rest:
                    self._send(buf)
            except OSError as exc:
                self._failed(exc)

    def poll(self) -> None:
        """A pass from the caller's thread if one is due (:data:`FLUSH_ROWS` queued, or :data:`PASS_PERIOD` since
        the last): the plant calls it after a sample's sends, so that a pass never delays them, and no other
        thread is woken for it."""
        if len(self._queue) >= FLUSH_ROWS or _monotonic() >= self._due:
            self._pass_now()

    def close(self) -> None:
        """Pipe what is queued, close the child's input and wait until it has finished.  Idempotent; OSError
        with the child's error if it failed."""
        with self._state:
            if self.closed:
                return
            self.closed, self._open = True, False
        self._stop.set()
        self._pump_thread.join()
        try:
            self._proc.stdin.close()
        except OSError:
            pass
        code = self._proc.wait()
        os.set_blocking(self._status, True)
        self._read_status(final=True)
        os.close(self._status)
        if code != 0 and self.error is None:
            self.error = f"{self.what} exited with status {code}"
        if self.error is not None:
            raise OSError(self.error)
