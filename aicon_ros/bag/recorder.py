"""`aicon-bag record`: a ROS node that writes topics into a rosbag2 v9 MCAP bag.

- Raw (serialized) subscriptions: messages go to disk as received, never deserialized. The log
  time is read from the bytes: for a Header-first (or Time-first, e.g. /clock) type the stamp is
  the int32 sec + uint32 nanosec right after the 4-byte CDR encapsulation header
  (`writer.header_stamp_ns`; /tf: its first transform's); other types (or a zero stamp) get
  the receive time on the node clock, i.e. simulated time under `use_sim_time`.
- Typed names (`TOPIC:TYPE`) are subscribed at start, before any publisher exists, so nothing
  a later publisher sends is missed. Topic discovery on a steady-clock timer adds every topic
  that matches the selection (names, regex, all) and has exactly one type on the graph, whether
  it has publishers yet or only subscribers. Subscription QoS like rosbag2 (reliable /
  transient_local only if every publisher offers it); with no publisher yet best effort +
  volatile (see `_choose_qos`); a reliable subscription is switched to best effort if a
  best-effort publisher shows up later. The offered
  QoS profiles go into the bag (topics first seen without publishers: as known at the first
  message).
- `--ready-file` is touched once everything selected and resolvable is subscribed.
- Counts received vs written per topic (and DDS "message lost" events where the RMW reports
  them) and prints them at the end. SIGINT/SIGTERM close the bag cleanly; after SIGKILL
  everything up to the last flushed chunk survives (`aicon-bag repair`).
"""

from __future__ import annotations

import contextlib
import importlib
import re
import sys
import time
from pathlib import Path

from .typestore import build_typestore
from .writer import BagWriter, header_stamp_ns, make_qos, normalize_type

_INFINITE_NS = 2**63 - 1
# Every node publishes these; recorded only when named.
NOISE_TOPICS = ('/rosout', '/parameter_events')
# Recorded by default whatever the selection (unless --no-tf or excluded): without them no
# viewer can relate the frames of a bag's topics. Subscribed at start, /tf_static reliable and
# transient local (static broadcasters publish once, latched: a volatile reader misses it).
TF_TOPICS = {'/tf': 'tf2_msgs/msg/TFMessage', '/tf_static': 'tf2_msgs/msg/TFMessage'}
LATCHED_TOPICS = ('/tf_static',)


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


def parse_topic_arg(item: str) -> tuple[str, str | None]:
    """'NAME' or 'NAME:TYPE' (TYPE as pkg/msg/Name or pkg/Name) -> ('/NAME', type or None)."""
    name, sep, msgtype = item.partition(':')
    if not name or (sep and not msgtype):
        raise ValueError(f'topic {item!r}: expected NAME or NAME:TYPE')
    name = name if name.startswith('/') else '/' + name
    return name, normalize_type(msgtype) if sep else None


class TopicSelection:
    """Which topics to record: explicit names (optionally typed), a regex, or all; minus an
    exclude regex. Typed names (`TOPIC:TYPE`) are subscribed at once, before any publisher."""

    def __init__(self, names=(), regex=None, exclude=None, record_all=False, tf=True):
        self.typed: dict[str, str] = {}
        self.names: set[str] = set()
        for item in names:
            name, msgtype = parse_topic_arg(item)
            self.names.add(name)
            if msgtype is not None:
                self.typed[name] = msgtype
        self.regex = re.compile(regex) if regex else None
        self.exclude = re.compile(exclude) if exclude else None
        self.record_all = record_all or (not self.names and self.regex is None)
        if tf:
            for name, msgtype in TF_TOPICS.items():
                if self.exclude is None or not self.exclude.search(name):
                    self.names.add(name)
                    self.typed.setdefault(name, msgtype)

    def __call__(self, topic: str) -> bool:
        if self.exclude is not None and self.exclude.search(topic):
            return False
        if topic in self.names:
            return True
        if topic in NOISE_TOPICS:  # only when named explicitly
            return False
        if self.record_all:
            return True
        return self.regex is not None and bool(self.regex.search(topic))


def make_recorder_node(writer: BagWriter, selection: TopicSelection, *, qos_depth: int = 1000,
                       discovery_period: float = 0.2, duration: float | None = None,
                       max_messages: int | None = None, node_name: str = 'aicon_bag_recorder',
                       ready_file: str | None = None):
    """Build the recorder node (rclpy imported here so the pure modules stay importable)."""
    import rclpy
    from rclpy.clock import Clock, ClockType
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
            self._sub_reliable: dict[str, bool] = {}
            self._types: dict[str, str] = {}
            self._warned: set = set()
            self._ready = False
            self._start = time.monotonic()
            # Steady-clock receive times of each topic's first and last message (report only).
            self.first_receive: dict[str, float] = {}
            self.last_receive: dict[str, float] = {}
            self.finished = rclpy.task.Future() if (duration or max_messages) else None
            # Housekeeping runs on the steady clock: under use_sim_time a node-clock timer would
            # wait for a /clock that may only start once we record. Log times still use the
            # node clock (sim time).
            steady = Clock(clock_type=ClockType.STEADY_TIME)
            self.create_timer(discovery_period, self._discover, clock=steady)
            if writer.flush_interval_s:
                self.create_timer(writer.flush_interval_s, writer.maybe_flush, clock=steady)
            if duration:
                self.create_timer(min(0.05, duration), self._check_duration, clock=steady)
            for topic, msgtype in selection.typed.items():
                self._subscribe(topic, msgtype)
            self._discover()

        # discovery ---------------------------------------------------------------------
        def _discover(self) -> None:
            for topic, types in self.get_topic_names_and_types():
                if topic in self.skipped or not selection(topic):
                    continue
                if topic in self._subs:
                    self._check_types(topic, types)
                    self._adapt_qos(topic)
                    continue
                if len(types) != 1:
                    self._skip(topic, f'several types on the graph: {types}')
                    continue
                self._subscribe(topic, normalize_type(types[0]))
            # Ready: subscribed to everything asked for that is resolvable (typed names at
            # once; names/regex/all: every matching topic the graph knows a type for, whether
            # it has publishers yet or only subscribers).
            if ready_file and not self._ready:
                Path(ready_file).touch()
                self._ready = True

        def _check_types(self, topic: str, types) -> None:
            others = [t for t in map(normalize_type, types) if t != self._types[topic]]
            if others and (topic, 'type') not in self._warned:
                self._warned.add((topic, 'type'))
                self.get_logger().warning(
                    f'{topic}: also offered as {others}; recording {self._types[topic]} only')

        def _skip(self, topic: str, why: str) -> None:
            self.skipped[topic] = why
            self.get_logger().warning(f'not recording {topic}: {why}')

        def _choose_qos(self, topic: str) -> QoSProfile:
            """rosbag2's rule: reliable / transient_local only if every publisher offers it.

            With no publisher yet: best effort, volatile. It matches reliable and best-effort,
            volatile and transient-local writers, and it keeps a writer's first samples, sent
            while discovery was still completing: a reliable volatile reader skips whatever the
            writer had written before the reader side matched (measured: sim_node's step-0
            ground truth reported as lost). Transient-local history is not needed when we
            listen before the publisher exists; over loopback with depth 1000 best effort
            loses nothing at the graph's rates (tested by counts).
            """
            if topic in LATCHED_TOPICS:
                return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=qos_depth,
                                  reliability=ReliabilityPolicy.RELIABLE,
                                  durability=DurabilityPolicy.TRANSIENT_LOCAL)
            offered = [i.qos_profile for i in self.get_publishers_info_by_topic(topic)]
            reliable = bool(offered) and all(
                q.reliability == ReliabilityPolicy.RELIABLE for q in offered)
            latched = bool(offered) and all(
                q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in offered)
            return QoSProfile(
                history=HistoryPolicy.KEEP_LAST,
                depth=qos_depth,
                reliability=ReliabilityPolicy.RELIABLE if reliable
                else ReliabilityPolicy.BEST_EFFORT,
                durability=DurabilityPolicy.TRANSIENT_LOCAL if latched
                else DurabilityPolicy.VOLATILE,
            )

        def _subscribe(self, topic: str, msgtype: str) -> None:
            try:
                cls = import_message_class(msgtype)
            except (ImportError, AttributeError, ValueError):
                self._skip(topic, f'type {msgtype} not installed here')
                return
            if not ensure_type(writer.typestore, msgtype):
                self._skip(topic, f'no message definition for {msgtype}')
                return
            self._types[topic] = msgtype
            self.received.setdefault(topic, 0)
            self.lost.setdefault(topic, 0)
            if self.get_publishers_info_by_topic(topic):
                self._add_to_bag(topic)
            self._create_sub(topic, cls, self._choose_qos(topic))
            self.get_logger().info(f'recording {topic} [{msgtype}]')

        def _create_sub(self, topic: str, cls, qos: QoSProfile) -> None:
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
            self._sub_reliable[topic] = qos.reliability == ReliabilityPolicy.RELIABLE

        def _adapt_qos(self, topic: str) -> None:
            """A best-effort publisher appeared on a topic subscribed reliably (it would never
            match): re-subscribe best effort, which matches every publisher."""
            if not self._sub_reliable[topic]:
                return
            infos = self.get_publishers_info_by_topic(topic)
            if all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos):
                return
            self.get_logger().warning(f'{topic}: a best-effort publisher appeared; '
                                      're-subscribing best effort')
            old = self._subs.pop(topic)
            self._create_sub(topic, import_message_class(self._types[topic]), QoSProfile(
                history=HistoryPolicy.KEEP_LAST, depth=qos_depth,
                reliability=ReliabilityPolicy.BEST_EFFORT, durability=DurabilityPolicy.VOLATILE))
            self.destroy_subscription(old)

        def _add_to_bag(self, topic: str) -> None:
            """Register the topic in the bag with its publishers' offered QoS (as known now)."""
            if topic in writer.topics:
                return
            offered = [qos_from_rclpy(i.qos_profile)
                       for i in self.get_publishers_info_by_topic(topic)]
            writer.add_topic(topic, self._types[topic], qos=offered)

        # messages ----------------------------------------------------------------------
        def _on_msg(self, topic: str, data: bytes) -> None:
            # Hot path (tens of thousands per second): no deserializing, the node clock only
            # when the bytes carry no stamp.
            now = time.monotonic()
            count = self.received[topic] = self.received[topic] + 1
            self.last_receive[topic] = now
            if count == 1:
                self.first_receive[topic] = now
                if topic not in writer.topics:  # subscribed before its first publisher
                    self._add_to_bag(topic)
            offset = writer.stamp_offset(topic)
            stamp = header_stamp_ns(data, offset) if offset else None
            if stamp is None:
                stamp = self.get_clock().now().nanoseconds
            writer.write(topic, stamp, data)
            if max_messages is not None and writer.total >= max_messages:
                self._finish()

        def _on_lost(self, topic: str, info) -> None:
            self.lost[topic] += int(getattr(info, 'total_count_change', 1))

        def _check_duration(self) -> None:
            if time.monotonic() - self._start >= duration:
                self._finish()

        def _finish(self) -> None:
            if self.finished is not None and not self.finished.done():
                self.finished.set_result(0)

        def finalize(self) -> None:
            """Topics subscribed but never published still appear in the bag (0 messages)."""
            for topic in self._types:
                if topic not in writer.topics:
                    with contextlib.suppress(Exception):
                        self._add_to_bag(topic)

        def report(self) -> str:
            lines = [f'bag {writer.path}: {sum(writer.counts.values())} messages written']
            for topic in sorted(self.received):
                lost = self.lost.get(topic, 0)
                lines.append(f'  {topic}: received {self.received[topic]}, '
                             f'written {writer.counts.get(topic, 0)}'
                             + (f', lost (DDS) {lost}' if lost else '')
                             + (f', over {self.last_receive[topic] - self.first_receive[topic]:.3f}'
                                ' s wall' if self.received[topic] > 1 else ''))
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

    EventsExecutor where available (several times cheaper per message than the
    SingleThreadedExecutor: the recorder's throughput), spun in timed slices by
    `rosutil.spin_until`: Jazzy's EventsExecutor runs no timers in an untimed spin.
    """
    import rclpy
    from rclpy.executors import ExternalShutdownException

    from ..rosutil import make_executor, spin_until

    executor = make_executor()
    executor.add_node(node)
    try:
        spin_until(executor, node.finished, slice_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.shutdown()
        node.finalize()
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
        selection = TopicSelection(args.topics, args.regex, args.exclude, args.all,
                                   tf=not args.no_tf)
    except re.error as exc:
        print(f'aicon-bag record: error: bad regex: {exc}', file=sys.stderr)
        return 1
    except ValueError as exc:
        print(f'aicon-bag record: error: {exc}', file=sys.stderr)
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
