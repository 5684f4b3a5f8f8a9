"""rclpy adapters around the ROS-free core: message mapping, QoS, parameters and the nodes.

Each node module has ``main()`` (console script, ``ros2 run thermal_attitude
<exe>``, or ``python -m thermal_attitude.ros.<module> --ros-args ...``).
:func:`run` is their shared entry: a start-up error (bad parameter file,
unknown or out-of-range parameter) is one line on stderr and exit status 2,
never a traceback; SIGINT/SIGTERM end the node cleanly with status 0.
"""

from __future__ import annotations

import sys

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from .messages import COMMAND, TELEMETRY

EXIT_BAD_CONFIG = 2


def qos(kind: str, reliability: str = "best_effort", depth: int = 5) -> QoSProfile:
    """QoS of a topic kind: ``command`` is reliable (keep last 10); ``telemetry`` follows the arguments.

    The telemetry default is the sensor-data profile (best effort, keep last
    5, volatile).  A best-effort subscription matches either telemetry
    setting; a reliable one needs ``reliable`` telemetry.
    """
    if kind == COMMAND:
        return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
    if kind != TELEMETRY:
        raise ValueError(f"QoS kind must be {COMMAND!r} or {TELEMETRY!r}, got {kind!r}")
    policy = {"best_effort": ReliabilityPolicy.BEST_EFFORT, "reliable": ReliabilityPolicy.RELIABLE}[reliability]
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=int(depth), reliability=policy,
                      durability=DurabilityPolicy.VOLATILE)


def run(node_class, args=None, prog: str | None = None) -> int:
    """Initialise rclpy, build ``node_class()``, spin until shutdown; returns the exit status."""
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

    prog = prog or node_class.__name__
    try:
        rclpy.init(args=args)
    except Exception as exc:  # rclpy raises its RCLError (a RuntimeError) for e.g. an unreadable params file
        print(f"{prog}: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_BAD_CONFIG
    node = None
    try:
        try:
            node = node_class()
        except ValueError as exc:
            print(f"{prog}: error: {_one_line(exc)}", file=sys.stderr)
            return EXIT_BAD_CONFIG
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        try:
            executor.spin()
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        return 0
    finally:
        if node is not None:
            close = getattr(node, "close", None)
            if close is not None:
                close()
            node.destroy_node()
        rclpy.try_shutdown()


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__
