"""Run every benchmark and write bench/results.json and bench/results.md.

Usage::

    python bench/run_all.py [--quick] [--only NAME[,NAME...]] [--timeout S]

Every ``bench/bench_*.py`` module that defines ``run(quick: bool) -> dict`` is
a benchmark; NAME is the part after ``bench_`` (``--only propagation,modes``).
Each runs in its own subprocess, so a missing dependency, an exception or a
hang (``--timeout``, default 1800 s, 600 s with ``--quick``) is reported as a
failed entry and the rest continue.  With ``--only``, the other entries of an
existing results.json are kept.  Benchmarks report; they never assert
wall-clock limits.

``run`` returns::

    {"name": str,                      # short name, e.g. "propagation"
     "scenario": str,                  # optional: what was run (horizon, step, preset)
     "results": [{"metric": str,       # what was measured
                  "value": float,      # our figure
                  "unit": str,         # "s", "us/step", "states/s", "MB/s", ...
                  "baseline": str | None,         # the peer or baseline measured in the same run
                  "baseline_value": float | None, # its figure, same unit
                  "ratio": float | None,          # > 1 means better than the baseline: peer time / our
                                                  # time for costs, our rate / peer rate for throughputs;
                                                  # where another reading fits better the note says so
                  "goal": str | None,             # the issue's target, e.g. ">= 100x faster than Basilisk"
                  "goal_met": bool | None,        # optional
                  "note": str | None}, ...]}

Timing conventions (bench/timing.py): time.perf_counter, best of N
repetitions (min reported, median in the note), ratios from the same run.
The children run with one BLAS/OpenMP thread unless the caller sets
OPENBLAS_NUM_THREADS / OMP_NUM_THREADS / MKL_NUM_THREADS itself: the
matrices are small, and on a shared machine extra BLAS threads only add noise.
"""

from __future__ import annotations

import argparse
import datetime as dt
import importlib.util
import json
import os
import platform
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
RESULTS_JSON = HERE / "results.json"
RESULTS_MD = HERE / "results.md"
THREAD_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
ROW_KEYS = ("metric", "value", "unit", "baseline", "baseline_value", "ratio", "goal", "goal_met", "note")


def discover() -> dict[str, Path]:
    """name -> path of every bench/bench_*.py."""
    return {p.stem.removeprefix("bench_"): p for p in sorted(HERE.glob("bench_*.py"))}


def cpu_model() -> str:
    """CPU model name from /proc/cpuinfo (or platform's guess)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def machine() -> dict:
    """Date, host, CPU, core count, load, Python and numpy versions."""
    import numpy

    try:
        load = os.getloadavg()
    except OSError:
        load = None
    return {
        "date": dt.datetime.now(dt.UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "hostname": socket.gethostname(),
        "cpu": cpu_model(),
        "nproc": os.cpu_count(),
        "loadavg_1_5_15": None if load is None else [round(x, 2) for x in load],
        "python": platform.python_version(),
        "numpy": numpy.__version__,
        "platform": platform.platform(),
        "blas_threads": {k: os.environ.get(k, "1") for k in THREAD_VARS},
    }


def child(path: Path, quick: bool, out: Path) -> int:
    """In the subprocess: import one bench module, run it, write its dict as JSON to ``out``."""
    sys.path[:0] = [str(HERE), str(REPO)]
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    run = getattr(module, "run", None)
    if not callable(run):
        raise TypeError(f"{path.name} has no run(quick) function")
    result = run(quick)
    out.write_text(json.dumps(result, default=float))
    return 0


def check(result: dict, name: str) -> dict:
    """Validate a bench's returned dict; raise ValueError naming what is wrong."""
    if not isinstance(result, dict) or not isinstance(result.get("results"), list):
        raise ValueError(f"{name}: run() must return a dict with a 'results' list")
    for r in result["results"]:
        missing = {"metric", "value", "unit"} - set(r)
        if missing:
            raise ValueError(f"{name}: result row without {sorted(missing)}: {r}")
        for key in ROW_KEYS:
            r.setdefault(key, None)
    result.setdefault("name", name)
    return result


def run_one(name: str, path: Path, quick: bool, timeout: float) -> dict:
    """Run one bench in a subprocess; its result dict, or a failure entry with the reason."""
    env = dict(os.environ)
    for var in THREAD_VARS:
        env.setdefault(var, "1")
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "result.json"
        cmd = [sys.executable, str(Path(__file__).resolve()), "--child", str(path), "--out", str(out)]
        cmd += ["--quick"] if quick else []
        proc = subprocess.Popen(cmd, cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                start_new_session=True)
        try:
            _, stderr = proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)  # the bench and anything it started (its own session)
            proc.communicate()
            return {"name": name, "error": f"timed out after {timeout:.0f} s", "results": [], "wall_s": timeout}
        wall = time.perf_counter() - t0
        if proc.returncode != 0 or not out.exists():
            lines = [ln for ln in stderr.strip().splitlines() if ln.strip()]
            return {"name": name, "error": f"exit {proc.returncode}: {lines[-1] if lines else 'no output'}",
                    "stderr_tail": lines[-15:], "results": [], "wall_s": wall}
        try:
            result = check(json.loads(out.read_text()), name)
        except ValueError as exc:
            return {"name": name, "error": str(exc), "results": [], "wall_s": wall}
    result["wall_s"] = wall
    result["quick"] = quick
    return result


def fmt(x) -> str:
    """Compact number for the Markdown table."""
    if x is None:
        return ""
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, (int, float)):
        return f"{x:.4g}"
    return str(x).replace("|", "\\|")


def markdown(doc: dict) -> str:
    """results.md: machine header, one table of every row, then failures."""
    m = doc["machine"]
    lines = [
        "# Benchmark results",
        "",
        f"Generated by `python bench/run_all.py{' --quick' if doc['quick'] else ''}` on {m['date']}, host "
        f"`{m['hostname']}`, {m['cpu']}, {m['nproc']} logical CPUs (load average {m['loadavg_1_5_15']}), "
        f"Python {m['python']}, numpy {m['numpy']}, BLAS threads {m['blas_threads']['OPENBLAS_NUM_THREADS']}.",
        "Ratio > 1 means better than the baseline measured in the same run (peer time / our time, or our rate /"
        " peer rate) unless the note says otherwise.",
        "",
        "| bench | metric | value | unit | baseline | baseline value | ratio | goal | met | note |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    failures = []
    for entry in doc["benches"]:
        if entry.get("error"):
            failures.append(f"- **{entry['name']}**: {entry['error']}")
        for r in entry["results"]:
            label = entry["name"] + (" (quick)" if entry.get("quick") else "")
            lines.append("| " + " | ".join(fmt(v) for v in (
                label, r["metric"], r["value"], r["unit"], r["baseline"], r["baseline_value"], r["ratio"],
                r["goal"], r["goal_met"], r["note"])) + " |")
    scenarios = [f"- **{e['name']}**: {e['scenario']}" for e in doc["benches"] if e.get("scenario")]
    if scenarios:
        lines += ["", "Scenarios:", ""] + scenarios
    if failures:
        lines += ["", "Benchmarks that did not run:", ""] + failures
    return "\n".join(lines) + "\n"


def merge(previous: dict | None, fresh: list[dict]) -> list[dict]:
    """Keep the previous entries not re-run now, in name order."""
    by_name = {e["name"]: e for e in (previous or {}).get("benches", [])}
    by_name.update({e["name"]: e for e in fresh})
    return [by_name[k] for k in sorted(by_name)]


def main(argv: list[str] | None = None) -> int:
    """The one command: run the benches, write results.json and results.md, print the table."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="short horizons and fewer repetitions")
    ap.add_argument("--only", default="", help="comma-separated bench names (the part after bench_)")
    ap.add_argument("--timeout", type=float, default=None, help="per-bench timeout, s")
    ap.add_argument("--child", type=Path, help=argparse.SUPPRESS)
    ap.add_argument("--out", type=Path, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        return child(args.child, args.quick, args.out)
    found = discover()
    wanted = [n.strip().removeprefix("bench_") for n in args.only.split(",") if n.strip()] or list(found)
    unknown = [n for n in wanted if n not in found]
    if unknown:
        print(f"unknown bench {', '.join(unknown)}; have {', '.join(found)}", file=sys.stderr)
        return 2
    timeout = args.timeout or (600.0 if args.quick else 1800.0)
    fresh = []
    for name in wanted:
        print(f"[bench] {name} ...", file=sys.stderr, flush=True)
        entry = run_one(name, found[name], args.quick, timeout)
        status = f"FAILED: {entry['error']}" if entry.get("error") else f"{len(entry['results'])} results"
        print(f"[bench] {name}: {status} ({entry.get('wall_s', timeout):.1f} s)", file=sys.stderr, flush=True)
        fresh.append(entry)
    previous = json.loads(RESULTS_JSON.read_text()) if args.only and RESULTS_JSON.exists() else None
    doc = {"machine": machine(), "quick": args.quick, "benches": merge(previous, fresh)}
    RESULTS_JSON.write_text(json.dumps(doc, indent=1) + "\n")
    RESULTS_MD.write_text(markdown(doc))
    print(RESULTS_MD.read_text())
    return 1 if any(e.get("error") for e in fresh) else 0


if __name__ == "__main__":
    sys.exit(main())
