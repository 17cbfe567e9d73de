"""R1 + R2 for an object in the robot frame: paper Eq. (4), f^R2(x^target_t; x^robot_t).

State [theta, d, v_x, v_y, r]: bearing, distance, the object's own (world-fixed) velocity
expressed in the body frame, radius. Relative position p = d (cos theta, sin theta) moves by
(v_object - v_robot) dt; then the body frame turns by omega dt, so p and the object's velocity
rotate by -omega dt (REP-103: a left turn decreases a static object's bearing). r is constant.
"""

import jax.numpy as jnp

# Keeps atan2 and |p| differentiable if a belief ever puts the object at the robot's centre.
_TINY = 1e-12


def object_in_robot_frame(x, inputs, params):
    (robot,) = inputs
    dt = params["dt"]
    theta, d, vox, voy, r = x[0], x[1], x[2], x[3], x[4]
    vx, vy, omega = robot[0], robot[1], robot[2]
    px = d * jnp.cos(theta) + (vox - vx) * dt
    py = d * jnp.sin(theta) + (voy - vy) * dt
    c, s = jnp.cos(omega * dt), jnp.sin(omega * dt)
    # Rotation by -omega dt: [[c, s], [-s, c]].
    qx, qy = c * px + s * py, -s * px + c * py
    wx, wy = c * vox + s * voy, -s * vox + c * voy
    dist = jnp.sqrt(qx * qx + qy * qy + _TINY)
    return jnp.stack([jnp.arctan2(qy, qx), dist, wx, wy, r])
