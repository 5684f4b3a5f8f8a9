"""MCAP recording speed and size: the batch path while simulating, against the raw ``mcap`` writer.

Scenario: the boom sunrise, 600 s at dt = 0.01 s, all ten telemetry topics
(600 010 messages).  Measured in the same run, best of N:

* ours, while simulating: ``simulate`` + ``log_simulation`` (vectorized CDR
  rows, then ``mcap.writer.Writer`` with our chunk bounds, zstd), messages per
  second of the whole;
* baseline: ``mcap.writer.Writer`` (zstd, 1 MiB chunks, the library's
  defaults) fed the *same, already serialized* payloads one ``add_message`` at
  a time -- the raw writer with no simulation and no serialization.  Both
  write through the same Writer, so the ratio (< 1) is what the simulation,
  the CDR rows and the chunk bounds add;
* for reference, the per-message path the plant node uses (``to_messages`` +
  ``McapLogger.write``) and the naive one (``to_messages`` +
  ``rclpy.serialization.serialize_message`` + raw writer).

File size per simulated hour, for zstd, lz4 and no compression (100 Hz x 10
topics; half that at the node's default 50 Hz).

Usage: ``python bench/bench_mcap.py [--quick]`` (or through run_all.py).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent))

from timing import best_of, row  # noqa: E402

from thermal_attitude.io.mcap_writer import McapLogger, log_simulation  # noqa: E402
from thermal_attitude.io.telemetry import flux_since, stamps_ns, telemetry_rows  # noqa: E402
from thermal_attitude.model import params as P  # noqa: E402
from thermal_attitude.model.planar.presets import BOOM  # noqa: E402
from thermal_attitude.model.planar.simulate import simulate  # noqa: E402
from thermal_attitude.topics import planar as M  # noqa: E402

GOAL = 250_000.0  # messages/s


def prepared(p: dict, duration: float) -> tuple[dict, np.ndarray]:
    out = {k: np.asarray(v, dtype=float) for k, v in simulate(p, duration=duration).items()}
    out["t_S"] = flux_since(out["t"], out["S"])
    return out, stamps_ns(out["t"])


def raw_writer(path: Path, payloads: list[tuple[str, str, np.ndarray]], stamps: np.ndarray) -> int:
    """The mcap library's Writer, one add_message per message, payloads already serialized."""
    from mcap.writer import CompressionType, Writer

    rows = [[bytes(r) for r in p] for _, _, p in payloads]
    with open(path, "wb") as f:
        w = Writer(f, compression=CompressionType.ZSTD)
        w.start("ros2", "bench")
        ids = [w.register_channel(topic, "cdr", w.register_schema(name, "ros2msg", b"")) for topic, name, _ in payloads]
        n = 0
        for k, t in enumerate(stamps.tolist()):
            for cid, data in zip(ids, rows, strict=True):
                w.add_message(cid, t, data[k], t, k)
                n += 1
        w.finish()
    return n


def per_message(path: Path, out: dict, stamps: np.ndarray, serializer: str) -> int:
    """Row by row through messages.to_messages: our McapLogger.write, or rclpy + the raw writer."""
    n = 0
    if serializer == "ours":
        with McapLogger(path, flush_interval=None) as log:
            for k, t in enumerate(stamps.tolist()):
                row = {key: float(v[k]) for key, v in out.items()}
                for name, msg in M.to_messages(row, t, "body").items():
                    log.write(name, msg, t)
                    n += 1
        return n
    from mcap.writer import CompressionType, Writer
    from rclpy.serialization import serialize_message

    with open(path, "wb") as f:
        w = Writer(f, compression=CompressionType.ZSTD)
        w.start("ros2", "bench")
        ids = {name: w.register_channel("/" + name, "cdr", w.register_schema(name, "ros2msg", b""))
               for name in M.OUTPUT_TOPICS}
        for k, t in enumerate(stamps.tolist()):
            row = {key: float(v[k]) for key, v in out.items()}
            for name, msg in M.to_messages(row, t, "body").items():
                w.add_message(ids[name], t, serialize_message(msg), t, k)
                n += 1
        w.finish()
    return n


def run(quick: bool = False) -> dict:
    p = P.validate(BOOM)
    duration = 120.0 if quick else 600.0
    repeats = 2 if quick else 3
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)

        def ours():
            return log_simulation(simulate(p, duration=duration), tmp / "ours.mcap", p)["messages"]

        t_ours = best_of(ours, repeats)
        n = t_ours["value"]
        out, stamps = prepared(p, duration)
        payloads = [(f"/{topic}", f"{cls.__module__.split('.')[0]}/msg/{cls.__name__}", rows)
                    for topic, cls, rows in telemetry_rows(out, stamps, "body", "inertial", M.OUTPUT_TOPICS)]
        t_raw = best_of(lambda: raw_writer(tmp / "raw.mcap", payloads, stamps), repeats)
        assert t_raw["value"] == n
        rate_ours, rate_raw = n / t_ours["min"], n / t_raw["min"]
        results.append(row(
            "MCAP write throughput while simulating (simulate + log_simulation, zstd)", rate_ours, "msg/s",
            baseline="mcap.writer.Writer, zstd, same pre-serialized payloads, one add_message each",
            baseline_value=rate_raw, ratio=rate_ours / rate_raw, goal=">= 250k msg/s", goal_met=rate_ours >= GOAL,
            note=f"{n} messages, {duration:g} s sim at dt 0.01 s x 10 topics; ours min of {repeats} "
                 f"{t_ours['min']:.3f} s (median {t_ours['median']:.3f} s); raw writer {t_raw['min']:.3f} s "
                 "(serialization and simulation not included)"))
        m = len(stamps) // 5  # the per-message paths are slow: a fifth of the run
        short = {k: v[:m] for k, v in out.items()}
        t_node = best_of(lambda: per_message(tmp / "node.mcap", short, stamps[:m], "ours"), 1)
        t_naive = best_of(lambda: per_message(tmp / "naive.mcap", short, stamps[:m], "rclpy"), 1)
        results.append(row(
            "per-message path (to_messages + McapLogger.write, as the plant node)", t_node["value"] / t_node["min"],
            "msg/s", baseline="to_messages + rclpy serialize_message + mcap.writer.Writer",
            baseline_value=t_naive["value"] / t_naive["min"], ratio=t_naive["min"] / t_node["min"],
            note=f"{t_node['value']} messages; message construction in to_messages dominates"))
        for compression in ("zstd", "lz4", "none"):
            path = tmp / f"size_{compression}.mcap"
            info = log_simulation(out, path, p, compression=compression)
            per_hour = info["bytes"] / duration * 3600
            results.append(row(f"file size per simulated hour, {compression}", per_hour / 1e6, "MB/h",
                               note=f"{info['bytes']} bytes for {duration:g} s, 100 Hz x 10 topics "
                                    f"({info['bytes'] / n:.1f} B/message incl. 16 B message index); "
                                    "the node's default 50 Hz halves it"))
    results.append(row("data lost on SIGKILL (bound)", 0.5, "s of log time",
                       note="the open chunk: chunk_span 0.5 s of log time and flush_interval 0.5 s of wall time; "
                            "test_mcap_recovery measures it"))
    return {"name": "mcap", "scenario": f"boom sunrise, {duration:g} s at dt = 0.01 s, 10 telemetry topics",
            "results": results}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    print(json.dumps(run(ap.parse_args().quick), indent=2))


if __name__ == "__main__":
    main()
