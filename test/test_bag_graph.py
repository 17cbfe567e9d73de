"""The recorder inside the graph: started first by aicon-run with the typed topic list, it has
every message of the episode; readiness and sim-time log times without a publisher or /clock."""

from __future__ import annotations

import ast
import os
import re
import signal
import sys
from collections import Counter

from rosenv import aicon_run, require_rclpy, spawn, wait_for

from aicon_ros.bag.reader import open_reader, read_topics

BAG_CMD = [sys.executable, '-m', 'aicon_ros.bag.cli']
STEPS = 50
STEP_NS = 50_000_000
START_NS = 1_000_000_000


def _recorder_counts(text: str) -> dict[str, tuple[int, int]]:
    return {m[1]: (int(m[2]), int(m[3]))
            for m in re.finditer(r'^\s+(/\S+): received (\d+), written (\d+)', text, re.M)}


def test_aicon_run_bag_has_every_message_of_the_episode(tmp_path):
    require_rclpy()
    out = tmp_path / 'run'
    proc = aicon_run(out, 'base', '--steps', str(STEPS), '--no-plot')
    assert f'aicon-run: bag  {out / "bag"}' in proc.stdout

    rec = _recorder_counts((out / 'recorder.log').read_text())
    sim_log = (out / 'sim_node.log').read_text()
    sim_counts = ast.literal_eval(re.search(r'counts (\{.*\})', sim_log)[1])
    resent = sim_counts['resent']
    sets = STEPS + 1  # step 0 (before any command) .. step STEPS
    # What sim_node published: every step once, measurements and /clock also at each re-send.
    expected = {'/velocity': sets + resent, '/visual_measurements': sets + resent,
                '/clock': sets + resent, '/ground_truth/robot': sets,
                '/ground_truth/target': sets, '/episode_end': 1}
    for topic, n in expected.items():
        assert rec[topic] == (n, n), (topic, rec[topic], n)
    for topic, (received, written) in rec.items():
        assert received == written, topic
    assert 'lost (DDS)' not in (out / 'recorder.log').read_text()

    bag = out / 'bag'
    with open_reader(bag) as reader:
        in_bag = Counter(c.topic for c, _, _ in reader.messages())
    for topic, n in expected.items():
        assert in_bag[topic] == n, topic
    # One measurement set and one answering command per step, nothing missing at the start.
    want = [START_NS + k * STEP_NS for k in range(sets)]
    got = read_topics(bag, ['/velocity', '/ground_truth/robot', '/cmd_vel', '/episode_end'])
    assert sorted({t for t, _ in got['/velocity']}) == want
    assert [t for t, _ in got['/ground_truth/robot']] == want
    assert sorted({t for t, _ in got['/cmd_vel']}) == want
    # episode_end has no header: logged at the receive time on sim time, i.e. the last step.
    (end_t, _), = got['/episode_end']
    assert want[-1] <= end_t < want[-1] + 1_000_000_000


def test_typed_topics_ready_before_publishers_and_sim_time_log_times(tmp_path):
    """--ready-file appears with no publisher and no /clock (use_sim_time); header-less messages
    get the simulated receive time once /clock runs."""
    require_rclpy()
    from rosenv import ros_node
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import UInt64

    bag, ready = tmp_path / 'bag', tmp_path / 'ready'
    cmd = [*BAG_CMD, 'record', '/counter:std_msgs/msg/UInt64', '/clock:rosgraph_msgs/Clock',
           '-o', str(bag), '--ready-file', str(ready), '--ros-args', '-p', 'use_sim_time:=true']
    with spawn(cmd) as rec, ros_node('typed_probe') as probe:
        wait_for(ready.exists, timeout=30, what='ready file (no publisher, no /clock)')
        assert 'recording /counter [std_msgs/msg/UInt64]' in rec.output()
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        clock = probe.node.create_publisher(Clock, '/clock', 10)
        pub = probe.node.create_publisher(
            UInt64, '/counter', QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
        probe.spin_until(lambda: pub.get_subscription_count() and clock.get_subscription_count(),
                         timeout=20, what='recorder matched')
        # The reader side of the match comes after the writer side and shows nowhere outside
        # the recorder: a generous settle (0.5 s was the margin before, too tight under load).
        probe.spin_for(2.0)
        sim_ns = 5_000_000_000_000  # far from any wall or steady time
        msg = Clock()
        for k in range(20):
            msg.clock.sec, msg.clock.nanosec = divmod(sim_ns + k * STEP_NS, 1_000_000_000)
            clock.publish(msg)
            probe.spin_for(0.02)
            pub.publish(UInt64(data=k))
            probe.spin_for(0.02)
        probe.spin_for(0.5)
        os.killpg(rec.pid, signal.SIGINT)
        wait_for(lambda: rec.poll() is not None, timeout=20, what='recorder exit')
    got = read_topics(bag, ['/counter', '/clock'])
    assert [m.data for _, m in got['/counter']] == list(range(20))
    times = [t for t, _ in got['/counter']]
    assert all(sim_ns <= t <= sim_ns + 20 * STEP_NS for t in times), times
    assert times == sorted(times)
    assert len(got['/clock']) == 20
