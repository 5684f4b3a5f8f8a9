"""What rosbag2 (Jazzy) keeps beside the messages: offered QoS profiles and the bag metadata, as YAML.

QoS entries are dicts in rosbag2's metadata format version 9 (policies as
lower-case strings, durations as ``{sec, nsec}``).  :func:`qos_dict` converts
any QoS profile object with rclpy's attribute names; :func:`default_qos` gives
the plant's default QoS per topic without importing rclpy.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

from ..topics import planar as M

ROS_DISTRO = "jazzy"
BAG_VERSION = 9  # rosbag2 metadata version of Jazzy (QoS policies as strings)
_INFINITE = (9223372036, 854775807)  # RMW_DURATION_INFINITE as {sec, nsec}


def _duration(d) -> tuple[int, int]:
    """A Duration as rosbag2's {sec, nsec}; 0 (= "default") is what Fast DDS applies: infinite."""
    ns = d.nanoseconds
    return _INFINITE if ns == 0 else divmod(ns, 1_000_000_000)


def qos_dict(profile) -> dict:
    """An rclpy QoSProfile (or any object with its attributes) as one ``offered_qos_profiles`` entry."""
    liveliness = profile.liveliness.name.lower()
    return {
        "history": profile.history.name.lower(),
        "depth": int(profile.depth),
        "reliability": profile.reliability.name.lower(),
        "durability": profile.durability.name.lower(),
        "deadline": _duration(profile.deadline),
        "lifespan": _duration(profile.lifespan),
        "liveliness": "automatic" if liveliness == "system_default" else liveliness,
        "liveliness_lease_duration": _duration(profile.liveliness_lease_duration),
        "avoid_ros_namespace_conventions": bool(profile.avoid_ros_namespace_conventions),
    }


def _entry(reliability: str, depth: int) -> dict:
    return {"history": "keep_last", "depth": depth, "reliability": reliability, "durability": "volatile",
            "deadline": _INFINITE, "lifespan": _INFINITE, "liveliness": "automatic",
            "liveliness_lease_duration": _INFINITE, "avoid_ros_namespace_conventions": False}


def default_qos(topic: str) -> dict:
    """The QoS entry the plant offers on ``topic`` by default (``thermal_attitude.ros.qos``).

    Telemetry: sensor-data profile (best effort, keep last 5); commands and /diagnostics: reliable,
    keep last 10; /clock: reliable, keep last 10; any other topic: rclpy's default (reliable, keep
    last 10).  Pass ``qos=`` to McapLogger when the node is configured otherwise.
    """
    name = topic.lstrip("/")
    if name in M.TOPICS and M.TOPICS[name][1] == M.TELEMETRY:
        return _entry("best_effort", 5)
    return _entry("reliable", 10)


def _yaml_qos_entry(q: dict) -> list[str]:
    lines = []
    for key, value in q.items():
        if isinstance(value, tuple):
            lines += [f"{key}:", f"  sec: {value[0]}", f"  nsec: {value[1]}"]
        elif isinstance(value, bool):
            lines.append(f"{key}: {'true' if value else 'false'}")
        else:
            lines.append(f"{key}: {value}")
    return [("- " if i == 0 else "  ") + line for i, line in enumerate(lines)]


def qos_yaml(entries: list[dict]) -> str:
    """rosbag2's ``offered_qos_profiles`` channel metadata (yaml-cpp block style)."""
    return "\n".join(line for q in entries for line in _yaml_qos_entry(q))


def _yaml_str(s: str) -> str:
    return json.dumps(s)  # a JSON string is a valid YAML double-quoted scalar


@dataclass
class TopicRecord:
    """One recorded topic as the bag metadata lists it."""

    topic: str
    type_name: str
    type_hash: str
    qos: list[dict]
    encoding: str = "cdr"
    count: int = 0


def bag_metadata_yaml(file_name: str, topics: list[TopicRecord], start: int, end: int) -> str:
    """rosbag2's BagMetadata (version 9) as YAML, as stored in the ``rosbag2`` Metadata record.

    ``start`` and ``end`` are the first and last log times (ns) of the file's messages.
    """
    count = sum(t.count for t in topics)
    duration = max(0, end - start) if count else 0
    start = start if count else 0
    lines = [
        f"version: {BAG_VERSION}",
        "storage_identifier: mcap",
        "duration:",
        f"  nanoseconds: {duration}",
        "starting_time:",
        f"  nanoseconds_since_epoch: {start}",
        f"message_count: {count}",
        "topics_with_message_count:" + ("" if topics else " []"),
    ]
    for t in topics:
        lines += [
            "  - topic_metadata:",
            f"      name: {_yaml_str(t.topic)}",
            f"      type: {t.type_name}",
            f"      serialization_format: {t.encoding}",
            "      offered_qos_profiles:" + ("" if t.qos else " []"),
        ]
        lines += ["        " + line for q in t.qos for line in _yaml_qos_entry(q)]
        lines += [
            f"      type_description_hash: {_yaml_str(t.type_hash)}",
            f"    message_count: {t.count}",
        ]
    lines += [
        'compression_format: ""',
        'compression_mode: ""',
        "relative_file_paths:",
        f"  - {_yaml_str(file_name)}",
        "files:",
        f"  - path: {_yaml_str(file_name)}",
        "    starting_time:",
        f"      nanoseconds_since_epoch: {start}",
        "    duration:",
        f"      nanoseconds: {duration}",
        f"    message_count: {count}",
        "custom_data: ~",
        f"ros_distro: {ROS_DISTRO}",
    ]
    return "\n".join(lines)
