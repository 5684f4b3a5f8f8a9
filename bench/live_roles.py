"""The bare baselines of bench_live.py, each run as a child process: ``python bench/live_roles.py NAME``.

* ``bare-fast``: constructs and publishes the plant's ten telemetry messages
  plus /clock per sample, as fast as it can, with no physics;
* ``bare-rt``: publishes ``imu`` on absolute deadlines at 100 Hz;
* ``pinger``: sends ``imu`` n+1 when the ``control_torque`` stamped n arrives;
* ``echo``: answers each ``imu`` with a ``control_torque`` carrying its header.

Each uses the plant's QoS for the same topic, starts once its own publishers
and subscriptions are matched, and runs until SIGINT or SIGTERM.
"""

from __future__ import annotations

import signal
import struct
import sys
import threading
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, str(REPO))

CONFIG = REPO / "config" / "boom.yaml"
RATE = 100.0
"""Telemetry rate of every goal, Hz."""
FAST_DT, RT_DT = 0.01, 0.001
"""Physics steps of the fast and lockstep goals, and of the real-time goal, s."""
PING_RESEND = 1.0
"""Wall seconds after which the pinger sends its last ping again (a ping lost before matching completed)."""
_STAMP = struct.Struct("<iI")
"""builtin_interfaces/Time at offset 4 of the CDR of Clock and of every stamped message (header first)."""


def stamp_of(data: bytes) -> int:
    """Nanoseconds of the stamp that leads a serialized message (Clock, or a header's stamp)."""
    sec, nanosec = _STAMP.unpack_from(data, 4)
    return sec * 1_000_000_000 + nanosec



def _wait_matched(entities, stop: threading.Event) -> bool:
    """Poll until every publisher has a subscription and every subscription a publisher; False if stopped."""
    def matched(e):
        return (e.get_subscription_count() if hasattr(e, "get_subscription_count") else e.get_publisher_count()) > 0

    while not all(matched(e) for e in entities):
        if stop.wait(0.01):
            return False
    return True


def _rest_outputs() -> dict:
    """Outputs of the boom plant at rest, the content every bare sample carries."""
    from thermal_attitude.model import params as P
    from thermal_attitude.model.planar.plant import Plant

    _, values = P.load_yaml(CONFIG)
    out = Plant(values).outputs()
    out["t_S"] = 0.0
    return out


def role_bare_fast(node, stop: threading.Event) -> None:
    """Construct and publish the ten telemetry messages plus /clock per sample, as fast as possible."""
    from rosgraph_msgs.msg import Clock

    from thermal_attitude.ros.qos import qos
    from thermal_attitude.topics import planar as M

    pubs = {name: node.create_publisher(M.TOPICS[name][0], name, qos(M.TELEMETRY)) for name in M.OUTPUT_TOPICS}
    clock_pub = node.create_publisher(Clock, M.CLOCK_TOPIC, qos(M.TELEMETRY, "reliable", 10))
    if not _wait_matched([*pubs.values(), clock_pub], stop):
        return
    out, step = _rest_outputs(), round(FAST_DT * 1e9)
    k = 0
    while not stop.is_set():
        k += 1
        stamp = k * step
        msgs = M.to_messages(out, stamp)
        clock = Clock()
        clock.clock.sec, clock.clock.nanosec = divmod(stamp, 1_000_000_000)
        clock_pub.publish(clock)
        for name, msg in msgs.items():
            pubs[name].publish(msg)


def role_bare_rt(node, stop: threading.Event) -> None:
    """Publish ``imu`` on absolute deadlines at RATE (stamp n / RATE), the real-time floor."""
    from sensor_msgs.msg import Imu

    from thermal_attitude.ros.qos import qos
    from thermal_attitude.topics import planar as M

    pub = node.create_publisher(Imu, "imu", qos(M.TELEMETRY))
    if not _wait_matched([pub], stop):
        return
    period, step = 1.0 / RATE, round(1e9 / RATE)
    t0, n = time.monotonic(), 0
    while True:
        remaining = t0 + n * period - time.monotonic()
        if remaining > 0.0:
            time.sleep(remaining)
        if stop.is_set():
            return
        msg = Imu(header=M.header(n * step, "body"))
        o = msg.orientation
        o.x, o.y, o.z, o.w = M.quaternion_z(0.0)
        msg.linear_acceleration_covariance[0] = M.NOT_PROVIDED
        pub.publish(msg)
        n += 1


def role_pinger(node, stop: threading.Event) -> None:
    """Send ``imu`` n+1 when the ``control_torque`` stamped n arrives (reliable, the plant's lockstep QoS)."""
    from geometry_msgs.msg import WrenchStamped
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import Imu

    from thermal_attitude.ros.qos import qos
    from thermal_attitude.topics import planar as M

    pub = node.create_publisher(Imu, "imu", qos(M.TELEMETRY, "reliable", 5))
    step = round(FAST_DT * 1e9)
    state = {"n": 0, "sent": 0.0}

    def ping() -> None:
        msg = Imu(header=M.header(state["n"] * step, "body"))
        msg.linear_acceleration_covariance[0] = M.NOT_PROVIDED
        state["sent"] = time.monotonic()
        pub.publish(msg)

    def on_pong(msg) -> None:
        if M.stamp_ns(msg.header) == state["n"] * step:
            state["n"] += 1
            ping()

    def resend() -> None:
        if time.monotonic() - state["sent"] > PING_RESEND:
            ping()

    sub = node.create_subscription(WrenchStamped, "control_torque", on_pong, qos(M.COMMAND))
    if not _wait_matched([pub, sub], stop):
        return
    node.create_timer(PING_RESEND, resend)
    ping()
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    while not stop.is_set():
        executor.spin_once(timeout_sec=0.1)


def role_echo(node, stop: threading.Event) -> None:
    """Answer each ``imu`` with a ``control_torque`` carrying its header (no control law)."""
    from geometry_msgs.msg import WrenchStamped
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import Imu

    from thermal_attitude.ros.qos import qos
    from thermal_attitude.topics import planar as M

    pub = node.create_publisher(WrenchStamped, "control_torque", qos(M.COMMAND))
    node.create_subscription(Imu, "imu", lambda msg: pub.publish(WrenchStamped(header=msg.header)),
                             qos(M.TELEMETRY, "reliable", 10))
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    while not stop.is_set():
        executor.spin_once(timeout_sec=0.1)


ROLES = {"bare-fast": role_bare_fast, "bare-rt": role_bare_rt, "pinger": role_pinger, "echo": role_echo}


def child_main(name: str) -> int:
    """A bare role as this process: runs until SIGINT or SIGTERM."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    stop = threading.Event()
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    node = rclpy.create_node(f"bench_{name.replace('-', '_')}")
    try:
        ROLES[name](node, stop)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0



if __name__ == "__main__":
    sys.exit(child_main(sys.argv[1]))
