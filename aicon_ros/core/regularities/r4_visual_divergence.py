"""R4 visual divergence: paper Eq. (7),

    c^R4 = phi_dot - 2 eta / sqrt(1 - eta^2) * v_lon / d = 0,  eta = r / d,

with v_lon = w . e_r, w = v_robot - v_object, e_r = (cos theta, sin theta); v_lon > 0 when the
robot closes in, so the object grows. Connects [robot, object]; channel [object/phi_dot].

With the object's size rate r_dot in its state (sixth entry, r2_target_frame), the exact
derivative of phi = 2 asin(r/d) is used:

    c^R4 = phi_dot - 2 / sqrt(1 - eta^2) * (r_dot + eta v_lon) / d = 0,

which is the paper's Eq. (7) when r_dot = 0.
"""

import jax.numpy as jnp

from aicon_ros.core import fastmath as fm

from aicon_ros.core.regularities.direct import D_MIN, size_ratio


def longitudinal_velocity(robot, obj):
    theta = obj[0]
    wx, wy = robot[0] - obj[2], robot[1] - obj[3]
    return jnp.cos(theta) * wx + jnp.sin(theta) * wy


def divergence_gain(obj):
    """d phi_dot / d v_lon = 2 eta / (sqrt(1 - eta^2) d)."""
    eta = size_ratio(obj)
    return 2.0 * eta * fm.recip(fm.sqrt(1.0 - eta * eta) * fm.maximum(obj[1], D_MIN))


def growth_rate(obj):
    """phi_dot caused by the object's own size change: 2 r_dot / (sqrt(1 - eta^2) d)."""
    if obj.shape[0] < 6:
        return 0.0
    eta = size_ratio(obj)
    return 2.0 * obj[5] * fm.recip(fm.sqrt(1.0 - eta * eta) * fm.maximum(obj[1], D_MIN))


def visual_divergence(states, z, params):
    robot, obj = states
    return z[0:1] - divergence_gain(obj) * longitudinal_velocity(robot, obj) - growth_rate(obj)
