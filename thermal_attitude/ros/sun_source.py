"""``sun_source``: sun flux and eclipse state on a circular orbit (:class:`~thermal_attitude.model.flux.OrbitSun`).

Publishes, at ``publish_rate`` on the node's clock (sim time with
``use_sim_time:=true``, then the plant's /clock drives it):

* ``sun_flux`` std_msgs/Float64, S = S0 × illumination (W/m²), or, with
  ``output:=illumination``, ``illumination`` std_msgs/Float64 (0–1);
* ``eclipse`` std_msgs/Bool: true in the umbra (illumination 0);
* ``sun_vector`` geometry_msgs/Vector3Stamped, the unit vector towards the
  sun in the inertial frame N (``frame_id``), stamped with the node clock.
  N is the orbit's frame: the orbit lies in the N1–N2 plane, orbit noon on
  the N1 side, so the sun is (cos β, 0, sin β), the direction that the
  shadow model uses (the satellite–sun angle ψ has cos ψ = cos β cos u).
  Over an orbit the sun's own motion (about 1°/day) is neglected.

The orbit time is the node's clock time (sim time), or the wall time since
start-up without sim time.  ``shadow:=cylindrical`` gives sharp eclipse
entry and exit; ``conical`` gives the penumbra ramp from the overlap of the
solar and Earth discs.  Parameters can be changed at run time; a bad set is
rejected with its reason.
"""

from __future__ import annotations

import sys

from geometry_msgs.msg import Vector3Stamped
from rclpy.node import Node
from std_msgs.msg import Bool, Float64

from ..model import params as P
from ..model.flux import OrbitSun
from ..topics import planar as M
from . import parameters as ros_params
from .qos import qos
from .spin import run

NODE_NAME = "sun_source"
SCHEMA: dict[str, P.Param] = {
    "altitude": P.SCHEMA["sun.altitude"],
    "beta_deg": P.SCHEMA["sun.beta_deg"],
    "S0": P.SCHEMA["thermal.S0"],
    "start_phase_deg": P.SCHEMA["sun.start_phase_deg"],
    "shadow": P.SCHEMA["sun.shadow"],
    "publish_rate": P.Param(10.0, "Hz", "rate of the flux and eclipse messages (node clock)", 0.0, 1e4, True),
    "output": P.Param("flux", "", "publish sun_flux (W/m^2) or illumination (0-1), with eclipse",
                      choices=("flux", "illumination")),
    "frame_id": P.Param("inertial", "", "inertial frame N of sun_vector (the plant's node.reference_frame_id)"),
}
"""The sun source's parameters (orbit entries shared with the plant schema's sun.* and thermal.S0)."""
USAGE = f"""\
usage: sun_source [--help] [--ros-args [--params-file FILE] [-p NAME:=VALUE ...] [-p use_sim_time:=true]]

Sun flux (or illumination) and eclipse on a circular orbit, for the plant's inputs.

  --params-file FILE   a parameter file keyed '/**/sun_source:' (or -p for each parameter)
parameters:
{ros_params.usage_lines(SCHEMA)}
  use_sim_time         true: the orbit follows the plant's /clock (needed for sun_vector: the plant checks its
                       stamps against sim time)
topics (published at publish_rate on the node clock, reliable):
  sun_flux       std_msgs/Float64, S = S0 x illumination, W/m^2 (output:=flux)
  illumination   std_msgs/Float64, 0-1 (output:=illumination)
  eclipse        std_msgs/Bool, true in the umbra
  sun_vector     geometry_msgs/Vector3Stamped, (cos beta, 0, sin beta) in frame_id, stamped with the node clock
reference: docs/parameters.md; the orbit model: thermal_attitude/model/flux.py (OrbitSun)
"""


def orbit(values: dict) -> OrbitSun:
    """The orbit of a validated parameter set."""
    return OrbitSun(values["altitude"], values["beta_deg"], values["S0"], values["start_phase_deg"], values["shadow"])


def illumination(sun: OrbitSun, t: float) -> float:
    """Illumination at orbit time t, clipped to [0, 1].

    The disc-overlap formula of the conical shadow can return −1e−11 near the
    umbra edge (round-off); a negative flux would be rejected by the plant.
    """
    return min(1.0, max(0.0, sun.illumination(t)))


class SunSource(ros_params.GatedParameters, Node):
    """The ``sun_source`` node (see the module docstring)."""

    def __init__(self):
        super().__init__(NODE_NAME)
        values = ros_params.startup_values(self, SCHEMA)
        self._orbit = orbit(values)
        ros_params.declare(self, SCHEMA, values)
        self._values = values
        command = qos(M.COMMAND)
        self._flux_pub = self.create_publisher(Float64, "sun_flux", command)
        self._illumination_pub = self.create_publisher(Float64, "illumination", command)
        self._eclipse_pub = self.create_publisher(Bool, "eclipse", command)
        self._sun_vector_pub = self.create_publisher(Vector3Stamped, "sun_vector", command)
        sim = self.get_parameter("use_sim_time").value
        self._t0 = 0 if sim else self.get_clock().now().nanoseconds
        self._timer = self.create_timer(1.0 / values["publish_rate"], self._tick)
        self._gate = ros_params.ParameterGate(self, SCHEMA, values, self._prepare, self._apply)
        o = self._orbit
        self.get_logger().info(f"orbit period {o.period:.1f} s, {values['shadow']} shadow, beta {o.beta_deg:g} deg;"
                               f" time base: {'sim time' if sim else 'wall time since start'}")

    def orbit_time(self) -> float:
        """Seconds on the orbit (node clock minus the start)."""
        return (self.get_clock().now().nanoseconds - self._t0) * 1e-9

    def _tick(self) -> None:
        x = illumination(self._orbit, self.orbit_time())
        if self._values["output"] == "flux":
            self._flux_pub.publish(Float64(data=self._orbit.S0 * x))
        else:
            self._illumination_pub.publish(Float64(data=x))
        self._eclipse_pub.publish(Bool(data=x == 0.0))
        msg = Vector3Stamped(header=M.header(self.get_clock().now().nanoseconds, self._values["frame_id"]))
        msg.vector.x, msg.vector.y, msg.vector.z = self._orbit.sun_vector()
        self._sun_vector_pub.publish(msg)

    def _prepare(self, values: dict, changed: frozenset):
        try:
            return values, orbit(values)
        except ValueError as exc:
            raise ValueError(f"orbit: {exc}") from None

    def _apply(self, prepared) -> None:
        values, new_orbit = prepared
        rate_changed = values["publish_rate"] != self._values["publish_rate"]
        self._values, self._orbit = values, new_orbit
        if rate_changed:
            self.destroy_timer(self._timer)
            self._timer = self.create_timer(1.0 / values["publish_rate"], self._tick)


def main(args=None) -> int:
    """Console script ``sun_source``."""
    return run(SunSource, args, prog=NODE_NAME, usage=USAGE)


if __name__ == "__main__":
    sys.exit(main())
