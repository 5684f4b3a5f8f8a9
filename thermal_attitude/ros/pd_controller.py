"""``pd_controller``: a minimal attitude controller closing the loop around the plant.

On every ``imu`` message it publishes ``control_torque``
(geometry_msgs/WrenchStamped, N m, stamped with the measurement's stamp and
frame).  ``law:=planar`` (the default, for the planar plant) reads θ from the
orientation about z and θ̇ = angular_velocity.z, and sets torque.z:

    u = −kp (θ − θ_ref) − kd θ̇,   clipped to ±max_torque.

``law:=quaternion`` (for the 3-axis plant) feeds back the attitude error
q_e = q_refᴴ ⊗ q of B relative to the target attitude ``q_ref`` (scalar
first, in N) and the body rate ω, on all three axes:

    u = −2 kp sign(q_e,w) q_e,vec − kd ω,   each component clipped to ±max_torque.

For a rotation θ about one axis, 2 sin(θ/2) replaces θ, so the planar gains
carry over for small errors; sign(q_e,w) takes the shorter way round.  With
positive gains and a rigid body this law is globally asymptotically stable
(Wie, Space Vehicle Dynamics and Control, 7.3); hub attitude and hub torque
are collocated, so the flexible modes do not change that.

For a rigid hub of inertia I_sc this places the closed-loop poles at
ω_n = √(kp / I_sc), ζ = kd / (2 √(kp I_sc)); the defaults (kp = 344 N m/rad,
kd = 963 N m s/rad) give ω_n = 0.5 rad/s and ζ = 0.7 for the boom preset
(I_sc = 1376 kg m²).  Hub attitude and hub torque are collocated, so the PD
is stable for any positive gains, flexible modes included.  Measurements
that are not finite are skipped (and counted in the log).
"""

from __future__ import annotations

import math
import sys

import numpy as np
from geometry_msgs.msg import WrenchStamped
from rclpy.node import Node
from sensor_msgs.msg import Imu

from ..model import params as P
from ..model.spacecraft.config import QUATERNION_TOL, unit_quaternion
from ..topics import planar as M
from . import parameters as ros_params
from .qos import qos
from .spin import run

NODE_NAME = "pd_controller"
SCHEMA: dict[str, P.Param] = {
    "kp": P.Param(344.0, "N m/rad", "proportional gain", 0.0, 1e9),
    "kd": P.Param(963.0, "N m s/rad", "derivative gain", 0.0, 1e9),
    "theta_ref": P.Param(0.0, "rad", "commanded attitude about B3", -math.pi, math.pi),
    "max_torque": P.Param(10.0, "N m", "torque saturation (each component)", 0.0, 1e9, True),
    "law": P.Param("planar", "", "planar: torque.z from theta about z; quaternion: 3-axis quaternion-error feedback",
                   choices=("planar", "quaternion")),
    "q_ref": P.Param([1.0, 0.0, 0.0, 0.0], "", "quaternion law: target attitude of B in N, scalar first (normalised)"),
    "imu_reliability": P.Param("best_effort", "", "QoS reliability of the imu subscription (start-up only);"
                               " 'reliable' needs the plant's node.telemetry_reliability = reliable",
                               choices=("best_effort", "reliable")),
}
"""The controller's parameters."""
USAGE = f"""\
usage: pd_controller [--help] [--ros-args [--params-file FILE] [-p NAME:=VALUE ...] [-p use_sim_time:=true]]

A PD attitude controller: imu in, control_torque out.
  law:=planar       torque.z = -kp (theta - theta_ref) - kd theta_dot (the planar plant)
  law:=quaternion   u = -2 kp sign(q_e,w) q_e,vec - kd omega on three axes, q_e = q_ref^-1 q (the 3-axis plant)
  each component clipped to +-max_torque

  --params-file FILE   a parameter file keyed '/**/pd_controller:' (or -p for each parameter)
parameters:
{ros_params.usage_lines(SCHEMA)}
  use_sim_time         true: the node clock follows the plant's /clock
topics:
  imu              sensor_msgs/Imu, subscribed (QoS: telemetry, imu_reliability): orientation and angular_velocity;
                   a non-finite one, or an attitude off unit norm by more than 1e-6, is skipped and counted
  control_torque   geometry_msgs/WrenchStamped, published (reliable): the torque, N m, with the imu's stamp and
                   frame (the plant's body frame)
reference: docs/parameters.md; gains for the boom preset: the plant logs I_sc at start-up
"""


def pd_torque(theta: float, theta_dot: float, values: dict) -> float:
    """u = −kp (θ − θ_ref) − kd θ̇ with the error wrapped to (−π, π], clipped to ±max_torque."""
    error = math.remainder(theta - values["theta_ref"], 2.0 * math.pi)
    u = -values["kp"] * error - values["kd"] * theta_dot
    limit = values["max_torque"]
    return max(-limit, min(limit, u))


def target_quaternion(q_ref) -> np.ndarray:
    """``q_ref`` normalised (w, x, y, z); ValueError beyond the plant's quaternion tolerance (``unit_quaternion``)."""
    return unit_quaternion("parameter 'q_ref'", q_ref)


def measured_quaternion(q) -> tuple | None:
    """A measured attitude (w, x, y, z) normalised by the same rule as ``q_ref``; None beyond the tolerance."""
    norm = math.sqrt(math.fsum(c * c for c in q))
    if abs(norm - 1.0) > QUATERNION_TOL:
        return None
    return tuple(c / norm for c in q)


def quaternion_torque(q, omega, values: dict, q_ref: np.ndarray) -> np.ndarray:
    """u = −2 kp sign(q_e,w) q_e,vec − kd ω with q_e = q_refᴴ ⊗ q (q scalar first), each component clipped."""
    w0, v0 = q_ref[0], -q_ref[1:]  # the conjugate of q_ref
    w1, v1 = q[0], np.asarray(q[1:], dtype=float)
    e_w = w0 * w1 - v0 @ v1
    e_v = w0 * v1 + w1 * v0 + np.cross(v0, v1)
    u = -2.0 * values["kp"] * (1.0 if e_w >= 0.0 else -1.0) * e_v - values["kd"] * np.asarray(omega, dtype=float)
    limit = values["max_torque"]
    return np.clip(u, -limit, limit)


class PdController(ros_params.GatedParameters, Node):
    """The ``pd_controller`` node (see the module docstring)."""

    def __init__(self):
        super().__init__(NODE_NAME)
        values = ros_params.startup_values(self, SCHEMA)
        ros_params.declare(self, SCHEMA, values, read_only=["imu_reliability"])
        self._gate = ros_params.ParameterGate(self, SCHEMA, values, self._prepare, self._apply,
                                              read_only=["imu_reliability"])
        self._values, self._q_ref = self._prepare(values, frozenset())
        self._skipped = 0
        self._pub = self.create_publisher(WrenchStamped, "control_torque", qos(M.COMMAND))
        self.create_subscription(Imu, "imu", self._on_imu, qos(M.TELEMETRY, values["imu_reliability"], 10))

    def _prepare(self, values: dict, changed: frozenset) -> tuple[dict, np.ndarray]:
        return values, target_quaternion(values["q_ref"])

    def _apply(self, prepared) -> None:
        self._values, self._q_ref = prepared

    def _on_imu(self, msg: Imu) -> None:
        o, w = msg.orientation, msg.angular_velocity
        q, omega = (o.w, o.x, o.y, o.z), (w.x, w.y, w.z)
        if not all(map(math.isfinite, q + omega)):  # scalars: numpy's per-call cost is most of the callback
            self._skipped += 1
            self.get_logger().warning(f"non-finite measurement skipped ({self._skipped} so far)",
                                      throttle_duration_sec=5.0)
            return
        out = WrenchStamped(header=msg.header)
        t = out.wrench.torque
        if self._values["law"] == "planar":
            t.z = pd_torque(M.theta_from_quaternion(o), w.z, self._values)
        else:
            unit = measured_quaternion(q)
            if unit is None:
                self._skipped += 1
                self.get_logger().warning(f"attitude {q} is not a unit quaternion (within {QUATERNION_TOL:g}): "
                                          f"skipped ({self._skipped} so far)", throttle_duration_sec=5.0)
                return
            t.x, t.y, t.z = quaternion_torque(unit, omega, self._values, self._q_ref).tolist()
        self._pub.publish(out)


def main(args=None) -> int:
    """Console script ``pd_controller``."""
    return run(PdController, args, prog=NODE_NAME, usage=USAGE)


if __name__ == "__main__":
    sys.exit(main())
