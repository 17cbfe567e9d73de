"""Graph benchmarks over DDS (loopback): prints figures; targets from issues 5, 11 and 35.

1. lock-step episode: sim_node <-> aicon_node, 300 steps, wall time from the first ground-truth
   message to episode_end (target <= 1.5 s);
2. real time at 20 Hz: latency from measurement stamp to command publish as the node measures it
   (its /diagnostics: stamp -> publish and receive of the completing message -> publish; targets
   median <= 2 ms, p99 <= 10 ms), and from stamp to command arrival at a subscriber in this
   process (two DDS hops and this process's executor on top; the command taken raw, its stamp
   read from the bytes; targets median <= 1.5 ms, p99 <= 3 ms, issue 35), also split at the
   subscriber's middleware receive timestamp (what the Python executor adds), for
   trigger=measurements (default) and, for comparison, trigger=timer;
3. unsynchronised sensors: nav_msgs/Odometry at 50 Hz and visual measurements at 30 Hz with
   unaligned stamps, aicon_node on trigger=visual: camera stamp -> command at a subscriber
   (targets median <= 5 ms, p99 <= 10 ms, issue 35);
4. cold start: aicon-node process start -> first command, with an empty JAX compilation cache
   (which the node seeds from the install-time cache of `make setup`, if there is one) and with
   a warm one (target <= 5 s).

    .venv/bin/python benchmarks/bench_graph.py [--steps 300] [--seconds 10] [--skip-lockstep]
        [--skip-cold] [--skip-timer] [--skip-unsync] [--node-param NAME:=VALUE ...]

``--node-param`` goes to aicon_node in the latency runs (A/B runs of node settings under one
load).
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from aicon_ros.bag.writer import header_stamp_ns  # noqa: E402
from aicon_ros.rosutil import (  # noqa: E402
    clean_stale_shm,
    isolated_env,
    start_process,
    stop_process_group,
)

ENV = isolated_env()
os.environ.update({k: ENV[k] for k in ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_DOMAIN_ID")})
os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)
BIN = Path(sys.executable).parent
T0 = time.time()


@contextlib.contextmanager
def child(cmd, log):
    proc = start_process(cmd, ENV, log)
    try:
        yield proc
    finally:
        stop_process_group(proc, grace=5.0, term_grace=2.0)


def spin_until(executor, pred, timeout, what):
    end = time.monotonic() + timeout
    while not pred():
        if time.monotonic() > end:
            raise TimeoutError(what)
        executor.spin_once(timeout_sec=0.01)


def make_probe(name):
    # SingleThreadedExecutor: the EventsExecutor's spin_once raises SystemError in this rclpy
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node(name, context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    return ctx, node, ex


def close_probe(ctx, node, ex):
    ex.shutdown()
    node.destroy_node()
    ctx.try_shutdown()


def bench_lockstep(steps, cache, logdir):
    from nav_msgs.msg import Odometry
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import UInt64

    ctx, node, ex = make_probe("bench_lockstep")
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT)
    gt, end = [], []
    node.create_subscription(Odometry, "/bench/ground_truth/robot",
                             lambda m: gt.append(time.perf_counter()), qos)
    node.create_subscription(UInt64, "/bench/episode_end",
                             lambda m: end.append(time.perf_counter()), qos)
    scenario = REPO / "config" / "scenarios" / "base.yaml"
    node_cmd = [str(BIN / "aicon-node"), "--ros-args", "-r", "__ns:=/bench",
                "-p", "use_sim_time:=true", "-p", f"jax_cache_dir:={cache}"]
    sim_cmd = [str(BIN / "aicon-sim"), "--ros-args", "-r", "__ns:=/bench",
               "-p", f"scenario:={scenario}", "-p", "mode:=lockstep",
               "-p", f"episode_steps:={steps}"]
    try:
        with child(node_cmd, logdir / "lockstep_node.log") as pn:
            spin_until(ex, lambda: node.count_publishers("/bench/cmd_vel") > 0 or pn.poll(),
                       120, "aicon_node up")
            with child(sim_cmd, logdir / "lockstep_sim.log"):
                spin_until(ex, lambda: end, 120, "episode_end")
                ex.spin_once(timeout_sec=0.1)
    finally:
        close_probe(ctx, node, ex)
    wall = end[0] - gt[0]
    print(f"lock-step episode: {len(gt)} ground-truth steps, {wall:.3f} s from first step to "
          f"episode_end ({wall / max(len(gt) - 1, 1) * 1e3:.2f} ms/step)  [target <= 1.5 s for "
          f"300]")
    return wall


def bench_latency(seconds, cache, logdir, trigger, node_params=()):
    from aicon_msgs.msg import AiconStatus, VisualMeasurement, VisualMeasurementArray
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import TwistStamped
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    ns = f"/lat_{trigger}"
    ctx, node, ex = make_probe(f"bench_latency_{trigger}")
    qos = QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT)
    vel_pub = node.create_publisher(TwistStamped, f"{ns}/velocity", qos)
    vis_pub = node.create_publisher(VisualMeasurementArray, f"{ns}/visual_measurements", qos)
    lat, step = [], []
    sent = set()

    rmw_lat = []  # the same commands, at the subscriber's middleware (its receive timestamp)

    def on_cmd(data, info):
        now = node.get_clock().now().nanoseconds
        stamp_ns = header_stamp_ns(data) or 0
        key = divmod(stamp_ns, 1_000_000_000)
        if key in sent:  # only commands that answer a measurement set
            lat.append((now - stamp_ns) * 1e-9)
            received = info.get("received_timestamp", 0)  # system clock, as the stamps
            if received > 0:
                rmw_lat.append(((received - stamp_ns) * 1e-9, (now - received) * 1e-9))

    # raw: the stamp read from the bytes, as a C++ subscriber has its message at once (this
    # Python probe's own deserialisation took 0.2 ms after idle: not the node's latency)
    node.create_subscription(TwistStamped, f"{ns}/cmd_vel", on_cmd, 100, raw=True)
    node.create_subscription(AiconStatus, f"{ns}/aicon/status",
                             lambda m: step.append(m.step_time), 100)
    node_side = {}  # the node's own latency figures, from its newest step-time status

    def on_diag(msg):
        for st in msg.status:
            if st.name.endswith(": step time"):
                node_side.update({kv.key: float(kv.value) for kv in st.values
                                  if kv.key.endswith("_ms")})

    node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 10)
    cmd = [str(BIN / "aicon-node"), "--ros-args", "-r", f"__ns:={ns}",
           "-p", f"jax_cache_dir:={cache}", "-p", f"trigger:={trigger}", "-p", "rate:=20.0",
           *(a for p in node_params for a in ("-p", p))]
    try:
        with child(cmd, logdir / f"latency_{trigger}.log") as pn:
            spin_until(ex, lambda: (node.count_subscribers(f"{ns}/visual_measurements") > 0
                                    and node.count_publishers(f"{ns}/cmd_vel") > 0) or pn.poll(),
                       120, "aicon_node up")
            period = 0.05
            t_next = time.monotonic()
            end = t_next + seconds + 1.0
            k = 0
            while time.monotonic() < end:
                now = time.monotonic()
                if now >= t_next:
                    v = TwistStamped()
                    a = VisualMeasurementArray()
                    m = VisualMeasurement(object_id=0, kind=0, visible=True, bearing=0.2,
                                          visual_angle=2 * math.asin(1 / (15 - 0.01 * k)),
                                          bearing_rate=0.0, visual_angle_rate=0.0)
                    a.measurements = [m]
                    # Stamped after building the messages, just before publishing (as a driver
                    # stamps at capture): this script's message building is not node latency.
                    stamp = node.get_clock().now().to_msg()
                    v.header.stamp = a.header.stamp = a.measurements[0].header.stamp = stamp
                    if k >= 20:  # the first second only warms up the graph
                        sent.add((stamp.sec, stamp.nanosec))
                    vis_pub.publish(a)
                    vel_pub.publish(v)
                    k += 1
                    t_next += period
                ex.spin_once(timeout_sec=max(0.0, min(0.005, t_next - time.monotonic())))
            ex.spin_once(timeout_sec=0.1)
    finally:
        close_probe(ctx, node, ex)
    lat_ms = np.asarray(lat) * 1e3
    st = np.asarray(step[20:]) * 1e3
    if "stamp_to_publish_median_ms" in node_side:
        d = node_side
        rx = ""
        if "receive_to_publish_median_ms" in d:
            # the difference of the two medians: this script's publish calls, DDS, the node's
            # executor and its callback of the set's first message, up to the completing one
            before = d["stamp_to_publish_median_ms"] - d["receive_to_publish_median_ms"]
            rx = (f"; receive->publish median {d['receive_to_publish_median_ms']:.2f} ms, p99 "
                  f"{d['receive_to_publish_p99_ms']:.2f} ms (stamp->the node's callback of the "
                  f"completing message ~{before:.2f} ms)")
        print(f"real time 20 Hz, trigger={trigger}: in the node (last {min(len(lat_ms), 200)} "
              f"ticks) stamp->publish median {d['stamp_to_publish_median_ms']:.2f} ms, p99 "
              f"{d['stamp_to_publish_p99_ms']:.2f} ms, max {d['stamp_to_publish_max_ms']:.2f} ms"
              + rx + ("  [targets median <= 2 ms, p99 <= 10 ms]"
                      if trigger == "measurements" else ""))
    extra = f" ({', '.join(node_params)})" if node_params else ""
    print(f"real time 20 Hz, trigger={trigger}{extra}: {len(lat_ms)}/{len(sent)} commands; latency "
          f"stamp->command received median {np.median(lat_ms):.2f} ms, p99 "
          f"{np.percentile(lat_ms, 99):.2f} ms, max {lat_ms.max():.2f} ms; core step median "
          f"{np.median(st):.3f} ms"
          + ("  [targets median <= 1.5 ms, p99 <= 3 ms (issue 35)]" if trigger == "measurements"
             else ""))
    if rmw_lat and trigger == "measurements":
        # where the time goes: up to the subscriber process's DDS reader, the rest is this
        # Python subscriber's executor waking and dispatching the callback
        r, py = (np.asarray(x) * 1e3 for x in zip(*rmw_lat))
        print(f"real time 20 Hz, trigger={trigger}: the same commands at the subscriber's "
              f"middleware (rmw receive timestamp) median {np.median(r):.2f} ms, p99 "
              f"{np.percentile(r, 99):.2f} ms; the Python subscriber's executor adds median "
              f"{np.median(py):.2f} ms")
    return lat_ms


def bench_unsynchronised(seconds, cache, logdir, node_params=()):
    """A robot's sensors: nav_msgs/Odometry at 50 Hz and the camera's visual measurements at
    30 Hz, each stamped at its own send time (unaligned), aicon_node on trigger=visual with
    velocity_input=odometry; latency from the camera stamp to the command at a subscriber."""
    from aicon_msgs.msg import VisualMeasurement, VisualMeasurementArray
    from nav_msgs.msg import Odometry
    from geometry_msgs.msg import TwistStamped
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    ns = "/lat_unsync"
    ctx, node, ex = make_probe("bench_unsync")
    qos = QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT)
    odom_pub = node.create_publisher(Odometry, f"{ns}/velocity", qos)
    vis_pub = node.create_publisher(VisualMeasurementArray, f"{ns}/visual_measurements", qos)
    lat, sent = [], set()

    def on_cmd(data):
        now = node.get_clock().now().nanoseconds
        stamp_ns = header_stamp_ns(data) or 0
        if divmod(stamp_ns, 1_000_000_000) in sent:  # answers to camera frames only
            lat.append((now - stamp_ns) * 1e-9)

    node.create_subscription(TwistStamped, f"{ns}/cmd_vel", on_cmd, 100, raw=True)
    cmd = [str(BIN / "aicon-node"), "--ros-args", "-r", f"__ns:={ns}",
           "-p", f"jax_cache_dir:={cache}", "-p", "trigger:=visual",
           "-p", "velocity_input:=odometry", *(a for p in node_params for a in ("-p", p))]
    n_odom = n_cam = 0
    try:
        with child(cmd, logdir / "latency_unsync.log") as pn:
            spin_until(ex, lambda: (node.count_subscribers(f"{ns}/visual_measurements") > 0
                                    and node.count_publishers(f"{ns}/cmd_vel") > 0) or pn.poll(),
                       120, "aicon_node up")
            t0 = time.monotonic()
            next_odom, next_cam = t0, t0 + 0.0137  # no common phase
            end = t0 + seconds + 1.0
            while time.monotonic() < end:
                now = time.monotonic()
                if now >= next_odom:
                    o = Odometry()
                    o.child_frame_id = "base_link"
                    o.twist.twist.linear.x = 0.1
                    o.header.stamp = node.get_clock().now().to_msg()
                    odom_pub.publish(o)
                    n_odom += 1
                    next_odom += 0.02
                if now >= next_cam:
                    a = VisualMeasurementArray()
                    m = VisualMeasurement(object_id=0, kind=0, visible=True, bearing=0.2,
                                          visual_angle=2 * math.asin(1 / (15 - 0.005 * n_cam)))
                    a.measurements = [m]
                    stamp = node.get_clock().now().to_msg()  # at capture, as a driver does
                    a.header.stamp = m.header.stamp = stamp
                    if now - t0 >= 1.0:  # the first second only warms up the graph
                        sent.add((stamp.sec, stamp.nanosec))
                    vis_pub.publish(a)
                    n_cam += 1
                    next_cam += 1.0 / 30.0
                wait = min(next_odom, next_cam) - time.monotonic()
                ex.spin_once(timeout_sec=max(0.0, min(0.005, wait)))
            ex.spin_once(timeout_sec=0.1)
    finally:
        close_probe(ctx, node, ex)
    lat_ms = np.asarray(lat) * 1e3
    if not lat_ms.size:
        print("unsynchronised sensors: no command answered a camera frame")
        return lat_ms
    print(f"unsynchronised sensors (odometry 50 Hz, camera 30 Hz, unaligned stamps), "
          f"trigger=visual: {len(lat_ms)}/{len(sent)} camera frames answered "
          f"({n_odom} odometry messages); latency camera stamp->command received median "
          f"{np.median(lat_ms):.2f} ms, p99 {np.percentile(lat_ms, 99):.2f} ms, max "
          f"{lat_ms.max():.2f} ms  [targets median <= 5 ms, p99 <= 10 ms]")
    return lat_ms


def bench_cold_start(cache, logdir, label):
    from aicon_msgs.msg import VisualMeasurement, VisualMeasurementArray
    from geometry_msgs.msg import TwistStamped
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    ns = "/cold"
    ctx, node, ex = make_probe("bench_cold")
    qos = QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT)
    vel_pub = node.create_publisher(TwistStamped, f"{ns}/velocity", qos)
    vis_pub = node.create_publisher(VisualMeasurementArray, f"{ns}/visual_measurements", qos)
    got = []
    node.create_subscription(TwistStamped, f"{ns}/cmd_vel",
                             lambda m: got.append(time.perf_counter()), 10)
    cmd = [str(BIN / "aicon-node"), "--ros-args", "-r", f"__ns:={ns}",
           "-p", f"jax_cache_dir:={cache}"]
    try:
        t0 = time.perf_counter()
        with child(cmd, logdir / f"cold_{label}.log") as pn:
            t_next = time.monotonic()
            while not got and time.perf_counter() - t0 < 120 and pn.poll() is None:
                if time.monotonic() >= t_next:
                    stamp = node.get_clock().now().to_msg()
                    v = TwistStamped()
                    v.header.stamp = stamp
                    a = VisualMeasurementArray()
                    a.header.stamp = stamp
                    m = VisualMeasurement(object_id=0, kind=0, visible=True, bearing=0.2,
                                          visual_angle=0.13)
                    m.header = a.header
                    a.measurements = [m]
                    vis_pub.publish(a)
                    vel_pub.publish(v)
                    t_next += 0.05
                ex.spin_once(timeout_sec=0.005)
    finally:
        close_probe(ctx, node, ex)
    dt = got[0] - t0 if got else float("nan")
    print(f"cold start ({label}): process start -> first command {dt:.2f} s  [target <= 5 s]")
    return dt


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--skip-lockstep", action="store_true")
    ap.add_argument("--skip-cold", action="store_true")
    ap.add_argument("--skip-timer", action="store_true")
    ap.add_argument("--skip-unsync", action="store_true",
                    help="skip the unsynchronised-sensor run (odometry 50 Hz, camera 30 Hz)")
    ap.add_argument("--node-param", action="append", default=[],
                    help="NAME:=VALUE for aicon_node in the latency runs (repeatable)")
    args = ap.parse_args()
    logdir = Path(tempfile.mkdtemp(prefix="bench_graph_"))
    cache = logdir / "jax_cache"
    load = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    print(f"ROS_DOMAIN_ID={ENV['ROS_DOMAIN_ID']} (localhost only); logs in {logdir}; "
          f"{os.cpu_count()} CPUs, load average {load}")
    try:
        if not args.skip_cold:
            from aicon_ros.jaxsetup import install_cache_dir

            seeded = install_cache_dir()
            n = len(list(seeded.iterdir())) if seeded.is_dir() else 0
            bench_cold_start(cache, logdir, f"empty compilation cache, {n} install-time "
                             "entries to seed from")
            bench_cold_start(cache, logdir, "warm compilation cache")
        if not args.skip_lockstep:
            bench_lockstep(args.steps, cache, logdir)
        bench_latency(args.seconds, cache, logdir, "measurements", args.node_param)
        if not args.skip_unsync:
            bench_unsynchronised(args.seconds, cache, logdir, args.node_param)
        if not args.skip_timer:
            bench_latency(min(args.seconds, 5.0), cache, logdir, "timer", args.node_param)
    finally:
        clean_stale_shm(T0)


if __name__ == "__main__":
    main()
