"""E4 restricted field of view (paper Sec. "Systematic Variations", E4, after Mengers et al.
2025, Sec. V): a scalar visibility likelihood p_visible is estimated recursively and weights
the visual interconnections, so that they fall silent while the target is out of view.

Estimator `visibility`, state [p], input: the target's predicted state:

    p' = lambda p + (1 - lambda) s(theta'),   s(theta) = sigmoid((half_fov - |theta|) / w),

a recursive estimate tied to the bearing relative to the FOV (half-angle half_fov, soft edge
w), with memory lambda. The one-to-one constraint c = p - z with z = 1 for a sighting and
z = 0 when the sensor reports none lets p decay while the target goes unseen, wherever the
belief puts it (occlusion, drop-out).

The visual interconnections carry `weighted_by: visibility.p`: their measurement variance is
divided by p (network.py). In the real update a present measurement has p near 1; in the
look-ahead an action that turns the target out of view lowers the predicted p, so the
interconnections promise less information and the distance uncertainty term of the goal
rises: the robot keeps the target in view without a goal term of its own.

A tick without a sighting also tells the bearing: `unseen_bearing` conditions it on "not in
view" (negative information), and the look-ahead counts the weighted interconnections on such
a tick as well, weighted by the predicted p, so an action that brings the target back pays off
(docs/design.md, "E4: a tick without a sighting is information").
"""

import jax
import jax.numpy as jnp

from aicon_ros.core.regularities import affine_in_states


def in_view(theta, params):
    """Soft indicator of |theta| < half_fov (1 inside, 0 outside, width fov_edge)."""
    return jax.nn.sigmoid((params["half_fov"] - jnp.abs(theta)) / params["fov_edge"])


def visibility(x, inputs, params):
    (obj,) = inputs
    lam = params["visibility_memory"]
    return jnp.stack([lam * x[0] + (1.0 - lam) * in_view(obj[0], params)])


@affine_in_states
def sighting(states, z, params):
    """c = p - z, z = 1 when the sensor saw the object this tick, 0 when it did not."""
    (vis,) = states
    return vis[0:1] - z[0:1]


def _piece(mu, sigma, lo, hi, shift):
    """Mass, first and second moment (of theta + shift) of N(mu, sigma^2) on [lo, hi]."""
    a, b = (lo - mu) / sigma, (hi - mu) / sigma
    pa, pb = jnp.exp(-0.5 * a * a), jnp.exp(-0.5 * b * b)
    pa, pb = pa / jnp.sqrt(2.0 * jnp.pi), pb / jnp.sqrt(2.0 * jnp.pi)
    mass = jax.scipy.special.ndtr(b) - jax.scipy.special.ndtr(a)
    # E[x 1{lo<x<hi}] and E[x^2 1{..}] of x ~ N(mu, sigma^2), then shifted by `shift`
    m1 = mu * mass + sigma * (pa - pb)
    m2 = (mu * mu + sigma * sigma) * mass + 2.0 * mu * sigma * (pa - pb) \
        + sigma * sigma * (a * pa - b * pb)
    return mass, m1 + shift * mass, m2 + 2.0 * shift * m1 + shift * shift * mass


def _window_moments(mu, sigma, bounds, weights, p_miss):
    """Mass, mean and variance on one period [bounds[0], bounds[-1]] of the wrapped normal
    WN(mu, sigma^2) times the detection weight (p_miss inside the view, 1 outside), the
    period split at `bounds` into pieces of the given weights (1: unseen, 0: in view)."""
    lo, hi = jnp.asarray(bounds[:-1]), jnp.asarray(bounds[1:])
    w = jnp.where(jnp.asarray(weights) > 0.5, 1.0, p_miss)
    shifts = 2.0 * jnp.pi * jnp.arange(-2.0, 3.0)[:, None]  # images of the line Gaussian
    mass, m1, m2 = _piece(mu, sigma, lo + shifts, hi + shifts, -shifts)
    mass, m1, m2 = (jnp.sum(w * x) for x in (mass, m1, m2))
    safe = jnp.where(mass > 1e-12, mass, 1.0)
    mean = m1 / safe
    return mass, mean, m2 / safe - mean * mean


def unseen_bearing(mu, var, half_fov, p_miss):
    """Negative information of a tick with no sighting: the bearing belief N(mu, var)
    conditioned on "not seen", moment-matched (the PDF-truncation form of a constrained
    Kalman filter, Simon & Simon 2010, with a detection probability 1 - p_miss as in PDA,
    Bar-Shalom & Tse 1975):

        p(theta | unseen) ∝ WN(theta; mu, var) · (p_miss·1[|theta| <= h] + 1[|theta| > h]),

    with WN the belief wrapped onto the circle. A Gaussian stands for it on one period: the
    one centred on the view, [-π, π], or the one centred on the unseen arc, [0, 2π] (mu ≥ 0)
    or [-2π, 0], whichever gives the smaller variance (the period cut where least mass lies).
    Returns (mean, variance) in mu's coordinates. Departure: the variance is not made smaller
    than min(var, w²/3), w = π − h, the variance of a bearing spread evenly over the unseen
    arc: that is the exact posterior of a broad belief after any number of unseen ticks,
    while a Gaussian truncated again each tick would narrow at every tick and count the same
    non-sighting over and over (test_core_regularities.py)."""
    sigma = jnp.sqrt(jnp.maximum(var, 1e-30))
    h = half_fov
    pi = jnp.pi
    view = _window_moments(mu, sigma, [-pi, -h, h, pi], [1, 0, 1], p_miss)
    up = _window_moments(mu, sigma, [0.0, h, 2 * pi - h, 2 * pi], [0, 1, 0], p_miss)
    down = _window_moments(mu, sigma, [-2 * pi, -2 * pi + h, -h, 0.0], [0, 1, 0], p_miss)
    arc = jax.tree.map(lambda a, b: jnp.where(mu >= 0.0, a, b), up, down)
    mass, mean, v = jax.tree.map(lambda a, b: jnp.where(view[2] <= arc[2], a, b), view, arc)
    ok = mass > 1e-12  # no mass anywhere (numerically): leave the belief as it is
    v = jnp.maximum(v, jnp.minimum(var, (pi - h) ** 2 / 3.0))
    return jnp.where(ok, mean, mu), jnp.where(ok, v, var)

