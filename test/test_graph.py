"""The whole graph over DDS: aicon-run (sim_node <-> aicon_node, recorder) in lock-step."""

from __future__ import annotations

import json
import subprocess

import numpy as np
from rosenv import require_rclpy, ros_env, script

require_rclpy()


def run(args, tmp_path, name, timeout=240):
    out = tmp_path / name
    proc = subprocess.Popen([script("aicon-run"), *args, "--out", str(out), "--quiet"],
                            env=ros_env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, start_new_session=True)
    return proc, out


def finish(proc, out, timeout=240):
    text, _ = proc.communicate(timeout=timeout)
    assert proc.returncode == 0, text
    return json.loads((out / "summary.json").read_text()), text


def test_lockstep_episode_reaches_and_holds_desired_distance(tmp_path):
    proc, out = run(["base", "--steps", "300"], tmp_path, "base")
    summary, text = finish(proc, out)
    d_star = summary["d_star"]
    assert summary["sim_steps"] == 300 and summary["complete"], summary
    assert summary["steps"] == summary["expected_sets"] == 301
    assert summary["last_steps"] == 100
    bag = bag_figures(out / "bag", d_star)
    assert bag["sim_steps"] == summary["sim_steps"] and bag["sets"] == summary["steps"]
    for key in ("mean_abs_error_last", "final_distance"):
        assert abs(bag[key] - summary[key]) <= 1e-9, (key, bag, summary)
    assert summary["mean_abs_error_last"] < 0.1 * d_star, summary
    assert (out / "run.png").stat().st_size > 10_000
    assert (out / "bag" / "metadata.yaml").exists(), text
    assert f"plot {out / 'run.png'}" in text


def test_two_robots_under_namespaces_in_one_graph(tmp_path):
    # Same domain (ros_env), different namespaces: each runner sees only its own robot.
    runs = [run([*"base --steps 150 --no-record --no-plot".split(), "--namespace", ns],
                tmp_path, ns) for ns in ("robot1", "robot2")]
    for proc, out in runs:
        summary, text = finish(proc, out)
        # exactly its own robot's steps: none lost, none of the other robot's
        assert summary["sim_steps"] == 150 and summary["complete"], (summary, text)
        assert summary["steps"] == 151, summary
        assert summary["final_distance"] < 15.0, summary  # approached from 20 m


def bag_figures(bag, d_star):
    """The summary's figures straight from the bag (rosbags, not aicon_ros.analysis): robot
    and target paired by header stamp, sim_node's count from episode_stats."""
    from rosbags.highlevel import AnyReader

    pos = {"/ground_truth/robot": {}, "/ground_truth/target": {}}
    stats = {}
    with AnyReader([bag]) as reader:
        for conn, _, raw in reader.messages():
            if conn.topic in pos:
                msg = reader.deserialize(raw, conn.msgtype)
                t = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
                pos[conn.topic][t] = (msg.pose.pose.position.x, msg.pose.pose.position.y)
            elif conn.topic == "/episode_stats":
                msg = reader.deserialize(raw, conn.msgtype)
                stats = {kv.key: kv.value for kv in msg.values}
    robot, target = pos.values()
    common = sorted(set(robot) & set(target))
    d = np.array([np.hypot(target[t][0] - robot[t][0], target[t][1] - robot[t][1])
                  for t in common])
    return {"sets": len(common), "sim_steps": int(stats["steps"]),
            "mean_abs_error_last": float(np.mean(np.abs(d[-100:] - d_star))),
            "final_distance": float(d[-1])}
