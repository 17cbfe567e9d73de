"""`aicon-bag play`: publish a bag's messages with the recorded timing.

Messages are published still serialized (raw bytes, `Publisher.publish(bytes)`), each at
`wall_start + (log_time − bag_start − offset) / rate`; rate 0 publishes as fast as possible.
`/clock` is published from bag time (at a fixed wall rate, and just before each message so a
`use_sim_time` subscriber never sees a message stamped ahead of its clock); a `/clock` topic
recorded in the bag is then not replayed. Publisher QoS = the first offered profile recorded.

Lock-step (`lockstep_topic`, e.g. `/cmd_vel`): the messages of one log time (a measurement set)
are published together, then the player waits until a message on that topic carries their
stamp in its header (a controller answering the set) before the next set; timing and `rate`
are ignored and `/clock` is published only before each set. An unanswered set is re-published
every `lockstep_resend` s (a first sample can be lost while discovery completes; receivers drop
duplicate stamps) and given up after `lockstep_timeout` s. Deterministic on a loaded machine.
"""

from __future__ import annotations

import sys
import time

from rosbags.interfaces import QosDurability, QosReliability

from aicon_ros.messages import set_stamp

from .reader import open_reader, select_topics
from .recorder import import_message_class
from .writer import header_stamp_ns


def parse_remaps(items) -> dict[str, str]:
    remaps = {}
    for item in items:
        if ':=' not in item:
            raise ValueError(f'remap {item!r}: expected FROM:=TO')
        src, dst = item.split(':=', 1)
        remaps['/' + src.lstrip('/')] = dst if dst.startswith('/') else '/' + dst
    return remaps


def _qos_profile(offered):
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    depth = 1000
    reliability = ReliabilityPolicy.RELIABLE
    durability = DurabilityPolicy.VOLATILE
    if offered:
        q = offered[0]
        if q.reliability == QosReliability.BEST_EFFORT:
            reliability = ReliabilityPolicy.BEST_EFFORT
        if q.durability == QosDurability.TRANSIENT_LOCAL:
            durability = DurabilityPolicy.TRANSIENT_LOCAL
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=reliability,
                      durability=durability)


class Player:
    """Publishes one bag through `node` (an rclpy Node); `run()` blocks until done."""

    def __init__(self, node, bag, *, rate=1.0, start_offset=0.0, loop=False, topics=None,
                 regex=None, remaps=None, clock_hz=100.0, wait_for_subscribers=0.0,
                 lockstep_topic=None, lockstep_timeout=10.0, lockstep_resend=0.5):
        if rate < 0 or rate != rate:
            raise ValueError(f'rate must be >= 0, got {rate}')
        if start_offset < 0:
            raise ValueError(f'start offset must be >= 0, got {start_offset}')
        self.node = node
        self.bag = bag
        self.rate = rate
        self.start_offset_ns = int(start_offset * 1e9)
        self.loop = loop
        self.remaps = remaps or {}
        self.clock_hz = clock_hz
        self.wait_for_subscribers = wait_for_subscribers
        self.published: dict[str, int] = {}
        self._reader = open_reader(bag)
        self._reader.open()
        names = [c.topic for c in self._reader.connections]
        chosen = set(select_topics(names, topics or (), regex))
        if clock_hz > 0:
            chosen.discard('/clock')
        self._conns = []
        self._pubs = {}
        for conn in self._reader.connections:
            if conn.topic not in chosen:
                continue
            try:
                cls = import_message_class(conn.msgtype)
            except (ImportError, AttributeError):
                node.get_logger().warning(f'skipping {conn.topic}: {conn.msgtype} not installed')
                continue
            out = self.remaps.get('/' + conn.topic.lstrip('/'), conn.topic)
            key = (out, conn.msgtype)
            if key not in self._pubs:
                qos = _qos_profile(getattr(conn.ext, 'offered_qos_profiles', []))
                self._pubs[key] = node.create_publisher(cls, out, qos)
                self.published[out] = 0
            self._conns.append((conn, key))
        self._clock_pub = None
        if clock_hz > 0:
            from rosgraph_msgs.msg import Clock

            self._clock_pub = node.create_publisher(Clock, '/clock', 10)
            self._clock_cls = Clock
        self.bag_start_ns = self._reader.start_time
        self.lockstep_topic = lockstep_topic
        self.lockstep_timeout = lockstep_timeout
        self.lockstep_resend = lockstep_resend
        self.unanswered = 0  # lock-step sets given up after lockstep_timeout
        self.resent = 0
        self._answered: set[int] = set()
        self._executor = None
        if lockstep_topic:
            self._setup_lockstep(lockstep_topic)

    def _setup_lockstep(self, topic: str) -> None:
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        topic = topic if topic.startswith('/') else '/' + topic
        known = {c.topic: c.msgtype for c in self._reader.connections}
        msgtype = known.get(topic)
        if msgtype is None:  # not in the bag: ask the graph (the controller may be up)
            types = dict(self.node.get_topic_names_and_types()).get(topic, [])
            msgtype = types[0] if types else 'geometry_msgs/msg/TwistStamped'
        cls = import_message_class(msgtype)

        def on_answer(data):
            stamp = header_stamp_ns(data)
            if stamp is not None:
                self._answered.add(stamp)

        # Best effort matches reliable and best-effort publishers alike.
        qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT)
        self._lock_sub = self.node.create_subscription(cls, topic, on_answer, qos, raw=True)
        self._lock_topic = topic
        self._executor = SingleThreadedExecutor()
        self._executor.add_node(self.node)

    def close(self) -> None:
        self._reader.close()
        if self._executor is not None:
            self._executor.remove_node(self.node)
            self._executor.shutdown()
            self._executor = None

    def _publish_clock(self, bag_ns: int) -> None:
        msg = self._clock_cls()
        set_stamp(msg.clock, bag_ns)
        self._clock_pub.publish(msg)

    def _wait_subscribers(self) -> None:
        deadline = time.monotonic() + self.wait_for_subscribers
        pubs = list(self._pubs.values())
        if self._clock_pub is not None:
            pubs.append(self._clock_pub)
        while time.monotonic() < deadline:
            if all(p.get_subscription_count() > 0 for p in pubs) and (
                    self._executor is None or self.node.count_publishers(self._lock_topic) > 0):
                return
            time.sleep(0.01)

    def _publish_set(self, stamp: int, group) -> None:
        if self._clock_pub is not None:
            self._publish_clock(stamp)
        for key, raw in group:
            self._pubs[key].publish(raw)

    def _play_lockstep(self, conns, key_of, first_ns, ok) -> bool:
        """One pass in lock-step; False when stopped."""
        import rclpy

        def sets():
            stamp, group = None, []
            for conn, t, raw in self._reader.messages(connections=conns, start=first_ns):
                if t != stamp and group:
                    yield stamp, group
                    group = []
                stamp = t
                group.append((key_of[conn.id], bytes(raw)))
            if group:
                yield stamp, group

        for stamp, group in sets():
            self._publish_set(stamp, group)
            for key, _ in group:
                self.published[key[0]] += 1
            start = sent = time.monotonic()
            while stamp not in self._answered:
                if not (ok() and rclpy.ok()):
                    return False
                now = time.monotonic()
                if now - start >= self.lockstep_timeout:
                    self.unanswered += 1
                    self.node.get_logger().warning(
                        f'lock-step: no {self._lock_topic} stamped {stamp} ns within '
                        f'{self.lockstep_timeout:g} s; going on')
                    break
                if now - sent >= self.lockstep_resend:
                    self._publish_set(stamp, group)
                    self.resent += 1
                    sent = now
                self._executor.spin_once(timeout_sec=0.005)
            self._answered.discard(stamp)
        return True

    def run(self, ok=lambda: True) -> dict[str, int]:
        """Publish (loops if asked) while `ok()`; returns messages published per topic."""
        import rclpy

        if self.wait_for_subscribers > 0:
            self._wait_subscribers()
        conns = [c for c, _ in self._conns]
        key_of = {c.id: k for c, k in self._conns}
        first_ns = self.bag_start_ns + self.start_offset_ns
        clock_period = 1.0 / self.clock_hz if self.clock_hz > 0 else None
        if self._clock_pub is not None:
            # Sim-time nodes get the start time before the first message, not with it.
            self._publish_clock(first_ns)
            time.sleep(0.05)
        while self._executor is not None:  # lock-step
            if not self._play_lockstep(conns, key_of, first_ns, ok) or not self.loop:
                return self.published
        while True:
            wall0 = time.monotonic()
            last_clock_wall = -1e9
            last_clock_ns = None
            for conn, stamp, raw in self._reader.messages(connections=conns, start=first_ns):
                if not (ok() and rclpy.ok()):
                    return self.published
                if self.rate > 0:
                    due = wall0 + (stamp - first_ns) / 1e9 / self.rate
                    while True:
                        now = time.monotonic()
                        if clock_period is not None and now - last_clock_wall >= clock_period:
                            self._publish_clock(first_ns + (now - wall0) * self.rate * 1e9)
                            last_clock_wall = now
                        if now >= due:
                            break
                        time.sleep(min(due - now, clock_period or 0.05))
                if self._clock_pub is not None and stamp != last_clock_ns:
                    self._publish_clock(stamp)
                    last_clock_ns = stamp
                key = key_of[conn.id]
                self._pubs[key].publish(bytes(raw))
                self.published[key[0]] += 1
            if not self.loop:
                return self.published


def main(args, ros_args: list[str]) -> int:
    """Entry from `aicon-bag play`."""
    import rclpy
    from rclpy.node import Node

    try:
        remaps = parse_remaps(args.remap)
    except ValueError as exc:
        print(f'aicon-bag play: error: {exc}', file=sys.stderr)
        return 1
    from .reader import check_bag

    check_bag(args.bag)  # before any ROS: a damaged bag is one line (cli.py prints it)
    rclpy.init(args=[sys.argv[0], *ros_args])
    node = Node('aicon_bag_player')
    player = None
    code = 0
    try:
        player = Player(node, args.bag, rate=args.rate, start_offset=args.start_offset,
                        loop=args.loop, topics=args.topics, regex=args.regex, remaps=remaps,
                        clock_hz=0.0 if args.no_clock else args.clock,
                        wait_for_subscribers=args.wait_for_subscribers,
                        lockstep_topic=args.lockstep_topic,
                        lockstep_timeout=args.lockstep_timeout)
        counts = player.run()
        # Let reliable late joiners and the DDS queues drain before the participant goes.
        time.sleep(0.2)
        print('published ' + ', '.join(f'{t}: {n}' for t, n in sorted(counts.items())))
        if args.lockstep_topic:
            print(f'lock-step: {player.resent} sets re-sent, {player.unanswered} unanswered')
    except KeyboardInterrupt:
        code = 0
    except Exception as exc:  # noqa: BLE001 - report cleanly
        if rclpy.ok():
            from aicon_ros.errors import summary

            print(f'aicon-bag play: error: {summary(exc)}', file=sys.stderr)
            code = 1
    finally:
        if player is not None:
            player.close()
        node.destroy_node()
        rclpy.try_shutdown()
    return code
