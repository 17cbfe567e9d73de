"""E5 camera-like measurements (paper Sec. "Systematic Variations", E5): a camera reports the
image bearings of an object's right and left edges, theta -/+ phi/2, and their rates, which
couples bearing and size. The one-to-one constraint replaces theta and phi; the combined
interconnection joins R3 (Eq. 6) and R4 (Eq. 7) in one constraint over both edge rates:

    c = z_edges_dot - [theta_dot - phi_dot/2, theta_dot + phi_dot/2],
    theta_dot = -v_lat/d - omega,  phi_dot = 2 eta / sqrt(1 - eta^2) * v_lon / d.

Channels object/edges, object/edges_dot (2,), order [right, left] (docs/design.md).
"""

import jax.numpy as jnp

from aicon_ros.core import fastmath as fm
from aicon_ros.core.gaussian import wrap_angle
from aicon_ros.core.regularities.direct import D_MIN, size_ratio
from aicon_ros.core.regularities.r3_motion_parallax import lateral_velocity
from aicon_ros.core.regularities.r4_visual_divergence import (
    divergence_gain,
    growth_rate,
    longitudinal_velocity,
)


def edges(states, z, params):
    """[theta - phi/2, theta + phi/2] - z, innovations wrapped."""
    (obj,) = states
    half = fm.arcsin(size_ratio(obj))
    return wrap_angle(jnp.stack([obj[0] - half, obj[0] + half]) - z[0:2])


def parallax_and_divergence(states, z, params):
    robot, obj = states
    d = fm.maximum(obj[1], D_MIN)
    theta_dot = -lateral_velocity(robot, obj) / d - robot[2]
    phi_dot = divergence_gain(obj) * longitudinal_velocity(robot, obj) + growth_rate(obj)
    return z[0:2] - jnp.stack([theta_dot - 0.5 * phi_dot, theta_dot + 0.5 * phi_dot])
