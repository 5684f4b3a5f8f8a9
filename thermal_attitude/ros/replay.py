"""``replay``: republish an MCAP recording on its topics, with its timing (like ``ros2 bag play``).

``replay FILE.mcap [--rate R] [--loop] [--start S] [--topics T ...] [--clock]
[--delay D] [--wait-for-subscribers N] [--reliable] [--ros-args ...]``

Messages go out on their recorded (fully qualified) topic names, message i at
wall time ``t0 + (log_time_i - log_time_0) / R``; deadlines are absolute, so
errors do not accumulate.  Each topic is offered the QoS it was recorded
with (reliability, durability, liveliness; keep last >= 10), unless
``--reliable`` forces reliable delivery.  ``--clock`` publishes
rosgraph_msgs/Clock with the recorded log time (at every message time and at
``--clock-rate`` Hz in between), so nodes with ``use_sim_time`` follow the
recording; a recorded /clock topic is then not replayed.

Types come from the file's schemas: the class ``pkg/msg/Type`` must be
installed (common_interfaces are).  When the file's ``ros2msg`` text equals
the installed definition the recorded CDR bytes are published unchanged;
otherwise each message is decoded with the file's own schema and converted
field by field.  A truncated recording is recovered and replayed up to its
last complete chunk, with a warning; a corrupt chunk in a complete recording
ends the replay there with an error.  ``FILE`` may be a rosbag2 directory
holding one .mcap file.  SIGINT or SIGTERM stop the replay (exit status 0).
Errors a user can fix (missing file, not MCAP, bad
option) are one line on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import signal
import sys
import time

from ..io.mcap_reader import McapReader, McapReadError, TopicInfo, offered_qos, to_message
from ..io.ros_types import message_class, message_definition

EXIT_BAD_INPUT = 2
CLOCK_TOPIC = "/clock"


EPILOG = """\
Examples:
  replay bags/boom_sunrise.mcap --clock            play in real time, with /clock for use_sim_time nodes
  replay rosbag2_dir/ --rate 10 --topics theta     a rosbag2 directory, ten times faster, one topic

Messages go out on their recorded topics and types, each with the QoS it was recorded with, at
wall time t0 + (log_time - first log_time) / rate.  ROS arguments follow --ros-args (for example
--ros-args -r __ns:=/sc1).  Reference: docs/mcap.md.
"""


def build_parser() -> argparse.ArgumentParser:
    """Command-line options (ROS arguments after --ros-args are handled by rclpy)."""
    ap = argparse.ArgumentParser(prog="replay", description=__doc__.splitlines()[0].strip("`").replace("``", ""),
                                 epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("file", help="the .mcap recording, or a rosbag2 directory holding one")
    ap.add_argument("--rate", type=float, default=1.0, help="playback speed factor (default 1)")
    ap.add_argument("--loop", action="store_true", help="start again at the end")
    ap.add_argument("--start", type=float, default=0.0, metavar="S", help="skip the first S seconds of the recording")
    ap.add_argument("--topics", nargs="+", metavar="TOPIC", help="replay only these topics")
    ap.add_argument("--clock", action="store_true", help="publish /clock with the recorded time")
    ap.add_argument("--clock-rate", type=float, default=100.0, metavar="HZ",
                    help="with --clock: wall-clock rate of /clock between messages (default 100)")
    ap.add_argument("--delay", type=float, default=0.0, metavar="D", help="wait D wall seconds before playing")
    ap.add_argument("--wait-for-subscribers", type=int, default=0, metavar="N",
                    help="before playing, wait until every publisher has N matched subscriptions (add --delay "
                         "to give the subscribers' side of discovery time to finish too)")
    ap.add_argument("--wait-timeout", type=float, default=30.0, metavar="S",
                    help="longest wait for subscribers, s (then play anyway, with a warning)")
    ap.add_argument("--reliable", action="store_true", help="offer reliable QoS on every topic")
    ap.add_argument("--linger", type=float, default=2.0, metavar="S",
                    help="at the end, wait up to S s for reliable messages to be acknowledged")
    return ap


def check_args(args) -> None:
    """ValueError naming the first option out of range."""
    if not args.rate > 0 or args.rate != args.rate or args.rate == float("inf"):
        raise ValueError(f"--rate must be a finite number > 0, got {args.rate!r}")
    for name in ("start", "delay", "wait_timeout", "linger"):
        value = getattr(args, name)
        if not 0 <= value < float("inf"):
            raise ValueError(f"--{name.replace('_', '-')} must be finite and >= 0, got {value!r}")
    if args.clock and not args.clock_rate > 0:
        raise ValueError(f"--clock-rate must be > 0, got {args.clock_rate!r}")
    if args.wait_for_subscribers < 0:
        raise ValueError(f"--wait-for-subscribers must be >= 0, got {args.wait_for_subscribers}")


class Track:
    """One replayed topic: its publisher and how a recorded payload becomes what is published."""

    def __init__(self, node, info: TopicInfo, reader: McapReader, reliable: bool):
        from rclpy.qos import ReliabilityPolicy

        self.info = info
        self.cls = message_class(info.type_name)
        entries = offered_qos(info)
        self.qos = qos_profile(entries[0] if entries else {})
        if reliable:
            self.qos.reliability = ReliabilityPolicy.RELIABLE
        self.raw = info.schema_encoding != "ros2msg" or info.schema_text == _local_definition(info.type_name)
        self._decode = None if self.raw else reader.decoder(info.topic)
        self.publisher = node.create_publisher(self.cls, info.topic, self.qos)
        self.count = 0

    def payload(self, data: bytes):
        """The recorded bytes, or the message converted from the file's schema."""
        if self.raw:
            return data
        return to_message(self._decode(data), self.cls)


def qos_profile(entry: dict):
    """An rclpy QoSProfile from one offered-QoS entry, as ``ros2 bag play`` offers it (keep last >= 10)."""
    from rclpy.duration import Duration
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile, ReliabilityPolicy

    def policy(enum, key, default):
        value = entry.get(key, default)
        try:
            return enum(value) if isinstance(value, int) else enum[str(value).upper()]
        except (KeyError, ValueError):
            return enum[default.upper()]

    def duration(key):
        d = entry.get(key) or {}
        sec, nsec = int(d.get("sec", 0)), int(d.get("nsec", 0))
        if (sec, nsec) in ((9223372036, 854775807), (2147483647, 4294967295), (0x7FFFFFFF, 0x7FFFFFFF)):
            return Duration()  # infinite, as rmw reports an unset deadline/lifespan/lease: leave unset
        return Duration(seconds=sec, nanoseconds=nsec)

    reliability = policy(ReliabilityPolicy, "reliability", "reliable")
    durability = policy(DurabilityPolicy, "durability", "volatile")
    liveliness = policy(LivelinessPolicy, "liveliness", "automatic")
    if reliability == ReliabilityPolicy.UNKNOWN:
        reliability = ReliabilityPolicy.RELIABLE
    if durability == DurabilityPolicy.UNKNOWN:
        durability = DurabilityPolicy.VOLATILE
    if liveliness == LivelinessPolicy.UNKNOWN:
        liveliness = LivelinessPolicy.AUTOMATIC
    depth = entry.get("depth", 10)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=max(10, int(depth) if isinstance(depth, int) else 10),
                      reliability=reliability, durability=durability, liveliness=liveliness,
                      deadline=duration("deadline"), lifespan=duration("lifespan"),
                      liveliness_lease_duration=duration("liveliness_lease_duration"))


def _local_definition(type_name: str) -> str | None:
    try:
        return message_definition(type_name)
    except ValueError:
        return None


class Player:
    """Schedules and publishes the recording (main thread; rclpy needs no spinning for publishers)."""

    def __init__(self, node, reader: McapReader, args):
        import rclpy
        from rosgraph_msgs.msg import Clock

        from ..topics import planar as M
        from .qos import qos

        self.node, self.reader, self.args, self._ok = node, reader, args, rclpy.ok
        self.log = node.get_logger()
        names = reader.topics if args.topics is None else [t if t.startswith("/") else "/" + t for t in args.topics]
        missing = [t for t in names if t not in reader.topics]
        if missing:
            raise ValueError(f"{reader.path}: no topic(s) {', '.join(missing)}; it has {', '.join(reader.topics)}")
        if args.clock and CLOCK_TOPIC in names:
            self.log.warning("--clock: the recorded /clock is not replayed")
            names = [t for t in names if t != CLOCK_TOPIC]
        self.tracks: dict[str, Track] = {}
        for topic in names:
            info = reader.topics[topic]
            try:
                self.tracks[topic] = Track(node, info, reader, args.reliable)
            except (ValueError, McapReadError) as exc:
                self.log.warning(f"{topic} ({info.type_name}) is skipped: {exc}")
        if not self.tracks:
            raise ValueError(f"{reader.path}: nothing to replay")
        self.clock_pub = node.create_publisher(Clock, CLOCK_TOPIC, qos(M.TELEMETRY, "reliable", 10)) \
            if args.clock else None
        self._clock_msg = Clock
        self.last_clock: int | None = None

    # -- clock
    def publish_clock(self, t_ns: int) -> None:
        if self.clock_pub is None or t_ns == self.last_clock:
            return
        msg = self._clock_msg()
        msg.clock.sec, msg.clock.nanosec = divmod(int(t_ns), 1_000_000_000)
        self.clock_pub.publish(msg)
        self.last_clock = t_ns

    def wait_until(self, due: float, wall0: float, first: int, t_next: int) -> bool:
        """Sleep until wall time ``due`` (publishing /clock meanwhile); False if ROS shut down."""
        period = 1.0 / self.args.clock_rate if self.clock_pub is not None else 0.05
        while True:
            if not self._ok():
                return False
            now = time.monotonic()
            if now >= due:
                return True
            if self.clock_pub is not None:
                t = first + max(0, int((now - wall0) * self.args.rate * 1e9))  # held at the start while delayed
                if self.last_clock is None or t > self.last_clock:
                    self.publish_clock(min(t, t_next))
            time.sleep(min(due - now, period, 0.05))

    # -- playing
    def wait_for_subscribers(self) -> None:
        n = self.args.wait_for_subscribers
        if n <= 0:
            return
        deadline = time.monotonic() + self.args.wait_timeout
        while self._ok() and time.monotonic() < deadline:
            if all(tr.publisher.get_subscription_count() >= n for tr in self.tracks.values()):
                return
            time.sleep(0.02)
        short = [t for t, tr in self.tracks.items() if tr.publisher.get_subscription_count() < n]
        if short:
            self.log.warning(f"playing although {', '.join(short)} have fewer than {n} subscriber(s)")

    def play_once(self, delay: float) -> bool:
        """One pass over the recording; False if interrupted."""
        start = self.reader.start_time
        if start is None:
            return True
        first = start + int(round(self.args.start * 1e9))
        wall0 = time.monotonic() + delay
        for m in self.reader.messages(list(self.tracks), start_time=first):
            track = self.tracks[m.topic]
            due = wall0 + (m.log_time - first) * 1e-9 / self.args.rate
            if not self.wait_until(due, wall0, first, m.log_time):
                return False
            self.publish_clock(m.log_time)
            try:
                track.publisher.publish(track.payload(m.data))
            except Exception as exc:  # one undecodable message must not end the replay
                self.log.error(f"{m.topic}: message at {m.log_time} ns not replayed: {exc}",
                               throttle_duration_sec=5.0)
                continue
            track.count += 1
        return True

    def run(self) -> int:
        self.wait_for_subscribers()
        delay = self.args.delay
        t0 = time.monotonic()
        while self.play_once(delay) and self.args.loop:
            delay = 0.0
        self.linger()
        n = sum(tr.count for tr in self.tracks.values())
        self.log.info(f"replayed {n} messages on {len(self.tracks)} topics in {time.monotonic() - t0:.3f} s")
        return 0

    def linger(self) -> None:
        """Give reliable subscribers the last messages before the publishers go away."""
        from rclpy.duration import Duration
        from rclpy.qos import ReliabilityPolicy

        deadline = time.monotonic() + self.args.linger
        for tr in self.tracks.values():
            left = deadline - time.monotonic()
            if left <= 0 or not self._ok():
                break
            if tr.qos.reliability == ReliabilityPolicy.RELIABLE:
                tr.publisher.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))


def main(argv=None) -> int:
    """Console script ``replay``; returns the exit status."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions
    from rclpy.utilities import remove_ros_args

    argv = sys.argv if argv is None else [sys.argv[0], *argv]
    args = build_parser().parse_args(remove_ros_args(argv)[1:])
    try:
        check_args(args)
        reader = McapReader(args.file)
    except ValueError as exc:
        print(f"replay: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if reader.truncated:
        print(f"replay: warning: {args.file} is truncated ({reader.problem}); replaying the "
              f"{reader.message_count} messages before the cut", file=sys.stderr)
    # SIGINT and SIGTERM interrupt the main thread (KeyboardInterrupt) while the ROS context stays valid,
    # so the last log lines still reach /rosout and nothing is published into a shut-down context.
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("replay")
    player = None
    try:
        player = Player(node, reader, args)
        return player.run()
    except (ValueError, McapReadError) as exc:
        print(f"replay: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        n = 0 if player is None else sum(tr.count for tr in player.tracks.values())
        node.get_logger().info(f"interrupted after {n} messages")
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
