"""Disturbances, sensor schedules, scripted targets and obstacles do what they say."""

import jax
import numpy as np
import pytest
from test_world import init_world, noiseless, scan_run

from sim_node import scenario as S
from sim_node import world as W

STILL = [[0.0, 0.0, 0.0]]


def sc(overrides, base="base.yaml", quiet=True):
    p = S.load_scenario(f"config/scenarios/{base}", overrides).params
    return noiseless(p) if quiet else p


def test_kick_displaces_robot_and_target_at_the_given_time():
    p = sc({"start": {"bearing": 0.0}, "disturbances": {"kicks": [
        {"t": 0.5, "dx": 3.0, "dy": -1.0, "dyaw": 0.2},
        {"t": 1.0, "dx": 0.0, "dy": 2.0, "object": "target"}]}})
    s0 = jax.device_get(init_world(jax.random.PRNGKey(0), p))
    states, _, _ = scan_run(p, STILL * 30)
    t = states.t
    before, after = t < 0.5 - 1e-9, t >= 0.5 - 1e-9
    np.testing.assert_allclose(states.pose[before], np.broadcast_to(s0.pose, (before.sum(), 3)))
    delta = states.pose[after] - s0.pose
    delta[:, 2] = np.angle(np.exp(1j * delta[:, 2]))  # yaw wraps at ±π
    np.testing.assert_allclose(delta, [[3.0, -1.0, 0.2]] * after.sum(), atol=1e-12)
    moved = t >= 1.0 - 1e-9
    np.testing.assert_allclose(states.target_pos[moved], [[0.0, 2.0]] * moved.sum(), atol=1e-12)
    np.testing.assert_allclose(states.target_pos[~moved], 0.0, atol=1e-12)


def test_dropout_windows_and_rate_mask_channels():
    p = sc({"sensors": {"visual": {"dropout_windows": [[0.5, 1.0]]},
                        "velocity": {"dropout_rate": 0.5}}})
    states, meas, mask = scan_run(p, STILL * 400)
    t = states.t
    inside = (t >= 0.5 - 1e-9) & (t < 1.0 - 1e-9)
    np.testing.assert_array_equal(mask["target/theta"], ~inside)
    assert 0.4 < mask["vel"].mean() < 0.6  # random drop-outs at the configured rate
    # a masked channel repeats the last delivered value
    i = np.flatnonzero(inside)[3]
    assert meas["target/phi"][i] == meas["target/phi"][np.flatnonzero(inside)[0] - 1]


def test_update_rate_delivers_every_nth_step():
    p = sc({"sensors": {"velocity": {"rate_hz": 5.0}}})  # dt 0.05 → every 4th step
    _, _, mask = scan_run(p, STILL * 40)
    steps = np.arange(1, 41)
    np.testing.assert_array_equal(mask["vel"], steps % 4 == 0)
    assert mask["target/theta"].all()


def test_bias_constant_and_windowed():
    p = sc({"start": {"bearing": 0.0}, "sensors": {
        "velocity": {"bias": [0.3, 0.0, -0.1]},
        "visual": {"bias_windows": [[0.5, 1.0, 0.1, 0.0, 0.0, 0.0]]}}})
    states, meas, _ = scan_run(p, [[1.0, 0.0, 0.0]] * 40)
    np.testing.assert_allclose(meas["vel"], [[1.3, 0.0, -0.1]] * 40, atol=1e-12)
    t = states.t
    inside = (t >= 0.5 - 1e-9) & (t < 1.0 - 1e-9)
    assert np.allclose(meas["target/theta"][inside], 0.1, atol=1e-12)  # robot faces the target
    assert np.allclose(meas["target/theta"][~inside], 0.0, atol=1e-12)


def test_noise_window_scales_the_noise():
    p = sc({"sensors": {"visual": {"abs_std": [0.02, 0, 0, 0], "rel_std": 0.0,
                                   "noise_windows": [[5.0, 10.0, 5.0]]}}}, quiet=False)
    states, meas, _ = scan_run(p, STILL * 400)  # 20 s at rest, facing the target: true θ = 0
    t = states.t
    inside = (t >= 5.0 - 1e-9) & (t < 10.0 - 1e-9)
    s_in, s_out = meas["target/theta"][inside].std(), meas["target/theta"][~inside].std()
    assert s_out == pytest.approx(0.02, rel=0.15)
    assert s_in == pytest.approx(0.1, rel=0.2)


def test_drift_moves_the_robot_unseen_by_the_velocity_sensor():
    p = sc({"disturbances": {"drift": [[0.0, 1.0, 1.5, -0.5]]}})
    s0 = jax.device_get(init_world(jax.random.PRNGKey(0), p))
    states, meas, _ = scan_run(p, STILL * 40)
    np.testing.assert_allclose(states.pose[-1, :2] - s0.pose[:2], [1.5, -0.5], atol=1e-9)
    np.testing.assert_allclose(meas["vel"], 0.0)
    # the visual rates see the drift: θ̇ is non-zero while drifting sideways... and zero after
    assert np.abs(meas["target/theta_dot"][:19]).min() > 0
    np.testing.assert_allclose(meas["target/theta_dot"][21:], 0.0, atol=1e-12)
    seen = sc({"disturbances": {"drift": [[0.0, 1.0, 1.5, -0.5]],
                                "drift_seen_by_velocity_sensor": True}})
    _, meas2, _ = scan_run(seen, STILL * 40)
    np.testing.assert_allclose(np.linalg.norm(meas2["vel"][:19, :2], axis=1), np.hypot(1.5, 0.5))


def test_actuation_noise_perturbs_the_applied_velocity():
    p = sc({"robot": {"actuation_noise": {"abs_std": [0.2, 0.2, 0.0]}}})
    states, _, _ = scan_run(p, [[1.0, 0.0, 0.0]] * 400)
    dev = states.vel[:, :2] - [1.0, 0.0]
    assert dev.std(axis=0) == pytest.approx([0.2, 0.2], rel=0.15)
    np.testing.assert_allclose(states.vel[:, 2], 0.0)


def test_scripted_target_segments_and_frames():
    p = sc({"start": {"bearing": 0.0}, "target": {"motion": "scripted", "segments": [
        {"t": 0.5, "vel": [2.0, 0.0], "frame": "world"},
        {"t": 1.0, "vel": [3.0, 0.0], "frame": "line_of_sight"},     # flee
        {"t": 2.0, "vel": [0.0, 2.0], "frame": "line_of_sight"}]}})  # circle the robot
    states, _, _ = scan_run(p, STILL * 100)
    t = states.t
    speed = np.linalg.norm(states.target_vel, axis=1)
    np.testing.assert_allclose(speed[t <= 0.5 + 1e-9], 0.0)        # rests until 0.5 s
    np.testing.assert_allclose(states.target_vel[(t > 0.5 + 1e-9) & (t <= 1.0 + 1e-9)],
                               [[2.0, 0.0]] * 10, atol=1e-12)
    rel = states.target_pos - states.pose[:, :2]
    d = np.linalg.norm(rel, axis=1)
    flee = (t > 1.0 + 1e-9) & (t <= 2.0 + 1e-9)
    np.testing.assert_allclose(np.diff(d[flee]), 3.0 * 0.05, atol=1e-9)  # moves straight away
    circle = np.flatnonzero(t > 2.0 + 1e-9)
    # The velocity of interval k follows the line of sight at its start, the state k-1.
    radial = np.sum(states.target_vel[circle] * rel[circle - 1], axis=1) / d[circle - 1]
    np.testing.assert_allclose(radial, 0.0, atol=1e-9)  # tangential only
    np.testing.assert_allclose(speed[circle], 2.0)


def test_constant_target_random_heading_differs_per_seed():
    p = sc({}, base="moving_target.yaml")
    headings = []
    for seed in range(3):
        states, _, _ = scan_run(p, STILL * 2, key=seed)
        v = states.target_vel[-1]
        assert np.linalg.norm(v) == pytest.approx(4.0)
        headings.append(np.arctan2(v[1], v[0]))
    assert len(set(np.round(headings, 6))) == 3


def test_obstacles_start_frame_channels_and_collisions():
    p = sc({"start": {"bearing": np.pi / 2}, "obstacles": [
        {"position": [10.0, 0.0], "radius": 1.0, "frame": "start"},
        {"position": [50.0, 50.0], "radius": 2.0, "velocity": [1.0, 0.0], "frame": "world"}]})
    assert W.channel_names(2)[-7:] == [f"obstacle1/{c}" for c in W.VISUAL_CHANNELS] + [
        "obstacle1/edges", "obstacle1/edges_dot", "obstacle1/visible"]
    s0 = jax.device_get(init_world(jax.random.PRNGKey(0), p))
    np.testing.assert_allclose(s0.pose[:2], [0.0, 20.0], atol=1e-12)
    np.testing.assert_allclose(s0.obstacle_pos, [[0.0, 10.0], [50.0, 50.0]], atol=1e-12)
    # Drive straight at the target through obstacle 0 (robot faces the target).
    states, meas, mask = scan_run(p, [[4.0, 0.0, 0.0]] * 60)
    names = set(W.channel_names(2))
    reported = {n + W.VAR_SUFFIX for n in names if not n.endswith("/visible")}
    assert set(meas) == names | reported
    y = states.pose[:, 1]
    hit = np.abs(y - 10.0) < 1.0 + 0.3
    np.testing.assert_array_equal(states.collided[:, 1], hit)
    assert states.ever_collided[-1, 1] and not states.ever_collided[-1, 2]
    assert not states.collided[:, 0].any()
    np.testing.assert_allclose(states.obstacle_pos[-1, 1], [50.0 + 60 * 0.05, 50.0])
    # Obstacle 0 straight ahead until passed, then behind.
    ahead = y > 10.0 + 1e-6
    np.testing.assert_allclose(meas["obstacle0/theta"][ahead], 0.0, atol=1e-9)
    inside = np.abs(y - 10.0) < 1.0
    assert not mask["obstacle0/theta"][inside].any()  # inside an object nothing is seen
