"""Sign proofs: the regularities' predictions against finite differences of exact geometry
(docs/design.md conventions: REP-103, bearing CCW positive, w = v_robot - v_target)."""

import numpy as np
import pytest

import aicon_ros.core  # noqa: F401 - float64
import jax
import jax.numpy as jnp
from aicon_ros.core.regularities import direct, r1_robot_velocity, r2_target_frame
from aicon_ros.core.regularities import r3_motion_parallax as r3
from aicon_ros.core.regularities import r4_visual_divergence as r4


def _rot(a):
    return np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])


class Scene:
    """Robot moving with constant world velocity u and yaw rate omega; target moving with
    constant world velocity w; both exact, so theta(t), phi(t) are exact."""

    def __init__(self, robot0, yaw0, u, omega, target0, w, radius):
        self.r0, self.yaw0, self.u, self.omega = np.array(robot0), yaw0, np.array(u), omega
        self.q0, self.w, self.radius = np.array(target0), np.array(w), radius

    def rel_body(self, t):
        yaw = self.yaw0 + self.omega * t
        return _rot(-yaw) @ (self.q0 + self.w * t - self.r0 - self.u * t), yaw

    def theta(self, t):
        p, _ = self.rel_body(t)
        return np.arctan2(p[1], p[0])

    def phi(self, t):
        p, _ = self.rel_body(t)
        return 2.0 * np.arcsin(self.radius / np.linalg.norm(p))

    def states(self, t):
        p, yaw = self.rel_body(t)
        v_body = _rot(-yaw) @ self.u
        w_body = _rot(-yaw) @ self.w
        robot = jnp.array([v_body[0], v_body[1], self.omega])
        target = jnp.array([np.arctan2(p[1], p[0]), np.linalg.norm(p), *w_body, self.radius])
        return robot, target

    def rates(self, t, h=1e-5):
        dth = np.angle(np.exp(1j * (self.theta(t + h) - self.theta(t - h)))) / (2 * h)
        dph = (self.phi(t + h) - self.phi(t - h)) / (2 * h)
        return dth, dph


SCENES = {
    "static_lateral": Scene([0, 0], 0.0, [0.0, 3.0], 0.0, [10, 2], [0, 0], 1.0),
    "static_approach_turning": Scene([0, 0], 0.3, [4.0, 0.5], 0.8, [8, 3], [0, 0], 1.0),
    "moving_target_turning_right": Scene([1, -2], -1.0, [2.0, -1.0], -1.2, [6, -7], [3, 2.5], 1.5),
    "target_behind_left_turn": Scene([0, 0], 0.0, [-1.0, 2.0], 2.5, [-9, 1], [1, -1], 0.7),
    "large_close_target": Scene([0, 0], 1.0, [1.0, 1.0], 0.4, [5, 3], [-0.5, 0.2], 2.0),
}


@pytest.mark.parametrize("name", sorted(SCENES))
def test_r3_and_r4_match_finite_differences_of_exact_geometry(name):
    scene = SCENES[name]
    for t in (0.0, 0.37, 1.1):
        robot, target = scene.states(t)
        theta_dot, phi_dot = scene.rates(t)
        c3 = r3.motion_parallax((robot, target), jnp.array([theta_dot]), {})
        c4 = r4.visual_divergence((robot, target), jnp.array([phi_dot]), {})
        assert abs(float(c3[0])) < 1e-6 * max(1.0, abs(theta_dot)), (name, t, c3, theta_dot)
        assert abs(float(c4[0])) < 1e-6 * max(1.0, abs(phi_dot)), (name, t, c4, phi_dot)
        np.testing.assert_allclose(
            direct.visual_angle((target,), jnp.array([scene.phi(t)]), {}), 0.0, atol=1e-12
        )
        np.testing.assert_allclose(
            direct.bearing((target,), jnp.array([scene.theta(t)]), {}), 0.0, atol=1e-12
        )


def test_paper_sign_of_omega_is_wrong_in_rep103():
    """The printed Eq. (5) '- omega' fails as soon as the robot turns: the check above can fail."""
    scene = SCENES["static_approach_turning"]
    robot, target = scene.states(0.2)
    theta_dot, _ = scene.rates(0.2)
    v_lat = float(r3.lateral_velocity(robot, target))
    paper = theta_dot + v_lat / float(target[1]) - float(robot[2])
    assert abs(paper) > 1.0  # = 2 * omega


@pytest.mark.parametrize("name", sorted(SCENES))
def test_r2_forward_model_matches_exact_motion(name):
    """f^R2 over a short dt reproduces the exact relative motion to O(dt^2)."""
    scene = SCENES[name]
    dt = 1e-3
    robot, target = scene.states(0.5)
    pred = r2_target_frame.object_in_robot_frame(target, (robot,), {"dt": dt})
    _, exact = scene.states(0.5 + dt)
    err = np.abs(np.asarray(pred) - np.asarray(exact))
    err[0] = abs(np.angle(np.exp(1j * (float(pred[0]) - float(exact[0])))))
    assert err.max() < 5e-5, err


def test_bearing_innovation_wraps_across_pi():
    target = jnp.array([np.pi - 0.01, 10.0, 0.0, 0.0, 1.0])
    c = direct.bearing((target,), jnp.array([-np.pi + 0.01]), {})
    np.testing.assert_allclose(c, [-0.02], atol=1e-12)


def test_actuation_forward_models():
    x = jnp.array([1.0, 2.0, 0.5])
    np.testing.assert_allclose(
        r1_robot_velocity.velocity_control(x, (jnp.array([3.0, -1.0, 0.2]),), {}), [3, -1, 0.2]
    )
    np.testing.assert_allclose(
        r1_robot_velocity.acceleration_control(x, (jnp.array([2.0, 0.0, -1.0]),), {"dt": 0.1}),
        [1.2, 2.0, 0.4],
    )
    # Left wheel slower than right: forward motion with a left (CCW, positive) turn.
    dd = {"wheel_separation": 0.5, "omega_max": 3.0, "saturation_knee": 0.9}
    out = r1_robot_velocity.differential_drive(x, (jnp.array([1.0, 2.0]),), dd)
    np.testing.assert_allclose(out, [1.5, 0.0, 2.0])
    # Beyond the robot's yaw-rate limit the model saturates (smoothly) like the robot.
    out = r1_robot_velocity.differential_drive(x, (jnp.array([8.0, 1.0]),), dd)
    assert -3.0 <= float(out[2]) < -2.7 and float(out[0]) == 4.5
    # Straight driving must still carry a yaw gradient (else v_l = v_r forever).
    jac = jax.jacfwd(lambda a: r1_robot_velocity.differential_drive(x, (a,), dd))(
        jnp.array([2.0, 2.0])
    )
    np.testing.assert_allclose(jac[2], [-2.0, 2.0])


@pytest.mark.parametrize("name", sorted(SCENES))
def test_e5_edge_constraints_match_exact_geometry(name):
    from aicon_ros.core.regularities import e5_edges

    scene = SCENES[name]
    t, h = 0.37, 1e-5

    def edges_at(tt):
        return np.array([scene.theta(tt) - scene.phi(tt) / 2, scene.theta(tt) + scene.phi(tt) / 2])

    robot, target = scene.states(t)
    rates = (edges_at(t + h) - edges_at(t - h)) / (2 * h)
    c = e5_edges.edges((target,), jnp.asarray(edges_at(t)), {})
    np.testing.assert_allclose(c, 0.0, atol=1e-10)
    c = e5_edges.parallax_and_divergence((robot, target), jnp.asarray(rates), {})
    np.testing.assert_allclose(c, 0.0, atol=1e-6 * max(1.0, np.abs(rates).max()))


def test_lagged_servo_forward_models_predict_the_worlds_servo():
    """The lagged R1 variants (not in the paper) against the world's servo (sim_node.world,
    written separately): the same velocity below the soft acceleration bound, the bound held
    above it, the differential drive's v_y kept 0, and d x'/d u = 1 - exp(-dt/tau)."""
    from sim_node import world as W

    lag = jnp.array([0.1, 0.1, 0.08])
    params = {"dt": 0.05, "saturation_knee": 0.9, "actuation_lag": lag,
              "actuation_accel_max": 10.0, "actuation_yaw_accel_max": 22.0,
              "wheel_separation": 0.5, "omega_max": 3.0}
    wp = W.default_params("velocity")
    rp = wp.robot._replace(actuation_lag=lag, accel_limit=W._f(10.0),
                           yaw_accel_limit=W._f(22.0))
    wp = wp._replace(robot=rp)
    x = jnp.array([1.0, -0.5, 1.5])
    u = jnp.array([1.3, -0.2, 1.9])  # a small step: below every bound
    model = r1_robot_velocity.lagged_velocity_control(x, (u,), params)
    world, _ = W.actuate(x, u, wp, jax.random.PRNGKey(0))
    np.testing.assert_allclose(model, world, rtol=1e-12)
    big = r1_robot_velocity.lagged_velocity_control(x, (jnp.array([8.0, 0.0, -3.0]),), params)
    carried = x.at[:2].set([jnp.cos(0.075) * 1.0 - jnp.sin(0.075) * 0.5,
                            -0.5 * jnp.cos(0.075) - jnp.sin(0.075) * 1.0])
    assert float(jnp.linalg.norm(big[:2] - carried[:2])) <= 10.0 * 0.05 + 1e-12
    assert float(jnp.abs(big[2] - x[2])) <= 22.0 * 0.05 + 1e-12
    jac = jax.jacfwd(lambda a: r1_robot_velocity.lagged_velocity_control(x, (a,), params))(u)
    np.testing.assert_allclose(jnp.diag(jac), -jnp.expm1(-0.05 / lag), rtol=1e-9)
    dd = r1_robot_velocity.lagged_differential_drive(x.at[1].set(0.0), (jnp.array([1.0, 2.0]),),
                                                     params)
    assert float(dd[1]) == 0.0
    np.testing.assert_allclose(dd[0], 1.0 + (1.5 - 1.0) * -np.expm1(-0.5), rtol=1e-12)


def _unseen_oracle(mu, sd, h, p_miss, n=400_000):
    """Monte Carlo of the belief wrapped onto the circle, weighted by the chance of no
    sighting, on the period (view- or arc-centred) with the smaller variance."""
    x = np.random.default_rng(1).normal(mu, sd, n)
    x = (x + np.pi) % (2 * np.pi) - np.pi
    w = np.where(np.abs(x) <= h, p_miss, 1.0)
    best = None
    for lo in (-np.pi, 0.0 if mu >= 0 else -2 * np.pi):
        xs = (x - lo) % (2 * np.pi) + lo
        m = np.sum(w * xs) / w.sum()
        v = np.sum(w * (xs - m) ** 2) / w.sum()
        best = (m, v) if best is None or v < best[1] else best
    return best


@pytest.mark.parametrize("mu, sd", [(0.0, np.pi), (0.2, 0.05), (0.7, 0.1), (-0.7, 0.3),
                                    (2.0, 0.5), (-2.5, 1.0), (3.0, 2.0), (0.0, 0.3)])
def test_no_sighting_conditions_the_bearing_on_not_in_view(mu, sd):
    from aicon_ros.core.regularities.e4_visibility import unseen_bearing

    h, p_miss = np.pi / 4, 0.05
    m, v = unseen_bearing(mu, sd**2, h, p_miss)
    m_mc, v_mc = _unseen_oracle(mu, sd, h, p_miss)
    assert float(m) == pytest.approx(m_mc, abs=0.01)
    # departure from the exact moments: never narrower than min(prior, uniform over the arc)
    floor = min(sd**2, (np.pi - h) ** 2 / 3)
    assert float(v) == pytest.approx(max(v_mc, floor), rel=0.02, abs=1e-4)


def test_repeated_non_sightings_do_not_narrow_the_bearing_below_the_unseen_arc():
    from aicon_ros.core.regularities.e4_visibility import unseen_bearing

    h = np.pi / 4
    m, v = 0.0, np.pi**2  # the prior: nothing known about the bearing
    for _ in range(200):
        m, v = unseen_bearing(m, v, h, 0.05)
    # behind the robot, spread like a bearing anywhere on the unseen arc: not a point
    assert abs(abs(float(m)) - np.pi) < 0.05
    assert float(v) == pytest.approx((np.pi - h) ** 2 / 3, rel=0.05)


def test_condition_on_marginal_is_the_gaussian_conditional():
    from aicon_ros.core.gaussian import condition_on_marginal

    rng = np.random.default_rng(3)
    a = rng.normal(size=(3, 3))
    cov = a @ a.T + np.eye(3)
    mean = np.array([0.5, 2.0, -1.0])
    m, c = condition_on_marginal(jnp.asarray(mean), jnp.asarray(cov), 0, 1.5, 0.25)
    g = cov[:, 0] / cov[0, 0]
    assert np.allclose(m, mean + g * 1.0)
    assert np.isclose(c[0, 0], 0.25)
    # the others' conditional given x_0 is unchanged
    cond = cov[1:, 1:] - np.outer(cov[1:, 0], cov[0, 1:]) / cov[0, 0]
    assert np.allclose(np.asarray(c)[1:, 1:] - np.outer(c[1:, 0], c[0, 1:]) / c[0, 0], cond)


def test_tick_mean_target_motion_is_the_lagged_worlds_pose_step():
    """R2 for a lagging robot (not in the paper): the target moves in the body frame by the
    arc of the mean of the robot's velocity before and after the tick, which is the velocity the
    2-D world (sim_node.world, written separately) integrates a lagged servo's pose with; with
    an unchanged velocity it is the paper's R2."""
    from sim_node import world as W

    lag = jnp.array([0.1, 0.1, 0.1])
    wp = W.default_params("velocity")
    wp = wp._replace(robot=wp.robot._replace(actuation_lag=lag, accel_limit=W._f(10.0),
                                             yaw_accel_limit=W._f(22.0)))
    before = jnp.array([2.0, -1.0, 0.8])
    after, pose_velocity = W.actuate(before, jnp.array([-6.0, 4.0, -3.0]), wp,
                                     jax.random.PRNGKey(0))
    assert float(jnp.abs(after - before).max()) > 0.3  # the velocity really changes
    x = jnp.array([0.4, 9.0, 0.3, -0.2, 1.0, 0.0])
    params = {"dt": 0.05}
    got = r2_target_frame.object_in_robot_frame_tick_mean(x, (after, before), params)
    np.testing.assert_allclose(
        got, r2_target_frame.object_in_robot_frame(x, (pose_velocity,), params), rtol=1e-12)
    new_only = r2_target_frame.object_in_robot_frame(x, (after,), params)
    assert abs(float(got[1] - new_only[1])) > 1e-3  # the paper's R2 moves it elsewhere
    np.testing.assert_allclose(
        r2_target_frame.object_in_robot_frame_tick_mean(x, (before, before), params),
        r2_target_frame.object_in_robot_frame(x, (before,), params), rtol=1e-15)
