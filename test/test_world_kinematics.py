"""Actuation kinematics (E1, E2), field of view (E4), camera edges (E5), size-change rates."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from test_world import init_world, noiseless, observe, scan_run, truth

from sim_node import scenario as S
from sim_node import world as W


def with_start(params, bearing=0.0):
    return params._replace(start=params.start._replace(bearing=W._f(bearing)))


def test_diffdrive_forward_kinematics_and_arc():
    p = with_start(noiseless(W.default_params("diffdrive")))
    b = float(p.robot.wheel_separation)
    v_l, v_r = 1.0, 1.5
    n = 40
    states, meas, _ = scan_run(p, [[v_l, v_r]] * n)
    v, w = (v_l + v_r) / 2, (v_r - v_l) / b
    np.testing.assert_allclose(meas["vel"][-1], [v, 0.0, w], atol=1e-12)
    # Exact arc of radius v/w about the initial centre of curvature.
    x0, y0, yaw0 = np.asarray(init_world(jax.random.PRNGKey(0), p).pose)
    rc = v / w
    cx, cy = x0 - rc * np.sin(yaw0), y0 + rc * np.cos(yaw0)
    pose = np.asarray(states.pose)
    np.testing.assert_allclose(np.hypot(pose[:, 0] - cx, pose[:, 1] - cy), rc, atol=1e-9)
    yaw_expected = yaw0 + w * 0.05 * np.arange(1, n + 1)
    np.testing.assert_allclose(np.angle(np.exp(1j * (pose[:, 2] - yaw_expected))), 0, atol=1e-9)


def test_diffdrive_limits_wheels_and_yaw_rate():
    p = noiseless(W.default_params("diffdrive"))
    _, meas, _ = scan_run(p, [[20.0, 20.0], [0.0, 5.0]])
    np.testing.assert_allclose(meas["vel"][0], [8.0, 0.0, 0.0], atol=1e-12)  # wheel limit
    np.testing.assert_allclose(meas["vel"][1], [2.5, 0.0, 3.0], atol=1e-12)  # yaw-rate limit


def test_acceleration_control_integrates_with_limits():
    p = with_start(noiseless(W.default_params("acceleration")))
    x0 = np.asarray(init_world(jax.random.PRNGKey(0), p).pose)
    n = 20  # 1 s at 2 m/s^2 along the body x axis, no rotation
    states, meas, _ = scan_run(p, [[2.0, 0.0, 0.0]] * n)
    t = 0.05 * n
    np.testing.assert_allclose(meas["vel"][-1], [2.0 * t, 0.0, 0.0], atol=1e-12)
    heading = np.array([np.cos(x0[2]), np.sin(x0[2])])
    travelled = (np.asarray(states.pose[-1, :2]) - x0[:2]) @ heading
    assert travelled == pytest.approx(0.5 * 2.0 * t**2, abs=1e-9)  # constant acceleration
    # Acceleration and speed limits.
    _, meas, _ = scan_run(p, [[100.0, 0.0, 100.0]] * 30)
    np.testing.assert_allclose(meas["vel"][0], [8.0 * 0.05, 0.0, 6.0 * 0.05], atol=1e-12)
    np.testing.assert_allclose(meas["vel"][-1], [8.0, 0.0, 3.0], atol=1e-12)
    # A non-finite command stops the robot even under acceleration control.
    _, meas, _ = scan_run(p, [[2.0, 0.0, 0.0]] * 5 + [[np.inf, 0.0, 0.0]])
    np.testing.assert_array_equal(meas["vel"][-1], 0.0)


def test_field_of_view_gates_visual_and_camera():
    p = noiseless(S.load_scenario("config/scenarios/e4_fov.yaml").params)
    half = float(p.fov) / 2
    # Turn on the spot at 1 rad/s: the target's bearing goes 0, -0.05, ... and leaves the FOV.
    states, meas, mask = scan_run(p, [[0.0, 0.0, 1.0]] * 60)
    true_theta = np.array([float(truth(jax.tree.map(lambda x, i=i: x[i], states))
                                 ["target_theta"]) for i in range(60)])
    inside = np.abs(true_theta) <= half
    assert inside.any() and (~inside).any()
    np.testing.assert_array_equal(np.asarray(mask["target/theta"]), inside)
    np.testing.assert_array_equal(np.asarray(mask["target/edges"]), inside)
    np.testing.assert_array_equal(np.asarray(mask["vel"]), True)
    # Masked channels hold the last delivered value.
    last_in = np.flatnonzero(inside)[-1]
    out_after = np.flatnonzero(~inside)
    out_after = out_after[out_after > last_in][:1]
    if out_after.size:
        assert meas["target/theta"][out_after[0]] == meas["target/theta"][out_after[0] - 1]


def test_camera_edges_consistent_with_theta_phi():
    p = with_start(noiseless(S.load_scenario("config/scenarios/e5_camera.yaml").params), 1.0)
    p = p._replace(visual_sensor=p.visual_sensor._replace(enabled=jnp.asarray(True)))
    p = p._replace(target=p.target._replace(seg_vel=p.target.seg_vel.at[0].set([1.0, 2.0])))
    _, meas, mask = scan_run(p, [[2.0, 1.0, 0.4]] * 30)
    assert bool(np.all(mask["target/edges"])) and bool(np.all(mask["target/edges_dot"]))
    th, ph = np.asarray(meas["target/theta"]), np.asarray(meas["target/phi"])
    thd, phd = np.asarray(meas["target/theta_dot"]), np.asarray(meas["target/phi_dot"])
    edges, rates = np.asarray(meas["target/edges"]), np.asarray(meas["target/edges_dot"])
    wrap = lambda a: np.angle(np.exp(1j * a))  # noqa: E731
    np.testing.assert_allclose(wrap(edges[:, 0] - (th - ph / 2)), 0, atol=1e-12)
    np.testing.assert_allclose(wrap(edges[:, 1] - (th + ph / 2)), 0, atol=1e-12)
    np.testing.assert_allclose(rates[:, 0], thd - phd / 2, atol=1e-12)
    np.testing.assert_allclose(rates[:, 1], thd + phd / 2, atol=1e-12)
    # E5 scenario: visual channels masked, camera channels valid (as configured).
    sc = S.load_scenario("config/scenarios/e5_camera.yaml").params
    _, m2 = observe(init_world(jax.random.PRNGKey(0), sc), sc)
    assert not bool(m2["target/theta"]) and bool(m2["target/edges"])


def test_growing_target_phi_dot_includes_size_rate():
    p = with_start(noiseless(W.default_params()))
    st, sv = W._pad_profile([0.0, 10.0], [1.0, 3.0])
    p = p._replace(dt=W._f(0.005), target=p.target._replace(size_times=st, size_values=sv))
    _, meas, _ = scan_run(p, [[0.0, 0.0, 0.0]] * 50)  # robot at rest: φ changes only by growth
    phi = np.asarray(meas["target/phi"])
    fd = (phi[2:] - phi[:-2]) / (2 * 0.005)
    np.testing.assert_allclose(fd, np.asarray(meas["target/phi_dot"])[1:-1], rtol=1e-5)
    assert fd.min() > 0


def test_target_velocity_sensor_reports_body_frame():
    sc = S.load_scenario("config/scenarios/e3_target_vel.yaml")
    p = noiseless(sc.params)._replace(vel_sensor=sc.params.vel_sensor)
    states, meas, mask = scan_run(p, [[0.0, 0.0, 0.5]] * 10)
    assert bool(np.all(mask["target/vel"])) and not bool(np.any(mask["vel"]))
    yaw = np.asarray(states.pose[:, 2])
    tv = np.asarray(states.target_vel)
    body = np.stack([np.cos(yaw) * tv[:, 0] + np.sin(yaw) * tv[:, 1],
                     -np.sin(yaw) * tv[:, 0] + np.cos(yaw) * tv[:, 1]], axis=1)
    np.testing.assert_allclose(np.asarray(meas["target/vel"]), body, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(tv, axis=1), 4.0, atol=1e-12)


def lagged(params, lag, accel=8.0, yaw_accel=6.0):
    rp = params.robot._replace(actuation_lag=W._f(lag), accel_limit=W._f(accel),
                               yaw_accel_limit=W._f(yaw_accel))
    return params._replace(robot=rp)


def test_lagged_servo_approaches_the_command_within_its_acceleration_limits():
    p = noiseless(W.default_params("velocity"))
    a = 1.0 - np.exp(-0.05 / 0.1)  # share of the gap closed per tick at lag 0.1 s
    _, meas, _ = scan_run(lagged(p, [0.1, 0.1, 0.1]), [[0.2, 0.0, 0.0]] * 3)
    np.testing.assert_allclose(meas["vel"][:, 0], 0.2 * (1 - (1 - a) ** np.arange(1, 4)),
                               rtol=1e-12)
    # A large step is bounded by the acceleration limit: 8 m/s^2 x 0.05 s per tick.
    _, meas, _ = scan_run(lagged(p, [0.1, 0.1, 0.1]), [[8.0, 0.0, 0.0]] * 4)
    np.testing.assert_allclose(meas["vel"][:, 0], 0.4 * np.arange(1, 5), rtol=1e-12)
    _, meas, _ = scan_run(lagged(p, [0.1, 0.1, 0.1]), [[0.0, 0.0, 3.0]] * 4)
    np.testing.assert_allclose(meas["vel"][:, 2], 0.3 * np.arange(1, 5), rtol=1e-12)
    # Lag 0 is the paper's robot: the command at once, whatever the acceleration limits.
    _, instant, _ = scan_run(p, [[8.0, 0.0, 3.0]] * 2)
    _, zero, _ = scan_run(lagged(p, [0.0, 0.0, 0.0], accel=0.1), [[8.0, 0.0, 3.0]] * 2)
    np.testing.assert_array_equal(zero["vel"], instant["vel"])


def test_lagged_servo_keeps_the_world_velocity_while_turning():
    """A holonomic base's momentum is in the world: turning at w, its body velocity turns by
    -w dt per tick before the servo acts; a differential drive's wheels hold v_y = 0."""
    p = with_start(noiseless(W.default_params("velocity")))
    ws = init_world(jax.random.PRNGKey(0), p)
    ws = ws._replace(vel=jnp.array([2.0, 0.0, 2.0]))
    slow = lagged(p, [1e6, 1e6, 1e6])  # a servo that barely acts: what inertia alone does
    new, _ = W.actuate(ws.vel, jnp.array([2.0, 0.0, 2.0]), slow, jax.random.PRNGKey(1))
    th = 2.0 * 0.05
    np.testing.assert_allclose(new[:2], [2.0 * np.cos(th), -2.0 * np.sin(th)], atol=1e-6)
    dd = lagged(noiseless(W.default_params("diffdrive")), [0.1, 0.1, 0.1])
    _, meas, _ = scan_run(dd, [[1.0, 2.0]] * 10)
    np.testing.assert_array_equal(meas["vel"][:, 1], 0.0)
    assert 0.0 < meas["vel"][0, 0] < 1.5 and meas["vel"][-1, 0] == pytest.approx(1.5, rel=0.01)


def test_actuation_lag_in_a_scenario_file():
    sc = S.scenario_from_dict({"robot": {"actuation_lag": 0.1}})
    np.testing.assert_array_equal(sc.params.robot.actuation_lag, [0.1, 0.1, 0.1])
    with pytest.raises(S.ScenarioError, match="actuation_lag"):
        S.scenario_from_dict({"robot": {"actuation_lag": -0.1}})
