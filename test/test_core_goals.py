"""Goal terms: exact expectations against Monte Carlo under the Gaussian belief."""

import numpy as np

import aicon_ros.core  # noqa: F401 - float64
import jax.numpy as jnp
from aicon_ros.core import Belief, goals


def _belief(mu, sigma):
    return {"obj": Belief(jnp.asarray([0.0, mu]), jnp.diag(jnp.asarray([0.1, sigma]) ** 2))}


def test_squared_error_plus_variance_is_expected_squared_error():
    rng = np.random.default_rng(0)
    b = _belief(12.0, 1.5)
    p = {"ref": 10.0}
    exact = goals.squared_error(b, p, estimator="obj", index=1, reference="ref") + goals.variance(
        b, p, estimator="obj", index=1
    )
    mc = np.mean((rng.normal(12.0, 1.5, 400_000) - 10.0) ** 2)
    np.testing.assert_allclose(exact, mc, rtol=5e-3)


def test_safety_margin_is_exact_and_ignores_distant_obstacles():
    rng = np.random.default_rng(1)
    for mu, sigma in [(2.0, 0.5), (3.0, 1.0), (4.0, 0.3)]:
        exact = float(
            goals.safety_margin(
                _belief(mu, sigma), {"ds": 3.0}, estimator="obj", index=1, reference="ds"
            )
        )
        mc = np.mean(np.maximum(0.0, 3.0 - rng.normal(mu, sigma, 400_000)) ** 2)
        np.testing.assert_allclose(exact, mc, rtol=2e-2, atol=1e-5)
    far = float(
        goals.safety_margin(
            _belief(20.0, 1.0), {"ds": 3.0}, estimator="obj", index=1, reference="ds"
        )
    )
    assert far < 1e-12  # the paper's printed min(0, .)^2 would give ~289 here


def test_out_of_view_probability():
    rng = np.random.default_rng(2)
    b = {"obj": Belief(jnp.asarray([0.6, 10.0]), jnp.diag(jnp.asarray([0.3, 1.0]) ** 2))}
    exact = float(goals.out_of_view(b, {"h": np.pi / 4}, estimator="obj", index=0, reference="h"))
    mc = np.mean(np.abs(rng.normal(0.6, 0.3, 400_000)) > np.pi / 4)
    np.testing.assert_allclose(exact, mc, atol=3e-3)


def test_safety_margin_on_clearance_uses_the_radius_and_its_correlation():
    """With radius_index the term is E[max(0, d_safety - (d - r))^2] under the joint belief."""
    rng = np.random.default_rng(3)
    mean = np.array([0.0, 3.0, 1.5])
    cov = np.array([[0.01, 0.0, 0.0], [0.0, 0.25, 0.1], [0.0, 0.1, 0.09]])  # d, r correlated
    b = {"obj": Belief(jnp.asarray(mean), jnp.asarray(cov))}
    exact = float(goals.safety_margin(b, {"ds": 1.0}, estimator="obj", index=1,
                                      reference="ds", radius_index=2))
    x = rng.multivariate_normal(mean, cov, 400_000)
    mc = np.mean(np.maximum(0.0, 1.0 - (x[:, 1] - x[:, 2])) ** 2)
    np.testing.assert_allclose(exact, mc, rtol=2e-2)
    # A large obstacle whose centre is beyond d_safety still counts; the centre-distance form
    # does not see it.
    centre = float(goals.safety_margin(b, {"ds": 1.0}, estimator="obj", index=1, reference="ds"))
    assert centre < 1e-3 < exact
