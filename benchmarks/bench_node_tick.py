"""aicon_node's own tick, in-process (no DDS delivery): prints where a tick's time goes.

The node is built as `aicon-node` builds it and fed a measurement set like bench_graph's every
`--period` s (so the caches go cold between ticks, as at 20 Hz): its two raw input callbacks
are called directly with the messages' bytes. Printed per tick (medians and p90): the first
message's callback, the completing message's callback up to the published command, the
compiled step inside it
(`runtime.control`), and the whole tick including what follows the command (beliefs, status,
markers). `--rebuild-markers` builds the marker messages anew every tick, as before
2026-12-22, for the A/B.

    .venv/bin/python benchmarks/bench_node_tick.py [--ticks 300] [--period 0.05]
        [--rebuild-markers]
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from aicon_ros.rosutil import isolated_env  # noqa: E402

ENV = isolated_env()
os.environ.update({k: ENV[k] for k in ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_DOMAIN_ID")})


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=300)
    ap.add_argument("--period", type=float, default=0.05, help="s between measurement sets")
    ap.add_argument("--rebuild-markers", action="store_true")
    args = ap.parse_args()

    import rclpy
    from aicon_msgs.msg import VisualMeasurement, VisualMeasurementArray
    from geometry_msgs.msg import TwistStamped
    from rclpy.parameter import Parameter
    from rclpy.serialization import serialize_message

    from aicon_ros import messages as msgs
    from aicon_ros.nodes.aicon_node import AiconNode

    rclpy.init()
    cache = tempfile.mkdtemp(prefix="bench_node_tick_")
    node = AiconNode(parameter_overrides=[Parameter("jax_cache_dir", value=cache)])
    if args.rebuild_markers:
        node._markers = None  # markers.belief_markers then builds every message anew
    visual = next(t for t in msgs.TOPICS if "visual" in t)
    t = {"first": [], "to_command": [], "step": [], "tick": []}
    mark = [0.0]

    def timed(fn, key, since=None):
        def wrapper(*a):
            t0 = time.perf_counter()
            out = fn(*a)
            t[key].append(time.perf_counter() - (t0 if since is None else since[0]))
            return out
        return wrapper

    node.runtime.control = timed(node.runtime.control, "step")
    node._control_tick = timed(node._control_tick, "tick")
    node._publish_command = timed(node._publish_command, "to_command", since=mark)
    try:
        for k in range(args.ticks):
            time.sleep(args.period)
            a = VisualMeasurementArray()
            m = VisualMeasurement(object_id=0, kind=0, visible=True, bearing=0.2,
                                  visual_angle=2 * math.asin(1 / (15 - 0.01 * k)),
                                  bearing_rate=0.0, visual_angle_rate=0.0)
            a.measurements = [m]
            v = TwistStamped()
            v.header.stamp = a.header.stamp = m.header.stamp = node.get_clock().now().to_msg()
            # the bytes, as the node's raw subscriptions hand them over (raw_messages)
            da, dv = serialize_message(a), serialize_message(v)
            t0 = time.perf_counter()
            node._on_raw(visual, VisualMeasurementArray, da)
            t["first"].append(time.perf_counter() - t0)
            mark[0] = time.perf_counter()
            node._on_raw(msgs.VELOCITY, TwistStamped, dv)
    finally:
        node.destroy_node()
        rclpy.shutdown()
    skip = min(50, args.ticks // 5)  # warm-up ticks
    print(f"aicon_node tick in-process, {args.ticks - skip} ticks every {args.period * 1e3:.0f} "
          f"ms, markers {'rebuilt' if args.rebuild_markers else 'refilled'}:")
    names = {"first": "first message's callback", "to_command": "completing callback -> command "
             "published", "step": "  of which the step (runtime.control)",
             "tick": "whole tick (the command and what follows it)"}
    for key, label in names.items():
        x = np.asarray(t[key][skip:]) * 1e3
        print(f"  {label}: median {np.median(x):.3f} ms, p90 {np.percentile(x, 90):.3f} ms")


if __name__ == "__main__":
    main()
