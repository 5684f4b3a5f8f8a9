"""ROS 2 message types as MCAP needs them: names, ``ros2msg`` definitions, type hashes and fields.

Everything here reads the installed interface files (``share/<pkg>/msg/*.msg``
and ``*.json``) and the rosidl field descriptions of the message classes; no
rclpy is imported.
"""

from __future__ import annotations

import importlib
import json
import os
import re
import sys
from functools import cache
from pathlib import Path

from rosidl_parser import definition as D


def ros_type_name(msg_or_class) -> str:
    """``pkg/msg/Type`` of an rclpy message instance or class; TypeError for anything else."""
    cls = msg_or_class if isinstance(msg_or_class, type) else type(msg_or_class)
    if not hasattr(cls, "SLOT_TYPES") or not hasattr(cls, "get_fields_and_field_types"):
        raise TypeError(f"not a ROS 2 message: {cls!r}")
    parts = cls.__module__.split(".")
    return f"{parts[0]}/{parts[1]}/{cls.__name__}"


def split_type_name(type_name: str) -> tuple[str, str, str]:
    """``pkg/msg/Type`` or ``pkg/Type`` -> (pkg, namespace, Type); ValueError otherwise."""
    parts = type_name.split("/")
    if len(parts) == 2:
        parts.insert(1, "msg")
    if len(parts) != 3 or not all(re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*", p) for p in parts):
        raise ValueError(f"not a ROS 2 type name: {type_name!r}")
    return parts[0], parts[1], parts[2]


def message_class(type_name: str) -> type:
    """The installed rclpy class of ``pkg/msg/Type``; ValueError if the package or type is missing."""
    pkg, ns, name = split_type_name(type_name)
    try:
        cls = getattr(importlib.import_module(f"{pkg}.{ns}"), name)
    except (ImportError, AttributeError):
        raise ValueError(f"message type {type_name} is not installed") from None
    return cls


def fields(cls) -> list[tuple[str, object]]:
    """(name, rosidl type) of each field of message class ``cls``, in declaration order."""
    return list(zip(cls.get_fields_and_field_types(), cls.SLOT_TYPES, strict=True))


def nested_class(t: D.NamespacedType) -> type:
    """The message class of a nested rosidl field type."""
    return getattr(importlib.import_module(".".join(t.namespaces)), t.name)


def share_prefixes() -> list[Path]:
    """Install prefixes searched for ``share/<pkg>``: AMENT_PREFIX_PATH, then this interpreter's prefix.

    rosbag2 asks the ament index; the PyPI wheels install message packages into the venv
    (``sys.prefix/share``), which is also found when AMENT_PREFIX_PATH is unset.
    """
    prefixes = [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    return prefixes + [Path(sys.prefix)]


def interface_file(pkg: str, ns: str, name: str, ext: str) -> Path:
    """Path of ``<prefix>/share/<pkg>/<ns>/<name>.<ext>``; ValueError naming the searched prefixes."""
    for prefix in share_prefixes():
        path = prefix / "share" / pkg / ns / f"{name}.{ext}"
        if path.is_file():
            return path
    searched = ", ".join(str(p) for p in share_prefixes())
    raise ValueError(f"no {pkg}/{ns}/{name}.{ext} under share/ of {searched}")


_MSG_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_PRIMITIVES = frozenset(
    "bool byte char float32 float64 int8 uint8 int16 uint16 int32 uint32 int64 uint64 string".split()
)
_DELIMITER = "=" * 80 + "\n"


def _msg_dependencies(text: str, package: str) -> list[str]:
    """Field types of a .msg text that are messages, as ``pkg/Type``, sorted (rosbag2's std::set)."""
    deps = set()
    for match in _MSG_FIELD_TYPE.finditer(text):
        name = match.group(1)
        if name in _PRIMITIVES:
            continue
        deps.add(name if "/" in name else f"{package}/{name}")
    return sorted(deps)


@cache
def _msg_text(type_name: str) -> str:
    pkg, ns, name = split_type_name(type_name)
    return interface_file(pkg, ns, name, "msg").read_text()


@cache
def message_definition(type_name: str) -> str:
    """The ``ros2msg`` full text of ``pkg/msg/Type`` as rosbag2 stores it in a Schema record.

    The root .msg text first, then each dependency not yet seen, depth first in sorted order, each
    after a line of 80 ``=`` and a line ``MSG: pkg/Type``.
    """
    seen: set[str] = set()

    def recurse(name: str, depth: int) -> str:
        if depth <= 0:
            raise ValueError(f"message definition of {type_name} nests too deep")
        text = _msg_text(name)
        out = text
        for dep in _msg_dependencies(text, split_type_name(name)[0]):
            if dep not in seen:
                seen.add(dep)
                out += "\n" + _DELIMITER + f"MSG: {dep}\n" + recurse(dep, depth - 1)
        return out

    return recurse(type_name, 50)


@cache
def type_hash(type_name: str) -> str:
    """The type's RIHS01 hash from its ``.json`` type description (what Jazzy puts in topic_type_hash)."""
    pkg, ns, name = split_type_name(type_name)
    try:
        doc = json.loads(interface_file(pkg, ns, name, "json").read_text())
    except ValueError:
        return ""
    for entry in doc.get("type_hashes", []):
        if entry.get("type_name") == f"{pkg}/{ns}/{name}":
            return entry.get("hash_string", "")
    return ""
