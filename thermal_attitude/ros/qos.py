"""QoS profiles of the plant's topic kinds (``command`` and ``telemetry``)."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from ..topics.planar import COMMAND, TELEMETRY


def qos(kind: str, reliability: str = "best_effort", depth: int = 5) -> QoSProfile:
    """QoS of a topic kind: ``command`` is reliable (keep last 10); ``telemetry`` follows the arguments.

    The telemetry default is the sensor-data profile (best effort, keep last
    5, volatile).  A best-effort subscription matches either telemetry
    setting; a reliable one needs ``reliable`` telemetry.
    """
    if kind == COMMAND:
        return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
    if kind != TELEMETRY:
        raise ValueError(f"QoS kind must be {COMMAND!r} or {TELEMETRY!r}, got {kind!r}")
    policy = {"best_effort": ReliabilityPolicy.BEST_EFFORT, "reliable": ReliabilityPolicy.RELIABLE}[reliability]
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=int(depth), reliability=policy,
                      durability=DurabilityPolicy.VOLATILE)
