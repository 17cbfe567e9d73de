"""Gradient-descent action (paper Eq. (3)) with a leak and limits.

    a_t = project(lambda * a_{t-1} - k * grad_a g(a_{t-1}))

Limits are groups of action components: a group of several components has a norm bound
(xy speed), a single component an absolute bound (yaw rate). `project` is the hard limit applied
to the issued command; `soft_saturate` is a smooth stand-in used where the action enters the
look-ahead, so the gradient fades as a command approaches its limit instead of jumping.
"""

import jax.numpy as jnp

from aicon_ros.core import fastmath as fm
from aicon_ros.core.ekf import put, take

_EPS = 1e-12


def _soft_magnitude(n, limit, knee):
    """Identity up to knee*limit, then a tanh approach to limit (C1 at the knee)."""
    start = knee * limit
    span = fm.maximum((1.0 - knee) * limit, _EPS)
    over = fm.maximum(n - start, 0.0)
    return jnp.where(n > start, start + span * jnp.tanh(over * fm.recip(span)), n)


def soft_clip(x, limit, knee):
    """Scalar soft limit, identity (derivative 1, also at 0) below knee*limit."""
    outside = jnp.abs(x) > knee * limit
    return jnp.where(outside, jnp.sign(x) * _soft_magnitude(jnp.abs(x), limit, knee), x)


def soft_clip_norm(v, limit, knee):
    """Vector soft limit on the norm, identity below knee*limit (direction kept)."""
    n = fm.sqrt(jnp.sum(v * v) + _EPS)
    return v * (_soft_magnitude(n, limit, knee) * fm.recip(n))


def soft_saturate(action, limits, params):
    out = action
    knee = params["saturation_knee"]
    for indices, param_name in limits:
        limit = params[param_name]
        part = take(action, indices)
        n = fm.sqrt(jnp.sum(part * part) + _EPS)
        scale = _soft_magnitude(n, limit, knee) * fm.recip(n)
        out = put(out, indices, part * scale)
    return out


def project(action, limits, params):
    out = jnp.where(jnp.isfinite(action), action, 0.0)
    for indices, param_name in limits:
        limit = params[param_name]
        part = take(out, indices)
        n = jnp.sqrt(jnp.sum(part * part))
        scale = jnp.minimum(1.0, limit / jnp.maximum(n, _EPS))
        out = put(out, indices, part * scale)
    return out


def leaky_gradient_step(previous, grad, limits, params):
    """Returns (new action, gradient-was-finite flag); a non-finite gradient is ignored."""
    ok = jnp.all(jnp.isfinite(grad))
    grad = jnp.where(ok, grad, 0.0)
    raw = params["leak"] * previous - params["gain"] * grad
    return project(raw, limits, params), ok
