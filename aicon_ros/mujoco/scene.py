"""A scenario file -> a MuJoCo scene: which robot, where things start, how the target moves,
what the camera sees. Free of ROS; MuJoCo is needed only by :func:`build_model`.

Rules (docs/design.md, "MuJoCo world"):

* **Robot**: ``actuation: velocity`` -> ``config/mujoco/holonomic.xml`` (three velocity
  actuators with force limits on a 10 kg base: commands take effect with a lag);
  ``actuation: diffdrive`` -> ``config/mujoco/diffdrive.xml`` (two wheel hinges, casters),
  its wheels placed at ``robot.wheel_separation``. ``acceleration`` (E1) has no scene.
  ``robot.speed_limit`` / ``yaw_rate_limit`` (holonomic) and ``wheel_speed_limit`` (diffdrive)
  clip commands as a base driver does; ``robot.radius`` is the holonomic base's radius;
  ``actuation_noise`` is added to the command as in the testbed.
* **Start**: the testbed's draws from the same seed (:func:`start_draws` =
  ``sim_node.world.init_world``'s start): episode seed s puts the robot where the testbed puts
  it; ``start.velocity`` is the initial body velocity.
* **Target**: a sphere of the scenario's radius (its geom rescaled along ``size_profile``),
  centred at the camera's height, red and self-lit for the detector, moved kinematically (a mocap
  body) by the testbed's own motion rule (``sim_node.world.target_velocity``: stationary,
  constant, scripted segments in any frame, random heading, heading oscillation).
* **Obstacles**: grey cylinders (1 m high), kinematic, the testbed's positions (start or world
  frame) and velocities. Robot, target and obstacles collide (a physical world).
* **Camera**: pinhole at the robot's origin, level, along body x; horizontal opening
  ``sensors.fov_deg`` when the scenario restricts it (< 180), else the node's ``camera_hfov_deg``.
* **Sensors**: odometry = the base's body velocity with ``sensors.velocity``'s noise (abs, rel,
  bias). The testbed's visual sensor is replaced by the camera: its settings must be the
  defaults.
* **Refused** (:class:`SceneError`, every problem named with its key): E1 actuation; the
  camera (E5) and target-velocity (E3) sensors; velocity-sensor drop-outs, rates and windows;
  non-default visual-sensor settings; drift and kicks; a ``dt`` that is not a whole number of
  physics steps; a 360° opening with no camera opening given.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from aicon_ros.config import config_dirs

ROBOT_OF_ACTUATION = {"velocity": "holonomic", "diffdrive": "diffdrive"}
TARGET_RGBA = (0.9, 0.08, 0.08, 1.0)  # the detector's default colour (aicon_ros/detect.py)
OBSTACLE_RGBA = (0.35, 0.4, 0.45, 1.0)
OBSTACLE_HEIGHT = 1.0  # m
WHEEL_RADIUS = 0.1  # m, config/mujoco/diffdrive.xml


class SceneError(ValueError):
    """The scenario does not map onto a MuJoCo scene (the message names every key)."""


@dataclass(frozen=True)
class SceneConfig:
    """What the world is built from: the scenario, the robot's scene file, the camera."""

    scenario: object  # sim_node.scenario.Scenario
    robot: str  # "holonomic" | "diffdrive"
    scene_file: Path
    width: int  # px
    height: int  # px
    hfov: float  # rad, horizontal opening of the camera

    @property
    def params(self):
        return self.scenario.params

    @property
    def dt(self) -> float:
        return float(self.scenario.params.dt)


def scene_file(robot: str) -> Path:
    """``config/mujoco/<robot>.xml`` (source tree, else the installed share directory)."""
    for d in config_dirs("scenes"):
        if (d / f"{robot}.xml").is_file():
            return d / f"{robot}.xml"
    raise FileNotFoundError(f"no MuJoCo scene {robot}.xml (looked in "
                            f"{[str(d) for d in config_dirs('scenes')]})")


def _same(a, b) -> bool:
    return np.array_equal(np.asarray(a), np.asarray(b), equal_nan=True)


def problems(sc) -> list[str]:
    """Everything of scenario ``sc`` that the MuJoCo world cannot do (empty: it maps)."""
    from sim_node import world as W

    p = sc.params
    out = []
    act = p.static.actuation
    if act not in ROBOT_OF_ACTUATION:
        out.append(f"actuation: {act} (E1) has no MuJoCo scene; velocity (holonomic base) and "
                   "diffdrive (differential drive) do")
    ref = W.default_params(act, 0)
    vel = p.vel_sensor
    if not bool(vel.enabled):
        out.append("sensors.velocity.enabled: false; the MuJoCo robot always has odometry")
    for key, name in (("dropout_rate", "dropout_rate"), ("dropout_windows", "dropout_windows"),
                      ("rate", "rate_hz"), ("noise_windows", "noise_windows"),
                      ("bias_windows", "bias_windows")):
        if not _same(getattr(vel, key), getattr(ref.vel_sensor, key)):
            out.append(f"sensors.velocity.{name}: not mapped (odometry comes every control "
                       "step with constant noise)")
    vis = p.visual_sensor
    for key in vis._fields:
        if not _same(getattr(vis, key), getattr(ref.visual_sensor, key)):
            name = "rate_hz" if key == "rate" else key
            out.append(f"sensors.visual.{name}: the MuJoCo world's visual measurements come "
                       "from rendered images (detector + aicon-vision); the testbed sensor's "
                       "settings do not map")
    if bool(p.camera_sensor.enabled):
        out.append("sensors.camera.enabled: E5 edge measurements are not produced from images")
    if bool(p.target_vel_sensor.enabled):
        out.append("sensors.target_velocity.enabled: E3 has no sensor in the MuJoCo world")
    dist = p.disturbances
    if np.any(np.isfinite(np.asarray(dist.drift_windows)[:, 0])):
        out.append("disturbances.drift: not mapped (no external forces)")
    if np.any(np.isfinite(np.asarray(dist.kicks)[:, 0])):
        out.append("disturbances.kicks: not mapped")
    fov = float(p.fov)
    if fov < 2 * math.pi - 1e-9 and fov >= math.pi - 1e-9:
        out.append(f"sensors.fov_deg: {math.degrees(fov):g} deg; a pinhole camera's opening "
                   "must be below 180 deg")
    return out


def physics_substeps(dt: float, timestep: float) -> int:
    """Physics steps per control period; SceneError unless ``dt`` is a whole number of them."""
    n = round(dt / timestep)
    if n < 1 or abs(n * timestep - dt) > 1e-9:
        raise SceneError(f"dt: {dt:g} s is not a whole number of the scene's physics steps "
                         f"({timestep:g} s)")
    return int(n)


def camera_opening(sc, camera_hfov_deg: float = 0.0) -> float:
    """The camera's horizontal opening (rad): the scenario's ``sensors.fov_deg`` when it
    restricts the view (it wins), else ``camera_hfov_deg``."""
    fov = float(sc.params.fov)
    if fov < 2 * math.pi - 1e-9:
        return fov
    if not 0.0 < camera_hfov_deg < 180.0:
        raise SceneError("sensors.fov_deg: 360 deg; the camera's opening must be given "
                         f"(camera_hfov_deg in (0, 180), got {camera_hfov_deg:g})")
    return math.radians(camera_hfov_deg)


def scene_config(sc, width: int = 320, height: int = 240,
                 camera_hfov_deg: float = 120.0) -> SceneConfig:
    """The scene of scenario ``sc`` (a loaded :class:`sim_node.scenario.Scenario`) with a
    ``width`` x ``height`` camera; SceneError naming every key that does not map."""
    found = problems(sc)
    if found:
        raise SceneError(f"scenario {sc.name!r} does not map onto the MuJoCo world: "
                         + "; ".join(found))
    if width < 8 or height < 8:
        raise SceneError(f"camera image {width}x{height}: at least 8x8 px")
    robot = ROBOT_OF_ACTUATION[sc.params.static.actuation]
    return SceneConfig(sc, robot, scene_file(robot), int(width), int(height),
                       camera_opening(sc, camera_hfov_deg))


# ---- the start: the testbed's draws ---------------------------------------------------------


def start_draws(params, seed: int) -> dict:
    """The start of episode seed ``seed`` exactly as ``sim_node.world.init_world`` draws it:
    robot pose, the random heading of world-frame target segments, obstacle positions and
    velocities (world frame). Eager jax.random on the same key splits (no compile)."""
    import jax

    from sim_node import world as W  # float64 JAX, as the testbed draws

    pose, rotation, opos, ovel, _ = W.start_draws(jax.random.PRNGKey(int(seed)), params)
    return {"pose": np.asarray(pose, dtype=float), "rotation": float(rotation),
            "obstacle_pos": np.asarray(opos, dtype=float).reshape(-1, 2),
            "obstacle_vel": np.asarray(ovel, dtype=float).reshape(-1, 2)}


# ---- the MuJoCo model -----------------------------------------------------------------------


def build_model(cfg: SceneConfig):
    """(MjModel, names) of the scene: the robot's file plus the target, the obstacles and the
    camera (opening, offscreen buffer); ``names`` maps roles to MuJoCo ids."""
    mujoco = _mujoco()
    spec = mujoco.MjSpec.from_file(str(cfg.scene_file))
    p = cfg.params
    cam = spec.camera("camera")
    if cam is None:
        raise SceneError(f"{cfg.scene_file.name}: no camera named 'camera'")
    # square pixels: tan(fovy/2) = tan(hfov/2) * h / w
    cam.fovy = math.degrees(2.0 * math.atan(math.tan(0.5 * cfg.hfov) * cfg.height / cfg.width))
    spec.visual.global_.offwidth = max(cfg.width, spec.visual.global_.offwidth)
    spec.visual.global_.offheight = max(cfg.height, spec.visual.global_.offheight)
    if cfg.robot == "diffdrive":
        half = 0.5 * float(p.robot.wheel_separation)
        spec.body("wheel_left").pos = [0.0, half, 0.0]
        spec.body("wheel_right").pos = [0.0, -half, 0.0]
    else:
        base = spec.geom("base")
        base.size = [max(float(p.robot.radius), 0.05), base.size[1], 0.0]
    # the camera's height above the floor: the target's centre sits there (level camera)
    z_cam = _camera_height(spec, mujoco)
    radius = float(np.asarray(p.target.size_values)[0])
    target = spec.worldbody.add_body(name="target", mocap=True,
                                     pos=[*np.asarray(p.target.position, float), z_cam])
    spec.add_material(name="target", rgba=list(TARGET_RGBA), emission=1.0, specular=0.0,
                      shininess=0.0)  # self-lit: one colour whatever the light
    target.add_geom(name="target", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[radius, 0, 0],
                    material="target", contype=2, conaffinity=2)
    radii = np.asarray(p.obstacles.radius, dtype=float)
    for i, r in enumerate(radii):
        ob = spec.worldbody.add_body(name=f"obstacle{i}", mocap=True, pos=[0.0, 0.0, 0.0])
        ob.add_geom(name=f"obstacle{i}", type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                    size=[float(r), 0.5 * OBSTACLE_HEIGHT, 0], pos=[0, 0, 0.5 * OBSTACLE_HEIGHT],
                    rgba=list(OBSTACLE_RGBA), contype=2, conaffinity=2)
    model = spec.compile()
    obj = mujoco.mjtObj
    names = {
        "base": mujoco.mj_name2id(model, obj.mjOBJ_BODY, "base_link"),
        "camera": mujoco.mj_name2id(model, obj.mjOBJ_CAMERA, "camera"),
        "target_body": mujoco.mj_name2id(model, obj.mjOBJ_BODY, "target"),
        "target_geom": mujoco.mj_name2id(model, obj.mjOBJ_GEOM, "target"),
        "obstacles": [mujoco.mj_name2id(model, obj.mjOBJ_BODY, f"obstacle{i}")
                      for i in range(radii.size)],
        "camera_height": z_cam,
    }
    names["target_mocap"] = int(model.body_mocapid[names["target_body"]])
    names["obstacle_mocap"] = [int(model.body_mocapid[b]) for b in names["obstacles"]]
    return model, names


def _camera_height(spec, mujoco) -> float:
    """World height of the camera in the scene's initial pose (bodies' z offsets added)."""
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return float(data.cam_xpos[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA,
                                                 "camera")][2])


def _mujoco():
    from aicon_ros.mujoco import import_mujoco

    return import_mujoco()
