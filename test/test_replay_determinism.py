"""Replay determinism (issue 6): a recorded run's measurements, played in lock-step with /clock
from the bag into a fresh aicon_node, give back the recorded commands."""

from __future__ import annotations

import numpy as np
from rosenv import aicon_run, require_rclpy, ros_node, script, spawn

from aicon_ros.bag.info import bag_info
from aicon_ros.bag.reader import read_topics

STEPS = 60


def _commands(items):
    return {t: np.array([m.twist.linear.x, m.twist.linear.y, m.twist.angular.z])
            for t, m in items}


def test_lockstep_replay_reproduces_recorded_cmd_vel(tmp_path):
    require_rclpy()
    out = tmp_path / 'run'
    aicon_run(out, 'base', '--steps', str(STEPS), '--no-plot')
    bag = out / 'bag'
    custom = bag_info(bag).custom_data
    recorded = _commands(read_topics(bag, ['/cmd_vel'])['/cmd_vel'])
    assert len(recorded) == STEPS + 1

    from geometry_msgs.msg import TwistStamped
    from rclpy.qos import QoSProfile

    replayed = {}

    def on_cmd(msg):
        t = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        replayed[t] = np.array([msg.twist.linear.x, msg.twist.linear.y, msg.twist.angular.z])

    d_star = float(custom['d_star'])
    node_cmd = [script('aicon-node'), '--ros-args', '-p', f'model:={custom["model"]}',
                '-p', 'use_sim_time:=true', '-p', f'model_params.d_desired:={d_star!r}']
    with ros_node('replay_probe') as probe, spawn(node_cmd) as node:
        probe.node.create_subscription(TwistStamped, '/cmd_vel', on_cmd, QoSProfile(depth=500))
        probe.spin_until(lambda: probe.node.count_publishers('/cmd_vel') > 0
                         or node.poll() is not None, timeout=120, what='aicon_node up')
        assert node.poll() is None, node.output()
        play = [script('aicon-bag'), 'play', str(bag), '--topics', '/velocity',
                '/visual_measurements', '--lockstep-topic', '/cmd_vel',
                '--wait-for-subscribers', '30', '--lockstep-timeout', '5']
        with spawn(play) as player:
            probe.spin_until(lambda: player.poll() is not None, timeout=120, what='player done')
        # the last commands may still be in flight when the player exits
        probe.spin_until(lambda: len(replayed) >= len(recorded), timeout=30,
                         what='every replayed command')
        assert player.returncode == 0, player.output()
        assert '0 unanswered' in player.output(), player.output()
        assert node.poll() is None, node.output()

    assert sorted(replayed) == sorted(recorded)
    diff = max(np.max(np.abs(replayed[t] - recorded[t])) for t in recorded)
    scale = max(np.max(np.abs(c)) for c in recorded.values())
    assert scale > 0.5  # the robot really moved: not a trivially equal all-zero run
    assert diff <= 1e-9 * max(1.0, scale), diff
