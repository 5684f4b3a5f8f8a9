"""The 3-axis plant's ROS topics: outputs dict → messages, and the 3-axis inputs → checked values.

Used by the plant node when its parameter file describes a spacecraft with
an appendage list (:mod:`thermal_attitude.model.spacecraft`).  Frames: N is
inertial (``reference_frame_id``), B the hub body frame (``frame_id``); the
attitude is the quaternion of B relative to N.  All values are SI.

Telemetry (QoS kind ``telemetry``):

=========================  ==============================  ==================================================
topic                      type                            content
=========================  ==============================  ==================================================
attitude                   geometry_msgs/QuaternionStamped  q of B relative to N, frame N
imu                        sensor_msgs/Imu                 orientation as ``attitude``; angular_velocity = ω
                                                           (rad/s, in B); no linear acceleration
                                                           (covariance[0] = −1), frame B
disturbance_torque         geometry_msgs/WrenchStamped     torque = T = J_sc ω̇ + ω × J_sc ω − u (N m), frame B
angular_momentum           geometry_msgs/Vector3Stamped    H, total angular momentum (N m s), frame N
sun_flux_applied           geometry_msgs/Vector3Stamped    x = S in use (W/m², ν S0), y = sim time it took effect
sun_vector_applied         geometry_msgs/Vector3Stamped    the unit sun direction the plant heats with, frame B
angular_acceleration       geometry_msgs/Vector3Stamped    ω̇ (rad/s², in B; the right limit at a flux step)
control_torque_applied     geometry_msgs/WrenchStamped     torque = u in use (N m), frame B
tip_deflection/<name>      geometry_msgs/Vector3Stamped    tip displacement of appendage <name> (m), frame B
delta_T/<name>             geometry_msgs/Vector3Stamped    x = ΔT along the first bending direction (K), y =
                                                           ΔT along the second (a boom; 0 for a panel), z =
                                                           the flux incident on it (W/m²), frame B
angular_momentum/<name>    geometry_msgs/Vector3Stamped    h_k, the appendage's angular momentum about the hub
                                                           centre (N m s), frame B; J_hub ω + Σ h_k = H in B
thermal_moment/<name>      geometry_msgs/Vector3Stamped    x = M_T = c_M ΔT of the first bending direction
                                                           (N m), y = of the second (a boom; 0 for a panel)
=========================  ==============================  ==================================================

Commands (QoS kind ``command``): ``control_torque``
geometry_msgs/WrenchStamped (torque.x/y/z, N m; stamped with sim time) in
the body frame (``frame_id``, or an empty frame_id) or in the reference
frame (``reference_frame_id``: rotated into B with the attitude at the step
boundary where it is applied, then held in B); any other frame is rejected.
``sun_vector`` geometry_msgs/Vector3Stamped (towards the sun, frame N, any
non-zero length; normalised; stamped with sim time and checked as the
torque's stamps are), ``sun_flux``, ``illumination`` and ``eclipse`` as for
the planar plant.
"""

from __future__ import annotations

import math

import numpy as np
from geometry_msgs.msg import QuaternionStamped, Vector3Stamped, WrenchStamped
from sensor_msgs.msg import Imu

from ..model.spacecraft.config import ReferenceTorque
from . import planar as M

INPUT_TOPICS = ("sun_flux", "illumination", "eclipse", "control_torque", "sun_vector")
INPUT_SETTERS = {**M.INPUT_SETTERS, "sun_vector": "set_sun_vector"}
STAMPED_INPUTS = M.STAMPED_INPUTS | {"sun_vector"}
INPUT_TYPES = {**{name: M.TOPICS[name][0] for name in M.INPUT_TOPICS}, "sun_vector": Vector3Stamped}


def output_topics(names) -> dict[str, type]:
    """Telemetry topic → message class for an appendage list."""
    topics = {"attitude": QuaternionStamped, "imu": Imu, "disturbance_torque": WrenchStamped,
              "angular_momentum": Vector3Stamped, "sun_flux_applied": Vector3Stamped,
              "sun_vector_applied": Vector3Stamped, "control_torque_applied": WrenchStamped,
              "angular_acceleration": Vector3Stamped}
    for name in names:
        topics[f"tip_deflection/{name}"] = Vector3Stamped
        topics[f"delta_T/{name}"] = Vector3Stamped
        topics[f"angular_momentum/{name}"] = Vector3Stamped
        topics[f"thermal_moment/{name}"] = Vector3Stamped
    return topics


def _vec(out: dict, prefix: str, axes=("x", "y", "z")) -> tuple[float, float, float]:
    return tuple(float(out[f"{prefix}{a}"]) for a in axes)


def to_messages(outputs: dict, names, stamp_ns: int, frame_id: str = "body",
                reference_frame_id: str = "inertial") -> dict:
    """Telemetry messages for one sample of the 3-axis outputs (keys of the spacecraft plant's ``outputs()``).

    Returns {topic: message} in the order of :func:`output_topics`.
    """
    body, ref = M.header(stamp_ns, frame_id), M.header(stamp_ns, reference_frame_id)
    attitude = QuaternionStamped(header=ref)
    q = attitude.quaternion
    q.w, q.x, q.y, q.z = _vec(outputs, "q", ("w", "x", "y", "z"))
    imu = Imu(header=body)
    imu.orientation = attitude.quaternion
    w = imu.angular_velocity
    w.x, w.y, w.z = _vec(outputs, "w")
    imu.linear_acceleration_covariance[0] = M.NOT_PROVIDED
    msgs = {
        "attitude": attitude,
        "imu": imu,
        "disturbance_torque": _wrench(body, _vec(outputs, "T")),
        "angular_momentum": _vector(ref, _vec(outputs, "H")),
        "sun_flux_applied": _vector(body, (float(outputs["S"]), float(outputs.get("t_S", math.nan)), 0.0)),
        "sun_vector_applied": _vector(body, tuple(float(outputs.get(f"sun_{a}", math.nan)) for a in "xyz")),
        "control_torque_applied": _wrench(body, _vec(outputs, "u")),
        "angular_acceleration": _vector(body, _vec(outputs, "dw")),
    }
    for name in names:
        msgs[f"tip_deflection/{name}"] = _vector(body, _vec(outputs, f"{name}.tip_"))
        boom = f"{name}.dT_1" in outputs
        dT = (outputs[f"{name}.dT_1"], outputs[f"{name}.dT_2"]) if boom else (outputs[f"{name}.dT"], 0.0)
        msgs[f"delta_T/{name}"] = _vector(body, (float(dT[0]), float(dT[1]), float(outputs[f"{name}.S"])))
        msgs[f"angular_momentum/{name}"] = _vector(body, _vec(outputs, f"{name}.h"))
        M_T = (outputs[f"{name}.M_T_1"], outputs[f"{name}.M_T_2"]) if boom else (outputs[f"{name}.M_T"], 0.0)
        msgs[f"thermal_moment/{name}"] = _vector(body, (float(M_T[0]), float(M_T[1]), 0.0))
    return msgs


def _wrench(h, torque) -> WrenchStamped:
    msg = WrenchStamped(header=h)
    t = msg.wrench.torque
    t.x, t.y, t.z = torque
    return msg


def _vector(h, v) -> Vector3Stamped:
    msg = Vector3Stamped(header=h)
    msg.vector.x, msg.vector.y, msg.vector.z = v
    return msg


# --- inputs -------------------------------------------------------------------------------------------------------


def torque_vector(msg: WrenchStamped, max_torque: float) -> np.ndarray:
    """(torque.x, torque.y, torque.z) of a ``control_torque`` message, N m; ValueError as :func:`M.torque_value`."""
    M.torque_value(msg, max_torque)  # every component finite, every torque component within ±max_torque
    t = msg.wrench.torque
    return np.array([t.x, t.y, t.z])


def sun_vector_value(msg: Vector3Stamped, reference_frame_id: str, body_frame: bool) -> np.ndarray:
    """The unit sun direction in N of a ``sun_vector`` message; ValueError unless finite, non-zero and in N."""
    if body_frame:
        raise ValueError("sun_vector: this spacecraft's sun is fixed in B (sun.frame = body); sun_vector is ignored")
    frame = msg.header.frame_id
    if frame not in ("", reference_frame_id):
        raise ValueError(f"sun_vector: frame_id {frame!r}; expected the inertial frame {reference_frame_id!r}")
    v = np.array([msg.vector.x, msg.vector.y, msg.vector.z], dtype=float)
    if not np.all(np.isfinite(v)):
        raise ValueError(f"sun_vector: {v.tolist()} is not finite")
    norm = float(np.linalg.norm(v))
    if not norm > 1e-9:
        raise ValueError(f"sun_vector: {v.tolist()} has no direction (|v| = {norm:.3g})")
    return v / norm


def control_torque_value(msg: WrenchStamped, values: dict):
    """The torque of a ``control_torque`` message: a vector in B, or a :class:`ReferenceTorque` in N.

    ValueError as :func:`torque_vector`, or for a frame_id that is neither ``node.frame_id`` (or empty) nor
    ``node.reference_frame_id``.
    """
    u = torque_vector(msg, values["node.max_torque"])
    frame, body, ref = msg.header.frame_id, values["node.frame_id"], values["node.reference_frame_id"]
    if frame in ("", body):
        return u
    if frame == ref:
        return ReferenceTorque(u)
    raise ValueError(f"control_torque: frame_id {frame!r}; expected the body frame {body!r} (or empty) or the "
                     f"reference frame {ref!r}")


def read_input(topic: str, msg, values: dict):
    """The checked value of a 3-axis input message under the ``node.*`` limits of ``values``; ValueError if bad."""
    if topic == "control_torque":
        return control_torque_value(msg, values)
    if topic == "sun_vector":
        return sun_vector_value(msg, values["node.reference_frame_id"], values["sun.frame"] == "body")
    return M.read_input(topic, msg, values)
