"""`aicon-run --world mujoco`: its plan (no ROS), and one lean recorded lock-step episode of the
whole chain (aicon-mujoco -> camera/image_raw -> aicon-detect -> aicon-vision -> aicon_node ->
cmd_vel) at a small image size, which must equal the ROS-free batch runner step for step."""

import json

import numpy as np
import pytest
from rosenv import aicon_run, require_mujoco, require_rclpy

from aicon_ros.tools.plan import make_plan

SIZE = (160, 120)
STEPS = 30


def test_plan_starts_the_camera_chain_with_the_cameras_opening():
    require_mujoco()
    plan = make_plan("base", world="mujoco", image_size=SIZE, out="/tmp/x", camera_fov=100.0)
    assert [p.name for p in plan.processes] == ["recorder", "aicon_node", "vision", "detector",
                                                "world"]
    node = plan.process("aicon_node")
    assert node.params["model"] == "e4_fov_lagged" and node.params["velocity_input"] == "odometry"
    assert node.remaps == {"velocity": "odom"} and node.params["partial_set_timeout"] == 10.0
    assert node.params["model_params.half_fov"] == pytest.approx(np.radians(50.0))
    assert plan.process("detector").remaps == {"image": "camera/image_raw",
                                               "detection": "camera/detection"}
    world = plan.process("world")
    assert (world.script, world.params["camera_width"]) == ("aicon-mujoco", 160)
    rec = " ".join(plan.process("recorder").args)
    assert "/camera/image_raw:sensor_msgs/msg/Image" in rec and "/odom:" in rec
    assert "/velocity:" not in rec
    diff = make_plan("e2_diffdrive", world="mujoco", out="/tmp/x")
    assert diff.process("aicon_node").params["model"] == "e2_diffdrive_lagged"
    fov = make_plan("e4_fov", world="mujoco", out="/tmp/x")  # the scenario's 90 deg opening
    assert fov.half_fov == pytest.approx(np.radians(45.0), abs=1e-3)


def test_plan_refuses_what_the_mujoco_world_cannot_run(monkeypatch):
    require_mujoco()
    with pytest.raises(ValueError, match="actuation: acceleration"):
        make_plan("e1_accel", world="mujoco")
    with pytest.raises(ValueError, match="sensors.visual"):
        make_plan("noisy_sensors", world="mujoco")
    with pytest.raises(ValueError, match="AICON controller only"):
        make_plan("base", world="mujoco", controller="ppo")
    with pytest.raises(ValueError, match="--world"):
        make_plan("base", world="gazebo")
    # without EGL: one clear error before anything starts
    monkeypatch.setattr("aicon_ros.mujoco.rendering_problem",
                        lambda: "MuJoCo offscreen rendering (MUJOCO_GL=egl) failed: no libEGL")
    with pytest.raises(ValueError, match="no libEGL"):
        make_plan("base", world="mujoco")


@pytest.fixture(scope="module")
def mujoco_run(tmp_path_factory):
    require_rclpy()
    require_mujoco()
    out = tmp_path_factory.mktemp("mujoco_run") / "run"
    proc = aicon_run(out, "base", "--world", "mujoco", "--image-size", "x".join(map(str, SIZE)),
                     "--steps", str(STEPS), "--no-plot", timeout=300)
    return out, proc


def test_chain_records_a_complete_episode_with_images(mujoco_run):
    from aicon_ros.bag.reader import iter_messages

    out, proc = mujoco_run
    summary = json.loads((out / "summary.json").read_text())
    assert summary["ok"] and summary["complete"] and summary["sim_steps"] == STEPS
    images, rois, visual = [], [], []
    for topic, _, _, msg in iter_messages(out / "bag", ["/camera/image_raw", "/camera/detection",
                                                        "/visual_measurements"]):
        {"/camera/image_raw": images, "/camera/detection": rois,
         "/visual_measurements": visual}[topic].append(msg)
    # every step's frame, detected and measured; a step left unanswered for resend_period
    # (wall time, e.g. under load) is re-sent, so count the steps, not the messages
    def steps(msgs):
        return {(m.header.stamp.sec, m.header.stamp.nanosec) for m in msgs}

    assert len(steps(images)) == STEPS + 1 and steps(images) == steps(visual)
    assert len(rois) == len(images)  # the detector answers every frame (RegionOfInterest
    #                                  has no stamp)
    assert (images[0].width, images[0].height, images[0].encoding) == (*SIZE, "rgb8")
    assert len(images[0].data) == SIZE[0] * SIZE[1] * 3
    assert rois[0].width > 0 and visual[0].measurements[0].visible  # the target ahead at t = 0
    assert "stale" not in (out / "world.log").read_text().split("counts")[-1].replace(
        "'stale': 0", "")


def test_chain_equals_the_batch_runner_step_for_step(mujoco_run):
    """Lock-step: the graph's run depends on the seed only, so the ROS-free runner through the
    same rules (aicon-mujoco-batch, the 20-seed acceptance figures) gives the same episode."""
    import subprocess

    from rosenv import ros_env, script

    from aicon_ros.analysis.runs import load_runs

    out, _ = mujoco_run
    run = load_runs(out / "bag", d_star=10.0, split_episodes=False)[0]
    # its own process: the compilation cache aicon_node filled has the step
    proc = subprocess.run([script("aicon-mujoco-batch"), "base", "--seeds", "1", "--steps",
                           str(STEPS), "--size", "x".join(map(str, SIZE)), "--json",
                           str(out / "batch.json"), "--series"], env=ros_env(),
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "NEES of d" in proc.stdout
    batch = {k: np.asarray(v) for k, v in
             json.loads((out / "batch.json").read_text())["runs"][0].items()
             if k in ("d", "d_hat")}
    assert run.d_true.size == STEPS + 1
    np.testing.assert_allclose(run.d_true, batch["d"], atol=1e-9)
    np.testing.assert_allclose(run.d_hat[:STEPS + 1], batch["d_hat"], atol=1e-9)
    assert np.any(np.abs(np.diff(batch["d"])) > 0.05)  # the robot moved: not a trivial match
