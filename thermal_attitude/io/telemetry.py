"""The plant's telemetry messages for whole simulation runs, as CDR rows (vectorized ``to_messages``)."""

from __future__ import annotations

import numpy as np

from ..topics import planar as M
from .cdr import encode_rows, serialize


def _quaternion_columns(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """z and w of messages.quaternion_z(theta) per sample (the same function, so the same bits)."""
    q = np.array([M.quaternion_z(float(x)) for x in theta]).reshape(-1, 4)
    return q[:, 2], q[:, 3]


def telemetry_columns(out: dict[str, np.ndarray]) -> dict[str, dict[str, np.ndarray]]:
    """Per telemetry topic, the message fields that vary from sample to sample and their values.

    This is :func:`thermal_attitude.topics.planar.to_messages` for whole arrays; every other field (frames,
    covariances, constants) is taken from ``to_messages`` itself, and :func:`telemetry_rows` checks
    the result against ``to_messages`` on sample rows.
    """
    qz, qw = _quaternion_columns(out["theta"])
    return {
        "attitude": {"quaternion.z": qz, "quaternion.w": qw},
        "imu": {"orientation.z": qz, "orientation.w": qw, "angular_velocity.z": out["theta_dot"]},
        "theta": {"data": out["theta"]},
        "disturbance_torque": {"wrench.torque.z": out["T_TID"]},
        "tip_deflection": {"vector.y": out["tip"]},
        "delta_T": {"temperature": out["dT"]},
        "thermal_moment": {"wrench.torque.z": out["M_T"]},
        "angular_momentum": {"vector.z": out["H"]},
        "sun_flux_applied": {"vector.x": out["S"], "vector.y": out["t_S"]},
        "control_torque_applied": {"wrench.torque.z": out["u"]},
    }


def flux_since(t: np.ndarray, S: np.ndarray) -> np.ndarray:
    """Sim time at which the flux took its current value, per sample (the plant's ``t_S``)."""
    changed = np.flatnonzero(np.diff(S) != 0) + 1
    last = np.zeros(len(t), dtype=np.int64)
    last[changed] = changed
    return t[np.maximum.accumulate(last)]


def stamps_ns(t: np.ndarray) -> np.ndarray:
    """Header stamps (ns) of sim times t (s), rounded like the node (round(t * 1e9))."""
    t = np.asarray(t, dtype=float)
    if not np.all(np.isfinite(t)) or (len(t) and t.min() < 0):
        raise ValueError("sim times must be finite and >= 0 to be MCAP log times")
    return np.array([round(x * 1e9) for x in t], dtype=np.int64)


def sample_row(out: dict[str, np.ndarray], k: int) -> dict[str, float]:
    return {key: float(v[k]) for key, v in out.items()}


def telemetry_rows(out: dict[str, np.ndarray], stamps: np.ndarray, frame_id: str, reference_frame_id: str,
                   topics) -> list[tuple[str, type, np.ndarray]]:
    """[(topic, class, (n, L) payloads)] of the planar telemetry ``topics`` for every sample of ``out``
    (:func:`encoded_rows` of ``messages.to_messages`` and :func:`telemetry_columns`)."""
    return encoded_rows(lambda k: M.to_messages(sample_row(out, k), int(stamps[k]), frame_id, reference_frame_id),
                        telemetry_columns(out), stamps, topics)


def encoded_rows(messages_at, columns: dict[str, dict[str, np.ndarray]], stamps: np.ndarray,
                 topics) -> list[tuple[str, type, np.ndarray]]:
    """[(topic, class, (n, L) payloads)] of ``topics`` for every sample, from per-topic varying ``columns``.

    ``messages_at(k)`` is the node's message mapping ({topic: message}) of sample k.  The template of each
    topic is ``messages_at(0)``; the vectorized rows are compared with ``serialize(messages_at(k))`` at the
    first, middle and last sample (RuntimeError if any byte differs, which would mean the two conversions
    have drifted apart).
    """
    n = len(stamps)
    templates = messages_at(0)
    result = []
    for topic in topics:
        template = templates[topic]
        cols = dict(columns[topic])
        if hasattr(template, "header"):
            sec, nsec = np.divmod(stamps, 1_000_000_000)
            cols["header.stamp.sec"], cols["header.stamp.nanosec"] = sec, nsec
        result.append((topic, type(template), encode_rows(template, cols)))
    for k in sorted({0, n // 2, n - 1}):
        expected = messages_at(k)
        for topic, _, rows in result:
            if rows[k].tobytes() != serialize(expected[topic]):
                raise RuntimeError(f"vectorized {topic} sample {k} differs from its to_messages")
    return result
