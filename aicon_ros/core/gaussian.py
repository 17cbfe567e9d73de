"""Gaussian beliefs (mean, covariance) and the small numerical helpers they need."""

from typing import NamedTuple

import jax
import jax.numpy as jnp


class Belief(NamedTuple):
    """Gaussian belief of one recursive estimator: mean (n,), covariance (n, n)."""

    mean: jax.Array
    cov: jax.Array


def wrap_angle(angle):
    """Wrap to (-pi, pi]; smooth everywhere (derivative 1), unlike a modulo."""
    return jnp.arctan2(jnp.sin(angle), jnp.cos(angle))


def symmetrize(cov):
    return 0.5 * (cov + cov.T)


def condition(cov, floor):
    """Symmetrise and add a small diagonal floor so the covariance stays positive definite
    in float64 after many Joseph-form updates that drive some variances towards zero."""
    return symmetrize(cov) + floor * jnp.eye(cov.shape[0], dtype=cov.dtype)


def std(belief: Belief):
    return jnp.sqrt(jnp.clip(jnp.diagonal(belief.cov), 0.0))


def is_healthy(belief: Belief):
    """Finite mean and covariance with strictly positive variances."""
    return (
        jnp.all(jnp.isfinite(belief.mean))
        & jnp.all(jnp.isfinite(belief.cov))
        & jnp.all(jnp.diagonal(belief.cov) > 0.0)
    )
