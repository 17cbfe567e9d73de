"""EKF building blocks against independent references (numpy Kalman filter, explicit EKF,
joint update by hand, Gauss-Newton MAP)."""

import numpy as np
import pytest

import aicon_ros.core  # noqa: F401 - enables float64
import jax
import jax.numpy as jnp
from aicon_ros.core import ekf

PARAMS = {"dt": jnp.asarray(0.1)}


def _idx(n, sizes=None):
    return (np.arange(n, dtype=np.int32), tuple(sizes or (n,)))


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

    def constraint(states, z, params):
        return jnp.asarray(c) @ states[0] - z

    x_ref, p_ref = rng.normal(size=n), np.diag([1.0, 2.0, 0.5, 3.0])
    mean, cov = jnp.asarray(x_ref), jnp.asarray(p_ref)
    for _ in range(20):
        u, z = rng.normal(size=2), rng.normal(size=m)
        x_ref, p_ref = _kf_reference(x_ref, p_ref, a, b, u, q, c, r, z, 0.1)

        def forward(x, w, u=u):
            return jnp.asarray(a) @ x + jnp.asarray(b) @ jnp.asarray(u) + w

        mean, cov = ekf.predict(mean, cov, forward, jnp.asarray(q**2 * 0.1), 0.0)
        mean, cov, ok, _, _, _ = ekf.update(mean, cov, _idx(n), constraint, PARAMS, jnp.asarray(z),
                                         jnp.asarray(r), True, 0.0)
        assert bool(ok)
    np.testing.assert_allclose(mean, x_ref, rtol=1e-9, atol=1e-10)
    np.testing.assert_allclose(cov, p_ref, rtol=1e-9, atol=1e-10)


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

    mean, cov, _, _, _, _ = ekf.update(x, p, _idx(2), constraint, PARAMS, jnp.array([z]),
                                    jnp.array([r]), True, 0.0)
    h = np.asarray(jax.grad(_visual_angle)(x))[None, :]
    s = h @ np.asarray(p) @ h.T + r**2
    k = np.asarray(p) @ h.T / s
    x_ref = np.asarray(x) + (k * (z - float(_visual_angle(x))))[:, 0]
    p_ref = (np.eye(2) - k @ h) @ np.asarray(p)
    np.testing.assert_allclose(mean, x_ref, rtol=1e-12)
    np.testing.assert_allclose(cov, p_ref, rtol=1e-10, atol=1e-14)


def test_interconnection_of_two_estimators_is_the_joint_update_cross_covariance_kept():
    """c = x1[0] * x2[1] + x2[0] - z touching states 0 and 2..3 of a 5-state joint belief with
    correlations: equal to the joint EKF update by hand, untouched state 4 moves through its
    correlation, the new cross-covariance is kept."""
    rng = np.random.default_rng(3)
    a = rng.normal(size=(5, 5))
    p = a @ a.T + np.eye(5)
    x = np.array([1.0, 0.5, -0.5, 2.0, 0.3])
    z, r = jnp.array([0.9]), jnp.array([0.2])
    index = (np.array([0, 1, 2, 3], dtype=np.int32), (2, 2))

    def constraint(states, zz, params):
        return (states[0][0] * states[1][1] + states[1][0])[None] - zz

    mean, cov, ok, _, _, _ = ekf.update(jnp.asarray(x), jnp.asarray(p), index, constraint, PARAMS,
                                     z, r, True, 0.0)
    assert bool(ok)
    h = np.array([[x[3], 0.0, 1.0, x[0], 0.0]])
    s = h @ p @ h.T + r[0] ** 2
    k = p @ h.T / s
    res = float(x[0] * x[3] + x[2] - z[0])
    np.testing.assert_allclose(mean, x - k[:, 0] * res, rtol=1e-12)
    np.testing.assert_allclose(cov, (np.eye(5) - k @ h) @ p, rtol=1e-10, atol=1e-13)
    assert abs(float(mean[4] - x[4])) > 1e-4  # correlated, unconnected state moved


def test_masked_or_degenerate_update_is_skipped_without_nan():
    mean, cov = jnp.array([1.0, 2.0]), jnp.eye(2)

    def constraint(states, z, params):
        return states[0][:1] - z

    m2, c2, ok, _, _, _ = ekf.update(mean, cov, _idx(2), constraint, PARAMS, jnp.array([5.0]),
                                  jnp.array([0.1]), False, 0.0)
    assert not bool(ok)
    np.testing.assert_array_equal(m2, mean)
    np.testing.assert_array_equal(c2, cov)
    # Zero-variance prior and zero noise: S = 0, the update must be refused, not NaN.
    m2, c2, ok, _, _, _ = ekf.update(mean, jnp.zeros((2, 2)), _idx(2), constraint, PARAMS,
                                  jnp.array([5.0]), jnp.array([0.0]), True, 0.0, iterations=3)
    assert not bool(ok)
    assert np.all(np.isfinite(m2)) and np.all(np.isfinite(c2))


def test_predict_passes_an_input_estimators_noise_on_with_its_correlation():
    """x2' = x2 + x1' dt reads x1's *predicted* (noisy) state: P' = G diag(q) G^T with
    G = [[I, 0], [dt I, I]] plus the propagated prior, so x1 and x2 become correlated."""
    dt = 0.1

    def forward(x, w):
        x1 = x[:2] + w[:2]
        x2 = x[2:] + x1 * dt + w[2:]
        return jnp.concatenate([x1, x2])

    p0 = np.diag([0.5, 0.3, 1.0, 2.0])
    q = np.array([0.2, 0.1, 0.01, 0.02])
    mean, cov = ekf.predict(jnp.ones(4), jnp.asarray(p0), forward, jnp.asarray(q), 0.0)
    f = np.block([[np.eye(2), np.zeros((2, 2))], [dt * np.eye(2), np.eye(2)]])
    np.testing.assert_allclose(mean, [1.0, 1.0, 1.1, 1.1])
    np.testing.assert_allclose(cov, f @ p0 @ f.T + f @ np.diag(q) @ f.T, rtol=1e-12)
    assert cov[0, 2] > 0.0
    rng = np.random.default_rng(1)
    for m in (1, 2, 3, 5):
        a = rng.normal(size=(m, m))
        s = a @ a.T + m * np.eye(m)
        b = rng.normal(size=(m, 4))
        np.testing.assert_allclose(
            ekf.solve_spd(jnp.asarray(s), jnp.asarray(b)), np.linalg.solve(s, b), rtol=1e-10
        )
    # the inverse each update computes once (closed form up to 3 x 3), also ill-conditioned
    # as an innovation covariance HPH^T + R with a tiny R is
    for m in (1, 2, 3, 4, 6, 8):
        for rank, tiny in ((m, 1.0), (1, 1e-6)):
            a = rng.normal(size=(m, rank))
            s = a @ a.T + tiny * np.eye(m)
            inv = np.asarray(ekf.inv_spd(jnp.asarray(s)))
            np.testing.assert_allclose(inv @ s, np.eye(m), atol=1e-11 * np.linalg.cond(s))
            np.testing.assert_allclose(inv, inv.T, atol=1e-12 * np.abs(inv).max())


def test_iterated_update_reaches_the_posterior_mode_of_a_nonlinear_constraint():
    """phi = 2 asin(r/d) seen from a broad prior on [d, r]: one EKF step stays far from the mode
    of the posterior; the iterated update (Gauss-Newton) lands on it (numpy Newton reference)."""
    x0 = np.array([15.0, 1.0])
    p0 = np.diag([10.0**2, 0.5**2])
    z, r = 2.0 * np.arcsin(1.0 / 20.0), 0.002

    def constraint(states, zz, params):
        d, rr = states[0][0], states[0][1]
        return 2.0 * jnp.arcsin(rr / d)[None] - zz

    def neg_log_post(x):
        dx = x - x0
        c = 2.0 * np.arcsin(x[1] / x[0]) - z
        return 0.5 * dx @ np.linalg.solve(p0, dx) + 0.5 * c * c / r**2

    one, _, _, _, _, _ = ekf.update(jnp.asarray(x0), jnp.asarray(p0), _idx(2), constraint, PARAMS,
                                 jnp.array([z]), jnp.array([r]), True, 0.0)
    it, _, _, _, _, _ = ekf.update(jnp.asarray(x0), jnp.asarray(p0), _idx(2), constraint, PARAMS,
                                jnp.array([z]), jnp.array([r]), True, 0.0, iterations=6)
    # Reference mode by Newton iterations on the numpy objective (finite-difference Hessian).
    x = np.asarray(it, dtype=float).copy()
    for _ in range(20):
        e = 1e-5
        g = np.array([(neg_log_post(x + e * v) - neg_log_post(x - e * v)) / (2 * e)
                      for v in np.eye(2)])
        hess = np.array([[(neg_log_post(x + e * (u + v)) - neg_log_post(x + e * (u - v))
                           - neg_log_post(x - e * (u - v)) + neg_log_post(x - e * (u + v)))
                          / (4 * e * e) for v in np.eye(2)] for u in np.eye(2)])
        x = x - np.linalg.solve(hess, g)
    assert neg_log_post(np.asarray(it)) < neg_log_post(np.asarray(one))
    np.testing.assert_allclose(np.asarray(it), x, rtol=1e-4)
    assert abs(float(one[0]) - x[0]) > 10 * abs(float(it[0]) - x[0])


def test_covariance_at_prior_keeps_the_iterated_mean_and_the_one_step_covariance():
    """Departure from the textbook IEKF (design.md "Iterated EKF with a line search"):
    `covariance_at="prior"` moves the mean as the iterated update does, to the posterior mode,
    but takes the covariance (and the information reported) from the linearisation at the prior
    mean, as a one-step update does. R3's form v / d from a broad prior, where the two
    linearisations differ."""
    x0, p0 = jnp.array([10.0, 0.0]), jnp.diag(jnp.array([4.0, 1.5]) ** 2)

    def parallax(states, zz, params):
        return (states[0][1] / states[0][0])[None] - zz

    def run(**kw):
        return ekf.update(x0, p0, _idx(2), parallax, PARAMS, jnp.array([0.3]), jnp.array([0.05]),
                          True, 0.0, **kw)

    one, last, prior = run(), run(iterations=3), run(iterations=3, covariance_at="prior")
    np.testing.assert_allclose(prior[0], last[0], rtol=1e-12)  # the iterated mean
    np.testing.assert_allclose(prior[1], one[1], rtol=1e-12)  # the one-step covariance
    np.testing.assert_allclose(prior[5], one[5], rtol=1e-12)  # and its information
    assert not np.allclose(last[1], one[1], rtol=1e-3)  # the two linearisations differ here
    assert not np.allclose(last[0], one[0], rtol=1e-3)


# A belief on [theta, d, r] and a bearing measurement of it with noise 0.01, manoeuvre shape
# [0.01, 0.1, 0.05]: the inflation tests' common case.
_BEARING_PRIOR = (jnp.array([0.0, 10.0, 1.0]), jnp.diag(jnp.array([0.01, 0.04, 0.01]) ** 2))


def _bearing_break(z, **kw):
    def bearing(states, z, params):
        return states[0][:1] - z

    mean, cov = _BEARING_PRIOR
    return ekf.update(mean, cov, _idx(3), bearing, PARAMS, jnp.array([z]), jnp.array([0.01]),
                      True, 0.0, manoeuvre=jnp.array([0.01, 0.1, 0.05]), inflation_max=1e6, **kw)


def test_innovation_above_the_gate_adds_manoeuvre_noise_to_every_connected_state():
    """A bearing innovation of 40 sigma on [theta, d, r]: the update first inflates the
    belief by beta * Q_m so that the NIS equals the gate, including d and r which the bearing
    does not see; below the gate the update is the plain EKF update."""
    cov = _BEARING_PRIOR[1]

    def run(z, gate):
        return _bearing_break(z, gate=gate)

    _, c_far, _, nis, beta, _ = run(0.4, 9.0)
    s = 0.01**2 + 0.01**2
    assert float(nis) == pytest.approx(0.4**2 / s)
    assert float(beta) == pytest.approx((0.4**2 / s / 9.0 - 1.0) * s / 0.01**2)
    # After inflation the NIS is exactly the gate: S' = s + beta m_theta^2 = 0.16 / 9.
    np.testing.assert_allclose(0.01**2 + 0.01**2 + float(beta) * 0.01**2, 0.4**2 / 9.0)
    prior_d = float(cov[1, 1]) + float(beta) * 0.1**2
    np.testing.assert_allclose(c_far[1, 1], prior_d, rtol=1e-9)  # d not seen: inflated only
    assert float(c_far[2, 2]) > 100 * float(cov[2, 2])
    m_near, c_near, _, _, beta_near, _ = run(0.02, 9.0)
    m_plain, c_plain, _, _, _, _ = run(0.02, None)
    assert float(beta_near) == 0.0
    np.testing.assert_allclose(m_near, m_plain)
    np.testing.assert_allclose(c_near, c_plain)


def test_a_break_nis_of_one_explains_the_innovation_by_the_jump():
    """Departure from the paper (design.md "Core", break size): `break_nis` (a model's
    `filter: break_nis`, used by no shipped model) sets the NIS the inflation leaves. 1 gives
    the jump its maximum-likelihood size along the manoeuvre shape, S' = r^2; the gate itself
    (or more) is the old rule, bit for bit; below the gate nothing is inflated either way."""

    def run(z, break_nis):
        return _bearing_break(z, gate=9.0, break_nis=break_nis)

    s = 0.01**2 + 0.01**2
    m_ml, c_ml, _, nis, beta, _ = run(0.4, 1.0)
    assert float(nis) == pytest.approx(0.4**2 / s)
    np.testing.assert_allclose(s + float(beta) * 0.01**2, 0.4**2, rtol=1e-12)  # NIS' = 1
    _, c_gate, _, _, beta_gate, _ = run(0.4, 9.0)
    assert float(beta) > 8.0 * float(beta_gate)
    assert float(c_ml[1, 1]) > 8.0 * float(c_gate[1, 1])  # the unseen d is inflated as much
    for above in (9.0, 50.0):
        old = run(0.4, None)
        for a, b in zip(run(0.4, above), old):
            np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    # a 0.4 jump with S' = r^2 moves theta by (1 - s_noise / r^2) of the innovation
    np.testing.assert_allclose(float(m_ml[0]), 0.4 * (1.0 - 0.01**2 / 0.4**2), rtol=1e-9)
    m_near, _, _, _, b_near, _ = run(0.02, 1.0)
    m_plain, _, _, _, _, _ = run(0.02, None)
    assert float(b_near) == 0.0
    np.testing.assert_allclose(m_near, m_plain)


@pytest.mark.parametrize("idx", [[2, 3, 4], [0, 3, 5], [1]])
def test_static_index_helpers_equal_numpy_indexing(idx):
    """take / embed / put (slices and selects instead of gathers and scatters) are x[idx],
    a zero array with z[idx] = v, and x with x[idx] = v, for contiguous and scattered idx."""
    rng = np.random.default_rng(0)
    x, m = rng.normal(size=(6, 6)), rng.normal(size=(6, 2))
    v, w = rng.normal(size=(len(idx), 6)), rng.normal(size=(len(idx), 2))
    np.testing.assert_array_equal(ekf.take(jnp.asarray(x), idx, axis=1), x[:, idx])
    z = np.zeros((6, 6))
    z[idx] = v
    np.testing.assert_array_equal(ekf.embed(jnp.asarray(v), idx, 6), z)
    for a, b in ((x, v), (m, w), (x[:, 0], v[:, 0])):
        expected = a.copy()
        expected[idx] = b
        np.testing.assert_array_equal(ekf.put(jnp.asarray(a), idx, jnp.asarray(b)), expected)


def test_second_order_noise_counts_the_linearisation_error():
    """`second_order=True` is a first-order EKF update whose noise is R + 1/2 tr(C P C P) (C the
    residual's Hessian): for c = x0 * x1 - z, C = [[0, 1], [1, 0]], so the term is
    P01^2 + P00 P11 (by hand). Without it, the plain EKF. For phi = 2 asin(r/d) the term
    vanishes as the belief narrows."""
    from aicon_ros.core.regularities import direct

    def product(states, z, params):
        return states[0][0:1] * states[0][1:2] - z

    x = np.array([2.0, 3.0])
    p = np.array([[0.5, 0.1], [0.1, 0.3]])
    r, z = 0.2, 5.0

    def by_hand(noise_var):
        h = np.array([[x[1], x[0]]])
        s = h @ p @ h.T + noise_var
        k = p @ h.T / s
        return x - (k * (x[0] * x[1] - z)).ravel(), (np.eye(2) - k @ h) @ p

    for second, var in ((False, r**2), (True, r**2 + p[0, 1] ** 2 + p[0, 0] * p[1, 1])):
        mean, cov, ok, _, _, _ = ekf.update(jnp.asarray(x), jnp.asarray(p), _idx(2), product,
                                            PARAMS, jnp.asarray([z]), jnp.asarray([r]), True,
                                            0.0, second_order=second)
        want_mean, want_cov = by_hand(var)
        assert bool(ok)
        np.testing.assert_allclose(mean, want_mean, rtol=1e-9)
        np.testing.assert_allclose(cov, want_cov, rtol=1e-9, atol=1e-12)

    obj = jnp.asarray([0.0, 10.0, 0.0, 0.0, 1.0, 0.0])
    for scale, big in ((1.0, True), (1e-6, False)):
        cov6 = scale * jnp.diag(jnp.asarray([0.01, 4.0, 1.0, 1.0, 0.25, 1e-4]))
        extra = ekf._linearisation_noise(direct.visual_angle, obj, cov6, np.arange(6), (6,),
                                         jnp.asarray([0.2]), PARAMS)
        assert (float(extra[0, 0]) > 1e-6) == big
