"""On-demand Basilisk venv for the speed peer (never a runtime or test dependency).

Basilisk (PyPI ``bsk``) pins its own numpy and pandas, so it lives in a venv of
its own: ``$THERMAL_ATTITUDE_BSK_VENV`` if set, else
``~/.cache/thermal_attitude/bsk-venv``.  :func:`ensure` reuses a venv whose
Python imports Basilisk, otherwise creates it and runs ``pip install bsk``.
Set ``THERMAL_ATTITUDE_NO_BSK_INSTALL=1`` to forbid the install (the benchmark
then reports why the peer is missing).  Nothing here raises: the caller gets
the interpreter path or the reason there is none.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

INSTALL_TIMEOUT_S = 900.0
"""Upper bound on venv creation plus ``pip install bsk``."""


def venv_dir() -> Path:
    """Where the Basilisk venv lives."""
    override = os.environ.get("THERMAL_ATTITUDE_BSK_VENV")
    return Path(override).expanduser() if override else Path.home() / ".cache" / "thermal_attitude" / "bsk-venv"


def _python(venv: Path) -> Path:
    return venv / ("Scripts/python.exe" if os.name == "nt" else "bin/python")


def basilisk_version(python: Path) -> str | None:
    """Basilisk version importable by ``python``, or None."""
    if not python.exists():
        return None
    try:
        out = subprocess.run([str(python), "-c", "from Basilisk import __version__ as v; print(v)"],
                             capture_output=True, text=True, timeout=120)
    except (OSError, subprocess.SubprocessError):
        return None
    return (out.stdout.strip() or None) if out.returncode == 0 else None


def _run(cmd: list[str], timeout: float) -> str | None:
    """Run cmd; None on success, else a one-line reason."""
    try:
        out = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return f"{' '.join(cmd[:3])} timed out after {timeout:.0f} s"
    except OSError as exc:
        return f"{cmd[0]}: {exc}"
    if out.returncode != 0:
        lines = [ln for ln in (out.stderr or out.stdout).splitlines() if ln.strip() and "WARNING" not in ln]
        return f"{' '.join(cmd[:4])} exited {out.returncode}: {lines[-1] if lines else 'no output'}"
    return None


def ensure() -> tuple[Path | None, str]:
    """(python of the Basilisk venv, description) or (None, reason it is unavailable)."""
    venv = venv_dir()
    python = _python(venv)
    version = basilisk_version(python)
    if version:
        return python, f"Basilisk {version} in {venv}"
    if os.environ.get("THERMAL_ATTITUDE_NO_BSK_INSTALL") == "1":
        return None, f"Basilisk not installed in {venv} and THERMAL_ATTITUDE_NO_BSK_INSTALL=1"
    base = getattr(sys, "_base_executable", None) or sys.executable
    if not python.exists():
        reason = _run([base, "-m", "venv", str(venv)], INSTALL_TIMEOUT_S)
        if reason:
            return None, f"could not create the Basilisk venv: {reason}"
    reason = _run([str(python), "-m", "pip", "install", "--quiet", "bsk"], INSTALL_TIMEOUT_S)
    if reason:
        return None, f"pip install bsk failed: {reason}"
    version = basilisk_version(python)
    if not version:
        return None, f"bsk installed in {venv} but 'import Basilisk' fails"
    return python, f"Basilisk {version} in {venv} (installed now)"


if __name__ == "__main__":
    path, why = ensure()
    print(path if path else "unavailable", "-", why)
    sys.exit(0 if path else 1)
