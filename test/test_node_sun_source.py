"""sun_source over DDS on sim time: eclipse exit of the cylindrical and conical shadows against geometry.

The test is the time source: it publishes /clock in 0.05 s steps and, after
each, waits for the two sun sources (namespaces /cyl and /con) to answer.
At beta = 0 the Earth's limb clears the sun's centre at u = π + asin(R_E/r)
(:func:`ros_util.shadow_exit_phase_deg`); the cylindrical shadow ends there
with one jump 0 → S0, the conical umbra ends ρ_sun earlier and full light
comes ρ_sun later, so the penumbra lasts 2 ρ_sun / ω (8.4 s at 500 km) with
half the disc visible at its middle.
"""

from __future__ import annotations

import math
import time

import pytest
from ros_util import params, shadow_exit_phase_deg, start_node, wait_until
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Bool, Float64

from thermal_attitude.model import params as P
from thermal_attitude.model.flux import AU, R_SUN
from thermal_attitude.ros import sun_source
from thermal_attitude.ros.qos import qos
from thermal_attitude.topics import planar as M

pytestmark = pytest.mark.ros

pytest_plugins = ["ros_util"]

STEP, SWEEP = 0.05, 15.0
T_CYL, T_CON = 5.0, 3.0
"""Sim times of the cylindrical exit and of the first light of the conical shadow."""


def test_eclipse_exit_follows_the_shadow_geometry(probe):
    orbit = sun_source.orbit(P.validate({}, schema=sun_source.SCHEMA))
    omega = 360.0 / orbit.period  # deg/s
    rho_sun = math.asin(R_SUN / AU)
    phase_cyl = shadow_exit_phase_deg(orbit.altitude) - omega * T_CYL
    phase_con = shadow_exit_phase_deg(orbit.altitude, -rho_sun) - omega * T_CON
    nodes = [
        start_node("sun_source", "-r", "__ns:=/cyl", *params(use_sim_time=True, publish_rate=1000.0,
                                                             shadow="cylindrical", start_phase_deg=phase_cyl)),
        start_node("sun_source", "-r", "__ns:=/con", *params(use_sim_time=True, publish_rate=1000.0,
                                                             shadow="conical", start_phase_deg=phase_con,
                                                             output="illumination")),
    ]
    cyl = probe.record("/cyl/sun_flux", Float64, qos(M.COMMAND))
    cyl_eclipse = probe.record("/cyl/eclipse", Bool, qos(M.COMMAND))
    con = probe.record("/con/illumination", Float64, qos(M.COMMAND))
    con_eclipse = probe.record("/con/eclipse", Bool, qos(M.COMMAND))
    clock = probe.publisher(M.CLOCK_TOPIC, Clock, qos(M.TELEMETRY, "reliable", 10))
    probe.wait_recording(nodes[0])
    wait_until(lambda: clock.get_subscription_count() >= 2, 20, "both sun sources on /clock", nodes[1])

    def tick(t_ns: int) -> None:
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(t_ns, 1_000_000_000)
        clock.publish(msg)

    # warm-up: a reader may drop samples until it has matched the writer too; tick (1 ms apart) until both answer
    boxes = (cyl, cyl_eclipse, con, con_eclipse)
    for j in range(1, 40):
        tick(j * 1_000_000)
        if all(boxes):
            break
        time.sleep(0.25)
    assert all(boxes), "the sun sources do not answer /clock"

    samples = []  # (t, flux of /cyl, illumination of /con)
    for j in range(1, round(SWEEP / STEP) + 1):
        t_ns = round(j * STEP * 1e9)
        counts = [len(b) for b in boxes]
        tick(t_ns)
        wait_until(lambda counts=counts: all(len(b) > n for b, n in zip(boxes, counts, strict=True)), 20,
                   f"both sun sources at t = {t_ns * 1e-9:g} s", nodes[0])
        samples.append((t_ns * 1e-9, cyl[-1].data, con[-1].data))
        assert cyl_eclipse[-1].data == (cyl[-1].data == 0.0) and con_eclipse[-1].data == (con[-1].data == 0.0)

    # cylindrical: dark, then S0 from the first step at or after T_CYL, nothing in between
    assert {S for _, S, _ in samples} == {0.0, orbit.S0}
    first_cyl = next(t for t, S, _ in samples if S > 0.0)
    assert T_CYL <= first_cyl < T_CYL + STEP + 1e-9
    # conical: light from T_CON, full light 2 ρ_sun / ω later, half the disc at the middle
    first_con = next(t for t, _, x in samples if x > 0.0)
    full_con = next(t for t, _, x in samples if x == 1.0)
    ramp = 2.0 * math.degrees(rho_sun) / omega
    assert abs(first_con - T_CON) <= STEP + 1e-9
    assert abs(full_con - (T_CON + ramp)) <= STEP + 1e-9
    assert 8.0 < ramp < 9.0
    mid = min(samples, key=lambda s: abs(s[0] - (T_CON + 0.5 * ramp)))
    assert abs(mid[2] - 0.5) < 0.02, f"illumination {mid[2]} at the middle of the penumbra"
    ramp_values = [x for t, _, x in samples if first_con <= t < full_con]
    assert all(b >= a for a, b in zip(ramp_values, ramp_values[1:], strict=False)), "the penumbra ramp rises"


def test_sun_vector_points_at_the_sun_of_the_shadow_model(probe):
    """At beta = 30 deg the sun is (cos 30°, 0, sin 30°) in N; at orbit midnight the shadow axis is −s."""
    from geometry_msgs.msg import Vector3Stamped

    node = start_node("sun_source", *params(beta_deg=30.0, publish_rate=50.0, start_phase_deg=180.0,
                                            shadow="cylindrical", frame_id="N"))
    box = probe.record("sun_vector", Vector3Stamped, qos(M.COMMAND))
    eclipse = probe.record("eclipse", Bool, qos(M.COMMAND))
    probe.wait_recording(node)
    wait_until(lambda: len(box) >= 3 and eclipse, 30, "three sun vectors", node)
    v = box[-1].vector
    assert (v.x, v.y, v.z) == pytest.approx((math.cos(math.radians(30.0)), 0.0, 0.5), abs=1e-15)
    assert box[-1].header.frame_id == "N" and M.stamp_ns(box[-1].header) > 0
    # orbit midnight (u = 180 deg): the satellite is at r = a(-1, 0, 0); its distance from the shadow axis
    # through the Earth's centre along -s is a |r_hat x s| = a sin 30 deg = 3.4e6 m < R_E: eclipsed
    assert eclipse[-1].data is True
