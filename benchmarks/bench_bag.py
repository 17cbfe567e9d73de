"""Bag benchmarks: recorder throughput without loss vs the real graph's rate, writer cost,
and analysis time for many bags.

    python benchmarks/bench_bag.py [--rates 2000 3000 4000 6000 8000] [--seconds 3] [--bags 100]
                                   [--graph-steps 300 | --graph-rate STEPS_PER_S]

Graph: one real lock-step episode, `aicon-run base --steps 300 --quiet --no-plot`; its recorder
reports each topic's count and first-to-last receive span (wall); graph msg/s = messages of the
per-step topics / the /clock span (step 0 to the last step).
Recorder: `aicon-bag record -a` in its own process; this process publishes the graph's topic
mix (per control step: velocity, visual_measurements, ground_truth/robot + target, aicon/beliefs,
aicon/status, cmd_vel, /clock: 8 messages, serialized once, stamps patched) at each rate in turn,
then compares what was sent with what the bag holds. Reports messages/s and MB/s (serialized)
per rate, the highest rate without loss and the ratio to the graph's msg/s (target >= 10x).
Writer: rosbags' MCAP write through BagWriter, us per message.
Analysis: writes --bags synthetic 300-step bags and times `aicon-analyze` over all of them.
Sets ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and an own ROS_DOMAIN_ID; stops its processes.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import signal
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(REPO), str(REPO / 'test')]


def publish_mix(node, steps_per_s: float, seconds: float, am) -> tuple[int, int]:
    """Publish the topic mix; returns (messages sent, serialized bytes sent)."""
    from geometry_msgs.msg import TwistStamped
    from nav_msgs.msg import Odometry
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock

    def make_msgs(k):
        sec, nsec = divmod(10**9 + k * 50_000_000, 10**9)
        vel = TwistStamped()
        vis = am.VisualMeasurementArray(measurements=[am.VisualMeasurement(visible=True)])
        gt_r, gt_t = Odometry(), Odometry()
        bel = am.EstimatorBeliefArray(beliefs=[
            am.EstimatorBelief(name='robot', labels=['vx', 'vy', 'wz'], mean=[0.0] * 3,
                               covariance=[0.0] * 9),
            am.EstimatorBelief(name='target', labels=['theta', 'd', 'vx', 'vy', 'r'],
                               mean=[0.0] * 5, covariance=[0.0] * 25)])
        st = am.AiconStatus(model='base', goal_term_names=['a', 'b', 'c'], goal_terms=[0.0] * 3,
                            action_labels=['vx', 'vy', 'wz'], action=[0.0] * 3,
                            action_gradient=[0.0] * 3, contribution_names=['vel', 'theta', 'phi',
                                                                           'R3', 'R4'],
                            contributions=[0.0] * 15)
        cmd = TwistStamped()
        out = []
        for m in (vel, vis, gt_r, gt_t, bel, st, cmd):
            m.header.stamp.sec, m.header.stamp.nanosec = sec, nsec
            out.append(m)
        clock = Clock()
        clock.clock.sec, clock.clock.nanosec = sec, nsec
        return out + [clock]

    topics = [('velocity', TwistStamped), ('visual_measurements', am.VisualMeasurementArray),
              ('ground_truth/robot', Odometry), ('ground_truth/target', Odometry),
              ('aicon/beliefs', am.EstimatorBeliefArray), ('aicon/status', am.AiconStatus),
              ('cmd_vel', TwistStamped), ('/clock', Clock)]
    pubs = [node.create_publisher(cls, name, 1000) for name, cls in topics]
    deadline = time.monotonic() + 20
    while any(p.get_subscription_count() == 0 for p in pubs):
        if time.monotonic() > deadline:
            raise TimeoutError('recorder did not subscribe to every topic')
        time.sleep(0.02)
    # A writer sees the match before the reader may have matched it back: samples sent in
    # between never reach a volatile reader (a start-up artefact, not throughput).
    time.sleep(0.5)
    # Serialized once; per step only the stamp (CDR bytes 4..12, little endian) changes, and
    # publish(bytes) skips serialization: the publisher must outrun the recorder.
    templates = [serialize_message(m) for m in make_msgs(0)]
    size = sum(map(len, templates))
    stamp = struct.Struct('<iI')
    n_steps = int(steps_per_s * seconds)
    start = time.monotonic()
    for k in range(n_steps):
        due = start + k / steps_per_s
        now = time.monotonic()
        if due > now:
            time.sleep(due - now)
        packed = stamp.pack(*divmod(10**9 + k * 50_000_000, 10**9))
        for pub, tmpl in zip(pubs, templates, strict=True):
            pub.publish(tmpl[:4] + packed + tmpl[12:])
    achieved = n_steps / (time.monotonic() - start)
    return n_steps * len(pubs), n_steps * size, achieved


def bench_graph(steps: int) -> float | None:
    """Run one real lock-step episode; return the graph's messages/s over the episode (wall)."""
    from aicon_ros.rosutil import isolated_env

    out = Path(tempfile.mkdtemp(prefix='bench_bag_graph_'))
    try:
        t0 = time.monotonic()
        proc = subprocess.run([sys.executable, '-m', 'aicon_ros.tools.run', 'base', '--steps',
                               str(steps), '--quiet', '--no-plot', '--out', str(out)],
                              env=isolated_env(), cwd=REPO, capture_output=True, text=True,
                              timeout=240)
        t_run = time.monotonic() - t0
        log = (out / 'recorder.log').read_text() if (out / 'recorder.log').exists() else ''
        spans = {m[1]: (int(m[2]), float(m[3])) for m in re.finditer(
            r'^\s+(/\S+): received (\d+), written \d+.*?, over ([\d.]+) s wall', log, re.M)}
        if proc.returncode != 0 or '/clock' not in spans:
            print(f'graph: aicon-run failed or its recorder reports no receive spans (rc '
                  f'{proc.returncode}; an old install? `make setup`):\n{proc.stderr[-2000:]}')
            return None
        n_clock, span = spans['/clock']
        per_step = {t: n for t, (n, _) in spans.items() if n >= 0.9 * n_clock}
        msgs = sum(per_step.values())
        rate = msgs / span
        print(f'graph: aicon-run base --steps {steps} (lock-step, {t_run:.1f} s with start-up): '
              f'{n_clock} steps in {span:.2f} s wall = {n_clock / span:.0f} steps/s, '
              f'{len(per_step)} per-step topics, {msgs} msgs -> {rate:.0f} msgs/s')
        return rate
    finally:
        shutil.rmtree(out, ignore_errors=True)


def bench_writer(n: int = 30000) -> None:
    """rosbags' MCAP write through BagWriter (zstd chunks): us per message."""
    from geometry_msgs.msg import TwistStamped
    from nav_msgs.msg import Odometry
    from rclpy.serialization import serialize_message

    from aicon_ros.bag.writer import BagWriter, make_qos

    payloads = [serialize_message(Odometry()), serialize_message(TwistStamped())]
    tmp = Path(tempfile.mkdtemp(prefix='bench_bag_writer_'))
    try:
        with BagWriter(tmp / 'bag', flush_interval_s=None) as bag:
            bag.add_topic('/a', 'nav_msgs/msg/Odometry', qos=[make_qos()])
            bag.add_topic('/b', 'geometry_msgs/msg/TwistStamped', qos=[make_qos()])
            t0 = time.perf_counter()
            for k in range(n):
                bag.write('/a', 10**9 + k, payloads[0])
                bag.write('/b', 10**9 + k, payloads[1])
            dt = (time.perf_counter() - t0) / (2 * n)
        print(f'writer: {1e6 * dt:.2f} us/msg (rosbags MCAP writer, zstd chunks)')
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def missing_steps(bag: Path, n_steps: int) -> str:
    """Where the losses are: per topic, how many steps are missing and their range."""
    from aicon_ros.bag.reader import open_reader

    seen: dict[str, set[int]] = {}
    with open_reader(bag) as reader:
        for conn, stamp, _ in reader.messages():
            seen.setdefault(conn.topic, set()).add((stamp - 10**9) // 50_000_000)
    parts = []
    for topic, steps in sorted(seen.items()):
        gone = sorted(set(range(n_steps)) - steps)
        if gone:
            parts.append(f'{topic} {len(gone)} (steps {gone[0]}..{gone[-1]})')
    return '; '.join(parts)


def bench_recorder(rates, seconds, graph_msgs_per_s):
    import rclpy

    try:
        import aicon_msgs.msg as am
    except ImportError:
        print('recorder: skipped (aicon_msgs not installed)')
        return
    from aicon_ros.bag.info import bag_info
    from aicon_ros.rosutil import isolated_env

    env = isolated_env()
    os.environ.update({k: env[k] for k in ('ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_DOMAIN_ID',
                                           'AMENT_PREFIX_PATH')})
    tmp = Path(tempfile.mkdtemp(prefix='bench_bag_'))
    print(f'recorder throughput ({seconds:g} s per rate, 8 topics per step, '
          f'ROS_DOMAIN_ID={env["ROS_DOMAIN_ID"]}):')
    print(f'{"steps/s asked":>14} {"achieved":>9} {"msgs/s":>9} {"MB/s":>7} {"sent":>7} '
          f'{"written":>8} {"lost":>5}')
    best, clean = None, True  # best: the highest rate with it and every lower rate lossless
    try:
        for rate in sorted(rates):
            bag = tmp / f'r{rate}'
            proc = subprocess.Popen([sys.executable, '-m', 'aicon_ros.bag.cli', 'record', '-a',
                                     '-o', str(bag), '--discovery-period', '0.05'], env=env,
                                    stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                    start_new_session=True)
            rclpy.init()
            node = rclpy.create_node('bench_bag_publisher')
            try:
                sent, nbytes, achieved = publish_mix(node, rate, seconds, am)
                time.sleep(1.0)  # let the recorder drain its queues
            finally:
                node.destroy_node()
                rclpy.shutdown()
                os.killpg(proc.pid, signal.SIGINT)
                try:
                    proc.wait(timeout=30)
                except subprocess.TimeoutExpired:
                    os.killpg(proc.pid, signal.SIGKILL)
                    proc.wait()
            written = bag_info(bag).message_count
            lost = sent - written
            try:  # where the losses are; a recorder killed before it closed leaves no metadata
                where = missing_steps(bag, sent // 8) if lost > 0 else ''
            except (OSError, ValueError) as exc:
                where = f'(bag not readable: {exc})'

            dt = sent / 8 / achieved
            print(f'{rate:>14g} {achieved:>9.0f} {sent / dt:>9.0f} {nbytes / dt / 1e6:>7.2f} '
                  f'{sent:>7} {written:>8} {lost:>5}  {where}')
            if lost > 0:
                clean = False
            elif clean:
                best = (achieved, sent / dt, nbytes / dt / 1e6)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    if best:
        print(f'highest rate without loss (and none below): {best[0]:.0f} steps/s = '
              f'{best[1]:.0f} msgs/s, {best[2]:.2f} MB/s')
        if graph_msgs_per_s:
            print(f'recorder lossless msgs/s / graph msgs/s = {best[1]:.0f} / '
                  f'{graph_msgs_per_s:.0f} = {best[1] / graph_msgs_per_s:.1f}x (target >= 10x)')
    else:
        print('every rate lost messages')


def bench_analysis(n_bags: int):
    from bagutil import synthetic_run

    from aicon_ros.analysis.report import analyze
    from aicon_ros.bag.writer import write_messages

    tmp = Path(tempfile.mkdtemp(prefix='bench_analysis_'))
    try:
        t0 = time.perf_counter()
        bags = []
        for i in range(n_bags):
            msgs, _ = synthetic_run(300, seed=i)
            bags.append(write_messages(tmp / f'run{i:03d}', msgs))
        t_write = time.perf_counter() - t0
        t0 = time.perf_counter()
        result = analyze(bags, tmp / 'out', run_plots=False)
        t_an = time.perf_counter() - t0
        size = sum(f.stat().st_size for b in bags for f in b.iterdir()) / 1e6
        print(f'analysis: {n_bags} bags x 300 steps x 7 topics ({size:.1f} MB on disk): '
              f'{t_an:.1f} s ({1e3 * t_an / n_bags:.0f} ms per bag; writing them took '
              f'{t_write:.1f} s); {len(result.runs)} runs, across-run figure + CSV + markdown')
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--rates', type=float, nargs='+', default=[2000, 3000, 4000, 6000, 8000])
    p.add_argument('--seconds', type=float, default=3.0)
    p.add_argument('--bags', type=int, default=100)
    p.add_argument('--graph-steps', type=int, default=300,
                   help='steps of the real lock-step episode that gives the graph rate')
    p.add_argument('--graph-rate', type=float, default=None,
                   help="the graph's steps/s, instead of running it (x 8 msgs per step)")
    p.add_argument('--skip-recorder', action='store_true')
    p.add_argument('--skip-analysis', action='store_true')
    args = p.parse_args()
    os.environ.setdefault('AMENT_PREFIX_PATH', sys.prefix)  # the venv is the ROS prefix
    if not args.skip_recorder:
        graph = 8 * args.graph_rate if args.graph_rate else bench_graph(args.graph_steps)
        bench_writer()
        bench_recorder(args.rates, args.seconds, graph)
    if not args.skip_analysis:
        bench_analysis(args.bags)
    return 0


if __name__ == '__main__':
    sys.exit(main())
