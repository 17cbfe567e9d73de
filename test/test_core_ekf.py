"""EKF building blocks against independent references (numpy Kalman filter, explicit EKF)."""

import numpy as np
import pytest

import aicon_ros.core  # noqa: F401 - enables float64
import jax
import jax.numpy as jnp
from aicon_ros.core import ekf
from aicon_ros.core.gaussian import Belief

PARAMS = {"dt": jnp.asarray(0.1)}


def _kf_reference(x, p, a, b, u, q, c, r, z, dt):
    """Textbook linear KF (numpy): predict with x' = A x + B u, Q dt; update with z = C x + v."""
    x = a @ x + b @ u
    p = a @ p @ a.T + np.diag(q**2) * dt
    s = c @ p @ c.T + np.diag(r**2)
    k = p @ c.T @ np.linalg.inv(s)
    x = x + k @ (z - c @ x)
    p = (np.eye(len(x)) - k @ c) @ p
    return x, p


def test_linear_gaussian_model_equals_independent_kalman_filter():
    rng = np.random.default_rng(0)
    n, m = 4, 2
    a = np.eye(n) + 0.1 * rng.normal(size=(n, n))
    b = rng.normal(size=(n, 2))
    c = rng.normal(size=(m, n))
    q = np.array([0.1, 0.2, 0.05, 0.3])
    r = np.array([0.3, 0.1])

    def forward(x, inputs, params):
        return jnp.asarray(a) @ x + jnp.asarray(b) @ inputs[0]

    def constraint(states, z, params):
        return jnp.asarray(c) @ states[0] - z

    x_ref, p_ref = rng.normal(size=n), np.diag([1.0, 2.0, 0.5, 3.0])
    bel = Belief(jnp.asarray(x_ref), jnp.asarray(p_ref))
    for _ in range(20):
        u, z = rng.normal(size=2), rng.normal(size=m)
        x_ref, p_ref = _kf_reference(x_ref, p_ref, a, b, u, q, c, r, z, 0.1)
        bel = ekf.predict(bel, forward, [jnp.asarray(u)], [None], jnp.asarray(q), PARAMS, 0.0)
        (bel,), ok = ekf.implicit_update(
            (bel,), constraint, jnp.asarray(z), jnp.asarray(r), PARAMS, True, 0.0
        )
        assert bool(ok)
    np.testing.assert_allclose(bel.mean, x_ref, rtol=1e-9, atol=1e-10)
    np.testing.assert_allclose(bel.cov, p_ref, rtol=1e-9, atol=1e-10)


def _visual_angle(x):
    return 2.0 * jnp.arcsin(x[1] / x[0])


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_implicit_constraint_equals_explicit_ekf(sign):
    """c = sign * (h(x) - z) gives the explicit EKF update with h, for either sign of G."""
    x = jnp.array([12.0, 1.3])  # [d, r]
    p = jnp.array([[9.0, 0.3], [0.3, 0.25]])
    z, r = 0.25, 0.01

    def constraint(states, zz, params):
        return sign * (_visual_angle(states[0])[None] - zz)

    (post,), _ = ekf.implicit_update(
        (Belief(x, p),), constraint, jnp.array([z]), jnp.array([r]), PARAMS, True, 0.0
    )
    h = np.asarray(jax.grad(_visual_angle)(x))[None, :]
    s = h @ np.asarray(p) @ h.T + r**2
    k = np.asarray(p) @ h.T / s
    x_ref = np.asarray(x) + (k * (z - float(_visual_angle(x))))[:, 0]
    p_ref = (np.eye(2) - k @ h) @ np.asarray(p)
    np.testing.assert_allclose(post.mean, x_ref, rtol=1e-12)
    np.testing.assert_allclose(post.cov, p_ref, rtol=1e-10, atol=1e-14)


def test_two_estimator_interconnection_reduces_both_and_equals_joint_update():
    """c = x1 + x2 - z over two 2-state estimators: both shrink, and means and marginal
    covariances equal the joint EKF update with a block-diagonal prior."""
    m1, p1 = jnp.array([1.0, 0.5]), jnp.array([[2.0, 0.4], [0.4, 1.0]])
    m2, p2 = jnp.array([-0.5, 2.0]), jnp.array([[1.5, -0.2], [-0.2, 0.7]])
    z, r = jnp.array([0.9]), jnp.array([0.2])

    def constraint(states, zz, params):
        return (states[0][0] * states[1][1] + states[1][0])[None] - zz

    (b1, b2), ok = ekf.implicit_update(
        (Belief(m1, p1), Belief(m2, p2)), constraint, z, r, PARAMS, True, 0.0
    )
    assert bool(ok)
    assert np.all(np.diag(b1.cov) < np.diag(p1)) and np.all(np.diag(b2.cov) < np.diag(p2))
    # Joint reference.
    xj = np.concatenate([m1, m2])
    pj = np.zeros((4, 4))
    pj[:2, :2], pj[2:, 2:] = p1, p2
    h = np.array([[m2[1], 0.0, 1.0, m1[0]]])
    s = h @ pj @ h.T + r[0] ** 2
    k = pj @ h.T / s
    res = float(m1[0] * m2[1] + m2[0] - z[0])
    xj = xj - k[:, 0] * res
    pj = (np.eye(4) - k @ h) @ pj
    np.testing.assert_allclose(np.concatenate([b1.mean, b2.mean]), xj, rtol=1e-12)
    np.testing.assert_allclose(b1.cov, pj[:2, :2], rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(b2.cov, pj[2:, 2:], rtol=1e-10, atol=1e-14)
    assert np.abs(pj[:2, 2:]).max() > 1e-3  # the dropped cross-covariance is real


def test_masked_or_degenerate_update_is_skipped_without_nan():
    bel = Belief(jnp.array([1.0, 2.0]), jnp.eye(2))

    def constraint(states, z, params):
        return states[0][:1] - z

    (post,), ok = ekf.implicit_update(
        (bel,), constraint, jnp.array([5.0]), jnp.array([0.1]), PARAMS, False, 0.0
    )
    assert not bool(ok)
    np.testing.assert_array_equal(post.mean, bel.mean)
    # Zero-variance prior and zero noise: S = 0, the update must be refused, not NaN.
    zero = Belief(jnp.array([1.0, 2.0]), jnp.zeros((2, 2)))
    (post,), ok = ekf.implicit_update(
        (zero,), constraint, jnp.array([5.0]), jnp.array([0.0]), PARAMS, True, 0.0
    )
    assert not bool(ok)
    assert np.all(np.isfinite(post.mean)) and np.all(np.isfinite(post.cov))


def test_predict_adds_input_covariance_and_small_solver_matches_numpy():
    def forward(x, inputs, params):
        return x + inputs[0] * params["dt"]

    bel = Belief(jnp.zeros(2), jnp.eye(2))
    pu = jnp.array([[0.5, 0.1], [0.1, 0.3]])
    out = ekf.predict(bel, forward, [jnp.ones(2)], [pu], jnp.zeros(2), PARAMS, 0.0)
    np.testing.assert_allclose(out.cov, np.eye(2) + 0.01 * np.asarray(pu), rtol=1e-12)
    rng = np.random.default_rng(1)
    for m in (1, 2, 3, 5):
        a = rng.normal(size=(m, m))
        s = a @ a.T + m * np.eye(m)
        b = rng.normal(size=(m, 4))
        np.testing.assert_allclose(
            ekf.solve_spd(jnp.asarray(s), jnp.asarray(b)), np.linalg.solve(s, b), rtol=1e-10
        )
