"""Processes and sockets around Rerun's sinks: the viewer executable, free ports, waiting for a listener.

Rerun's servers bind 0.0.0.0 by default; everything here binds the address
it is given (127.0.0.1 unless the user asks otherwise).
"""

from __future__ import annotations

import ipaddress
import os
import shutil
import socket
import subprocess
import time
from pathlib import Path


def rerun_executable() -> str:
    """Path of the ``rerun`` binary shipped with rerun-sdk (the rerun_cli package), else ``rerun`` on PATH."""
    import rerun_cli

    exe = Path(rerun_cli.__file__).parent / "rerun"
    if exe.exists():
        return str(exe)
    found = shutil.which("rerun")
    if found is None:
        raise OSError("the rerun viewer executable was not found (rerun-sdk installs it)")
    return found


def free_port(bind: str) -> int:
    """A TCP port that is free on ``bind`` right now."""
    family = socket.AF_INET6 if ipaddress.ip_address(bind).version == 6 else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as s:
        s.bind((bind, 0))
        return s.getsockname()[1]


def wait_listening(host: str, port: int, timeout: float, proc: subprocess.Popen | None = None) -> None:
    """Return once something accepts TCP connections at host:port; OSError on timeout or if proc exited."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if proc is not None and proc.poll() is not None:
            raise OSError(f"rerun exited with status {proc.returncode} before listening on {host}:{port}")
        try:
            with socket.create_connection((host, port), timeout=0.5):
                return
        except OSError:
            time.sleep(0.1)
    raise OSError(f"nothing listening on {host}:{port} after {timeout:g} s")


def connect_host(bind: str) -> str:
    """Address a client uses for a server bound to ``bind`` (the wildcard binds are reached via loopback)."""
    return {"0.0.0.0": "127.0.0.1", "::": "::1"}.get(bind, bind)  # noqa: S104


def grpc_url(host: str, port: int) -> str:
    """The ``rerun+http://HOST:PORT/proxy`` URL of a gRPC server (IPv6 hosts in brackets)."""
    host = f"[{host}]" if ipaddress.ip_address(host).version == 6 else host
    return f"rerun+http://{host}:{port}/proxy"


def child_env() -> dict:
    """The environment for a viewer or server process started for the user."""
    env = dict(os.environ)
    env.setdefault("RERUN_APP_ONLY", "true")  # a viewer started for us: no first-run analytics prompt
    return env


def die_with_parent() -> None:
    """In the child before exec (Linux): SIGTERM when the thread that started it ends, e.g. the plant is killed."""
    import ctypes
    import signal

    PR_SET_PDEATHSIG = 1
    ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)


def check_port(name: str, value) -> int | None:
    """``value`` as a TCP port (None passes through; 0 means "pick a free one"); ValueError otherwise."""
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= 65535:
        raise ValueError(f"{name} must be an int in 0..65535 (0 = pick a free port), got {value!r}")
    return value


def stop_process(proc: subprocess.Popen) -> None:
    """Terminate a child we started (its own process group), then kill it if it lingers."""
    import signal

    for sig, wait in ((signal.SIGTERM, 5.0), (signal.SIGKILL, 5.0)):
        if proc.poll() is not None:
            return
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            return
        try:
            proc.wait(timeout=wait)
        except subprocess.TimeoutExpired:
            continue
