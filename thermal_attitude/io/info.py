"""``thermal-attitude info FILE.mcap``: what a recording holds, like ``ros2 bag info``.

Topics with type, message count, rate and serialization format; duration,
start and end; compression.  Rates are in sim time (the log time of the
plant's recordings), except for /diagnostics, which the plant publishes on
the wall clock (``node.diagnostics_period``): its rate is not given.  ``FILE`` may be a rosbag2 directory holding one
.mcap file.  A truncated recording (a killed recorder), or one with a corrupt
chunk, is recovered up to the damage and described, with a warning saying
where it ends.
"""

from __future__ import annotations

import json
import os
import sys
from datetime import UTC, datetime

from .mcap_reader import McapReader

WALL_CLOCK_TOPICS = ("diagnostics",)
"""Topics (last name component) published on the wall clock: a rate in the log's sim time says nothing of them."""
PER_APPENDAGE_TOPICS = ("tip_deflection", "delta_T")
"""Topics that the 3-axis plant publishes per appendage, as ``<topic>/<name>`` (the planar plant: ``<topic>``)."""


def recorded_params(path) -> dict | None:
    """The parameter set a recording stores (Metadata ``thermal_attitude``, key ``params``, JSON), or None."""
    reader = McapReader(path)
    for record in reader.metadata.get("thermal_attitude", []):
        if "params" in record:
            return json.loads(record["params"])
    return None


def is_spacecraft_recording(path) -> bool:
    """Whether a recording holds the 3-axis plant's telemetry (its topics name it)."""
    parts = (name.strip("/").split("/") for name in McapReader(path).topics)
    return any(p in PER_APPENDAGE_TOPICS for name in parts for p in name[:-1])


def register(sub) -> None:
    """Add the ``info`` subcommand."""
    ap = sub.add_parser("info", help="summarise an MCAP recording (topics, types, counts, rates)")
    ap.add_argument("file", help="an .mcap file, or a rosbag2 directory holding one")
    ap.add_argument("--json", action="store_true", help="print the summary as JSON")
    ap.set_defaults(func=run)


def summary(reader: McapReader) -> dict:
    """The facts ``info`` prints, as a dict."""
    topics = []
    for t in sorted(reader.topics.values(), key=lambda t: t.topic):
        topics.append({
            "topic": t.topic, "type": t.type_name, "count": t.count,
            "rate_hz": None if t.topic.rsplit("/", 1)[-1] in WALL_CLOCK_TOPICS else t.rate,
            "serialization_format": t.message_encoding, "schema_encoding": t.schema_encoding,
            "first_time_ns": t.first_time, "last_time_ns": t.last_time,
        })
    return {
        "file": str(reader.path), "bytes": reader.path.stat().st_size, "profile": reader.profile,
        "library": reader.library, "complete": not reader.recovered, "truncated": reader.truncated,
        "problem": reader.problem, "readable_bytes": reader.valid_bytes, "messages": reader.message_count,
        "start_ns": reader.start_time, "end_ns": reader.end_time, "duration_s": reader.duration,
        "compression": reader.compression(), "topics": topics,
    }


def _size(n: int) -> str:
    for unit in ("B", "KiB", "MiB", "GiB"):
        if n < 1024 or unit == "GiB":
            return f"{n:.1f} {unit}" if unit != "B" else f"{n} B"
        n /= 1024
    return f"{n} B"


def _time(ns: int | None) -> str:
    if ns is None:
        return "-"
    wall = datetime.fromtimestamp(ns // 1_000_000_000, UTC).strftime("%Y-%m-%d %H:%M:%S")
    return f"{wall}.{ns % 1_000_000_000:09d} UTC ({ns / 1e9:.9f} s)"


def format_summary(s: dict) -> str:
    """The human-readable report of :func:`summary`."""
    status = "complete" if s["complete"] else (
        f"recovered from a truncated file ({s['problem']}); {s['readable_bytes']} of {s['bytes']} bytes readable"
        if s["truncated"] else "recovered (no summary section)")
    lines = [
        f"Files:             {s['file']}",
        f"Bag size:          {_size(s['bytes'])}",
        "Storage id:        mcap",
        f"Profile:           {s['profile'] or '-'} (written by {s['library'] or 'unknown'})",
        f"Status:            {status}",
        f"Duration:          {s['duration_s']:.9f}s",
        f"Start:             {_time(s['start_ns'])}",
        f"End:               {_time(s['end_ns'])}",
        f"Messages:          {s['messages']}",
        f"Compression:       {', '.join(s['compression']) or 'none'}",
        "Topic information:" + ("" if s["topics"] else " none"),
    ]
    width_t = max((len(t["topic"]) for t in s["topics"]), default=0)
    width_y = max((len(t["type"]) for t in s["topics"]), default=0)
    width_c = max((len(str(t["count"])) for t in s["topics"]), default=0)
    for t in s["topics"]:
        rate = (f"{t['rate_hz']:.6g} Hz" if t["rate_hz"] is not None
                else "wall clock" if t["topic"].rsplit("/", 1)[-1] in WALL_CLOCK_TOPICS else "-")
        lines.append(f"  Topic: {t['topic']:<{width_t}} | Type: {t['type']:<{width_y}} | Count: {t['count']:>{width_c}}"
                     f" | Rate: {rate:>12} | Serialization Format: {t['serialization_format']}")
    return "\n".join(lines)


def run(args) -> int:
    """Print the summary of ``args.file``; McapReadError (a ValueError) becomes the CLI's one-line error."""
    reader = McapReader(args.file)
    s = summary(reader)
    try:
        print(json.dumps(s, indent=2) if args.json else format_summary(s), flush=True)
    except BrokenPipeError:  # the reader of stdout went away (``info … | head``): end quietly, as Unix tools do
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # nor complain at the exit's flush
        return 0
    if reader.truncated:
        print(f"thermal-attitude info: warning: {args.file} is truncated ({reader.problem}); "
              f"{reader.message_count} messages recovered", file=sys.stderr)
    return 0
