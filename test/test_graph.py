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
    markers_resolve_through_recorded_tf(out / "bag")


def markers_resolve_through_recorded_tf(bag):
    """The bag's /tf and /tf_static (read with rosbags) take aicon_node's markers from base_link
    into the world exactly where the ground-truth robot pose puts them (1 mm), at every stamp;
    the camera's static frame hangs below base_link."""
    from rosbags.highlevel import AnyReader

    from aicon_ros.frames import TfBuffer

    tf, robot, markers, n_static = TfBuffer(), {}, [], 0
    with AnyReader([bag]) as reader:
        topics = {c.topic for c in reader.connections}
        assert {"/tf", "/tf_static"} <= topics, topics
        for conn, _, raw in reader.messages():
            if conn.topic in ("/tf", "/tf_static", "/ground_truth/robot", "/aicon/markers"):
                msg = reader.deserialize(raw, conn.msgtype)
            if conn.topic in ("/tf", "/tf_static"):
                n = tf.add_message(msg, static=conn.topic == "/tf_static")
                n_static += n if conn.topic == "/tf_static" else 0
            elif conn.topic == "/ground_truth/robot":
                robot[msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec] = msg.pose.pose
            elif conn.topic == "/aicon/markers":
                markers.extend(m for m in msg.markers if m.header.frame_id == "base_link"
                               and m.action == 0)
    assert n_static >= 1 and tf.edges["camera_optical"].parent == "base_link"
    assert tf.edges["base_link"].parent == "odom" and tf.edges["odom"].parent == "world"
    assert len(markers) >= 300
    errors = []
    for m in markers:
        stamp = m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
        local = (m.pose.position.x, m.pose.position.y, m.pose.position.z)
        world = tf.transform_point("world", "base_link", stamp, local)
        pose = robot[stamp]
        yaw = 2 * np.arctan2(pose.orientation.z, pose.orientation.w)
        c, s = np.cos(yaw), np.sin(yaw)
        truth = (pose.position.x + c * local[0] - s * local[1],
                 pose.position.y + s * local[0] + c * local[1])
        errors.append(np.hypot(world[0] - truth[0], world[1] - truth[1]))
    assert max(errors) < 1e-3, max(errors)
    # the optical axis (camera z) is the body's x axis
    axis = (tf.transform_point("base_link", "camera_optical", stamp, (0, 0, 1))
            - tf.transform_point("base_link", "camera_optical", stamp, (0, 0, 0)))
    np.testing.assert_allclose(axis, [1, 0, 0], atol=1e-12)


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
