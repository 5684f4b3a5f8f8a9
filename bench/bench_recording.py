"""What recording costs the plant: fast mode with MCAP and the Rerun mirror on and off, and the batch ``--mcap``.

1. The plant node in fast mode (boom preset, ``node.real_time_factor: 0``, ``publish_rate: 100``, dt 10 ms), its
   own achieved real-time factor from /diagnostics (median of the windows after a warm-up), in four arms run
   alternately, the order rotated every round: recording and mirror off; ``log.mcap_path`` (zstd); ``rerun.mode:
   save``; both.  Ratios to the off arm of the same run: goals >= 0.9 (MCAP), >= 0.9 (Rerun), >= 0.8 (both).
   The MCAP arms also report the messages the logger dropped (``mcap_dropped_messages``: 0 means every sample is
   in the file), the mirror arms the rows the mirror sent and dropped, and all of them the CPU of the plant's
   child processes (the MCAP writer, the Rerun mirror), apart from the plant's.
2. ``thermal-attitude simulate config/boom.yaml --duration 600`` with ``--mcap`` against the same run with
   ``--out run.csv``, wall time of the whole process, alternately, best of N: goal <= 1.3x.
3. The writer alone, the same 600 s of rows: :class:`~thermal_attitude.io.mcap_file.McapFile` (what the logger
   writes with) against ``mcap.writer.Writer`` (one ``add_message`` per message, the logger's writer before),
   messages per second; the two files hold the same records (test_mcap_identity.py).

The load average is printed at the start and the end: the machine is shared, so compare ratios, not times.
"""

from __future__ import annotations

import os
import random
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent))

from bench_rerun import _node_rate  # noqa: E402
from timing import best_of, row  # noqa: E402

from thermal_attitude.io.mcap_file import McapFile  # noqa: E402
from thermal_attitude.io.telemetry import flux_since, stamps_ns, telemetry_rows  # noqa: E402
from thermal_attitude.model import params as P  # noqa: E402
from thermal_attitude.model.planar.presets import BOOM  # noqa: E402
from thermal_attitude.model.planar.simulate import simulate  # noqa: E402
from thermal_attitude.topics import planar as M  # noqa: E402

CONFIG = HERE.parent / "config" / "boom.yaml"
ARMS = ("off", "mcap", "rerun", "both")
GOALS = {"mcap": 0.9, "rerun": 0.9, "both": 0.8}


def settings(quick: bool) -> dict:
    if quick:
        return {"windows": 4, "warmup": 2, "rounds": 2, "batch_repeats": 2, "writer_repeats": 2}
    return {"windows": 6, "warmup": 2, "rounds": 5, "batch_repeats": 3, "writer_repeats": 3}


def _arm(arm: str, tmp: Path, env: dict, cfg: dict, k: int) -> dict:
    extra = (f"log.mcap_path:={str(tmp / f'arm{k}.mcap')!r}",) if arm in ("mcap", "both") else ()
    return _node_rate("save" if arm in ("rerun", "both") else "off", tmp, env, cfg, extra)


def node_arms(cfg: dict) -> dict[str, list[dict]]:
    """Every arm once per round, the starting arm rotated each round, in a fresh ROS domain of its own."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(random.SystemRandom().randint(101, 200)),
               ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONPATH=str(HERE.parent))
    out: dict[str, list[dict]] = {arm: [] for arm in ARMS}
    with tempfile.TemporaryDirectory() as tmp:
        env["ROS_LOG_DIR"] = str(Path(tmp) / "ros_log")
        k = 0
        for r in range(cfg["rounds"]):
            for arm in ARMS[r % len(ARMS):] + ARMS[:r % len(ARMS)]:
                out[arm].append(_arm(arm, Path(tmp), env, cfg, k))
                k += 1
    return out


def batch_times(repeats: int) -> dict[str, dict]:
    """Wall seconds of the CLI's 600 s boom run written to CSV and to MCAP, alternately."""
    times: dict[str, list[float]] = {"csv": [], "mcap": []}
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(repeats):
            for kind, args in (("csv", ["--out", f"{tmp}/run.csv"]), ("mcap", ["--mcap", f"{tmp}/run.mcap"])):
                t0 = time.perf_counter()
                subprocess.run([sys.executable, "-m", "thermal_attitude.cli", "simulate", str(CONFIG),
                                "--duration", "600", *args], check=True, env=env, stdout=subprocess.DEVNULL)
                times[kind].append(time.perf_counter() - t0)
    return times


def _rows(duration: float):
    p = P.validate(BOOM)
    out = {k: np.asarray(v, dtype=float) for k, v in simulate(p, duration=duration).items()}
    out["t_S"] = flux_since(out["t"], out["S"])
    stamps = stamps_ns(out["t"])
    return telemetry_rows(out, stamps, "body", "inertial", M.OUTPUT_TOPICS), stamps


def writer_rates(repeats: int, tmp: Path) -> dict[str, dict]:
    """The same rows through McapFile (blocks of 4096 rows) and through mcap.writer.Writer (one add_message each)."""
    from mcap.writer import CompressionType, Writer

    columns, stamps = _rows(600.0)
    n = len(stamps) * len(columns)

    def ours():
        with open(tmp / "ours.mcap", "wb") as f:
            file = McapFile(f, "zstd", 1 << 20, 500_000_000, profile="ros2", library="bench")
            cids = tuple(range(1, len(columns) + 1))
            for cid, (topic, cls, _) in zip(cids, columns, strict=True):
                file.add_schema(cid, cls.__name__, "ros2msg", b"")
                file.add_channel(cid, topic, "cdr", cid, {})
            t = stamps.astype(np.uint64)
            for a in range(0, len(t), 4096):
                file.add_rows(cids, t[a:a + 4096], t[a:a + 4096], [p[a:a + 4096] for _, _, p in columns])
            file.finish()

    def theirs():
        rows = [[bytes(r) for r in p] for _, _, p in columns]
        with open(tmp / "theirs.mcap", "wb") as f:
            w = Writer(f, compression=CompressionType.ZSTD)
            w.start("ros2", "bench")
            ids = [w.register_channel(topic, "cdr", w.register_schema(cls.__name__, "ros2msg", b""))
                   for topic, cls, _ in columns]
            for k, t in enumerate(stamps.tolist()):
                for cid, data in zip(ids, rows, strict=True):
                    w.add_message(cid, t, data[k], t, k)
            w.finish()

    return {"n": n, "ours": best_of(ours, repeats), "theirs": best_of(theirs, repeats)}


def run(quick: bool = False) -> dict:
    """Benchmark entry point (see bench/run_all.py)."""
    cfg = settings(quick)
    load_start = os.getloadavg()
    nodes = node_arms(cfg)
    batch = batch_times(cfg["batch_repeats"])
    with tempfile.TemporaryDirectory() as tmp:
        writer = writer_rates(cfg["writer_repeats"], Path(tmp))
    load_end = os.getloadavg()
    rtf = {arm: statistics.median(r["rtf"] for r in runs) for arm, runs in nodes.items()}
    reps = "; ".join(f"{arm} " + ", ".join(f"x{r['rtf']:.0f}" for r in runs) for arm, runs in nodes.items())
    cpu = {arm: min(r["cpu_per_sim_s"] for r in runs) * 1e3 for arm, runs in nodes.items()}
    cpus = ", ".join(f"{arm} {ms:.2f}" for arm, ms in cpu.items())
    child = {arm: min(r["child_cpu_per_sim_s"] for r in runs) * 1e3 for arm, runs in nodes.items()}
    cpus += "; its child processes, the MCAP writer and the Rerun mirror (ms, best run): " + ", ".join(
        f"{a} {child[a]:.2f}" for a in ("mcap", "rerun", "both"))
    dropped = {arm: [int(r["last"].get("mcap_dropped_messages", 0)) for r in nodes[arm]] for arm in ("mcap", "both")}
    mirrored = {arm: [(int(r["last"].get("rerun_sent_rows", 0)), int(r["last"].get("rerun_dropped_rows", 0)))
                      for r in nodes[arm]] for arm in ("rerun", "both")}
    load = f"load average {load_start[0]:.1f} at the start, {load_end[0]:.1f} at the end (2 logical CPUs shared)"
    results = []
    for arm, what in (("mcap", "log.mcap_path (zstd)"), ("rerun", "rerun.mode save"), ("both", "both")):
        ratio = rtf[arm] / rtf["off"]
        note = (f"median of {cfg['rounds']} alternating runs per arm: {reps}; plant process CPU per sim s (ms, best "
                f"run): {cpus}; {load}")
        if arm in dropped:
            note += f"; MCAP messages dropped per run {dropped[arm]}"
        if arm in mirrored:
            note += f"; Rerun rows (sent, dropped) per run {mirrored[arm]}"
        results.append(row(f"plant fast mode, 100 Hz telemetry: real-time factor with {what}", rtf[arm], "x",
                           baseline="recording and mirror off, same run", baseline_value=rtf["off"], ratio=ratio,
                           goal=f">= {GOALS[arm]:g}x the off arm", goal_met=ratio >= GOALS[arm], note=note))
    csv, mcap = min(batch["csv"]), min(batch["mcap"])
    results.append(row("batch simulate --mcap, 600 s boom at 100 Hz (600k messages), whole process", mcap, "s",
                       baseline="the same run with --out run.csv", baseline_value=csv, ratio=mcap / csv,
                       goal="<= 1.3x the CSV run", goal_met=mcap / csv <= 1.3,
                       note=f"best of {cfg['batch_repeats']} alternating; runs csv "
                            f"{[round(x, 2) for x in batch['csv']]}, mcap {[round(x, 2) for x in batch['mcap']]}; "
                            f"ratio = mcap / csv; {load}"))
    n, ours, theirs = writer["n"], writer["ours"]["min"], writer["theirs"]["min"]
    results.append(row("MCAP writer alone, 600k pre-serialized messages (zstd)", n / ours, "msg/s",
                       baseline="mcap.writer.Writer, one add_message per message", baseline_value=n / theirs,
                       ratio=theirs / ours, note=f"best of {cfg['writer_repeats']}: McapFile {ours:.3f} s, "
                                                 f"Writer {theirs:.3f} s; {load}"))
    return {"name": "recording", "results": results,
            "scenario": "boom preset, fast mode, 100 Hz telemetry (10 topics + /clock); batch: 600 s at 100 Hz"}


if __name__ == "__main__":
    import json

    print(json.dumps(run("--quick" in sys.argv), indent=2))
