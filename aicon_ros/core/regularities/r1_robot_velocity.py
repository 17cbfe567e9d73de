"""R1 (constant velocity) for the robot: paper Eq. (4), f^R1(x^robot_t, a_t) = x^robot_t+1.

State [v_x, v_y, omega] in the body frame. Three actuation variants share the estimator:
velocity control (base), acceleration control (E1) and differential drive (E2). A lagged
variant of velocity control and differential drive (not in the paper, whose robot follows its
command at once) models a real robot's velocity servo, e.g. MuJoCo's velocity actuators.
"""

import jax.numpy as jnp

from aicon_ros.core.action import soft_clip, soft_clip_norm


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


def _servo(x, commanded, params, holonomic=True):
    """First-order lag towards the commanded body velocity u, within acceleration limits:
    x' = y + sat(alpha (u - y)), alpha = 1 - exp(-dt / tau) per component, tau =
    ``actuation_lag`` (s). y = R(-omega dt) x is the velocity carried into the turned body
    frame (inertia keeps its world direction); y = x for a differential drive, whose wheels
    hold v_y = 0. sat softly bounds the xy change by ``actuation_accel_max`` dt and the
    yaw-rate change by ``actuation_yaw_accel_max`` dt (a force-limited actuator), soft as the
    look-ahead's action limits are, so the action gradient fades at the bound."""
    dt, knee = params["dt"], params["saturation_knee"]
    carried = _carried(x, dt) if holonomic else x
    step = -jnp.expm1(-dt / params["actuation_lag"]) * (commanded - carried)
    xy = soft_clip_norm(step[:2], params["actuation_accel_max"] * dt, knee)
    w = soft_clip(step[2], params["actuation_yaw_accel_max"] * dt, knee)
    return carried + jnp.concatenate([xy, w[None]])


def _carried(x, dt):
    """What the body velocity becomes without actuation over dt: the world velocity is kept
    (inertia), so in the turning body frame (vx, vy) turns by -omega dt."""
    c, s = jnp.cos(x[2] * dt), jnp.sin(x[2] * dt)
    return jnp.stack([c * x[0] + s * x[1], c * x[1] - s * x[0], x[2]])


def lagged_velocity_control(x, inputs, params):
    """Velocity control through a lagged servo: the commanded body velocity is approached as
    1 - exp(-t/tau) (``_servo``), not held at once."""
    (action,) = inputs
    return _servo(x, action, params)


def lagged_differential_drive(x, inputs, params):
    """Differential drive through a lagged servo: the forward kinematics of the wheel commands
    (``differential_drive``) is the velocity the servo approaches."""
    return _servo(x, differential_drive(x, inputs, params), params, holonomic=False)
