"""The plant's ROS topics: one table, outputs dict → messages, and input messages → checked values.

Every name is relative, so a namespace (``--ros-args -r __ns:=/sc1``) moves
them all.  Frames (REP-103): the inertial frame N (``reference_frame_id``)
and the body frame B of the hub (``frame_id``), B1 along the undeformed
appendage, both rotations about B3 = N3 (the plant is planar).  All values
are SI.

Telemetry (published by the plant, QoS kind ``telemetry``):

=======================  ==============================  =====================================================
topic                    type                            content
=======================  ==============================  =====================================================
attitude                 geometry_msgs/QuaternionStamped  B relative to N: rotation θ about z, frame N
imu                      sensor_msgs/Imu                 orientation as ``attitude``; angular_velocity.z = θ̇
                                                         (rad/s); no linear acceleration (covariance[0] = −1);
                                                         other covariances 0 (exact simulated values), frame B
theta                    std_msgs/Float64                θ (rad), for plotting
disturbance_torque       geometry_msgs/WrenchStamped     torque.z = T_TID (N m, Eq 10), frame B
tip_deflection           geometry_msgs/Vector3Stamped    y = v(L) (m): tip displacement from the undeformed
                                                         appendage, frame B
delta_T                  sensor_msgs/Temperature         temperature = ΔT across the section (K; a difference,
                                                         so K and °C agree), variance 0
thermal_moment           geometry_msgs/WrenchStamped     torque.z = M_T (N m), frame B
angular_momentum         geometry_msgs/Vector3Stamped    z = H, total angular momentum about B3 (N m s), frame N
sun_flux_applied         geometry_msgs/Vector3Stamped    x = S in use (W/m²), y = sim time (s) at which S took
                                                         that value (NaN if the outputs do not carry it)
control_torque_applied   geometry_msgs/WrenchStamped     torque.z = u in use (N m), frame B
=======================  ==============================  =====================================================

Commands (subscribed by the plant, QoS kind ``command``): ``sun_flux``
std_msgs/Float64 (W/m²), ``illumination`` std_msgs/Float64 (0–1, flux =
illumination × thermal.S0), ``eclipse`` std_msgs/Bool (true holds the flux at
0), ``control_torque`` geometry_msgs/WrenchStamped (torque.z, N m).  The
stamp of a control torque is checked against the plant's sim time
(:func:`thermal_attitude.runtime.inbox.checked_stamp`): out-of-order, far-future and malformed stamps are
rejected like bad values.

This module imports message classes only (no rclpy), so MCAP logging and the
Rerun mirror use the same conversion as the node.
"""

from __future__ import annotations

import math

from geometry_msgs.msg import QuaternionStamped, Vector3Stamped, WrenchStamped
from sensor_msgs.msg import Imu, Temperature
from std_msgs.msg import Bool, Float64, Header

TELEMETRY = "telemetry"
"""QoS kind of the plant's outputs: the sensor-data profile (best effort, keep last 5) by default."""
COMMAND = "command"
"""QoS kind of inputs: reliable, keep last 10, volatile."""

TOPICS: dict[str, tuple[type, str]] = {
    "attitude": (QuaternionStamped, TELEMETRY),
    "imu": (Imu, TELEMETRY),
    "theta": (Float64, TELEMETRY),
    "disturbance_torque": (WrenchStamped, TELEMETRY),
    "tip_deflection": (Vector3Stamped, TELEMETRY),
    "delta_T": (Temperature, TELEMETRY),
    "thermal_moment": (WrenchStamped, TELEMETRY),
    "angular_momentum": (Vector3Stamped, TELEMETRY),
    "sun_flux_applied": (Vector3Stamped, TELEMETRY),
    "control_torque_applied": (WrenchStamped, TELEMETRY),
    "sun_flux": (Float64, COMMAND),
    "illumination": (Float64, COMMAND),
    "eclipse": (Bool, COMMAND),
    "control_torque": (WrenchStamped, COMMAND),
}
"""Relative topic name → (message class, QoS kind)."""

OUTPUT_TOPICS = tuple(name for name, (_, kind) in TOPICS.items() if kind == TELEMETRY)
INPUT_TOPICS = tuple(name for name, (_, kind) in TOPICS.items() if kind == COMMAND)
CLOCK_TOPIC = "/clock"
DIAGNOSTICS_TOPIC = "/diagnostics"

NOT_PROVIDED = -1.0
"""sensor_msgs/Imu: covariance[0] = −1 marks a field the sensor does not provide."""


def header(stamp_ns: int, frame_id: str) -> Header:
    """std_msgs/Header for a time in nanoseconds (sim time ≥ 0)."""
    h = Header(frame_id=frame_id)
    h.stamp.sec, h.stamp.nanosec = divmod(int(stamp_ns), 1_000_000_000)
    return h


def stamp_ns(msg_header: Header) -> int:
    """Nanoseconds of a header's stamp."""
    return msg_header.stamp.sec * 1_000_000_000 + msg_header.stamp.nanosec


def quaternion_z(theta: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation by θ about z."""
    return 0.0, 0.0, math.sin(0.5 * theta), math.cos(0.5 * theta)


def theta_from_quaternion(q) -> float:
    """θ in (−π, π] of a rotation about z (x and y of the quaternion are ignored)."""
    return math.remainder(2.0 * math.atan2(q.z, q.w), 2.0 * math.pi)


def _wrench(h: Header, torque_z: float) -> WrenchStamped:
    msg = WrenchStamped(header=h)
    msg.wrench.torque.z = torque_z
    return msg


def _vector(h: Header, x: float = 0.0, y: float = 0.0, z: float = 0.0) -> Vector3Stamped:
    msg = Vector3Stamped(header=h)
    msg.vector.x, msg.vector.y, msg.vector.z = x, y, z
    return msg


def _imu(h: Header, theta: float, theta_dot: float) -> Imu:
    msg = Imu(header=h)
    o = msg.orientation
    o.x, o.y, o.z, o.w = quaternion_z(theta)
    msg.angular_velocity.z = theta_dot
    msg.linear_acceleration_covariance[0] = NOT_PROVIDED
    return msg


def to_messages(outputs: dict, stamp_ns: int, frame_id: str = "body", reference_frame_id: str = "inertial") -> dict:
    """Telemetry messages for one sample of the plant's outputs.

    ``outputs`` carries the keys of :meth:`Plant.outputs` (theta, theta_dot,
    T_TID, tip, dT, M_T, H, S, u) and optionally ``t_S``, the sim time at
    which the flux S took effect.  All headers carry ``stamp_ns``.  Returns
    {topic: message} for every name in :data:`OUTPUT_TOPICS`, in that order.
    """
    body, ref = header(stamp_ns, frame_id), header(stamp_ns, reference_frame_id)
    theta = float(outputs["theta"])
    attitude = QuaternionStamped(header=ref)
    q = attitude.quaternion
    q.x, q.y, q.z, q.w = quaternion_z(theta)
    msgs = {
        "attitude": attitude,
        "imu": _imu(body, theta, float(outputs["theta_dot"])),
        "theta": Float64(data=theta),
        "disturbance_torque": _wrench(body, float(outputs["T_TID"])),
        "tip_deflection": _vector(body, y=float(outputs["tip"])),
        "delta_T": Temperature(header=body, temperature=float(outputs["dT"]), variance=0.0),
        "thermal_moment": _wrench(body, float(outputs["M_T"])),
        "angular_momentum": _vector(ref, z=float(outputs["H"])),
        "sun_flux_applied": _vector(body, x=float(outputs["S"]), y=float(outputs.get("t_S", math.nan))),
        "control_torque_applied": _wrench(body, float(outputs["u"])),
    }
    return msgs


# --- inputs -------------------------------------------------------------------------------------------------------


def _finite(topic: str, what: str, value: float) -> float:
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{topic}: {what} {value!r} is not finite")
    return value


def flux_value(msg: Float64, max_flux: float) -> float:
    """Sun flux (W/m²) of a ``sun_flux`` message; ValueError unless finite and in [0, max_flux]."""
    S = _finite("sun_flux", "flux", msg.data)
    if not 0.0 <= S <= max_flux:
        raise ValueError(f"sun_flux: {S!r} W/m^2 outside [0, {max_flux:g}]")
    return S


def illumination_value(msg: Float64) -> float:
    """Illumination factor of an ``illumination`` message; ValueError unless finite and in [0, 1]."""
    x = _finite("illumination", "factor", msg.data)
    if not 0.0 <= x <= 1.0:
        raise ValueError(f"illumination: {x!r} outside [0, 1]")
    return x


def eclipse_value(msg: Bool) -> bool:
    """Eclipse flag of an ``eclipse`` message."""
    return bool(msg.data)


def torque_value(msg: WrenchStamped, max_torque: float) -> float:
    """torque.z (N m) of a ``control_torque`` message.

    The plant rotates about B3 only, so force and torque.x/y do not act; every
    component must still be finite and every torque component within
    ±max_torque, else ValueError (a corrupt message is not half-applied).
    """
    w = msg.wrench
    for name, v in (("force.x", w.force.x), ("force.y", w.force.y), ("force.z", w.force.z)):
        _finite("control_torque", name, v)
    for name, v in (("torque.x", w.torque.x), ("torque.y", w.torque.y), ("torque.z", w.torque.z)):
        if abs(_finite("control_torque", name, v)) > max_torque:
            raise ValueError(f"control_torque: {name} = {v!r} N m exceeds {max_torque:g}")
    return float(w.torque.z)


INPUT_SETTERS = {"sun_flux": "set_sun_flux", "illumination": "set_illumination", "eclipse": "set_eclipse",
                 "control_torque": "set_torque"}
"""Input topic → the plant setter its value goes to (:mod:`thermal_attitude.runtime.planar`)."""
STAMPED_INPUTS = frozenset({"control_torque"})
"""Inputs whose header stamp is checked against the plant's sim time (and awaited in lockstep)."""


def read_input(topic: str, msg, values: dict):
    """The checked value of an input message under the ``node.*`` limits of ``values``; ValueError if bad."""
    if topic == "sun_flux":
        return flux_value(msg, values["node.max_flux"])
    if topic == "illumination":
        return illumination_value(msg)
    if topic == "eclipse":
        return eclipse_value(msg)
    if topic == "control_torque":
        return torque_value(msg, values["node.max_torque"])
    raise ValueError(f"{topic!r} is not an input topic; inputs: {', '.join(INPUT_TOPICS)}")


def input_stamp(topic: str, msg) -> tuple[int, int] | None:
    """(sec, nanosec) of a stamped input's header (checked by the runtime), None for an unstamped one."""
    return (msg.header.stamp.sec, msg.header.stamp.nanosec) if topic in STAMPED_INPUTS else None
