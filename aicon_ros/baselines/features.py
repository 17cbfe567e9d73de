"""Observation and action of the learned baselines, shared by the gymnasium environment
(training) and the JAX policies (batched evaluation), so both see exactly the same numbers.

Observation = what AICON receives, scaled to O(1) (fixed constants, part of the policy's
definition; no running normalisation): robot velocity [vx, vy, wz], bearing theta, visual angle
phi, their rates theta_dot, phi_dot, and the desired distance d*. Non-finite channels read 0 and
every entry is clipped to +-OBS_CLIP.

Action = a in [-1, 1]^3, the velocity command scaled to the limits: [vx, vy] = v_max * a[:2]
(xy norm then clipped to v_max, as the world does), wz = omega_max * a[2].
"""

import jax.numpy as jnp
import numpy as np

OBS_LABELS = ("vx", "vy", "wz", "theta", "phi", "theta_dot", "phi_dot", "d_star")
# 1 / typical magnitude: speed limit 8 m/s, yaw-rate limit 3 rad/s, bearing pi, phi ~0.2 rad at
# d* = 10 m with the 1 m target, rates ~1 rad/s and ~0.2 rad/s, d* 10 m.
OBS_SCALE = np.array([1 / 8, 1 / 8, 1 / 3, 1 / np.pi, 5.0, 1.0, 5.0, 1 / 10])
OBS_CLIP = 10.0
OBS_DIM, ACTION_DIM = len(OBS_LABELS), 3
CHANNELS = ("target/theta", "target/phi", "target/theta_dot", "target/phi_dot")


def observation(meas, d_star):
    """(OBS_DIM,) float64 observation from a world measurement dict (masked channels hold their
    last value in the world, so the mask is not needed)."""
    raw = jnp.concatenate([jnp.ravel(jnp.asarray(meas["vel"], dtype=jnp.float64))]
                          + [jnp.ravel(jnp.asarray(meas[c], dtype=jnp.float64)) for c in CHANNELS]
                          + [jnp.ravel(jnp.asarray(d_star, dtype=jnp.float64))])
    raw = jnp.where(jnp.isfinite(raw), raw, 0.0)
    return jnp.clip(raw * OBS_SCALE, -OBS_CLIP, OBS_CLIP)


def command(action, v_max, omega_max):
    """Policy output -> velocity command [vx, vy, wz] within the limits."""
    a = jnp.clip(jnp.asarray(action, dtype=jnp.float64), -1.0, 1.0)
    a = jnp.where(jnp.isfinite(a), a, 0.0)
    v = v_max * a[:2]
    norm = jnp.sqrt(jnp.sum(v**2))
    v = v * jnp.minimum(1.0, v_max / jnp.maximum(norm, 1e-12))
    return jnp.concatenate([v, omega_max * a[2:3]])


def reward(d, d_star):
    """Dense reward from the goal: -(d - d*)^2, divided by d*^2 so that it is O(1) (same optimum;
    PPO's value function learns better on that scale)."""
    return -(((d - d_star) / d_star) ** 2)
