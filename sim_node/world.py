"""The paper's 2-D testbed world as pure JAX functions (no rclpy).

API
---
``params = default_params(actuation="velocity", n_obstacles=0)``
    A :class:`WorldParams` with the defaults below; change fields with ``params._replace`` or
    load a scenario file with :func:`sim_node.scenario.load_scenario`.
``state = init_world(key, params)``
    Draws the start (bearing, yaw offset, target heading) from ``key``; the state carries its own
    key from then on, so a run is fixed by the seed.
``meas, mask = observe(state, params, key=None)``
    The measurements at the current time, so the first one exists before the first command.
    Without ``key`` a key derived from ``state.key`` is used (deterministic).
``state, meas, mask = world_step(state, command, params)``
    One tick: (1) actuation — the command acts for ``dt``; (2) target, obstacles, disturbances move;
    (3) observe at the new time. ``command`` is ``[vx, vy, wz]`` (velocity), ``[ax, ay, alpha]``
    (acceleration, E1) or ``[v_left, v_right]`` (diffdrive, E2), robot body frame. A non-finite
    command stops the robot (velocity set to zero in every mode): the safe reaction to bad input.
``truth(state) -> dict``
    Ground truth for analysis: robot pose and velocities, target/obstacle positions, velocities,
    radii, true distance, bearing, visual angle, visibility ignored, collision flags.

Everything is jit/vmap-able: ``jax.vmap(init_world, (0, None))(keys, params)``,
``jax.vmap(world_step, (0, 0, None))``, and world + controller inside one ``lax.scan``.
The only static part of the parameters is ``params.static`` (actuation mode), hashed by jit;
every number is an array leaf, so changing a value never retraces. Array shapes (number of
obstacles, padded schedule rows) are fixed per scenario.

Measurements (``meas``/``mask`` dicts, same keys, masks are scalar bools, True = valid now):
channel names and conventions are those of docs/design.md: ``vel`` (3,), ``target/theta``,
``target/phi``, ``target/theta_dot``, ``target/phi_dot`` (), ``target/vel`` (2,, E3),
``target/edges``, ``target/edges_dot`` (2,, E5; order right, left), ``target/visible`` (1 when a
visual or camera measurement came this tick, else 0; E4), and for each obstacle ``i``
the same visual and edge channels under ``obstacle{i}/``. All channels always exist; a disabled
sensor only masks its channels, so one model configuration never retraces across scenarios.
A masked channel holds its last value (update rate < control rate, drop-outs, out of FOV).

Defaults (paper silent → thesis simulator, the project notes on the method, or our choice):
dt 0.05 s; speed 8 m/s (xy norm); yaw rate 3 rad/s; start 20 m from the target at a uniformly
random bearing, robot facing the target (yaw offset 0, our choice: with a restricted FOV the
target must be visible at the start); target radius 1 m at the origin, stationary; visual noise
0.02 rad on θ and 2 % relative on φ, θ̇, φ̇ (thesis); velocity sensor 0.01 abs (our choice);
360° field of view; acceleration limits 8 m/s², 6 rad/s² (ours); wheel separation 0.5 m (ours).

Noise model of every sensor component ``x``: ``x + bias(t) + scale(t)·sqrt(abs² + (rel·|x|)²)·n``
with ``n ~ N(0, 1)``; ``scale(t)`` is the product of the active noise windows, ``bias(t)`` the
constant bias plus the active bias windows. Time windows are half open ``[t0, t1)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import jax
import jax.numpy as jnp

from aicon_ros.core.gaussian import wrap_angle

jax.config.update("jax_enable_x64", True)

ACTUATIONS = ("velocity", "acceleration", "diffdrive")
COMMAND_DIM = {"velocity": 3, "acceleration": 3, "diffdrive": 2}
# Target segment velocity frames.
FRAME_WORLD, FRAME_LINE_OF_SIGHT, FRAME_ROBOT_HEADING = 0, 1, 2
KICK_ROBOT, KICK_TARGET = 0, 1
VISUAL_CHANNELS = ("theta", "phi", "theta_dot", "phi_dot")
EDGE_CHANNELS = ("edges", "edges_dot")
VAR_SUFFIX = ":var"  # key suffix of a channel's reported noise variance (as the core reads it)
PAD_ROWS = 8  # schedules are padded to at least this many rows: scenarios share compiled loops
_EPS = 1e-12


@dataclass(frozen=True)
class WorldStatic:
    """Configuration that changes code paths or shapes (hashed by jit)."""

    actuation: str = "velocity"

    def __post_init__(self):
        if self.actuation not in ACTUATIONS:
            raise ValueError(f"actuation must be one of {ACTUATIONS}, got {self.actuation!r}")


jax.tree_util.register_static(WorldStatic)


class SensorParams(NamedTuple):
    """One sensor; ``C`` components (vel 3, visual 4, camera 4, target velocity 2)."""

    enabled: jax.Array  # () bool
    abs_std: jax.Array  # (C,)
    rel_std: jax.Array  # (C,) fraction of |true value|
    bias: jax.Array  # (C,) constant additive bias
    dropout_rate: jax.Array  # () probability per update (per object for visual sensors)
    dropout_windows: jax.Array  # (K, 2) [t0, t1): no measurement
    rate: jax.Array  # () Hz; 0 = every step
    noise_windows: jax.Array  # (K, 3) [t0, t1, scale]: std multiplied by scale
    bias_windows: jax.Array  # (K, 2 + C) [t0, t1, bias...]: added bias


class RobotParams(NamedTuple):
    speed_limit: jax.Array  # m/s, norm of (vx, vy)
    yaw_rate_limit: jax.Array  # rad/s
    accel_limit: jax.Array  # m/s², norm of (ax, ay): E1's command limit, a lagged servo's too
    yaw_accel_limit: jax.Array  # rad/s², likewise
    wheel_separation: jax.Array  # m, E2
    wheel_speed_limit: jax.Array  # m/s per wheel, E2
    radius: jax.Array  # m, for collisions
    act_abs_std: jax.Array  # (3,) actuation noise on the command components (E2 uses 2)
    act_rel_std: jax.Array  # (3,)
    # (3,) s, first-order time constants of the velocity servo per body component [vx, vy, wz]
    # (velocity and diffdrive actuation): the body velocity approaches the command as
    # 1 - exp(-t/lag), its change within the acceleration limits (a velocity actuator's force
    # limit). All 0: the command at once, unbounded; a 0 beside a lagged component closes its
    # gap in one step, still within the acceleration limits.
    actuation_lag: jax.Array


class StartParams(NamedTuple):
    distance: jax.Array  # m from the target centre (the smallest, with distance_max)
    distance_max: jax.Array  # m; above `distance`: uniform in [distance, distance_max] per run
    bearing: jax.Array  # rad, world direction target → robot; NaN = uniform random
    yaw_offset: jax.Array  # rad, added to the yaw that faces the target
    yaw_offset_range: jax.Array  # rad, plus uniform random in [-range, range]
    velocity: jax.Array  # (3,) initial body velocity


class TargetParams(NamedTuple):
    position: jax.Array  # (2,) world, at t = 0
    size_times: jax.Array  # (S,) increasing; radius is piecewise linear in time
    size_values: jax.Array  # (S,) m
    seg_times: jax.Array  # (M,) start times of velocity segments, increasing, padded with inf
    seg_vel: jax.Array  # (M, 2) m/s in the segment's frame
    seg_frame: jax.Array  # (M,) int: FRAME_WORLD, FRAME_LINE_OF_SIGHT, FRAME_ROBOT_HEADING
    random_heading: jax.Array  # () bool: rotate world-frame segments by a random angle per run
    osc_amplitude: jax.Array  # rad, heading oscillation added to the segment direction
    osc_frequency: jax.Array  # Hz
    osc_phase: jax.Array  # rad


class ObstacleParams(NamedTuple):
    position: jax.Array  # (N, 2)
    radius: jax.Array  # (N,)
    velocity: jax.Array  # (N, 2) world, constant
    start_frame: jax.Array  # (N,) bool: position given in the start frame (origin target,
    #                          x towards the robot's start) instead of the world frame


class DisturbanceParams(NamedTuple):
    drift_windows: jax.Array  # (K, 4) [t0, t1, vx, vy]: world velocity added to the robot
    drift_seen_by_vel_sensor: jax.Array  # () bool
    kicks: jax.Array  # (K, 5) [t, dx, dy, dyaw, who]: displacement at t (who: 0 robot, 1 target)


class WorldParams(NamedTuple):
    static: WorldStatic
    dt: jax.Array
    fov: jax.Array  # rad, full opening angle of the visual and camera sensors (2π = 360°)
    robot: RobotParams
    start: StartParams
    target: TargetParams
    obstacles: ObstacleParams
    vel_sensor: SensorParams
    visual_sensor: SensorParams  # θ, φ, θ̇, φ̇ of every object
    camera_sensor: SensorParams  # E5: right, left edge, their rates, every object
    target_vel_sensor: SensorParams  # E3
    disturbances: DisturbanceParams


class WorldState(NamedTuple):
    key: jax.Array
    step: jax.Array  # int
    t: jax.Array  # s
    pose: jax.Array  # (3,) x, y, yaw in world
    vel: jax.Array  # (3,) actuated body velocity vx, vy, wz (without drift)
    drift: jax.Array  # (2,) world drift velocity acting now
    target_pos: jax.Array  # (2,)
    target_vel: jax.Array  # (2,) world
    target_radius: jax.Array
    target_radius_rate: jax.Array
    target_rotation: jax.Array  # random heading of world-frame segments
    obstacle_pos: jax.Array  # (N, 2)
    obstacle_vel: jax.Array  # (N, 2)
    obstacle_radius: jax.Array  # (N,)
    collided: jax.Array  # (1 + N,) bool, target first, now
    ever_collided: jax.Array  # (1 + N,) bool, since the start
    held: dict  # last reported measurements (masked channels repeat them)


# ----------------------------------------------------------------------------- helpers


def _f(x):
    return jnp.asarray(x, dtype=jnp.float64)


def _windows(rows, width):
    """Pad a list of rows to at least PAD_ROWS rows of never-active windows (t0 = t1 = inf)."""
    rows = [list(map(float, r)) for r in rows]
    n = max(PAD_ROWS, len(rows))
    pad = [[jnp.inf, jnp.inf] + [0.0] * (width - 2)] * (n - len(rows))
    return _f(rows + pad).reshape(n, width)


def _pad_profile(times, values):
    """Pad a piecewise-linear profile to PAD_ROWS points by holding the last value (times far
    beyond any episode keep the abscissae increasing, as jnp.interp requires)."""
    times, values = list(map(float, times)), list(map(float, values))
    extra = max(PAD_ROWS, len(times)) - len(times)
    times += [times[-1] + 1e9 * (i + 1) for i in range(extra)]
    values += [values[-1]] * extra
    return _f(times), _f(values)


def _rot(a):
    c, s = jnp.cos(a), jnp.sin(a)
    return jnp.array([[c, -s], [s, c]])


def _active(windows, t):
    return (t >= windows[:, 0]) & (t < windows[:, 1])


def default_sensor(n, abs_std=0.0, rel_std=0.0, enabled=True):
    return SensorParams(
        enabled=jnp.asarray(enabled),
        abs_std=jnp.broadcast_to(_f(abs_std), (n,)),
        rel_std=jnp.broadcast_to(_f(rel_std), (n,)),
        bias=jnp.zeros(n),
        dropout_rate=_f(0.0),
        dropout_windows=_windows([], 2),
        rate=_f(0.0),
        noise_windows=_windows([], 3),
        bias_windows=_windows([], 2 + n),
    )


def default_params(actuation="velocity", n_obstacles=0):
    """Thesis defaults (module docstring); ``n_obstacles`` zero-sized obstacles at the origin."""
    n = int(n_obstacles)
    return WorldParams(
        static=WorldStatic(actuation),
        dt=_f(0.05),
        fov=_f(2.0 * jnp.pi),
        robot=RobotParams(
            speed_limit=_f(8.0),
            yaw_rate_limit=_f(3.0),
            accel_limit=_f(8.0),
            yaw_accel_limit=_f(6.0),
            wheel_separation=_f(0.5),
            wheel_speed_limit=_f(8.0),
            radius=_f(0.3),
            act_abs_std=jnp.zeros(3),
            act_rel_std=jnp.zeros(3),
            actuation_lag=jnp.zeros(3),
        ),
        start=StartParams(
            distance=_f(20.0),
            distance_max=_f(20.0),
            bearing=_f(jnp.nan),
            yaw_offset=_f(0.0),
            yaw_offset_range=_f(0.0),
            velocity=jnp.zeros(3),
        ),
        target=TargetParams(
            position=jnp.zeros(2),
            size_times=_pad_profile([0.0], [1.0])[0],
            size_values=_pad_profile([0.0], [1.0])[1],
            seg_times=_f([0.0] + [jnp.inf] * (PAD_ROWS - 1)),  # one resting segment, padded
            seg_vel=jnp.zeros((PAD_ROWS, 2)),
            seg_frame=jnp.zeros(PAD_ROWS, dtype=jnp.int32),
            random_heading=jnp.asarray(False),
            osc_amplitude=_f(0.0),
            osc_frequency=_f(0.0),
            osc_phase=_f(0.0),
        ),
        obstacles=ObstacleParams(
            position=jnp.zeros((n, 2)),
            radius=jnp.ones(n),
            velocity=jnp.zeros((n, 2)),
            start_frame=jnp.zeros(n, dtype=bool),
        ),
        vel_sensor=default_sensor(3, abs_std=0.01),
        visual_sensor=default_sensor(4, abs_std=[0.02, 0.0, 0.0, 0.0],
                                     rel_std=[0.0, 0.02, 0.02, 0.02]),
        camera_sensor=default_sensor(4, abs_std=[0.02, 0.02, 0.0, 0.0],
                                     rel_std=[0.0, 0.0, 0.02, 0.02],
                                     enabled=False),
        target_vel_sensor=default_sensor(2, abs_std=0.05, enabled=False),
        disturbances=DisturbanceParams(
            drift_windows=_windows([], 4),
            drift_seen_by_vel_sensor=jnp.asarray(False),
            kicks=_windows([], 5),
        ),
    )


def channel_names(n_obstacles):
    """All measurement channel keys, in a fixed order."""
    names = ["vel"]
    for obj in ["target"] + [f"obstacle{i}" for i in range(n_obstacles)]:
        names += [f"{obj}/{c}" for c in VISUAL_CHANNELS]
        if obj == "target":
            names.append("target/vel")
        names += [f"{obj}/{c}" for c in EDGE_CHANNELS]
        names.append(f"{obj}/visible")
    return names


def n_obstacles(params):
    return params.obstacles.radius.shape[0]


# ----------------------------------------------------------------------------- target motion


def target_radius(t, tp):
    """Radius and its time derivative from the piecewise-linear size profile."""
    ts, vs = tp.size_times, tp.size_values
    r = jnp.interp(t, ts, vs)
    if ts.shape[0] < 2:
        return r, jnp.zeros_like(r)
    dts = jnp.diff(ts)
    slopes = jnp.diff(vs) / jnp.where(dts > 0, dts, 1.0)
    inside = (t >= ts[:-1]) & (t < ts[1:])
    return r, jnp.sum(jnp.where(inside, slopes, 0.0))


def target_velocity(t, pose, target_pos, tp, rotation):
    """World velocity of the target at time t (constant over the following step)."""
    idx = jnp.sum(tp.seg_times <= t) - 1
    started = idx >= 0
    i = jnp.clip(idx, 0, tp.seg_times.shape[0] - 1)
    v = jnp.where(started, tp.seg_vel[i], 0.0)
    frame = tp.seg_frame[i]
    rel = target_pos - pose[:2]
    los = jnp.arctan2(rel[1], rel[0])  # direction robot → target
    world_rot = jnp.where(tp.random_heading, rotation, 0.0)
    ang = jnp.select([frame == FRAME_LINE_OF_SIGHT, frame == FRAME_ROBOT_HEADING], [los, pose[2]],
                     world_rot)
    osc = tp.osc_amplitude * jnp.sin(2.0 * jnp.pi * tp.osc_frequency * t + tp.osc_phase)
    return _rot(ang + osc) @ v


def drift_velocity(t, dp):
    on = _active(dp.drift_windows, t)
    return jnp.sum(jnp.where(on[:, None], dp.drift_windows[:, 2:4], 0.0), axis=0)


# ----------------------------------------------------------------------------- actuation


def _clip_norm(v, limit):
    n = jnp.sqrt(jnp.sum(v**2) + _EPS)
    return v * jnp.minimum(1.0, limit / n)


def _integrate_pose(pose, v_body, dt):
    """Exact SE(2) integration of a body velocity held constant for dt (an arc)."""
    vx, vy, w = v_body
    th = w * dt
    small = jnp.abs(th) < 1e-6
    th_s = jnp.where(small, 1.0, th)
    a = jnp.where(small, 1.0 - th**2 / 6.0, jnp.sin(th_s) / th_s)  # sin(th)/th
    b = jnp.where(small, th / 2.0, (1.0 - jnp.cos(th_s)) / th_s)  # (1 - cos th)/th
    local = jnp.array([a * vx - b * vy, b * vx + a * vy]) * dt
    xy = pose[:2] + _rot(pose[2]) @ local
    return jnp.array([xy[0], xy[1], wrap_angle(pose[2] + th)])


def _servo(vel, commanded, mean, rp, dt, holonomic):
    """A velocity servo with first-order lags tau = ``actuation_lag`` (per body component): the
    body velocity moves towards the commanded one by (1 - exp(-dt/tau)) of the gap per step
    (holonomic: from the velocity carried into the turned body frame, R(-omega dt) v, as inertia
    keeps its world direction; a differential drive's wheels hold v_y = 0),
    the change bounded by the acceleration limits times dt (a force-limited velocity actuator,
    as MuJoCo's). The pose integrates the mean of the old and new velocity. All tau = 0: the
    command at once, unbounded (the paper's robot)."""
    lagged = rp.actuation_lag > 0.0
    alpha = jnp.where(lagged, -jnp.expm1(-dt / jnp.where(lagged, rp.actuation_lag, 1.0)), 1.0)
    carried = vel
    if holonomic:  # inertia keeps the world velocity: in the turned body frame it turns by -w dt
        c, s = jnp.cos(vel[2] * dt), jnp.sin(vel[2] * dt)
        carried = jnp.stack([c * vel[0] + s * vel[1], c * vel[1] - s * vel[0], vel[2]])
    step = alpha * (commanded - carried)
    step = jnp.concatenate([_clip_norm(step[:2], rp.accel_limit * dt),
                            jnp.clip(step[2:], -rp.yaw_accel_limit * dt,
                                     rp.yaw_accel_limit * dt)])
    new = carried + step
    any_lag = jnp.any(lagged)
    return (jnp.where(any_lag, new, commanded),
            jnp.where(any_lag, 0.5 * (vel + new), mean))


def actuate(vel, command, params, key):
    """New body velocity and the body velocity to integrate the pose with over this step."""
    mode = params.static.actuation
    rp = params.robot
    finite = jnp.all(jnp.isfinite(command))
    cmd = jnp.where(finite, command, 0.0)
    n = cmd.shape[0]
    if mode == "velocity":
        cmd = jnp.concatenate([_clip_norm(cmd[:2], rp.speed_limit),
                               jnp.clip(cmd[2:], -rp.yaw_rate_limit, rp.yaw_rate_limit)])
    elif mode == "acceleration":
        cmd = jnp.concatenate([_clip_norm(cmd[:2], rp.accel_limit),
                               jnp.clip(cmd[2:], -rp.yaw_accel_limit, rp.yaw_accel_limit)])
    else:
        cmd = jnp.clip(cmd, -rp.wheel_speed_limit, rp.wheel_speed_limit)
    std = jnp.sqrt(rp.act_abs_std[:n] ** 2 + (rp.act_rel_std[:n] * cmd) ** 2)
    cmd = cmd + std * jax.random.normal(key, (n,))
    if mode == "velocity":
        new = cmd
        mean = new
    elif mode == "acceleration":
        new = vel + cmd * params.dt
        new = jnp.concatenate([_clip_norm(new[:2], rp.speed_limit),
                               jnp.clip(new[2:], -rp.yaw_rate_limit, rp.yaw_rate_limit)])
        mean = 0.5 * (vel + new)  # constant acceleration: average velocity over the step
    else:
        v_l, v_r = cmd
        w = jnp.clip((v_r - v_l) / rp.wheel_separation, -rp.yaw_rate_limit, rp.yaw_rate_limit)
        new = jnp.array([0.5 * (v_l + v_r), 0.0, w])
        mean = new
    if mode != "acceleration":
        new, mean = _servo(vel, new, mean, rp, params.dt, mode == "velocity")
    # Non-finite command: stop at once (every mode).
    new = jnp.where(finite, new, 0.0)
    mean = jnp.where(finite, mean, 0.0)
    return new, mean


# ----------------------------------------------------------------------------- geometry


def relative_geometry(state):
    """Per object (target first, then obstacles): body-frame position p and its rate ṗ, radius
    and radius rate. ṗ = R(yaw)ᵀ(v_obj − v_robot_world) − ω × p."""
    yaw = state.pose[2]
    rt = _rot(yaw).T
    pos = jnp.concatenate([state.target_pos[None], state.obstacle_pos], axis=0)
    vel = jnp.concatenate([state.target_vel[None], state.obstacle_vel], axis=0)
    rad = jnp.concatenate([state.target_radius[None], state.obstacle_radius])
    rad_rate = jnp.concatenate([state.target_radius_rate[None],
                                jnp.zeros_like(state.obstacle_radius)])
    v_robot_world = _rot(yaw) @ state.vel[:2] + state.drift
    p = (pos - state.pose[:2]) @ rt.T
    w = state.vel[2]
    p_dot = (vel - v_robot_world) @ rt.T - w * jnp.stack([-p[:, 1], p[:, 0]], axis=1)
    return p, p_dot, rad, rad_rate


def true_channels(state):
    """Noise-free θ, φ, θ̇, φ̇ (each (1+N,)) and distance, from the exact geometry."""
    p, p_dot, r, r_dot = relative_geometry(state)
    d2 = jnp.sum(p**2, axis=1)
    d = jnp.sqrt(d2)
    theta = jnp.arctan2(p[:, 1], p[:, 0])
    theta_dot = (p[:, 0] * p_dot[:, 1] - p[:, 1] * p_dot[:, 0]) / d2
    d_dot = jnp.sum(p * p_dot, axis=1) / d
    eta = jnp.clip(r / d, 0.0, 1.0 - 1e-9)  # inside an object: φ saturates at π
    phi = 2.0 * jnp.arcsin(eta)
    phi_dot = 2.0 / jnp.sqrt(1.0 - eta**2) * (r_dot * d - r * d_dot) / d2
    return theta, phi, theta_dot, phi_dot, d


# ----------------------------------------------------------------------------- sensors


def _in_fov(theta, fov):
    return (jnp.abs(theta) <= 0.5 * fov + 1e-12) | (fov >= 2.0 * jnp.pi)


def _noisy(sp, x, t, z):
    """x with bias and noise; z: standard normal draws of x's shape."""
    on = _active(sp.noise_windows, t)
    scale = jnp.prod(jnp.where(on, sp.noise_windows[:, 2], 1.0))
    on_b = _active(sp.bias_windows, t)
    bias = sp.bias + jnp.sum(jnp.where(on_b[:, None], sp.bias_windows[:, 2:], 0.0), axis=0)
    std = scale * jnp.sqrt(sp.abs_std**2 + (sp.rel_std * x) ** 2)
    return x + bias + std * z


def _available(sp, step, t, dt, u):
    """Enabled, due at this step (update rate), not in a drop-out window, not dropped at random
    (u: uniform draws, one per delivery)."""
    k = step.astype(jnp.float64)
    due_now = jnp.floor(k * dt * sp.rate + 1e-9) > jnp.floor((k - 1.0) * dt * sp.rate + 1e-9)
    due = (sp.rate <= 0.0) | (step == 0) | due_now
    blocked = jnp.any(_active(sp.dropout_windows, t))
    return sp.enabled & due & ~blocked & ~(u < sp.dropout_rate)


def _measure(state, params, key, held):
    t, step, dt = state.t, state.step, params.dt
    theta, phi, theta_dot, phi_dot, d = true_channels(state)
    n_obj = theta.shape[0]
    # One normal and one uniform draw per step (each random call compiles its own generator).
    k_n, k_u = jax.random.split(key)
    z = jax.random.normal(k_n, (8 * n_obj + 5,))
    u = jax.random.uniform(k_u, (2 * n_obj + 2,))
    z_vis, z_cam = z[:4 * n_obj].reshape(n_obj, 4), z[4 * n_obj:8 * n_obj].reshape(n_obj, 4)
    z_vel, z_tv = z[8 * n_obj:8 * n_obj + 3], z[8 * n_obj + 3:]
    radius = jnp.concatenate([state.target_radius[None], state.obstacle_radius])
    # FOV gating on the true bearing of the object's centre; inside an object nothing is seen.
    seen = _in_fov(theta, params.fov) & (d > radius)

    vis_true = jnp.stack([theta, phi, theta_dot, phi_dot], axis=1)
    vis = _noisy(params.visual_sensor, vis_true, t, z_vis)
    vis = vis.at[:, 0].set(wrap_angle(vis[:, 0]))
    vis_ok = seen & _available(params.visual_sensor, step, t, dt, u[:n_obj])

    cam_true = jnp.stack([theta - 0.5 * phi, theta + 0.5 * phi,
                          theta_dot - 0.5 * phi_dot, theta_dot + 0.5 * phi_dot], axis=1)
    cam = _noisy(params.camera_sensor, cam_true, t, z_cam)
    cam = cam.at[:, :2].set(wrap_angle(cam[:, :2]))
    cam_ok = seen & _available(params.camera_sensor, step, t, dt, u[n_obj:2 * n_obj])

    rt = _rot(state.pose[2]).T
    drift_body = rt @ state.drift
    vel_true = state.vel + jnp.where(params.disturbances.drift_seen_by_vel_sensor,
                                     jnp.concatenate([drift_body, jnp.zeros(1)]), 0.0)
    vel = _noisy(params.vel_sensor, vel_true, t, z_vel)
    vel_ok = _available(params.vel_sensor, step, t, dt, u[2 * n_obj])
    tv = _noisy(params.target_vel_sensor, rt @ state.target_vel, t, z_tv)
    tv_ok = _available(params.target_vel_sensor, step, t, dt, u[2 * n_obj + 1])

    meas = {"vel": vel}
    mask = {"vel": vel_ok}
    for j in range(n_obj):
        obj = "target" if j == 0 else f"obstacle{j - 1}"
        for c, name in enumerate(VISUAL_CHANNELS):
            meas[f"{obj}/{name}"] = vis[j, c]
            mask[f"{obj}/{name}"] = vis_ok[j]
        if j == 0:
            meas["target/vel"] = tv
            mask["target/vel"] = tv_ok
        meas[f"{obj}/edges"] = cam[j, :2]
        meas[f"{obj}/edges_dot"] = cam[j, 2:]
        mask[f"{obj}/edges"] = cam_ok[j]
        mask[f"{obj}/edges_dot"] = cam_ok[j]
        # Sighting flag (E4): 1 when a visual or camera measurement of the object came this
        # tick, 0 when not; known whenever one of those sensors is on.
        meas[f"{obj}/visible"] = jnp.where(vis_ok[j] | cam_ok[j], 1.0, 0.0)
        mask[f"{obj}/visible"] = (params.visual_sensor.enabled
                                  | params.camera_sensor.enabled)
    if held is not None:
        meas = {k: jnp.where(mask[k], v, held[k]) for k, v in meas.items() if k in mask}
    # The noise variance each sensor reports with its values: its nominal model evaluated at
    # the value it reports (what a driver knows; bias and noise windows are disturbances it
    # does not know of).
    var = {"vel": _nominal_var(params.vel_sensor, meas["vel"]),
           "target/vel": _nominal_var(params.target_vel_sensor, meas["target/vel"])}
    for j in range(n_obj):
        obj = "target" if j == 0 else f"obstacle{j - 1}"
        v = _nominal_var(params.visual_sensor,
                         jnp.stack([meas[f"{obj}/{c}"] for c in VISUAL_CHANNELS]))
        for c, name in enumerate(VISUAL_CHANNELS):
            var[f"{obj}/{name}"] = v[c]
        e = _nominal_var(params.camera_sensor,
                         jnp.concatenate([meas[f"{obj}/edges"], meas[f"{obj}/edges_dot"]]))
        var[f"{obj}/edges"], var[f"{obj}/edges_dot"] = e[:2], e[2:]
    meas.update({k + VAR_SUFFIX: v for k, v in var.items()})
    return meas, mask


def _nominal_var(sp, x):
    return sp.abs_std**2 + (sp.rel_std * x) ** 2


def observe(state, params, key=None):
    """Measurements and masks at the state's current time (see module docstring)."""
    if key is None:
        key = jax.random.fold_in(state.key, 0x0B5)
    return _measure(state, params, key, state.held)


# ----------------------------------------------------------------------------- world


def _collisions(pose, target_pos, target_r, obstacle_pos, obstacle_r, robot_r):
    pos = jnp.concatenate([target_pos[None], obstacle_pos], axis=0)
    rad = jnp.concatenate([target_r[None], obstacle_r])
    d = jnp.sqrt(jnp.sum((pos - pose[:2]) ** 2, axis=1))
    return d < rad + robot_r


def start_draws(key, params):
    """The start of an episode from its key: (pose [x, y, yaw], the heading rotation of
    world-frame target segments, obstacle positions, obstacle velocities, (k_obs, k_state)).
    The robot is ``start.distance`` (uniform up to ``distance_max``) from the target at
    ``start.bearing`` (random when NaN), facing the target plus ``yaw_offset`` (+ uniform
    ±``yaw_offset_range``); obstacles with ``start_frame`` are placed in the frame of that
    bearing. The MuJoCo world draws its start with this too."""
    k_b, k_y, k_rot, k_obs, k_state = jax.random.split(key, 5)
    sp, tp, op = params.start, params.target, params.obstacles
    bearing = jnp.where(jnp.isfinite(sp.bearing), sp.bearing,
                        jax.random.uniform(k_b, (), minval=-jnp.pi, maxval=jnp.pi))
    # The distance draw uses its own key (folded from the bearing's), so scenarios with a fixed
    # distance keep their start bearings and yaws.
    u = jax.random.uniform(jax.random.fold_in(k_b, 1), ())
    distance = sp.distance + jnp.maximum(sp.distance_max - sp.distance, 0.0) * u
    xy = tp.position + distance * jnp.array([jnp.cos(bearing), jnp.sin(bearing)])
    yaw = wrap_angle(bearing + jnp.pi + sp.yaw_offset
                     + sp.yaw_offset_range * jax.random.uniform(k_y, (), minval=-1.0, maxval=1.0))
    pose = jnp.array([xy[0], xy[1], yaw])
    rotation = jax.random.uniform(k_rot, (), minval=-jnp.pi, maxval=jnp.pi)
    r_start = _rot(bearing)
    sf = op.start_frame[:, None]
    opos = jnp.where(sf, tp.position + op.position @ r_start.T, op.position)
    ovel = jnp.where(sf, op.velocity @ r_start.T, op.velocity)
    return pose, rotation, opos, ovel, (k_obs, k_state)


def init_world(key, params):
    """Initial state: the start of :func:`start_draws`, the target and obstacles at t = 0."""
    sp, tp, op = params.start, params.target, params.obstacles
    pose, rotation, opos, ovel, (k_obs, k_state) = start_draws(key, params)
    t0 = _f(0.0)
    radius, radius_rate = target_radius(t0, tp)
    coll = _collisions(pose, tp.position, radius, opos, op.radius, params.robot.radius)
    state = WorldState(
        key=k_state,
        step=jnp.asarray(0, dtype=jnp.int64),
        t=t0,
        pose=pose,
        vel=jnp.asarray(sp.velocity, dtype=jnp.float64),
        drift=drift_velocity(t0, params.disturbances),
        target_pos=tp.position,
        target_vel=target_velocity(t0, pose, tp.position, tp, rotation),
        target_radius=radius,
        target_radius_rate=radius_rate,
        target_rotation=rotation,
        obstacle_pos=opos,
        obstacle_vel=ovel,
        obstacle_radius=op.radius,
        collided=coll,
        ever_collided=coll,
        held=None,
    )
    meas, _ = _measure(state, params, k_obs, None)
    return state._replace(held=meas)


def world_step(state, command, params):
    """Advance one ``dt``: actuation, object motion and disturbances, then observe."""
    mode = params.static.actuation
    command = jnp.asarray(command, dtype=jnp.float64)
    if command.shape != (COMMAND_DIM[mode],):
        raise ValueError(f"{mode} actuation takes a command of shape ({COMMAND_DIM[mode]},), "
                         f"got {command.shape}")
    key, k_act, k_obs = jax.random.split(state.key, 3)
    dt = params.dt
    t_old = state.t
    t_new = (state.step + 1).astype(jnp.float64) * dt  # no accumulated rounding

    vel, v_mean = actuate(state.vel, command, params, k_act)
    drift = drift_velocity(t_old, params.disturbances)
    pose = _integrate_pose(state.pose, v_mean, dt)
    pose = pose.at[:2].add(drift * dt)

    tvel = target_velocity(t_old, state.pose, state.target_pos, params.target,
                           state.target_rotation)
    tpos = state.target_pos + tvel * dt
    opos = state.obstacle_pos + state.obstacle_vel * dt

    kicks = params.disturbances.kicks
    fire = (kicks[:, 0] > t_old + 1e-9) & (kicks[:, 0] <= t_new + 1e-9)
    robot_fire = (fire & (kicks[:, 4] == KICK_ROBOT))[:, None]
    target_fire = (fire & (kicks[:, 4] == KICK_TARGET))[:, None]
    robot_kick = jnp.sum(jnp.where(robot_fire, kicks[:, 1:4], 0.0), axis=0)
    target_kick = jnp.sum(jnp.where(target_fire, kicks[:, 1:3], 0.0), axis=0)
    pose = pose + robot_kick
    pose = pose.at[2].set(wrap_angle(pose[2]))
    tpos = tpos + target_kick

    radius, radius_rate = target_radius(t_new, params.target)
    coll = _collisions(pose, tpos, radius, opos, state.obstacle_radius, params.robot.radius)
    new = state._replace(
        key=key, step=state.step + 1, t=t_new, pose=pose, vel=vel, drift=drift,
        target_pos=tpos, target_vel=tvel, target_radius=radius, target_radius_rate=radius_rate,
        obstacle_pos=opos, collided=coll, ever_collided=state.ever_collided | coll,
    )
    meas, mask = _measure(new, params, k_obs, state.held)
    return new._replace(held=meas), meas, mask


def truth(state, params=None):
    """Ground truth of the current state (world frame unless named ``_body``). With ``params``
    also whether each object's centre is inside the field of view."""
    theta, phi, theta_dot, phi_dot, d = true_channels(state)
    rot = _rot(state.pose[2])
    out = {
        "t": state.t,
        "step": state.step,
        "robot_pose": state.pose,
        "robot_vel_body": state.vel,
        "robot_vel_world": jnp.concatenate([rot @ state.vel[:2] + state.drift, state.vel[2:]]),
        "target_pos": state.target_pos,
        "target_vel": state.target_vel,
        "target_vel_body": rot.T @ state.target_vel,
        "target_radius": state.target_radius,
        "target_distance": d[0],
        "target_theta": theta[0],
        "target_phi": phi[0],
        "target_theta_dot": theta_dot[0],
        "target_phi_dot": phi_dot[0],
        "obstacle_pos": state.obstacle_pos,
        "obstacle_vel": state.obstacle_vel,
        "obstacle_radius": state.obstacle_radius,
        "obstacle_distance": d[1:],
        "obstacle_theta": theta[1:],
        "obstacle_phi": phi[1:],
        "collided_target": state.collided[0],
        "collided_obstacles": state.collided[1:],
        "ever_collided_target": state.ever_collided[0],
        "ever_collided_obstacles": state.ever_collided[1:],
    }
    if params is not None:
        out["in_fov"] = _in_fov(theta, params.fov)
    return out


# ----------------------------------------------------------------------------- batches


def _pad_rows(x, n, fill):
    """x (rows first) with rows appended up to n, each `fill` (a row or a function of x)."""
    import numpy as np

    x = np.asarray(x)
    extra = n - x.shape[0]
    if extra <= 0:
        return x
    rows = fill(x, extra) if callable(fill) else np.broadcast_to(
        np.asarray(fill, dtype=x.dtype), (extra,) + x.shape[1:])
    return np.concatenate([x, rows.astype(x.dtype)], axis=0)


def _never(width):
    return [float("inf"), float("inf")] + [0.0] * (width - 2)


def stack_params(params_list):
    """One WorldParams with a leading axis over worlds of the same static configuration and
    obstacle count: schedules (windows, kicks, segments, size profiles) padded with inactive
    rows to the longest, so the worlds run batched (vmap over the axis) in one compiled loop."""
    import numpy as np

    if len({p.static for p in params_list}) != 1 or len(
            {n_obstacles(p) for p in params_list}) != 1:
        raise ValueError("stack_params needs worlds of one actuation and obstacle count")

    def longest(get):
        return max(np.shape(get(p))[0] for p in params_list)

    def hold_last(x, extra):
        return x[-1] + 1e9 * np.arange(1, extra + 1)

    padded = []
    sensors = ("vel_sensor", "visual_sensor", "camera_sensor", "target_vel_sensor")
    rows = {s: {f: longest(lambda p, s=s, f=f: getattr(getattr(p, s), f))
                for f in ("dropout_windows", "noise_windows", "bias_windows")} for s in sensors}
    n_seg = longest(lambda p: p.target.seg_times)
    n_size = longest(lambda p: p.target.size_times)
    n_drift = longest(lambda p: p.disturbances.drift_windows)
    n_kick = longest(lambda p: p.disturbances.kicks)
    for p in params_list:
        changes = {}
        for s in sensors:
            sp = getattr(p, s)
            changes[s] = sp._replace(**{
                f: _pad_rows(getattr(sp, f), rows[s][f], _never(np.shape(getattr(sp, f))[1]))
                for f in rows[s]})
        tp = p.target
        changes["target"] = tp._replace(
            seg_times=_pad_rows(tp.seg_times, n_seg, np.inf),
            seg_vel=_pad_rows(tp.seg_vel, n_seg, [0.0, 0.0]),
            seg_frame=_pad_rows(tp.seg_frame, n_seg, 0),
            size_times=_pad_rows(tp.size_times, n_size, hold_last),
            size_values=_pad_rows(tp.size_values, n_size, lambda x, e: np.repeat(x[-1:], e)))
        dp = p.disturbances
        changes["disturbances"] = dp._replace(
            drift_windows=_pad_rows(dp.drift_windows, n_drift, _never(4)),
            kicks=_pad_rows(dp.kicks, n_kick, _never(5)))
        padded.append(p._replace(**changes))
    return jax.tree.map(lambda *xs: np.stack([np.asarray(x) for x in xs]), *padded)
