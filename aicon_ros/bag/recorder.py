"""`aicon-bag record`: a ROS node that writes topics into a rosbag2 v9 MCAP bag.

- Raw (serialized) subscriptions: messages go to disk as received, never deserialized. The log
  time is read from the bytes: for a Header-first (or Time-first, e.g. /clock) type the stamp is
  the int32 sec + uint32 nanosec right after the 4-byte CDR encapsulation header
  (`writer.header_stamp_ns`); other types (or a zero stamp) get the receive time on the node
  clock, i.e. simulated time under `use_sim_time`.
- Topic discovery on a timer: every topic that matches the selection (names, regex, all) and
  has exactly one type is subscribed when it appears. The subscription QoS adapts to the
  publishers like rosbag2 (reliable / transient_local only if every publisher offers it), and
  their offered QoS profiles go into the bag.
- Counts received vs written per topic (and DDS "message lost" events where the RMW reports
  them) and prints them at the end. SIGINT/SIGTERM close the bag cleanly; after SIGKILL
  everything up to the last flushed chunk survives (`aicon-bag repair`).
"""

from __future__ import annotations

import importlib
import re
import sys
import time
from pathlib import Path

from .typestore import build_typestore
from .writer import BagWriter, make_qos, normalize_type

_INFINITE_NS = 2**63 - 1
# Every node publishes these; recorded only when named.
NOISE_TOPICS = ('/rosout', '/parameter_events')


def qos_from_rclpy(profile) -> object:
    """rclpy QoSProfile (as discovered from a publisher) -> rosbags Qos."""

    def ns(duration) -> int | None:
        value = duration.nanoseconds
        return None if value <= 0 or value >= _INFINITE_NS else value

    def name(policy) -> str:
        return policy.name.lower()  # rclpy and rosbags share the policy names

    return make_qos(
        history=name(profile.history),
        depth=profile.depth,
        reliability=name(profile.reliability),
        durability=name(profile.durability),
        deadline_ns=ns(profile.deadline),
        lifespan_ns=ns(profile.lifespan),
        liveliness=name(profile.liveliness),
        liveliness_lease_duration_ns=ns(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=profile.avoid_ros_namespace_conventions,
    )


def import_message_class(msgtype: str):
    """'pkg/msg/Name' -> the generated Python class (raises ImportError/AttributeError)."""
    pkg, kind, name = normalize_type(msgtype).split('/')
    return getattr(importlib.import_module(f'{pkg}.{kind}'), name)


def ensure_type(typestore, msgtype: str) -> bool:
    """Make sure the type store can embed `msgtype`: register its installed .msg if needed."""
    if msgtype in typestore.fielddefs:
        return True
    try:
        from ament_index_python.packages import get_package_share_directory
        from rosbags.typesys import get_types_from_msg

        pkg, kind, name = msgtype.split('/')
        path = Path(get_package_share_directory(pkg)) / kind / f'{name}.msg'
        typestore.register(get_types_from_msg(path.read_text(encoding='utf8'), msgtype))
        typestore.generate_msgdef(msgtype, ros_version=2)  # fails if a dependency is unknown
        return True
    except Exception:  # noqa: BLE001 - unknown type: skipped with a warning by the caller
        return False


class TopicSelection:
    """Which topics to record: explicit names, a regex, or all; minus an exclude regex."""

    def __init__(self, names=(), regex=None, exclude=None, record_all=False):
        self.names = {n if n.startswith('/') else '/' + n for n in names}
        self.regex = re.compile(regex) if regex else None
        self.exclude = re.compile(exclude) if exclude else None
        self.record_all = record_all or (not self.names and self.regex is None)

    def __call__(self, topic: str) -> bool:
        if self.exclude is not None and self.exclude.search(topic):
            return False
        if topic in self.names:
            return True
        if topic in NOISE_TOPICS:  # only when named explicitly
            return False
        if self.record_all:
            return True
        return topic in self.names or (self.regex is not None and bool(self.regex.search(topic)))


def make_recorder_node(writer: BagWriter, selection: TopicSelection, *, qos_depth: int = 1000,
                       discovery_period: float = 0.2, duration: float | None = None,
                       max_messages: int | None = None, node_name: str = 'aicon_bag_recorder',
                       ready_file: str | None = None):
    """Build the recorder node (rclpy imported here so the pure modules stay importable)."""
    import rclpy
    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    class Recorder(Node):
        def __init__(self):
            super().__init__(node_name)
            self.writer = writer
            self.received: dict[str, int] = {}
            self.lost: dict[str, int] = {}
            self.skipped: dict[str, str] = {}
            self._subs = {}
            self._ready = False
            self._start = time.monotonic()
            self.finished = rclpy.task.Future() if (duration or max_messages) else None
            self.create_timer(discovery_period, self._discover)
            if writer.flush_interval_s:
                self.create_timer(writer.flush_interval_s, writer.maybe_flush)
            if duration:
                self.create_timer(min(0.05, duration), self._check_duration)
            self._discover()

        # discovery ---------------------------------------------------------------------
        def _discover(self) -> None:
            pending = False
            for topic, types in self.get_topic_names_and_types():
                if topic in self._subs or topic in self.skipped:
                    continue
                if not selection(topic):
                    continue
                if len(types) != 1:
                    self._skip(topic, f'several types on the graph: {types}')
                    continue
                self._subscribe(topic, normalize_type(types[0]))
                pending = pending or topic not in self._subs
            # Ready: subscribed to every selected topic that has a publisher right now.
            if ready_file and self._subs and not pending and not self._ready:
                Path(ready_file).touch()
                self._ready = True

        def _skip(self, topic: str, why: str) -> None:
            self.skipped[topic] = why
            self.get_logger().warning(f'not recording {topic}: {why}')

        def _subscribe(self, topic: str, msgtype: str) -> None:
            infos = self.get_publishers_info_by_topic(topic)
            if not infos:
                return  # only subscribers so far: look again later
            try:
                cls = import_message_class(msgtype)
            except (ImportError, AttributeError):
                self._skip(topic, f'type {msgtype} not installed here')
                return
            if not ensure_type(writer.typestore, msgtype):
                self._skip(topic, f'no message definition for {msgtype}')
                return
            offered = [i.qos_profile for i in infos]
            reliable = all(q.reliability == ReliabilityPolicy.RELIABLE for q in offered)
            latched = all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in offered)
            qos = QoSProfile(
                history=HistoryPolicy.KEEP_LAST,
                depth=qos_depth,
                reliability=ReliabilityPolicy.RELIABLE if reliable
                else ReliabilityPolicy.BEST_EFFORT,
                durability=DurabilityPolicy.TRANSIENT_LOCAL if latched
                else DurabilityPolicy.VOLATILE,
            )
            writer.add_topic(topic, msgtype, qos=[qos_from_rclpy(q) for q in offered])
            self.received[topic] = 0
            self.lost[topic] = 0
            kwargs = {}
            try:
                from rclpy.event_handler import SubscriptionEventCallbacks

                kwargs['event_callbacks'] = SubscriptionEventCallbacks(
                    message_lost=lambda info, t=topic: self._on_lost(t, info))
            except ImportError:
                pass
            def callback(data, t=topic):
                self._on_msg(t, data)

            try:
                sub = self.create_subscription(cls, topic, callback, qos, raw=True, **kwargs)
            except Exception:  # noqa: BLE001 - RMW without message-lost events
                sub = self.create_subscription(cls, topic, callback, qos, raw=True)
            self._subs[topic] = sub
            self.get_logger().info(f'recording {topic} [{msgtype}]')

        # messages ----------------------------------------------------------------------
        def _on_msg(self, topic: str, data: bytes) -> None:
            self.received[topic] += 1
            writer.write_received(topic, self.get_clock().now().nanoseconds, data)
            if max_messages is not None and sum(writer.counts.values()) >= max_messages:
                self._finish()

        def _on_lost(self, topic: str, info) -> None:
            self.lost[topic] += int(getattr(info, 'total_count_change', 1))

        def _check_duration(self) -> None:
            if time.monotonic() - self._start >= duration:
                self._finish()

        def _finish(self) -> None:
            if self.finished is not None and not self.finished.done():
                self.finished.set_result(0)

        def report(self) -> str:
            lines = [f'bag {writer.path}: {sum(writer.counts.values())} messages written']
            for topic in sorted(self.received):
                lost = self.lost.get(topic, 0)
                lines.append(f'  {topic}: received {self.received[topic]}, '
                             f'written {writer.counts.get(topic, 0)}'
                             + (f', lost (DDS) {lost}' if lost else ''))
            for topic, why in sorted(self.skipped.items()):
                lines.append(f'  {topic}: not recorded ({why})')
            return '\n'.join(lines)

        def destroy_node(self):
            for sub in self._subs.values():
                self.destroy_subscription(sub)
            self._subs.clear()
            return super().destroy_node()

    return Recorder()


def default_output() -> Path:
    return Path(time.strftime('rosbag2_%Y_%m_%d-%H_%M_%S'))


def spin(node) -> int:
    """Spin until the node's `finished` future (if any) or SIGINT/SIGTERM.

    SingleThreadedExecutor, not rclpy's EventsExecutor: with the latter (Jazzy 7.1.x) our
    timers stopped firing once the raw subscriptions existed (measured; the bag then never
    closed on --duration).
    """
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        if node.finished is not None:
            executor.spin_until_future_complete(node.finished)
        else:
            executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def main(args, ros_args: list[str]) -> int:
    """Entry from `aicon-bag record` (args: argparse namespace of cli.py)."""
    import rclpy

    output = Path(args.output) if args.output else default_output()
    if output.exists():
        print(f'aicon-bag record: error: {output} exists already', file=sys.stderr)
        return 1
    try:
        selection = TopicSelection(args.topics, args.regex, args.exclude, args.all)
    except re.error as exc:
        print(f'aicon-bag record: error: bad regex: {exc}', file=sys.stderr)
        return 1
    flush = args.flush_interval if args.flush_interval and args.flush_interval > 0 else None
    custom = {}
    for item in args.custom or []:
        key, sep, value = item.partition('=')
        if not sep or not key:
            print(f'aicon-bag record: error: --custom {item!r}: expected KEY=VALUE',
                  file=sys.stderr)
            return 1
        custom[key] = value
    writer = BagWriter(output, typestore=build_typestore(), compress=not args.no_compress,
                       flush_interval_s=flush, custom_data=custom)
    rclpy.init(args=[sys.argv[0], *ros_args])
    node = None
    try:
        writer.open()
        node = make_recorder_node(writer, selection, qos_depth=args.qos_depth,
                                  discovery_period=args.discovery_period,
                                  duration=args.duration, max_messages=args.max_messages,
                                  ready_file=args.ready_file)
        code = spin(node)
    except Exception as exc:  # noqa: BLE001 - report cleanly, still close the bag
        print(f'aicon-bag record: error: {type(exc).__name__}: {exc}', file=sys.stderr)
        code = 1
        rclpy.try_shutdown()
    writer.close()
    if node is not None:
        print(node.report(), flush=True)
    return code
