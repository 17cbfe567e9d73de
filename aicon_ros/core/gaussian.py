"""Gaussian beliefs (mean, covariance) and the small numerical helpers they need."""

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp


class Belief(NamedTuple):
    """Gaussian belief of one recursive estimator: mean (n,), covariance (n, n)."""

    mean: jax.Array
    cov: jax.Array


def wrap_angle(angle):
    """Wrap to (-pi, pi]; smooth everywhere (derivative 1), unlike a modulo. A Python float
    (numpy's float64 too) is wrapped on the host by the same formula: no JAX dispatch."""
    if isinstance(angle, float):
        return math.atan2(math.sin(angle), math.cos(angle))
    return _wrap_angle(angle)


@jax.custom_jvp
def _wrap_angle(angle):
    return jnp.arctan2(jnp.sin(angle), jnp.cos(angle))


# The derivative is exactly 1; arctan2's own rule would add a division per use and order.
_wrap_angle.defjvp(lambda primals, tangents: (_wrap_angle(*primals), tangents[0]))


def symmetrize(cov):
    return 0.5 * (cov + cov.T)


def condition_on_marginal(mean, cov, i, m_new, v_new):
    """The joint Gaussian with state i's marginal replaced by N(m_new, v_new), the rest
    conditioned through their regression on it (the others' conditional given x_i kept)."""
    pii = jnp.maximum(cov[i, i], 1e-30)
    g = cov[:, i] / pii
    return mean + g * (m_new - mean[i]), symmetrize(cov + (v_new - pii) * jnp.outer(g, g))


def condition(cov, floor):
    """Symmetrise and add a small diagonal floor so the covariance stays positive definite
    in float64 after many updates that drive some variances towards zero."""
    return symmetrize(cov) + floor * jnp.eye(cov.shape[0], dtype=cov.dtype)


def std(belief: Belief):
    return jnp.sqrt(jnp.clip(jnp.diagonal(belief.cov), 0.0))


def is_healthy(belief: Belief, bound):
    """Finite mean and covariance, strictly positive variances, and |mean|, std below `bound`.
    Beyond the bound (inconsistent data can drive a distance to 1e9 m) float64 can no longer
    keep the covariance positive definite next to variances of 1e-4, so the network resets."""
    var = jnp.diagonal(belief.cov)
    return (
        jnp.all(jnp.isfinite(belief.mean))
        & jnp.all(jnp.isfinite(belief.cov))
        & jnp.all(var > 0.0)
        & jnp.all(jnp.abs(belief.mean) < bound)
        & jnp.all(var < bound * bound)
    )
