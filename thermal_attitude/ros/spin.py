"""The nodes' shared entry point: usage, start rclpy, build the node, spin, exit cleanly.

Each node module has ``main()`` (console script, ``ros2 run thermal_attitude
<exe>``, or ``python -m thermal_attitude.ros.<module> --ros-args ...``).
:func:`run` is their shared entry:

* ``--help`` (or ``-h``) before ``--ros-args`` prints the node's usage and
  exits 0 without starting rclpy;
* a start-up error (bad parameter file, unknown or out-of-range parameter)
  is one line on stderr and exit status 2, never a traceback;
* a ``--params-file`` with no key that matches the node's fully qualified
  name (``/**``, ``/**/plant``, ``/sc1/plant``, ``plant`` ...) is named in a
  warning: none of its parameters applied;
* SIGINT/SIGTERM end the node cleanly with status 0.
"""

from __future__ import annotations

import re
import sys

import yaml

EXIT_BAD_CONFIG = 2
HELP_FLAGS = frozenset({"-h", "--help"})


def wants_help(args: list[str]) -> bool:
    """Whether ``--help`` or ``-h`` comes before any ``--ros-args``."""
    for arg in args[1:]:
        if arg == "--ros-args":
            return False
        if arg in HELP_FLAGS:
            return True
    return False


def params_files(args: list[str]) -> list[str]:
    """The ``--params-file`` paths among the ROS arguments."""
    out, in_ros = [], False
    for arg, nxt in zip(args, [*args[1:], None], strict=True):
        if arg == "--ros-args":
            in_ros = True
        elif arg == "--":
            in_ros = False
        elif in_ros and arg == "--params-file" and nxt is not None:
            out.append(nxt)
    return out


def key_matches(key: str, fully_qualified_name: str) -> bool:
    """Whether a parameter-file node key (with rcl's ``*`` and ``**`` wildcards) names this node."""
    tokens = key.strip("/").split("/")
    pattern = "".join("(?:/[^/]+)*" if t == "**" else "/[^/]+" if t == "*" else "/" + re.escape(t) for t in tokens)
    return re.fullmatch(pattern, fully_qualified_name) is not None


def unmatched_files(node, args: list[str]) -> list[tuple[str, list[str]]]:
    """(path, its node keys) of every parameter file with no key for ``node``."""
    out = []
    for path in params_files(args):
        try:
            with open(path, encoding="utf-8") as f:
                tree = yaml.safe_load(f)
        except (OSError, yaml.YAMLError):
            continue  # rcl has read it already; an unreadable file stopped rclpy.init
        keys = [str(k) for k in tree] if isinstance(tree, dict) else []
        if not any(key_matches(k, node.get_fully_qualified_name()) for k in keys):
            out.append((path, keys))
    return out


def run(node_class, args=None, prog: str | None = None, usage: str | None = None) -> int:
    """Initialise rclpy, build ``node_class()``, spin until shutdown; returns the exit status."""
    prog = prog or node_class.__name__
    argv = list(sys.argv if args is None else args)
    if usage is not None and wants_help(argv):
        print(usage, end="")
        return 0
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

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
        for path, keys in unmatched_files(node, argv):
            node.get_logger().warning(
                f"parameter file {path} has no key for {node.get_fully_qualified_name()} (its keys:"
                f" {', '.join(keys) or 'none'}); none of its parameters applied. Key it '/**/{node.get_name()}:'"
                " to apply in any namespace")
        try:
            executor = SingleThreadedExecutor()
            executor.add_node(node)
            executor.spin()
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        except RuntimeError:  # rclpy's RCLError when a signal shut the context down as the executor or its wait
            if rclpy.ok():  # set is built (a SIGINT during start-up, before the executor exists)
                raise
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
