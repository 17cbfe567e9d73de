"""The MuJoCo world without ROS: scenario -> scene mapping and its refusals, the testbed's
start, actuator lag, differential drive, target motion and size, odometry noise, rendered
frames against the camera model and the detector (aicon_ros/mujoco/, aicon_ros/detect.py)."""

import math

import numpy as np
import pytest
from rosenv import require_mujoco

from aicon_ros.config import config_names
from aicon_ros.detect import detect
from aicon_ros.mujoco.scene import SceneError, camera_opening, problems, scene_config, start_draws
from sim_node.scenario import load_scenario, resolve_scenario_path, scenario_from_dict


def scenario(name, **over):
    sc = load_scenario(resolve_scenario_path(name), over or None)
    return sc


@pytest.fixture(scope="module")
def holonomic():
    require_mujoco(render=True)
    from aicon_ros.mujoco.world import MujocoWorld

    w = MujocoWorld(scene_config(scenario("base"), 160, 120, 120.0))
    yield w
    w.close()


@pytest.mark.parametrize("name", config_names("scenarios"))
def test_every_scenario_maps_or_is_refused_naming_its_keys(name):
    sc = scenario(name)
    found = problems(sc)
    if not found:
        cfg = scene_config(sc)
        assert cfg.robot in ("holonomic", "diffdrive") and 0 < cfg.hfov < math.pi
        return
    with pytest.raises(SceneError) as err:
        scene_config(sc)
    for problem in found:  # every key, not only the first
        assert problem.split(":")[0] in str(err.value)


def test_refusals_and_the_camera_opening():
    assert any(p.startswith("actuation: acceleration") for p in problems(scenario("e1_accel")))
    assert any(p.startswith("sensors.visual.") for p in problems(scenario("noisy_sensors")))
    assert any(p.startswith("disturbances.drift") for p in
               problems(scenario("disturbance_drift")))
    assert any(p.startswith("sensors.camera") for p in problems(scenario("e5_camera")))
    assert problems(scenario("e2_diffdrive")) == [] and problems(scenario("scripted_target")) == []
    assert camera_opening(scenario("e4_fov")) == pytest.approx(math.radians(90.0))
    assert camera_opening(scenario("base"), 100.0) == pytest.approx(math.radians(100.0))
    assert camera_opening(scenario("e4_fov"), 120.0) == pytest.approx(math.radians(90.0))
    with pytest.raises(SceneError, match="opening must be given"):
        camera_opening(scenario("base"), 0.0)
    wide = scenario_from_dict({"sensors": {"fov_deg": 200.0}})
    assert any("below 180" in p for p in problems(wide))
    with pytest.raises(SceneError, match="whole number"):
        from aicon_ros.mujoco.scene import physics_substeps

        physics_substeps(0.051, 0.002)


def test_start_is_the_testbeds_for_the_same_seed():
    import jax

    from sim_node import world as W

    init = jax.jit(W.init_world)
    for name in ("random_yaw", "start_range", "e6_obstacles"):
        p = scenario(name).params
        for seed in (0, 7):
            s = init(jax.random.PRNGKey(seed), p)
            d = start_draws(p, seed)
            assert d["pose"] == pytest.approx(np.asarray(s.pose), abs=1e-12)
            assert d["rotation"] == pytest.approx(float(s.target_rotation), abs=1e-12)
            assert d["obstacle_pos"] == pytest.approx(np.asarray(s.obstacle_pos), abs=1e-12)
            assert d["obstacle_vel"] == pytest.approx(np.asarray(s.obstacle_vel), abs=1e-12)


def test_holonomic_base_follows_with_a_lag_in_its_own_frame_and_stops_on_nan(holonomic):
    w = holonomic
    w.reset(3)
    speeds = []
    for _ in range(20):
        w.step([2.0, 0.0, 0.0])
        speeds.append(w.body_velocity[0])
    assert 0.5 < speeds[0] < 1.5  # a lag (m / kv = 0.1 s), not the command at once
    assert all(b >= a - 1e-6 for a, b in zip(speeds, speeds[1:]))
    assert speeds[-1] == pytest.approx(2.0, rel=0.03)  # joint damping: just below
    for _ in range(30):  # turning: the command stays in the body frame, the lag trails it
        w.step([1.0, 0.5, 1.0])
    vx, vy, wz = w.body_velocity
    assert wz == pytest.approx(1.0, rel=0.03)
    assert math.hypot(vx, vy) == pytest.approx(math.hypot(1.0, 0.5), rel=0.03)
    trail = math.atan2(0.5, 1.0) - math.atan2(vy, vx)  # about omega * m / kv = 0.1 rad
    assert 0.05 < trail < 0.15
    assert w.limit([9.0, 9.0, 5.0])[:2] == pytest.approx(8.0 * np.array([1, 1]) / math.sqrt(2))
    assert w.limit([0.0, 0.0, 5.0])[2] == 3.0 and not w.limit([math.nan, 1.0, 0.0]).any()
    for _ in range(30):
        w.step([math.nan, 0.0, 0.0])
    assert np.abs(w.body_velocity).max() < 0.02


def test_differential_drive_drives_straight_and_turns_on_the_spot():
    require_mujoco(render=False)
    from aicon_ros.mujoco.world import MujocoWorld

    w = MujocoWorld(scene_config(scenario("e2_diffdrive")), render=False)
    w.reset(0)
    for _ in range(30):
        w.step([1.0, 1.0])
    vx, vy, wz = w.body_velocity
    assert vx == pytest.approx(1.0, rel=0.03) and abs(vy) < 0.02 and abs(wz) < 0.02
    for _ in range(30):
        w.step([-0.5, 0.5])
    vx, vy, wz = w.body_velocity
    assert abs(vx) < 0.05 and wz == pytest.approx(1.0 / 0.5, rel=0.2)  # (v_r - v_l) / b
    wide = MujocoWorld(scene_config(scenario("e2_diffdrive", robot={"wheel_separation": 0.8})),
                       render=False)
    assert wide.model.body("wheel_left").pos[1] == pytest.approx(0.4)


def test_target_moves_by_the_testbeds_rule_and_resizes_along_its_profile():
    require_mujoco(render=False)
    from aicon_ros.mujoco.world import MujocoWorld

    sc = scenario("moving_target", target={"heading": 0.5, "speed": 2.0})
    w = MujocoWorld(scene_config(sc), render=False)
    w.reset(1)
    for _ in range(10):
        w.step([0.0, 0.0, 0.0])
    assert w.target_pos == pytest.approx(0.5 * 2.0 * np.array([math.cos(0.5), math.sin(0.5)]))
    assert w.truth()["target_vel"] == pytest.approx(2.0 * np.array([math.cos(0.5),
                                                                     math.sin(0.5)]))
    grow = load_scenario(resolve_scenario_path("size_grow"))
    w = MujocoWorld(scene_config(grow), render=False)
    w.reset(0)
    profile = grow.params.target
    for _ in range(100):
        w.step([0.0, 0.0, 0.0])
    expected = np.interp(w.t, np.asarray(profile.size_times), np.asarray(profile.size_values))
    assert w.target_radius == pytest.approx(expected) and w.target_radius != pytest.approx(
        float(profile.size_values[0]))


def test_odometry_noise_is_the_velocity_sensors_and_reported_as_such():
    require_mujoco(render=False)
    from aicon_ros.mujoco.world import MujocoWorld

    sc = scenario("base", sensors={"velocity": {"abs_std": 0.05}})
    w = MujocoWorld(scene_config(sc), render=False)
    w.reset(2)
    samples = []
    for _ in range(400):
        w.step([0.0, 0.0, 0.0])
        vel, var = w.odometry()
        assert np.array_equal(w.odometry()[0], vel)  # one draw per state
        samples.append(vel - w.body_velocity)
    assert np.std(samples, axis=0) == pytest.approx([0.05] * 3, rel=0.15)
    assert var == pytest.approx([0.05**2] * 3)


def test_rendered_frames_give_the_camera_models_box(holonomic):
    """The detector on rendered frames: the box's horizontal edges are those the pinhole model
    gives for the true bearing and visual angle (MuJoCo renders without anti-aliasing)."""
    w = holonomic
    checked = 0
    for seed, cmd in [(0, [2.0, 1.0, 0.3]), (1, [0.0, 3.0, -0.4]), (4, [4.0, 0.0, 0.0]),
                      (6, [1.0, -2.0, 0.6])]:
        w.reset(seed)
        for _ in range(12):
            w.step(cmd)
            tr = w.truth()
            box = detect(w.render())
            expected = w.camera.box(tr["target_theta"], tr["target_phi"])
            if expected is None or expected[0] <= 1 or expected[0] + expected[2] >= 159:
                assert box is None or expected is not None
                continue
            assert box is not None
            assert abs(box[0] - expected[0]) <= 1 and abs(box[2] - expected[2]) <= 1
            checked += 1
    assert checked >= 20
    w.reset(0)
    for _ in range(25):
        w.step([0.0, 0.0, 3.0])  # turned away: the target behind the camera
    assert abs(w.truth()["target_theta"]) > math.radians(90) and detect(w.render()) is None


def test_obstacles_are_rendered_but_not_detected():
    require_mujoco(render=True)
    from aicon_ros.mujoco.world import MujocoWorld

    sc = scenario("base", obstacles=[{"position": [8.0, 0.0], "radius": 1.5, "frame": "start"}])
    w = MujocoWorld(scene_config(sc, 160, 120), render=True)
    w.reset(0)
    img = w.render()
    w.close()
    grey = np.all(np.abs(img.astype(int) - np.array([89, 102, 115])) < 40, axis=2)
    assert grey.sum() > 50  # the obstacle stands between robot and target
    assert detect(img) is None or detect(img)[2] < 10  # the target behind it is (mostly) hidden


@pytest.mark.parametrize("scene,model", [("base", "e4_fov_lagged"),
                                         ("e2_diffdrive", "e2_diffdrive_lagged")])
def test_lagged_models_servo_values_are_the_robots_step_responses(scene, model):
    """The lagged models' servo values (config/models/*_lagged.yaml) are the MuJoCo robot's
    physics, read off open-loop step responses from rest: the lag from the first tick of a
    small step, the acceleration limits from the steepest tick of a large one."""
    require_mujoco(render=False)
    from aicon_ros.core import load_model
    from aicon_ros.mujoco.world import MujocoWorld

    values = load_model(model).default_params()
    dt = 0.05
    w = MujocoWorld(scene_config(scenario(scene)), render=False)

    def response(cmd, ticks):
        w.reset(0)
        out = []
        for _ in range(ticks):
            w.step(cmd)
            out.append(np.array(w.body_velocity))
        return np.array(out)

    holonomic = scene == "base"
    small, large = ([[0.2, 0, 0], [0, 0, 0.2]], [[8, 0, 0], [0, 0, 3]]) if holonomic else \
        ([[0.2, 0.2], [-0.05, 0.05]], [[8, 8], [-1.5, 1.5]])
    goals = (0.2, 0.2)
    for k, (cmd, big, goal) in enumerate(zip(small, large, goals)):
        axis = 2 * k  # vx, then wz
        first = response(cmd, 1)[0, axis]
        lag = -dt / math.log(1.0 - first / goal)
        assert lag == pytest.approx(float(values["actuation_lag"][axis]), rel=0.15), axis
        steepest = np.max(np.diff(response(big, 20)[:, axis], prepend=0.0)) / dt
        limit = values["actuation_accel_max" if axis == 0 else "actuation_yaw_accel_max"]
        assert steepest == pytest.approx(float(limit), rel=0.25), axis
    w.close()


def test_truth_visual_rates_are_the_derivatives_of_the_geometrys_angles():
    """The diagnosis `--truth` feeds the geometry's rates: they must be the time derivatives of
    the bearing and visual angle the world's ground truth gives (central differences over one
    physics step, the base turning and moving, the target moving)."""
    require_mujoco(render=False)
    from aicon_ros.mujoco.episodes import truth_visual
    from aicon_ros.mujoco.world import MujocoWorld

    sc = scenario("moving_target", target={"heading": 0.5, "speed": 2.0})
    w = MujocoWorld(scene_config(sc), render=False)
    w.reset(3)
    for _ in range(8):
        w.step([2.0, -1.5, 1.2])  # accelerating: the rates change within the tick
    h = float(w.model.opt.timestep)
    samples = []
    for _ in range(3):
        samples.append(truth_visual(w.truth()))
        # one physics step, the target moved by its velocity as MujocoWorld.step moves it
        w.data.mocap_pos[w.names["target_mocap"], :2] += w.target_vel * h
        w.mj.mj_step(w.model, w.data)
        w.mj.mj_forward(w.model, w.data)
        w._read_body_velocity()
    a, b, c = samples
    assert abs(b["target/theta_dot"]) > 0.1 and abs(b["target/phi_dot"]) > 1e-3  # not trivial
    for name in ("theta", "phi"):
        fd = (c[f"target/{name}"] - a[f"target/{name}"]) / (2 * h)
        assert b[f"target/{name}_dot"] == pytest.approx(fd, rel=0.01)
    geo = truth_visual(w.truth())
    tr = w.truth()
    assert geo["target/theta"] == pytest.approx(tr["target_theta"], abs=1e-12)
    assert geo["target/phi"] == pytest.approx(tr["target_phi"], abs=1e-12)


def test_camera_chain_honesty_against_a_known_answer():
    from aicon_ros.mujoco.episodes import chain_honesty

    geo = {"target/theta": 3.1, "target/phi": 0.2, "target/theta_dot": 0.0, "target/phi_dot": 0.0}
    samples = [({"target/theta": -3.1, "target/theta:var": 0.04,  # wraps: error 2 pi - 6.2
                 "target/phi": 0.2 + e, "target/phi:var": 4.0}, geo) for e in (1.0, -1.0)]
    h = chain_honesty(samples)
    assert set(h) == {"target/theta", "target/phi"}  # channels the chain never gave: left out
    assert h["target/phi"] == {"n": 2, "rms_error": pytest.approx(1.0),
                               "reported_std": pytest.approx(2.0), "nees": pytest.approx(0.25)}
    wrapped = 2 * math.pi - 6.2
    assert h["target/theta"]["rms_error"] == pytest.approx(wrapped)
    assert h["target/theta"]["nees"] == pytest.approx(wrapped ** 2 / 0.04)
