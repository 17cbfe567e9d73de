"""R1 + R2 for an object in the robot frame: paper Eq. (5), f^R2(x^target_t; x^robot_t).

State [theta, d, v_x, v_y, r]: bearing, distance, the object's own (world-fixed) velocity
expressed in the body frame, radius. Over dt the robot, holding its body velocity
(v_x, v_y, omega), moves along a circular arc: in the old body frame it is displaced by
dt [s_a v_x - c_a v_y, c_a v_x + s_a v_y], s_a = sin(omega dt)/(omega dt),
c_a = (1 - cos(omega dt))/(omega dt) (the exact SE(2) motion; the straight-line Euler step is
off by ~v omega dt^2 / 2 per step, which a confident filter would absorb as bias). The object
moves by v_object dt. Then the body frame has turned by omega dt, so the relative position and
the object's velocity rotate by -omega dt (REP-103: a left turn decreases a static object's
bearing). The size follows R1 too: over a short interval it changes at a constant rate,
r' = r + r_dot dt (optional sixth state r_dot; without it r is constant, as in the paper's
5-state estimator). The paper's testbed never changes a target's size; ours does (size_grow,
size_shrink), and a size change is otherwise explained only as an approach (R4), see
docs/design.md "Core".

`object_in_robot_frame_tick_mean` (inputs [robot, robot@before]), for a robot whose velocity lags
its command: the arc of the mean of its body velocity before and after the tick, the exact
displacement when the velocity moves linearly over the tick (a lagged servo's first-order
approach, to O(dt^2 / tau)). A robot that follows its command at once holds the new velocity the
whole tick and keeps `object_in_robot_frame`. With the velocity after the tick a lagging robot's
every change counts as if held the whole tick: a distance error of dt (v' - v) / 2 per tick that
precise rate measurements (R3, R4) hide and a camera's noisy rates do not (docs/design.md
"Lagged servo").
"""

import jax.numpy as jnp

from aicon_ros.core import fastmath as fm

# Keeps atan2 and |p| differentiable if a belief ever puts the object at the robot's centre.
_TINY = 1e-12


def arc_factors(turn):
    """sin(turn)/turn and (1 - cos(turn))/turn, smooth through turn = 0 (Taylor below 1e-4)."""
    small = jnp.abs(turn) < 1e-4
    t = jnp.where(small, 1.0, turn)
    inv_t = fm.recip(t)
    s_a = jnp.where(small, 1.0 - turn * turn / 6.0, jnp.sin(t) * inv_t)
    c_a = jnp.where(small, 0.5 * turn, (1.0 - jnp.cos(t)) * inv_t)
    return s_a, c_a


def object_in_robot_frame(x, inputs, params):
    (robot,) = inputs
    dt = params["dt"]
    theta, d, vox, voy, r = x[0], x[1], x[2], x[3], x[4]
    vx, vy, omega = robot[0], robot[1], robot[2]
    s_a, c_a = arc_factors(omega * dt)
    px = d * jnp.cos(theta) + (vox - (s_a * vx - c_a * vy)) * dt
    py = d * jnp.sin(theta) + (voy - (c_a * vx + s_a * vy)) * dt
    c, s = jnp.cos(omega * dt), jnp.sin(omega * dt)
    # Rotation by -omega dt: [[c, s], [-s, c]].
    qx, qy = c * px + s * py, -s * px + c * py
    wx, wy = c * vox + s * voy, -s * vox + c * voy
    dist = fm.sqrt(qx * qx + qy * qy + _TINY)
    if x.shape[0] == 5:
        return jnp.stack([fm.atan2(qy, qx), dist, wx, wy, r])
    r_dot = x[5]
    return jnp.stack([fm.atan2(qy, qx), dist, wx, wy, r + r_dot * dt, r_dot])


def object_in_robot_frame_tick_mean(x, inputs, params):
    """`object_in_robot_frame` with the mean of the robot's velocity after and before the tick
    (module docstring)."""
    after, before = inputs
    return object_in_robot_frame(x, (0.5 * (after + before),), params)
