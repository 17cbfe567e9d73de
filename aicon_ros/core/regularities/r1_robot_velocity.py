"""R1 (constant velocity) for the robot: paper Eq. (4), f^R1(x^robot_t, a_t) = x^robot_t+1.

State [v_x, v_y, omega] in the body frame. Three actuation variants share the estimator:
velocity control (base), acceleration control (E1) and differential drive (E2).
"""

import jax.numpy as jnp

from aicon_ros.core.action import soft_clip


def velocity_control(x, inputs, params):
    """The commanded body velocity is held over the step (process noise covers tracking error)."""
    (action,) = inputs
    return action


def acceleration_control(x, inputs, params):
    """E1: action [a_x, a_y, alpha] integrated over dt under constant acceleration."""
    (action,) = inputs
    return x + action * params["dt"]


def differential_drive(x, inputs, params):
    """E2: action [v_left, v_right] (wheel contact speeds) through forward kinematics:
    v_x = (v_l + v_r)/2, v_y = 0, omega = (v_r - v_l)/b with b the wheel separation.

    The yaw rate saturates at omega_max (softly, as in the look-ahead): the wheel limits alone
    allow (v_r - v_l)/b = 32 rad/s, which the robot does not do; without this the belief is
    told a yaw rate 10x the real one and the distance estimate breaks."""
    (action,) = inputs
    v_left, v_right = action[0], action[1]
    b = params["wheel_separation"]
    omega = soft_clip((v_right - v_left) / b, params["omega_max"], params["saturation_knee"])
    return jnp.stack([0.5 * (v_left + v_right), 0.0 * v_left, omega])
