"""Random input streams against the plant runtime, without DDS (hypothesis).

Random mixes of good and bad messages of all four inputs (real message
objects, read by :func:`thermal_attitude.topics.planar.read_input` as the node
reads them), ``~/reset`` requests and random runs of steps go to a
:class:`~thermal_attitude.runtime.runner.Runtime` stepping the boom preset.
The state after every run of steps is bit-identical to a second runtime that
got only the good messages; a bad message never changes the state; the
state stays finite; the counters match the verdicts.
"""

from __future__ import annotations

import math
from functools import partial

import numpy as np
from geometry_msgs.msg import WrenchStamped
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from std_msgs.msg import Bool, Float64

from procs import REPO_ROOT
from thermal_attitude.model import params as P
from thermal_attitude.runtime.planar import build_plant, publish_every
from thermal_attitude.runtime.runner import Request, Runtime
from thermal_attitude.topics import planar as M

CONFIG = REPO_ROOT / "config"
MAX_FLUX = P.SCHEMA["node.max_flux"].default
MAX_TORQUE = P.SCHEMA["node.max_torque"].default
LEAD = P.SCHEMA["node.max_stamp_lead"].default
DT = 0.01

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


def state(rt: Runtime) -> tuple:
    """Everything the next steps depend on, as exact bytes and values."""
    p = rt.plant
    return (rt.k, p.plant.z.tobytes(), p.plant._w.tobytes(), p.plant.S, p.plant.u, p.S_src, p.eclipse, p.t_S,
            rt.inbox.newest_stamp, rt.torque_age())


def make_runtime() -> Runtime:
    _, values = P.load_yaml(CONFIG / "boom.yaml")
    values = P.validate({"node.autostart": False, "node.torque_timeout": 0.3}, base=values)
    return Runtime(build_plant(values), values, publish_every(values), M.INPUT_TOPICS, on_sample=lambda t, out: None)


def offer(rt: Runtime, name: str, msg) -> None:
    """What the node does with an input message."""
    rt.offer(name, M.INPUT_SETTERS[name], partial(M.read_input, name, msg, rt.values), stamp=M.input_stamp(name, msg))


def run_stream(rt: Runtime, events, record_bad: bool) -> tuple[list, list, dict]:
    """Feed ``events`` (good only unless ``record_bad``); returns states after each steps event, verdicts."""
    states, verdicts = [], []
    counts = rt.inbox.counts
    for event in events:
        kind = event[0]
        if kind == "steps":
            rt.advance(event[1])
            states.append(state(rt))
        elif kind == "reset":
            rt.inbox.put(Request("reset"))
            rt.drain()
        else:
            name, good, msg = event
            if not good and not record_bad:
                continue
            rt.drain()  # what is due at this step boundary anyway (e.g. a torque timeout) happens first
            before = state(rt)
            n = counts.accepted[name], counts.rejected[name]
            offer(rt, name, msg)
            rt.drain()  # apply now: a good message may change the state, a bad one must not
            verdicts.append((name, good, counts.accepted[name] - n[0], counts.rejected[name] - n[1]))
            if not good:
                assert state(rt) == before, f"a rejected {name} message changed the state"
        p = rt.plant.plant
        assert np.all(np.isfinite(p.z)) and all(math.isfinite(v) for v in p.outputs().values())
    return states, verdicts, dict(counts.rejected)


@settings(max_examples=50, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(raw=st.lists(EVENTS, min_size=10, max_size=60))
def test_random_streams_bad_messages_leave_the_state_bit_identical(raw):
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
    states_mixed, verdicts, rejected = run_stream(make_runtime(), events, record_bad=True)
    states_good, _, rejected_good = run_stream(make_runtime(), events, record_bad=False)
    assert states_mixed == states_good, "bad messages changed the trajectory"
    for name, good, accepted, rejected_now in verdicts:
        assert (accepted, rejected_now) == ((1, 0) if good else (0, 1)), (name, good)
    n_bad = sum(1 for e in events if len(e) == 3 and e[1] is False)
    assert sum(rejected.values()) == n_bad and sum(rejected_good.values()) == 0


