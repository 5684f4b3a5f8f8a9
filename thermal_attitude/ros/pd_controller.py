"""``pd_controller``: a minimal attitude controller closing the loop around the plant.

On every ``imu`` message (sensor_msgs/Imu: θ from the orientation about z,
θ̇ = angular_velocity.z) it publishes ``control_torque``
(geometry_msgs/WrenchStamped, torque.z, N m, stamped with the measurement's
stamp and frame)

    u = −kp (θ − θ_ref) − kd θ̇,   clipped to ±max_torque.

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

from geometry_msgs.msg import WrenchStamped
from rclpy.node import Node
from sensor_msgs.msg import Imu

from ..model import params as P
from . import messages as M
from . import parameters as ros_params
from .qos import qos
from .spin import run

NODE_NAME = "pd_controller"
SCHEMA: dict[str, P.Param] = {
    "kp": P.Param(344.0, "N m/rad", "proportional gain", 0.0, 1e9),
    "kd": P.Param(963.0, "N m s/rad", "derivative gain", 0.0, 1e9),
    "theta_ref": P.Param(0.0, "rad", "commanded attitude about B3", -math.pi, math.pi),
    "max_torque": P.Param(10.0, "N m", "torque saturation", 0.0, 1e9, True),
    "imu_reliability": P.Param("best_effort", "", "QoS reliability of the imu subscription (start-up only);"
                               " 'reliable' needs the plant's node.telemetry_reliability = reliable",
                               choices=("best_effort", "reliable")),
}
"""The controller's parameters."""
USAGE = f"""\
usage: pd_controller [--help] [--ros-args [--params-file FILE] [-p NAME:=VALUE ...] [-p use_sim_time:=true]]

A PD attitude controller: imu in, control_torque out (u = -kp (theta - theta_ref) - kd theta_dot).

  --params-file FILE   a parameter file keyed '/**/pd_controller:' (or -p for each parameter)
parameters:
{ros_params.usage_lines(SCHEMA)}
reference: docs/parameters.md; gains for the boom preset: the plant logs I_sc at start-up
"""


def pd_torque(theta: float, theta_dot: float, values: dict) -> float:
    """u = −kp (θ − θ_ref) − kd θ̇ with the error wrapped to (−π, π], clipped to ±max_torque."""
    error = math.remainder(theta - values["theta_ref"], 2.0 * math.pi)
    u = -values["kp"] * error - values["kd"] * theta_dot
    limit = values["max_torque"]
    return max(-limit, min(limit, u))


class PdController(ros_params.GatedParameters, Node):
    """The ``pd_controller`` node (see the module docstring)."""

    def __init__(self):
        super().__init__(NODE_NAME)
        values = ros_params.startup_values(self, SCHEMA)
        ros_params.declare(self, SCHEMA, values, read_only=["imu_reliability"])
        self._gate = ros_params.ParameterGate(self, SCHEMA, values, lambda v, changed: v, self._apply,
                                              read_only=["imu_reliability"])
        self._values = values
        self._skipped = 0
        self._pub = self.create_publisher(WrenchStamped, "control_torque", qos(M.COMMAND))
        self.create_subscription(Imu, "imu", self._on_imu, qos(M.TELEMETRY, values["imu_reliability"], 10))

    def _apply(self, values: dict) -> None:
        self._values = values

    def _on_imu(self, msg: Imu) -> None:
        theta, theta_dot = M.theta_from_quaternion(msg.orientation), msg.angular_velocity.z
        if not (math.isfinite(theta) and math.isfinite(theta_dot)):
            self._skipped += 1
            self.get_logger().warning(f"non-finite measurement skipped ({self._skipped} so far)",
                                      throttle_duration_sec=5.0)
            return
        out = WrenchStamped(header=msg.header)
        out.wrench.torque.z = pd_torque(theta, theta_dot, self._values)
        self._pub.publish(out)


def main(args=None) -> int:
    """Console script ``pd_controller``."""
    return run(PdController, args, prog=NODE_NAME, usage=USAGE)


if __name__ == "__main__":
    sys.exit(main())
