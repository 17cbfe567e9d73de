"""aicon-bag record / play over DDS: round trip, metadata, kill -9 + repair, /clock replay."""

from __future__ import annotations

import os
import signal
import sys
import time

import numpy as np
import pytest
from bagutil import twist_stamped
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosenv import fill_message, require, require_rclpy, spawn, wait_for
from ruamel.yaml import YAML

from aicon_ros.bag.reader import open_reader, read_topics
from aicon_ros.bag.repair import repair
from aicon_ros.bag.typestore import build_typestore
from aicon_ros.bag.writer import write_messages

BAG_CMD = [sys.executable, '-m', 'aicon_ros.bag.cli']


def _same(published, decoded, path='msg'):
    """Field-by-field equality of an rclpy message and a decoded (rosbags / mcap) one."""
    if hasattr(published, 'get_fields_and_field_types'):
        for name in published.get_fields_and_field_types():
            _same(getattr(published, name), getattr(decoded, name), f'{path}.{name}')
    elif isinstance(published, (list, tuple, np.ndarray)) or type(published).__name__ == 'array':
        pub = list(published)
        dec = list(decoded)
        assert len(pub) == len(dec), path
        for i, (a, b) in enumerate(zip(pub, dec, strict=True)):
            _same(a, b, f'{path}[{i}]')
    elif isinstance(published, (float, np.floating)):
        assert float(decoded) == pytest.approx(published, nan_ok=True), path
    elif isinstance(published, bytes):
        assert bytes([decoded]) == published if isinstance(decoded, int) else decoded == published
    else:
        assert decoded == published, path


def _publish_all(probe, pubs, rounds, period=0.0):
    for k in range(rounds):
        for pub, make in pubs:
            pub.publish(make(k))
        probe.spin_for(period) if period else None


@pytest.fixture
def probe():
    rclpy = require_rclpy()
    from rosenv import ros_node

    with ros_node('bag_probe') as p:
        yield p, rclpy


def _stop(proc):
    os.killpg(proc.pid, signal.SIGINT)
    wait_for(lambda: proc.poll() is not None, timeout=15, what='recorder exit')


def test_round_trip_live_to_bag(tmp_path, probe):
    p, rclpy = probe
    from geometry_msgs.msg import TwistStamped
    from nav_msgs.msg import Odometry
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import UInt64

    am = require('aicon_msgs.msg')
    node = p.node
    latched = QoSProfile(depth=5, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    best_effort = QoSProfile(depth=20, reliability=ReliabilityPolicy.BEST_EFFORT)

    def stamped(cls, k, seed):
        m = fill_message(cls, seed=seed + k)
        m.header.stamp.sec, m.header.stamp.nanosec = 1000 + k, 500
        return m

    makers = {
        '/cmd_vel': (TwistStamped, 10, lambda k: stamped(TwistStamped, k, 1)),
        '/ground_truth/robot': (Odometry, 10, lambda k: stamped(Odometry, k, 2)),
        '/episode_end': (UInt64, latched, lambda k: UInt64(data=k)),
        '/visual_measurements': (am.VisualMeasurementArray, best_effort,
                                 lambda k: stamped(am.VisualMeasurementArray, k, 3)),
        '/aicon/status': (am.AiconStatus, 10, lambda k: stamped(am.AiconStatus, k, 4)),
        '/aicon/beliefs': (am.EstimatorBeliefArray, 10,
                           lambda k: stamped(am.EstimatorBeliefArray, k, 5)),
    }
    pubs = {t: node.create_publisher(c, t, q) for t, (c, q, _) in makers.items()}
    other = node.create_publisher(UInt64, '/not_recorded', 10)
    bag = tmp_path / 'live'
    cmd = BAG_CMD + ['record', '-o', str(bag), '-e', '^/(cmd_vel|ground_truth|episode_end|'
                     'visual_measurements|aicon)', '--discovery-period', '0.05']
    n = 20
    with spawn(cmd) as proc:
        p.spin_until(lambda: all(pb.get_subscription_count() for pb in pubs.values()), 20,
                     'recorder subscriptions')
        t_before = time.time_ns()
        sent = {t: [] for t in makers}
        for k in range(n):
            for topic, (_, _, make) in makers.items():
                msg = make(k)
                pubs[topic].publish(msg)
                sent[topic].append(msg)
            other.publish(UInt64(data=k))
            p.spin_for(0.005)
        p.spin_for(2.0)  # the recorder's queue drains (not observable from here): generous
        _stop(proc)
        t_after = time.time_ns()  # after the exit: a loaded recorder may take its time
        out = proc.output()
    assert proc.returncode == 0, out
    for topic in makers:
        assert f'{topic}: received {n}, written {n}' in out, out

    meta = YAML(typ='safe').load((bag / 'metadata.yaml').read_text())
    info = meta['rosbag2_bagfile_information']
    assert info['version'] == 9 and info['storage_identifier'] == 'mcap'
    assert info['ros_distro'] == 'jazzy'
    topics = {t['topic_metadata']['name']: t for t in info['topics_with_message_count']}
    assert set(topics) == set(makers)
    q = topics['/episode_end']['topic_metadata']['offered_qos_profiles'][0]
    assert q['durability'] == 'transient_local' and q['reliability'] == 'reliable'
    q = topics['/visual_measurements']['topic_metadata']['offered_qos_profiles'][0]
    assert q['reliability'] == 'best_effort'

    # rosbags AnyReader with a Jazzy store that lacks aicon_msgs: types from the bag
    with open_reader(bag) as reader:
        got = {t: [] for t in makers}
        for conn, stamp, raw in reader.messages():
            got[conn.topic].append((stamp, reader.deserialize(raw, conn.msgtype)))
    for topic in makers:
        assert len(got[topic]) == n
        for k, ((stamp, dec), pub) in enumerate(zip(got[topic], sent[topic], strict=True)):
            _same(pub, dec)
            if hasattr(pub, 'header'):  # log time = header stamp
                assert stamp == (1000 + k) * 10**9 + 500
            else:  # no header: receive time on the recorder's clock
                assert t_before <= stamp <= t_after
    # mcap-ros2 decoder: only the embedded schemas
    with open(bag / 'live.mcap', 'rb') as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert all(summary.schemas[c.schema_id].encoding == 'ros2msg'
                   for c in summary.channels.values())
        decoded = {t: [] for t in makers}
        for _, channel, _, dec in reader.iter_decoded_messages(log_time_order=False):
            decoded[channel.topic].append(dec)
    for topic in makers:
        for pub, dec in zip(sent[topic], decoded[topic], strict=True):
            _same(pub, dec)


def test_kill_9_then_repair(tmp_path, probe):
    p, _ = probe
    from std_msgs.msg import Header

    bag = tmp_path / 'killed'
    pub = p.node.create_publisher(Header, '/ticks', 100)
    cmd = BAG_CMD + ['record', '-o', str(bag), '/ticks', '--flush-interval', '0.2']
    sent = 0
    with spawn(cmd) as proc:
        p.spin_until(lambda: pub.get_subscription_count(), 20, 'recorder subscription')
        end = time.monotonic() + 2.0
        while time.monotonic() < end:
            for _ in range(20):
                h = Header(frame_id=str(sent))
                h.stamp.sec, h.stamp.nanosec = 50, sent
                pub.publish(h)
                sent += 1
            p.spin_for(0.02)
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
    assert not (bag / 'metadata.yaml').exists()
    report = repair(bag)
    got = [int(m.frame_id) for _, m in read_topics(bag, ['/ticks'])['/ticks']]
    assert report.total == len(got)
    # everything up to the last flushed chunk (≤ 0.2 s + one discovery period before the kill)
    assert got == list(range(len(got)))
    assert len(got) >= sent * 0.6, (len(got), sent)


def test_play_publishes_clock_for_sim_time_nodes(tmp_path, probe):
    p, _ = probe
    from geometry_msgs.msg import TwistStamped
    from rclpy.parameter import Parameter

    ts = build_typestore()
    t0 = 100 * 10**9
    msgs = [('/cmd_vel', 'geometry_msgs/msg/TwistStamped', t0 + k * 50_000_000,
             twist_stamped(ts, t0 + k * 50_000_000, float(k), 0.0, 0.0)) for k in range(30)]
    msgs += [('/other', 'geometry_msgs/msg/TwistStamped', t0 + k * 50_000_000,
              twist_stamped(ts, t0 + k * 50_000_000, -1.0, 0.0, 0.0)) for k in range(30)]
    bag = write_messages(tmp_path / 'clock', msgs)
    node = p.node
    node.set_parameters([Parameter('use_sim_time', value=True)])
    seen = []  # (value, stamp, node clock at receipt)

    def on_msg(m):
        stamp = m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
        seen.append((m.twist.linear.x, stamp, node.get_clock().now().nanoseconds))

    node.create_subscription(TwistStamped, '/replayed', on_msg, 100)
    others = []
    node.create_subscription(TwistStamped, '/other', others.append, 100)
    cmd = BAG_CMD + ['play', str(bag), '--topics', '/cmd_vel', '--remap', '/cmd_vel:=/replayed',
                     '--rate', '2', '--start-offset', '0.5', '--wait-for-subscribers', '10']
    with spawn(cmd) as proc:
        p.spin_until(lambda: proc.poll() is not None and len(seen) >= 20, 30, 'replay')
        out = proc.output()
    assert proc.returncode == 0, out
    assert [v for v, _, _ in seen] == [float(k) for k in range(10, 30)]
    assert not others
    # the node's clock follows the bag: never behind the message it just got (the player sends
    # /clock first), never past the bag's end. How far ahead of a message it is when this
    # process gets to it depends on how late it gets to it (0.5 s seen under load): not tested.
    # A sim-time node has no clock (0) until its first /clock arrives: the player waits until it
    # sees the node's subscriptions, but the node may match the /clock writer a moment after the
    # data writer (discovery is not symmetric), so the first one or two messages may come first.
    unclocked = [k for k, (_, _, clock) in enumerate(seen) if clock == 0]
    assert unclocked == list(range(len(unclocked))) and len(unclocked) <= 2, seen[:4]
    for _, stamp, clock in seen[len(unclocked):]:
        assert stamp - 60_000_000 <= clock <= t0 + 29 * 50_000_000 + 60_000_000, (stamp, clock)
    assert node.get_clock().now().nanoseconds >= t0 + 29 * 50_000_000
