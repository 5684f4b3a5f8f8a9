"""The measuring side of bench_live.py: child processes of one arm, and a listener node in this process."""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from live_roles import CONFIG, REPO, stamp_of

DISCOVERY_TIMEOUT = 30.0
"""Seconds allowed for the children to start and match (loaded 2-core machine)."""
WARM_UP = 0.5
"""Wall seconds at the start of each window left out of the figures (start-up transients)."""
ROLE_SCRIPT = Path(__file__).resolve().parent / "live_roles.py"
"""The bare baselines, started as ``python live_roles.py NAME``."""



class Children:
    """Child processes of one arm, each in its own session, with its output in a log file; stopped on exit."""

    def __init__(self, domain: int):
        self.env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, (str(REPO), os.environ.get("PYTHONPATH")))),
                        ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1")
        self.env.setdefault("ROS_LOG_DIR", tempfile.mkdtemp(prefix="bench_live_roslog_"))
        self.procs: list[tuple[subprocess.Popen, Path]] = []

    def start(self, args: list[str]) -> subprocess.Popen:
        log = tempfile.NamedTemporaryFile(prefix="bench_live_", suffix=".log", delete=False)  # noqa: SIM115
        proc = subprocess.Popen([sys.executable, *args], env=self.env, cwd=REPO, stdin=subprocess.DEVNULL,
                                stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
        log.close()
        self.procs.append((proc, Path(log.name)))
        return proc

    def node(self, module: str, *ros_args: str) -> subprocess.Popen:
        return self.start(["-m", f"thermal_attitude.ros.{module}", "--ros-args", *ros_args])

    def role(self, name: str) -> subprocess.Popen:
        return self.start([str(ROLE_SCRIPT), name])

    def check(self) -> None:
        """RuntimeError with the log tail of any child that has exited."""
        for proc, log in self.procs:
            if proc.poll() is not None:
                tail = log.read_text(errors="replace").strip().splitlines()[-5:]
                raise RuntimeError(f"child {proc.args[1:3]} exited with {proc.returncode}: {' | '.join(tail)}")

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        for proc, _ in self.procs:  # the process groups this arm started, by their ids
            for sig, grace in ((signal.SIGINT, 5.0), (signal.SIGTERM, 3.0), (signal.SIGKILL, 3.0)):
                if proc.poll() is not None:
                    break
                try:
                    os.killpg(proc.pid, sig)
                    proc.wait(timeout=grace)
                except (ProcessLookupError, subprocess.TimeoutExpired):
                    continue
        for _, log in self.procs:
            log.unlink(missing_ok=True)


class Listener:
    """An rclpy node in this process, in its own context and domain, spun in a background thread.

    :meth:`sink` subscriptions live on a second node that is never spun: their
    readers match and receive (in the middleware's threads) but cost this
    process no Python callbacks, so a publisher pays for a matched reader on
    every topic while the listener takes only what it measures.
    """

    def __init__(self, domain: int):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node("bench_listener", context=self.context)
        self.sink_node = rclpy.create_node("bench_sink", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._started = False

    def _spin(self) -> None:
        try:
            self.executor.spin()
        except Exception:  # noqa: BLE001 - the shutdown may interrupt a callback in flight
            pass

    def start(self) -> None:
        self._thread.start()
        self._started = True

    def arrivals(self, msg_type, topic: str, qos) -> list:
        """Record (monotonic arrival, stamp ns) of each message of ``topic`` (raw: no deserialisation)."""
        got: list = []
        clock = time.monotonic
        self.node.create_subscription(msg_type, topic, lambda data: got.append((clock(), stamp_of(data))), qos,
                                      raw=True)
        return got

    def sink(self, msg_type, topic: str, qos) -> None:
        """A matched reader of ``topic`` that is never taken from."""
        self.sink_node.create_subscription(msg_type, topic, lambda _data: None, qos, raw=True)

    def messages(self, msg_type, topic: str, qos) -> list:
        got: list = []
        self.node.create_subscription(msg_type, topic, got.append, qos)
        return got

    def matched(self) -> bool:
        """Every subscription of this listener has a publisher."""
        subs = [*self.node.subscriptions, *self.sink_node.subscriptions]
        return all(s.get_publisher_count() > 0 for s in subs)

    def call(self, srv_type, name: str, request, children: Children):
        """Call a service once it is discovered; its response."""
        client = self.node.create_client(srv_type, name)
        wait_until(client.service_is_ready, DISCOVERY_TIMEOUT, f"service {name}", children)
        future = client.call_async(request)
        wait_until(future.done, DISCOVERY_TIMEOUT, f"the response of {name}", children)
        return future.result()

    def close(self) -> None:
        import rclpy

        self.executor.shutdown(timeout_sec=2.0)
        if self._started:
            self._thread.join(timeout=5.0)
        self.node.destroy_node()
        self.sink_node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def wait_until(predicate, timeout: float, what: str, children: Children | None = None) -> None:
    """Poll ``predicate`` (checking that the children still run); RuntimeError on timeout."""
    deadline = time.monotonic() + timeout
    while not predicate():
        if children is not None:
            children.check()
        if time.monotonic() > deadline:
            raise RuntimeError(f"timed out after {timeout:g} s waiting for {what}")
        time.sleep(0.01)


def measure(got: list, seconds: float, what: str, children: Children) -> None:
    """Wait for the first arrival, then for ``seconds`` of wall time (the measurement window)."""
    wait_until(lambda: len(got) > 0, DISCOVERY_TIMEOUT, what, children)
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        children.check()
        time.sleep(min(0.1, max(0.0, end - time.monotonic())))


def steady(got: list) -> list:
    """The arrivals after the warm-up at the start of the window."""
    t0 = got[0][0] if isinstance(got[0], tuple) else got[0]
    return [g for g in got if (g[0] if isinstance(g, tuple) else g) >= t0 + WARM_UP]


def plant_args(config: Path = CONFIG, **values) -> list[str]:
    """``--params-file <config> -p name:=value ...`` (boom.yaml unless given; keyword ``a__b`` = parameter ``a.b``)."""
    out = ["--params-file", str(config)]
    for key, value in values.items():
        text = str(value).lower() if isinstance(value, bool) else str(value)
        out += ["-p", f"{key.replace('__', '.')}:={text}"]
    return out


def domains():
    """Fresh ROS domain ids for the arms of this run (localhost discovery keeps them off the network)."""
    pool = list(range(102, 200))
    random.SystemRandom().shuffle(pool)
    return iter(pool)

