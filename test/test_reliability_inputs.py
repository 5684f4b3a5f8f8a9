"""Bad input (issue 9): control-torque stamps, random mixed streams (hypothesis), the torque timeout.

* Stamps (over DDS): a control torque stamped older than the newest accepted
  one, more than ``node.max_stamp_lead`` ahead of the plant's sim time,
  negative, or with nanosec >= 1e9 is rejected with a throttled warning and a
  /diagnostics counter; the trajectory is the batch one under the good torque.
* Random streams (in-process, real rclpy node, real message objects): the
  node's own input handlers get random mixes of good and bad messages of all
  four inputs between random runs of steps; the state after every step is
  bit-identical to a second node that got only the good messages, never
  changed by a bad message, and finite; the counters match the verdicts.
* ``node.torque_timeout`` (over DDS): a torque not refreshed within that much
  sim time is zeroed at the step where it expires, warned about and counted.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from ros_util import CONFIG, params, start_node, wait_until
from sensor_msgs.msg import Imu
from std_msgs.msg import Bool, Float64
from std_srvs.srv import SetBool

import procs
from thermal_attitude.model import params as P
from thermal_attitude.model.simulate import simulate
from thermal_attitude.ros import messages as M
from thermal_attitude.ros.plant_node import PlantNode, _Request
from thermal_attitude.ros.qos import qos

pytestmark = pytest.mark.ros

pytest_plugins = ["ros_util"]

S0 = P.SCHEMA["thermal.S0"].default
MAX_FLUX = P.SCHEMA["node.max_flux"].default
MAX_TORQUE = P.SCHEMA["node.max_torque"].default
LEAD = P.SCHEMA["node.max_stamp_lead"].default
DT, RATE = 0.01, 10.0


def torque_msg(u: float, stamp_ns: int | None = None, sec: int | None = None, nanosec: int = 0) -> WrenchStamped:
    msg = WrenchStamped()
    msg.wrench.torque.z = u
    if stamp_ns is not None:
        sec, nanosec = divmod(stamp_ns, 1_000_000_000)
    msg.header.stamp.sec, msg.header.stamp.nanosec = sec or 0, nanosec
    return msg


def diag_inputs(box) -> dict | None:
    for array in reversed(box):
        for status in array.status:
            if status.name == "plant: inputs":
                return {kv.key: kv.value for kv in status.values}
    return None


def base_params() -> dict:
    _, base = P.load_yaml(CONFIG / "boom.yaml")
    return base


# --- (a) control_torque stamps over DDS ---------------------------------------------------------------------------

STAMP_CASES = [  # (message, words of the rejection or None if accepted); the plant is paused at t = 0
    (torque_msg(1.0, stamp_ns=800_000_000), None),  # within the lead
    (torque_msg(2.0, stamp_ns=500_000_000), "out of order"),
    (torque_msg(3.0, stamp_ns=100 * 10**9), "node.max_stamp_lead"),
    (torque_msg(5.0, stamp_ns=round(LEAD * 1e9) + 1), "node.max_stamp_lead"),  # 1 ns past the lead
    (torque_msg(6.0, sec=-3), "malformed stamp"),
    (torque_msg(7.0, sec=0, nanosec=1_500_000_000), "malformed stamp"),
    (torque_msg(4.0, stamp_ns=800_000_000), None),  # equal to the newest accepted stamp
]


def torque_rig(probe, **node_params):
    """A paused boom plant (unlimited pacing, reliable telemetry) and the probe's recorders and torque publisher.

    Returns (plant, applied torques, imu, diagnostics, control_torque publisher), all matched.
    """
    plant = start_node("plant_node", *params(
        node__autostart=False, node__real_time_factor=0.0, node__publish_rate=RATE,
        node__telemetry_reliability="reliable", node__telemetry_depth=1000, node__diagnostics_period=0.2,
        **node_params,
    ), params_file=CONFIG / "boom.yaml")
    reliable = qos(M.TELEMETRY, "reliable", 1000)
    applied = probe.record("control_torque_applied", WrenchStamped, reliable)
    imu = probe.record("imu", Imu, reliable)
    diag = probe.record(M.DIAGNOSTICS_TOPIC, DiagnosticArray, qos(M.COMMAND))
    pub = probe.publisher("control_torque", WrenchStamped, qos(M.COMMAND))
    probe.wait_recording(plant)
    probe.wait_matched(pub, plant)
    return plant, applied, imu, diag, pub


def test_out_of_order_and_far_future_torque_stamps_are_rejected(probe):
    plant, applied, imu, diag, pub = torque_rig(probe, node__stop_time=3.0)
    n_good = n_bad = 0
    for msg, words in STAMP_CASES:
        pub.publish(msg)
        n_good, n_bad = n_good + (words is None), n_bad + (words is not None)

        def judged(good=n_good, bad=n_bad):
            v = diag_inputs(diag)
            return v if v and (v["accepted_control_torque"], v["rejected_control_torque"]) == (str(good), str(bad)) \
                else None

        values = wait_until(judged, 30, f"the verdict on stamp {M.stamp_ns(msg.header)} ns", plant)
        if words is not None:
            assert words in values["last_rejection"], values["last_rejection"]
    assert float(values["control_torque_n_m"]) == 4.0, "the last good torque is held, no bad one acted"
    assert probe.call(SetBool, "/plant/run", SetBool.Request(data=True), plant).success
    N = round(3.0 * RATE) + 1
    wait_until(lambda: len(imu) >= N and len(applied) >= N, 30, "3 s of sim time", plant)

    assert {m.wrench.torque.z for m in applied} == {4.0}
    batch = simulate(base_params(), duration=3.0, dt=DT, flux=lambda t: 0.0 * t, torque=lambda t: 4.0 + 0.0 * t)
    k = [round(M.stamp_ns(m.header) * 1e-9 / DT) for m in imu]
    theta = np.array([M.theta_from_quaternion(m.orientation) for m in imu])
    assert np.max(np.abs(theta - batch["theta"][k])) <= 1e-9 * np.max(np.abs(batch["theta"]))
    warnings = procs.output(plant).count("input rejected, state unchanged")
    assert 1 <= warnings < n_bad, f"{warnings} warnings for {n_bad} rejections: throttled, not silent"


# --- (b) random streams, in-process -------------------------------------------------------------------------------

NAN, INF = math.nan, math.inf
finite = dict(allow_nan=False, allow_infinity=False)
bad_flux = st.one_of(st.sampled_from([NAN, INF, -INF, 1e30, -5.0]), st.floats(max_value=-1e-300, **finite),
                     st.floats(min_value=MAX_FLUX, exclude_min=True, allow_nan=False))
bad_illumination = st.one_of(st.sampled_from([NAN, INF, -INF, 1e30, 1.5, -0.1]),
                             st.floats(max_value=-1e-300, **finite), st.floats(min_value=1.0, exclude_min=True))
non_finite = st.sampled_from([NAN, INF, -INF])
torque_component = st.floats(-MAX_TORQUE, MAX_TORQUE)
too_big = st.tuples(st.one_of(st.just(1e30), st.floats(min_value=MAX_TORQUE, exclude_min=True, **finite)),
                    st.booleans()).map(lambda vs: -vs[0] if vs[1] else vs[0])
bad_wrench = st.one_of(
    st.tuples(st.sampled_from(["force.x", "force.y", "force.z", "torque.x", "torque.y", "torque.z"]), non_finite),
    st.tuples(st.sampled_from(["torque.x", "torque.y", "torque.z"]), too_big),
)
EVENTS = st.one_of(
    st.tuples(st.just("steps"), st.integers(0, 40)),
    st.tuples(st.just("sun_flux"), st.just(True), st.floats(0.0, MAX_FLUX)),
    st.tuples(st.just("sun_flux"), st.just(False), bad_flux),
    st.tuples(st.just("illumination"), st.just(True), st.floats(0.0, 1.0)),
    st.tuples(st.just("illumination"), st.just(False), bad_illumination),
    st.tuples(st.just("eclipse"), st.just(True), st.booleans()),
    st.tuples(st.just("control_torque"), st.just(True),
              st.tuples(torque_component, torque_component, st.floats(**finite), st.floats(0.0, 1.0))),
    st.tuples(st.just("control_torque"), st.just(False),
              st.one_of(st.tuples(st.just("value"), bad_wrench, st.floats(0.0, 1.0)),
                        st.tuples(st.sampled_from(["older", "future", "negative", "nanosec"]),
                                  st.integers(0, 10**18), st.integers(1_000_000_000, 2**32 - 1)))),
    st.tuples(st.just("reset")),
)
"""One event of a stream: steps, a good or bad message of one input, or a ~/reset."""
BAD_KINDS = {
    "sun_flux": ["NaN", "+inf", "-inf", "negative", "> node.max_flux (1e30)"],
    "illumination": ["NaN", "+inf", "-inf", "< 0", "> 1 (1e30)"],
    "control_torque": ["non-finite force.x/y/z", "non-finite torque.x/y/z", "|torque| > node.max_torque (1e30)",
                       "stamp older than the last accepted", "stamp > sim time + node.max_stamp_lead",
                       "negative stamp", "nanosec >= 1e9"],
}
"""The bad-message kinds the stream test draws (eclipse is std_msgs/Bool: no value of it is bad)."""


class Stamps:
    """What the test knows of the node's stamp state, to build good and bad stamps at run time."""

    def __init__(self):
        self.newest = -1

    def good(self, now_ns: int, frac: float) -> int:
        lo, hi = max(self.newest, 0), now_ns + round(LEAD * 1e9)
        stamp = lo + round(frac * (hi - lo))
        self.newest = stamp
        return stamp


def build_torque(good: bool, spec, now_ns: int, stamps: Stamps) -> WrenchStamped:
    msg = WrenchStamped()
    if good:
        tx, tz, fy, frac = spec
        msg.wrench.torque.x, msg.wrench.torque.z, msg.wrench.force.y = tx, tz, fy
        msg.header = M.header(stamps.good(now_ns, frac), "body")
        return msg
    kind, a, b = spec
    if kind == "value":
        (field, value), frac = a, b
        part, axis = field.split(".")
        setattr(getattr(msg.wrench, part), axis, value)
        msg.header = M.header(max(stamps.newest, 0), "body")
    elif kind == "older" and stamps.newest > 0:
        msg.header = M.header(max(0, stamps.newest - 1 - a), "body")
    elif kind == "future":
        msg.header = M.header(min(now_ns + round(LEAD * 1e9) + 1 + a, (2**31 - 1) * 10**9), "body")
    elif kind == "nanosec":
        msg.header.stamp.sec, msg.header.stamp.nanosec = max(stamps.newest, 0) // 10**9, b
    else:  # negative (also "older" while nothing later than 0 was accepted)
        msg.header.stamp.sec = -(1 + a % (2**31 - 1))
    return msg


def build_message(name: str, good: bool, spec, now_ns: int, stamps: Stamps):
    if name == "control_torque":
        return build_torque(good, spec, now_ns, stamps)
    return Bool(data=spec) if name == "eclipse" else Float64(data=spec)


def state(node) -> tuple:
    """Everything the next steps depend on, as exact bytes and values."""
    p = node._plant
    return (p.k, p.z.tobytes(), p._w.tobytes(), p.S, p.u, node._S_src, node._eclipse, node._t_S,
            node._torque_stamp, node._t_torque, node._log_t0)


def advance(node, n: int) -> None:
    """What the loop thread does per step (drain the inputs, step), without pacing or publishing."""
    for _ in range(n):
        node._drain()
        node._plant.step()


def handlers(node) -> dict:
    return {"sun_flux": node._on_sun_flux, "illumination": node._on_illumination, "eclipse": node._on_eclipse,
            "control_torque": node._on_control_torque}


@pytest.fixture(scope="module")
def context():
    """An rclpy context for in-process plant nodes in the session's isolated domain (never spun: only the test
    calls their handlers)."""
    ctx = rclpy.Context()
    rclpy.init(context=ctx, args=["--ros-args", "--params-file", str(CONFIG / "boom.yaml"), "-p",
                                  "node.autostart:=false", "-p", "node.torque_timeout:=0.3", "-r", "__ns:=/inproc"])
    yield ctx
    rclpy.try_shutdown(context=ctx)


def make_node(context) -> PlantNode:
    node = PlantNode(context=context)
    node.close()  # stops the loop thread: the test steps the node itself
    return node


def run_stream(node, events, record_bad: bool) -> tuple[list, list, dict]:
    """Feed ``events`` (good only unless ``record_bad``); returns states after each steps event, verdicts."""
    on = handlers(node)
    states, verdicts = [], []
    for event in events:
        kind = event[0]
        if kind == "steps":
            advance(node, event[1])
            states.append(state(node))
        elif kind == "reset":
            node._serve(_Request("reset"))
        else:
            name, good, msg = event
            if not good and not record_bad:
                continue
            node._drain()  # what is due at this step boundary anyway (e.g. a torque timeout) happens first
            before = state(node)
            counts = node._count.accepted[name], node._count.rejected[name]
            on[name](msg)
            node._drain()  # apply now: a good message may change the state, a bad one must not
            after = (node._count.accepted[name], node._count.rejected[name])
            verdicts.append((name, good, after[0] - counts[0], after[1] - counts[1]))
            if not good:
                assert state(node) == before, f"a rejected {name} message changed the state"
        p = node._plant
        assert np.all(np.isfinite(p.z)) and all(math.isfinite(v) for v in p.outputs().values())
    return states, verdicts, dict(node._count.rejected)


@settings(max_examples=50, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(raw=st.lists(EVENTS, min_size=10, max_size=60))
def test_random_streams_bad_messages_leave_the_state_bit_identical(context, raw):
    # concrete messages: stamps relative to the sim time at which each arrives (k dt, as the node computes it)
    events, stamps, k = [], Stamps(), 0
    for event in raw:
        if event[0] == "steps":
            k += event[1]
            events.append(event)
        elif event[0] == "reset":
            k, stamps = 0, Stamps()
            events.append(event)
        else:
            name, good, spec = event
            events.append((name, good, build_message(name, good, spec, round(k * DT * 1e9), stamps)))
    mixed, good_only = make_node(context), make_node(context)
    try:
        states_mixed, verdicts, rejected = run_stream(mixed, events, record_bad=True)
        states_good, _, rejected_good = run_stream(good_only, events, record_bad=False)
    finally:
        mixed.destroy_node()
        good_only.destroy_node()
    assert states_mixed == states_good, "bad messages changed the trajectory"
    for name, good, accepted, rejected_now in verdicts:
        assert (accepted, rejected_now) == ((1, 0) if good else (0, 1)), (name, good)
    n_bad = sum(1 for e in events if len(e) == 3 and e[1] is False)
    assert sum(rejected.values()) == n_bad and sum(rejected_good.values()) == 0


# --- (i) torque timeout -------------------------------------------------------------------------------------------

TIMEOUT = 0.5


def test_torque_timeout_zeroes_a_stale_torque(probe):
    plant, applied, imu, diag, pub = torque_rig(probe, node__stop_time=2.0, node__torque_timeout=TIMEOUT)
    pub.publish(torque_msg(2.0, stamp_ns=0))
    wait_until(lambda: (v := diag_inputs(diag)) and v["accepted_control_torque"] == "1", 30, "the torque", plant)
    assert probe.call(SetBool, "/plant/run", SetBool.Request(data=True), plant).success
    N = round(2.0 * RATE) + 1
    wait_until(lambda: len(imu) >= N and len(applied) >= N, 30, "2 s of sim time", plant)

    u = {round(M.stamp_ns(m.header) * 1e-9, 9): m.wrench.torque.z for m in applied}
    assert all(u[t] == (2.0 if t < TIMEOUT else 0.0) for t in u), f"2 N m on [0, {TIMEOUT}) s, then 0: {u}"
    batch = simulate(base_params(), duration=2.0, dt=DT, flux=lambda t: 0.0 * t,
                     torque=lambda t: np.where(t < TIMEOUT - 1e-9, 2.0, 0.0))
    k = [round(M.stamp_ns(m.header) * 1e-9 / DT) for m in imu]
    theta = np.array([M.theta_from_quaternion(m.orientation) for m in imu])
    assert np.max(np.abs(theta - batch["theta"][k])) <= 1e-9 * np.max(np.abs(batch["theta"]))
    values = wait_until(lambda: (v := diag_inputs(diag)) and v["torque_timeouts"] == "1" and v, 30,
                        "the timeout counter", plant)
    assert float(values["control_torque_n_m"]) == 0.0
    assert procs.output(plant).count("not refreshed") == 1
