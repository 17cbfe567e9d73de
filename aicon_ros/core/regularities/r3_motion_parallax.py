"""R3 motion parallax: paper Eq. (6), in REP-103 form (docs/design.md):

    c^R3 = theta_dot + v_lat / d + omega = 0,

with w = v_robot - v_object (body frame) and v_lat = w . e_t, e_t = (-sin theta, cos theta).
The paper writes "- omega" because its yaw is clockwise-positive; the test suite proves "+".
Connects [robot, object]; channel [object/theta_dot].
"""

import jax.numpy as jnp

from aicon_ros.core import fastmath as fm
from aicon_ros.core.regularities.direct import D_MIN


def lateral_velocity(robot, obj):
    theta = obj[0]
    wx, wy = robot[0] - obj[2], robot[1] - obj[3]
    return -jnp.sin(theta) * wx + jnp.cos(theta) * wy


def motion_parallax(states, z, params):
    robot, obj = states
    d = fm.maximum(obj[1], D_MIN)
    return z[0:1] + fm.div(lateral_velocity(robot, obj), d) + robot[2]
