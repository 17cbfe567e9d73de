"""Goal terms: functions of beliefs (dict name -> Belief) and params. Expectations are exact:
E[(d - d*)^2] = (mu_d - d*)^2 + sigma_d^2 (paper Eq. (8)) is the sum of `squared_error` and
`variance`; `std` is the thesis's sigma_d term. Each term is multiplied by its weight param.
"""

import jax.numpy as jnp
from jax.scipy.special import ndtr


def squared_error(beliefs, params, *, estimator, index, reference):
    """(mu - ref)^2, ref a params entry (e.g. d_desired)."""
    return (beliefs[estimator].mean[index] - params[reference]) ** 2


def variance(beliefs, params, *, estimator, index):
    return beliefs[estimator].cov[index, index]


def std(beliefs, params, *, estimator, index):
    return jnp.sqrt(jnp.maximum(beliefs[estimator].cov[index, index], 1e-30))


def safety_margin(beliefs, params, *, estimator, index, reference):
    """E6: E[max(0, d_safety - d)^2] under N(mu, sigma^2), exact (truncated second moment).

    The paper prints min(0, d_safety - d)^2, which would penalise being *far*; its text says
    the term enforces a margin "without affecting distant obstacles", so we implement that."""
    mu = beliefs[estimator].mean[index]
    sigma = jnp.sqrt(jnp.maximum(beliefs[estimator].cov[index, index], 1e-30))
    m = params[reference] - mu  # u = d_safety - d ~ N(m, sigma^2); E[max(0,u)^2]
    alpha = m / sigma
    pdf = jnp.exp(-0.5 * alpha * alpha) / jnp.sqrt(2.0 * jnp.pi)
    return (m * m + sigma * sigma) * ndtr(alpha) + m * sigma * pdf


def visibility_probability(mean, var, half_fov):
    """P(|theta| < half_fov) for theta ~ N(mean, var) (mean in (-pi, pi], no wrap mass)."""
    sigma = jnp.sqrt(jnp.maximum(var, 1e-30))
    return ndtr((half_fov - mean) / sigma) - ndtr((-half_fov - mean) / sigma)


def out_of_view(beliefs, params, *, estimator, index, reference):
    """E4: 1 - p_visible, the probability under the belief that the object's bearing lies
    outside the field of view (reference: the half-angle param)."""
    b = beliefs[estimator]
    return 1.0 - visibility_probability(b.mean[index], b.cov[index, index], params[reference])
