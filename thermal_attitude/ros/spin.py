"""The nodes' shared entry point: start rclpy, build the node, spin, exit cleanly.

Each node module has ``main()`` (console script, ``ros2 run thermal_attitude
<exe>``, or ``python -m thermal_attitude.ros.<module> --ros-args ...``).
:func:`run` is their shared entry: a start-up error (bad parameter file,
unknown or out-of-range parameter) is one line on stderr and exit status 2,
never a traceback; SIGINT/SIGTERM end the node cleanly with status 0.
"""

from __future__ import annotations

import sys

EXIT_BAD_CONFIG = 2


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
