"""The whole graph over DDS: aicon-run (sim_node <-> aicon_node, recorder) in lock-step."""

from __future__ import annotations

import json
import subprocess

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
    assert summary["steps"] >= 300
    assert summary["last_steps"] == 100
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
        assert 150 <= summary["steps"] <= 152, (summary, text)  # not the other robot's steps
        assert summary["final_distance"] < 15.0, summary  # approached from 20 m
