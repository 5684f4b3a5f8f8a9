"""Helpers for the node tests: a ROS domain per test, child nodes, and an in-test probe node.

``isolated_domain`` (a fixture, imported by the test modules) gives each test
its own random ``ROS_DOMAIN_ID`` on top of the session isolation from
``conftest.py``; children started with :func:`start_node` inherit it and are
stopped by conftest's reaper.  :class:`Probe` is a real rclpy node in the
test process, spun in a background thread, that records messages and calls
services and parameter services; every wait is on a condition with a
generous timeout, never a fixed sleep.
"""

from __future__ import annotations

import math
import os
import random
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy
from rcl_interfaces.msg import ParameterType
from rcl_interfaces.srv import GetParameters, SetParameters, SetParametersAtomically
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter

import procs

CONFIG = procs.REPO_ROOT / "config"
DISCOVERY_TIMEOUT = 20.0
"""Seconds allowed for a child to start and be discovered (loaded 2-core machine)."""


@pytest.fixture
def isolated_domain(monkeypatch) -> int:
    """A fresh ROS_DOMAIN_ID (1..100, not the session's) for this test and the children it starts."""
    session = int(os.environ.get("ROS_DOMAIN_ID", "0"))
    domain = random.SystemRandom().choice([d for d in range(1, 101) if d != session])
    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    return domain


def shadow_exit_phase_deg(altitude: float, offset: float = 0.0) -> float:
    """Orbit angle from orbit noon (deg) where, at beta = 0, the Earth's limb is ``offset`` rad past the sun's centre.

    At beta = 0 the angle between the Earth's centre and the sun, seen from
    the spacecraft, is u − π past midnight, so the limb (angular radius
    asin(R_E / r)) clears the sun's centre at u = π + asin(R_E / r).  That
    is the cylindrical-shadow exit (offset 0); the conical umbra ends at
    offset −ρ_sun and full light comes at +ρ_sun.
    """
    from thermal_attitude.model.flux import R_EARTH

    return math.degrees(math.pi + math.asin(R_EARTH / (R_EARTH + altitude)) + offset)


def start_node(module: str, *ros_args: str, params_file: str | Path | None = None):
    """Start ``python -m thermal_attitude.ros.<module> --ros-args [--params-file F] ros_args...`` as a child."""
    args = [procs.PYTHON, "-m", f"thermal_attitude.ros.{module}", "--ros-args"]
    if params_file is not None:
        args += ["--params-file", str(params_file)]
    return procs.spawn(args + list(ros_args), procs.ros_env())


def params(**values) -> list[str]:
    """``-p name:=value`` arguments; keyword ``a__b`` stands for parameter ``a.b``."""
    out = []
    for key, value in values.items():
        text = str(value).lower() if isinstance(value, bool) else repr(value) if isinstance(value, str) else str(value)
        out += ["-p", f"{key.replace('__', '.')}:={text}"]
    return out


_PROBES: set = set()
"""The open :class:`Probe` nodes: an error in one's spin thread is raised by the next :func:`wait_until` poll."""


def wait_until(predicate, timeout: float, what: str, proc=None, poll: float = 0.01):
    """Poll ``predicate`` until it returns a truthy value; AssertionError (with the child's log) on timeout.

    An exception raised in a probe's executor thread (a failing callback) is raised here at once, not
    turned into a timeout.
    """
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for probe in list(_PROBES):
            probe.raise_spin_error()
        value = predicate()
        if value:
            return value
        if proc is not None and proc.poll() is not None:
            raise AssertionError(f"child exited ({proc.returncode}) while waiting for {what}:\n{procs.output(proc)}")
        time.sleep(poll)
    log = f"\nchild log:\n{procs.output(proc)}" if proc is not None else ""
    raise AssertionError(f"timed out after {timeout:g} s waiting for {what}{log}")


def latest_status(diag, name: str) -> dict:
    """The key/value pairs of the newest /diagnostics status called ``name`` among the arrays received; {} if none."""
    for array in reversed(list(diag)):
        for status in array.status:
            if status.name == name:
                return {kv.key: kv.value for kv in status.values}
    return {}


def schedule_drift(arrivals, window: float = 1.0) -> tuple[float, float]:
    """(drift, span) of a real-time schedule from (arrival wall time s, sim stamp ns) pairs.

    The offset wall − sim of each sample is the schedule's offset plus that sample's latency; its minimum
    over a window of ``window`` wall seconds is the schedule's offset plus the least latency.  ``drift`` is
    that minimum over the last window minus the one over the first, ``span`` the wall time between the
    windows' starts: sim time running ahead of the wall clock by a fraction r shows as drift ≈ −r·span,
    whatever single sample comes late.
    """
    w = np.array([a for a, _ in arrivals])
    offset = w - np.array([s for _, s in arrivals]) * 1e-9
    first, last = w <= w[0] + window, w >= w[-1] - window
    return float(offset[last].min() - offset[first].min()), float(w[-1] - window - w[0])


class _Box(list):
    """A list of received messages that also holds its subscription."""

    subscription = None


class Probe:
    """A test-side node: subscriptions that record, publishers, service and parameter clients."""

    def __init__(self, name: str = "probe"):
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.received: dict[str, list] = {}
        self._closing = False
        self.spin_error: BaseException | None = None
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()
        _PROBES.add(self)

    def _spin(self):
        try:
            self.executor.spin()
        except Exception as exc:
            if not self._closing:  # else: the context is being shut down by close()
                self.spin_error = exc

    def raise_spin_error(self) -> None:
        """Raise the exception that stopped this probe's executor (a callback's error), if any."""
        if self.spin_error is not None:
            error, self.spin_error = self.spin_error, None
            raise AssertionError(f"the probe's executor stopped: {error!r}") from error

    def record(self, topic: str, msg_type, qos) -> list:
        """Subscribe; returns the list the messages are appended to (``box.subscription`` is the subscription)."""
        box = _Box()
        self.received[topic] = box
        box.subscription = self.node.create_subscription(msg_type, topic, box.append, qos)
        return box

    def wait_recording(self, proc=None, timeout: float = DISCOVERY_TIMEOUT) -> None:
        """Wait until every recording subscription is matched with a publisher."""
        for topic, box in self.received.items():
            wait_until(lambda box=box: box.subscription.get_publisher_count() > 0, timeout,
                       f"a publisher matched on {topic}", proc)

    def publisher(self, topic: str, msg_type, qos):
        return self.node.create_publisher(msg_type, topic, qos)

    def wait_matched(self, pub, proc=None, timeout: float = DISCOVERY_TIMEOUT) -> None:
        wait_until(lambda: pub.get_subscription_count() > 0, timeout, f"a subscriber on {pub.topic_name}", proc)

    def wait_publishers(self, topic: str, proc=None, n: int = 1, timeout: float = DISCOVERY_TIMEOUT) -> None:
        wait_until(lambda: self.node.count_publishers(topic) >= n, timeout, f"a publisher on {topic}", proc)

    def call(self, srv_type, name: str, request, proc=None, timeout: float = DISCOVERY_TIMEOUT,
             attempts: int = 4):
        """Call a service once it is available; returns the response.

        Fast DDS can drop a response sent before the server has matched the client's response reader ("failed
        to send response (timeout)" on the server side), although ``service_is_ready`` already holds. The
        request is then sent again, up to ``attempts`` times within ``timeout``; the services used in the
        tests are idempotent for a repeated request.
        """
        client = self.node.create_client(srv_type, name)
        wait_until(client.service_is_ready, timeout, f"service {name}", proc)
        futures = []
        for _ in range(attempts):
            futures.append(client.call_async(request))
            try:
                wait_until(lambda: any(f.done() for f in futures), timeout / attempts, f"the response of {name}",
                           proc)
                break
            except AssertionError:
                if proc is not None and proc.poll() is not None:
                    raise
        else:
            raise AssertionError(f"no response of {name} to {attempts} requests in {timeout:g} s")
        self.node.destroy_client(client)
        return next(f for f in futures if f.done()).result()

    def set_parameters(self, node: str, values: dict, atomically: bool = False, proc=None):
        """Set parameters on ``node`` through its parameter service; returns the list of results."""
        msgs = [Parameter(k, value=v).to_parameter_msg() for k, v in values.items()]
        if atomically:
            response = self.call(SetParametersAtomically, f"{node}/set_parameters_atomically",
                                 SetParametersAtomically.Request(parameters=msgs), proc)
            return [response.result]
        response = self.call(SetParameters, f"{node}/set_parameters", SetParameters.Request(parameters=msgs), proc)
        return list(response.results)

    def get_parameters(self, node: str, names: list[str], proc=None) -> dict:
        response = self.call(GetParameters, f"{node}/get_parameters", GetParameters.Request(names=names), proc)
        out = {}
        for name, value in zip(names, response.values, strict=True):
            out[name] = {ParameterType.PARAMETER_DOUBLE: value.double_value,
                         ParameterType.PARAMETER_INTEGER: value.integer_value,
                         ParameterType.PARAMETER_BOOL: value.bool_value,
                         ParameterType.PARAMETER_STRING: value.string_value}.get(value.type)
        return out

    def close(self):
        _PROBES.discard(self)
        self._closing = True
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
        self._thread.join(timeout=5.0)
        self.raise_spin_error()


@pytest.fixture
def probe(isolated_domain):
    """A :class:`Probe` on this test's domain."""
    p = Probe()
    yield p
    p.close()
