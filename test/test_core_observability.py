"""Which motions make distance observable through which regularity, and the paper's ablation
mechanism (Sec. "Composition Adapts Automatically")."""

import numpy as np
import pytest

import aicon_ros.core  # noqa: F401 - float64
import jax.numpy as jnp
from aicon_ros.core import Belief, load_model

F64 = np.float64
ON, OFF = jnp.asarray(True), jnp.asarray(False)


def exact_channels(robot_xy, robot_v, target_xy, radius):
    """Noise-free channels, robot yaw 0 (body = world), static target."""
    p = np.asarray(target_xy, F64) - robot_xy
    d = np.linalg.norm(p)
    theta = np.arctan2(p[1], p[0])
    vx, vy = robot_v
    v_lat = -np.sin(theta) * vx + np.cos(theta) * vy
    v_lon = np.cos(theta) * vx + np.sin(theta) * vy
    eta = radius / d
    return {
        "vel": jnp.asarray([vx, vy, 0.0], dtype=F64),
        "target/theta": jnp.asarray(theta, dtype=F64),
        "target/phi": jnp.asarray(2 * np.arcsin(eta), dtype=F64),
        "target/theta_dot": jnp.asarray(-v_lat / d, dtype=F64),
        "target/phi_dot": jnp.asarray(2 * eta / np.sqrt(1 - eta**2) * v_lon / d, dtype=F64),
    }


@pytest.fixture(scope="module")
def base():
    return load_model("base")


def final_sigma_d(model, velocity, r3, r4, steps=1):
    """sigma_d after `steps` ticks of exact measurements while moving with `velocity`, from a
    belief centred on the truth with sigma_d = 3 m (target velocity known to be ~0: otherwise
    relative motion of an unknown target blurs parallax and divergence alike). One tick shows
    the information each regularity carries at this instant; over many ticks the bearing and
    the visual angle themselves integrate the same parallax and divergence."""
    params = model.default_params(
        sigma_theta_dot=0.001,
        sigma_phi_dot=0.001,
    )
    robot = Belief(jnp.asarray([*velocity, 0.0], dtype=F64), jnp.eye(3) * 0.01**2)
    target = Belief(jnp.asarray([0.0, 15.0, 0.0, 0.0, 1.0, 0.0], dtype=F64),
                    jnp.diag(jnp.asarray([0.02, 3.0, 0.05, 0.05, 0.2, 0.001]) ** 2))
    state = model.state_from_beliefs({"robot": robot, "target": target},
                                     jnp.asarray([*velocity, 0.0], dtype=F64))
    mask = {
        "vel": ON,
        "target/theta": ON,
        "target/phi": ON,
        "target/theta_dot": ON if r3 else OFF,
        "target/phi_dot": ON if r4 else OFF,
    }
    robot = np.zeros(2)
    dt = float(params["dt"])
    for _ in range(steps):
        robot = robot + np.asarray(velocity) * dt
        meas = exact_channels(robot, velocity, [15.0, 0.0], 1.0)
        state, _, _, _ = model.filter(state, meas, mask, params)
    return float(np.sqrt(state.beliefs["target"].cov[1, 1]))


LATERAL, APPROACH = (0.0, 4.0), (4.0, 0.0)


def test_lateral_motion_with_r3_alone_makes_distance_observable(base):
    with_r3 = final_sigma_d(base, LATERAL, r3=True, r4=False)
    without = final_sigma_d(base, LATERAL, r3=False, r4=False)
    r4_only = final_sigma_d(base, LATERAL, r3=False, r4=True)
    assert with_r3 < 0.4 * without and with_r3 < 1.0
    assert without > 1.8  # phi alone only gives r/d, with r uncertain (prior sigma_d 3 m)
    assert r4_only > 0.95 * without  # lateral motion carries (almost) no divergence information


def test_approach_with_r4_alone_makes_distance_observable(base):
    with_r4 = final_sigma_d(base, APPROACH, r3=False, r4=True)
    without = final_sigma_d(base, APPROACH, r3=False, r4=False)
    r3_only = final_sigma_d(base, APPROACH, r3=True, r4=False)
    assert with_r4 < 0.4 * without and with_r4 < 1.0
    assert without > 1.8
    assert r3_only > 0.95 * without  # no lateral motion: no parallax


def uncertainty_gradient(model, radius, d=12.0, action=(2.0, 2.0, 0.0)):
    """d(sigma_d^2 after the look-ahead)/d action (x = longitudinal, y = lateral); error term
    switched off as in the paper's Fig. 5. The belief is one the filter holds mid-episode about
    a stationary target straight ahead (velocities known to a few cm/s, size to 5 %); the
    channels report the testbed sensor's noise (2 % of each rate and of phi)."""
    params = model.default_params(w_distance_error=0.0, w_distance_variance=1.0, w_distance_std=0.0)
    beliefs = {
        "robot": Belief(jnp.asarray(action, dtype=F64), jnp.eye(3) * 0.01**2),
        "target": Belief(
            jnp.asarray([0.0, d, 0.0, 0.0, radius, 0.0], dtype=F64),
            jnp.diag(jnp.asarray([0.02, 2.0, 0.05, 0.05, 0.05 * radius, 0.001]) ** 2),
        ),
    }
    meas = exact_channels(np.zeros(2), action[:2], [d, 0.0], radius)
    for ch in ("target/phi", "target/theta_dot", "target/phi_dot"):
        meas[ch + ":var"] = jnp.asarray((0.02 * float(meas[ch])) ** 2)
    obs, enabled = model.observe(meas, {ch: ON for ch in model.channels}, params)
    a = jnp.asarray(action, dtype=F64)
    _, grad = model.goal_and_gradient(a, beliefs, obs, enabled, params)
    return np.asarray(grad)


def test_ablation_shifts_the_uncertainty_gradient():
    no_r4 = uncertainty_gradient(load_model("no_r4"), 1.0)
    no_r3 = uncertainty_gradient(load_model("no_r3"), 1.0)
    # Gradient = direction of increasing uncertainty; its dominant component tells which motion
    # reduces uncertainty: lateral (y) without R4, longitudinal (x) without R3.
    assert abs(no_r4[1]) > 5 * abs(no_r4[0]), no_r4
    assert abs(no_r3[0]) > 5 * abs(no_r3[1]), no_r3
    assert no_r4[1] < 0 and no_r3[0] < 0  # moving more reduces uncertainty


def test_target_size_shifts_the_uncertainty_gradient(base):
    small = uncertainty_gradient(base, 0.2)
    large = uncertainty_gradient(base, 3.0)
    assert abs(small[1]) > 2 * abs(small[0]), small  # small target: lateral (parallax)
    assert abs(large[0]) > 2 * abs(large[1]), large  # large target: longitudinal (divergence)
