"""The MuJoCo world of one scene (:mod:`aicon_ros.mujoco.scene`), free of ROS.

    world = MujocoWorld(scene_config(load_scenario(path)))
    world.reset(seed)                  # the testbed's start for that seed
    vel, var = world.odometry()        # what a base driver reports
    image = world.render()             # (H, W, 3) uint8, the robot's camera
    world.step(command)                # one control period of physics

Rules (docs/design.md, "MuJoCo world"):

* **One control period** (``dt`` of the scenario) is ``dt / timestep`` MuJoCo steps (2 ms in
  both scene files). The command is held over it: holonomic ``[vx, vy, wz]`` (body frame; xy
  norm and |wz| clipped to the scenario's limits) is rotated into the world joints' targets at
  every physics step by the current yaw; diffdrive ``[v_left, v_right]`` (m/s at the wheel
  contact, clipped to ``wheel_speed_limit``) becomes hinge speeds ``v / wheel radius``. The
  actuators' force limits, mass, damping and (diffdrive) contact friction decide how the robot
  follows. A non-finite command stops the robot (zero targets). Actuation noise (scenario) is
  drawn once per period.
* **Target and obstacles** move kinematically: the target at the testbed's velocity rule
  evaluated at the period's start (``sim_node.world.target_velocity``), its sphere rescaled to
  the radius at the period's end; obstacles at their constant velocity.
* **Odometry**: the base body's velocity in its own frame ``(vx, vy, wz)`` plus the scenario's
  velocity-sensor noise and bias; the reported variance is the sensor's nominal model at the
  reported value (as the testbed's). ``odometry_pose`` integrates the reported velocity (dead
  reckoning, odom frame = the start pose).
* **Ground truth** (:meth:`truth`): planar pose and velocities of the robot (world; body),
  target and obstacles, distance, bearing and visual angle of the target from the true geometry,
  collisions (contacts of the robot with the target or an obstacle).
"""

from __future__ import annotations

import math

import numpy as np

from aicon_ros.mujoco import import_mujoco, renderer
from aicon_ros.mujoco.scene import (
    WHEEL_RADIUS,
    SceneConfig,
    build_model,
    physics_substeps,
    start_draws,
)
from aicon_ros.vision import Pinhole


def _yaw_of_quat(q) -> float:
    w, x, y, z = (float(v) for v in q)
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


class MujocoWorld:
    """One scene's physics, camera and sensors (see the module docstring). ``render=False``:
    no offscreen context (physics and sensors only). ``kinematic=True`` (holonomic base only,
    a diagnosis): the base's joint velocities are set to the command at every physics step,
    as the testbed does, instead of following through the actuators."""

    def __init__(self, cfg: SceneConfig, render: bool = True, kinematic: bool = False):
        import jax

        from sim_node import world as W

        self.mj = import_mujoco()
        self.cfg = cfg
        self.model, self.names = build_model(cfg)
        self.data = self.mj.MjData(self.model)
        self.substeps = physics_substeps(cfg.dt, float(self.model.opt.timestep))
        self.camera = Pinhole.from_fov(cfg.width, cfg.height, cfg.hfov)
        self.command_dim = 2 if cfg.robot == "diffdrive" else 3
        if kinematic and cfg.robot != "holonomic":
            raise ValueError("kinematic actuation: holonomic base only")
        self.kinematic = kinematic
        p = cfg.params
        self._tp = p.target
        self._motion = jax.jit(lambda t, pose, pos, rot, tp: (
            W.target_velocity(t, pose, pos, tp, rot), W.target_radius(t, tp)[0]))
        self._renderer = renderer(self.model, cfg.width, cfg.height) if render else None
        vs = p.vel_sensor
        self._vel_noise = (np.asarray(vs.abs_std, float), np.asarray(vs.rel_std, float),
                           np.asarray(vs.bias, float))
        self._act_noise = (np.asarray(p.robot.act_abs_std, float)[:self.command_dim],
                           np.asarray(p.robot.act_rel_std, float)[:self.command_dim])
        self._limits = (float(p.robot.speed_limit), float(p.robot.yaw_rate_limit),
                        float(p.robot.wheel_speed_limit))
        self._body_vel = np.zeros(6)
        self.seed = None
        self.k = 0
        self.applied = np.zeros(self.command_dim)  # the command acting (after limits, noise)
        self._motion(0.0, np.zeros(3), np.zeros(2), 0.0, self._tp)  # compile now

    # ---- episode ------------------------------------------------------------------------

    def reset(self, seed: int) -> None:
        """Episode start of seed ``seed``: the testbed's start pose, resting robot (plus
        ``start.velocity``), target and obstacles at t = 0."""
        mj, m, d, p = self.mj, self.model, self.data, self.cfg.params
        mj.mj_resetData(m, d)
        self.seed = int(seed)
        self.rng = np.random.default_rng(self.seed)
        draws = start_draws(p, self.seed)
        x, y, yaw = draws["pose"]
        v0 = np.asarray(p.start.velocity, dtype=float)
        if self.cfg.robot == "holonomic":
            d.qpos[:3] = [x, y, yaw]
            c, s = math.cos(yaw), math.sin(yaw)
            d.qvel[:3] = [c * v0[0] - s * v0[1], s * v0[0] + c * v0[1], v0[2]]
        else:
            d.qpos[:3] = [x, y, m.body_pos[self.names["base"]][2]]
            d.qpos[3:7] = [math.cos(0.5 * yaw), 0.0, 0.0, math.sin(0.5 * yaw)]
            d.qvel[:6] = [math.cos(yaw) * v0[0] - math.sin(yaw) * v0[1],
                          math.sin(yaw) * v0[0] + math.cos(yaw) * v0[1], 0.0, 0.0, 0.0, v0[2]]
        self.rotation = draws["rotation"]
        self.obstacle_vel = draws["obstacle_vel"]
        z = self.names["camera_height"]
        d.mocap_pos[self.names["target_mocap"]] = [*np.asarray(p.target.position, float), z]
        for i, mid in enumerate(self.names["obstacle_mocap"]):
            d.mocap_pos[mid] = [*draws["obstacle_pos"][i], 0.0]
        self.k = 0
        self.applied = np.zeros(self.command_dim)
        self.target_vel = np.zeros(2)
        self._set_radius(0.0)
        self.target_vel = self._target_velocity()
        mj.mj_forward(m, d)
        self._read_body_velocity()
        self._odom_pose = np.zeros(3)

    @property
    def t(self) -> float:
        """Simulated time of the current state (s since the episode's start)."""
        return self.k * self.cfg.dt

    def _target_velocity(self) -> np.ndarray:
        v, _ = self._motion(self.t, self.pose, self.target_pos, self.rotation, self._tp)
        return np.asarray(v, dtype=float)

    def _set_radius(self, t: float) -> None:
        _, r = self._motion(t, self.pose, self.target_pos, self.rotation, self._tp)
        g = self.names["target_geom"]
        self.model.geom_size[g, 0] = float(r)
        self.model.geom_rbound[g] = float(r)

    # ---- commands and physics -----------------------------------------------------------

    def limit(self, command) -> np.ndarray:
        """The command the driver applies: limits, actuation noise; zero when non-finite."""
        cmd = np.asarray(command, dtype=float).reshape(-1)
        if cmd.shape != (self.command_dim,):
            raise ValueError(f"{self.cfg.robot} takes a command of {self.command_dim} values, "
                             f"got {cmd.shape[0]}")
        if not np.all(np.isfinite(cmd)):
            return np.zeros(self.command_dim)
        speed, yaw_rate, wheel = self._limits
        if self.cfg.robot == "holonomic":
            n = math.hypot(cmd[0], cmd[1])
            if n > speed:
                cmd[:2] *= speed / n
            cmd[2] = min(max(cmd[2], -yaw_rate), yaw_rate)
        else:
            cmd = np.clip(cmd, -wheel, wheel)
        a, r = self._act_noise
        std = np.sqrt(a**2 + (r * cmd) ** 2)
        if np.any(std > 0):
            cmd = cmd + std * self.rng.standard_normal(self.command_dim)
        return cmd

    def step(self, command) -> None:
        """One control period with ``command`` held (see the module docstring)."""
        mj, m, d = self.mj, self.model, self.data
        self.applied = cmd = self.limit(command)
        self.target_vel = tvel = self._target_velocity()
        h = float(m.opt.timestep)
        tm = self.names["target_mocap"]
        for _ in range(self.substeps):
            if self.cfg.robot == "holonomic":
                yaw = d.qpos[2]
                c, s = math.cos(yaw), math.sin(yaw)
                d.ctrl[:3] = [c * cmd[0] - s * cmd[1], s * cmd[0] + c * cmd[1], cmd[2]]
                if self.kinematic:
                    d.qvel[:3] = d.ctrl[:3]
            else:
                d.ctrl[:2] = cmd / WHEEL_RADIUS
            d.mocap_pos[tm, :2] += tvel * h
            for i, mid in enumerate(self.names["obstacle_mocap"]):
                d.mocap_pos[mid, :2] += self.obstacle_vel[i] * h
            mj.mj_step(m, d)
        self.k += 1
        self._set_radius(self.t)
        mj.mj_forward(m, d)
        self._read_body_velocity()
        vel, _ = self._last_odometry = self._odometry()
        yaw = self._odom_pose[2]
        dt = self.cfg.dt
        self._odom_pose += dt * np.array([math.cos(yaw) * vel[0] - math.sin(yaw) * vel[1],
                                          math.sin(yaw) * vel[0] + math.cos(yaw) * vel[1],
                                          vel[2]])

    # ---- sensors ------------------------------------------------------------------------

    def _read_body_velocity(self) -> None:
        self.mj.mj_objectVelocity(self.model, self.data, self.mj.mjtObj.mjOBJ_XBODY,
                                  self.names["base"], self._body_vel, 1)
        self._last_odometry = None

    @property
    def body_velocity(self) -> np.ndarray:
        """True (vx, vy, wz) of the base in its own frame."""
        v = self._body_vel
        return np.array([v[3], v[4], v[2]])

    def _odometry(self):
        a, r, b = self._vel_noise
        true = self.body_velocity
        std = np.sqrt(a**2 + (r * true) ** 2)
        vel = true + b + std * self.rng.standard_normal(3)
        return vel, a**2 + (r * vel) ** 2

    def odometry(self) -> tuple[np.ndarray, np.ndarray]:
        """(reported body velocity (vx, vy, wz), its variance) of the current state; drawn
        once per state (asking again returns the same)."""
        if self._last_odometry is None:
            self._last_odometry = self._odometry()
        return self._last_odometry

    @property
    def odometry_pose(self) -> np.ndarray:
        """Dead-reckoned (x, y, yaw) in the odom frame (the episode's start pose)."""
        return self._odom_pose.copy()

    def render(self) -> np.ndarray:
        """The camera image of the current state, (height, width, 3) uint8, row 0 at the top."""
        if self._renderer is None:
            raise RuntimeError("MujocoWorld(render=False) has no camera")
        self._renderer.update_scene(self.data, camera=self.names["camera"])
        return self._renderer.render()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # ---- ground truth -------------------------------------------------------------------

    @property
    def pose(self) -> np.ndarray:
        d = self.data
        if self.cfg.robot == "holonomic":
            return np.array([d.qpos[0], d.qpos[1], math.remainder(d.qpos[2], 2 * math.pi)])
        return np.array([d.qpos[0], d.qpos[1], _yaw_of_quat(d.qpos[3:7])])

    @property
    def target_pos(self) -> np.ndarray:
        return np.array(self.data.mocap_pos[self.names["target_mocap"], :2])

    @property
    def target_radius(self) -> float:
        return float(self.model.geom_size[self.names["target_geom"], 0])

    def truth(self) -> dict:
        """Ground truth of the current state (world frame unless named ``_body``)."""
        x, y, yaw = pose = self.pose
        c, s = math.cos(yaw), math.sin(yaw)
        rel = self.target_pos - pose[:2]
        p_body = np.array([c * rel[0] + s * rel[1], -s * rel[0] + c * rel[1]])
        dist = float(np.hypot(*p_body))
        r = self.target_radius
        vb = self.body_velocity
        obstacles = np.array([self.data.mocap_pos[mid, :2]
                              for mid in self.names["obstacle_mocap"]]).reshape(-1, 2)
        return {
            "t": self.t, "step": self.k, "robot_pose": pose, "robot_vel_body": vb,
            "robot_vel_world": np.array([c * vb[0] - s * vb[1], s * vb[0] + c * vb[1], vb[2]]),
            "target_pos": self.target_pos, "target_vel": self.target_vel.copy(),
            "target_radius": r, "target_distance": dist,
            "target_theta": math.atan2(p_body[1], p_body[0]),
            "target_phi": 2.0 * math.asin(min(r / dist, 1.0)) if dist > 0 else math.pi,
            "obstacle_pos": obstacles,
            "obstacle_radius": np.asarray(self.cfg.params.obstacles.radius, float),
            "collided": self.collided(),
        }

    def collided(self) -> bool:
        """Whether the robot touches the target or an obstacle now."""
        m, d = self.model, self.data
        others = {self.names["target_body"], *self.names["obstacles"]}
        robot = {self.names["base"], *[b for b in range(m.nbody)
                                       if m.body_rootid[b] == self.names["base"]]}
        for i in range(d.ncon):
            b1 = m.geom_bodyid[d.contact[i].geom1]
            b2 = m.geom_bodyid[d.contact[i].geom2]
            if (b1 in robot and b2 in others) or (b2 in robot and b1 in others):
                return True
        return False
