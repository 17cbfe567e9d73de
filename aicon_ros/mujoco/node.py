"""aicon_mujoco: the MuJoCo world (:mod:`aicon_ros.mujoco.world`) as a ROS 2 node (console
script ``aicon-mujoco``), publishing what a robot's drivers would.

Publishes (relative names), each stamped with the simulated time of the state it shows:
``odom`` (nav_msgs/Odometry: the base's body velocity with the scenario's velocity-sensor
noise in ``base_frame``, its variance on the twist covariance's diagonal, the dead-reckoned
pose in ``odom_frame``), ``camera/image_raw`` (sensor_msgs/Image, rgb8) and
``camera/camera_info`` (sensor_msgs/CameraInfo, plumb_bob, D = 0) of the robot's camera,
rendered offscreen; ``/clock``; ``ground_truth/robot`` and ``ground_truth/target``
(nav_msgs/Odometry in ``world_frame``, twist in the child frame), ``ground_truth/markers``; and
the episode signals of sim_node's contract: ``episode_stats`` then ``episode_end`` (reliable,
transient local) after ``episode_steps`` steps, the ``reset`` service (std_srvs/Trigger: next
episode, seed + episode index).

Subscribes to the command of the scenario's robot: ``cmd_vel`` (TwistStamped, or Twist with
``stamped: false``; holonomic base) or ``wheel_cmd`` (aicon_msgs/WheelCommandStamped;
differential drive). A non-finite command stops the robot.

Modes, as sim_node's (docs/design.md, "sim_node"): ``lockstep`` advances one control period
when the command for the current step arrives (its stamp equals the step's; others are
ignored and counted; unanswered measurements are re-sent every ``resend_period`` wall seconds;
step 0 waits for a command publisher, ``start_subscribers`` ground-truth subscribers and
``start_settle``): results do not depend on how fast frames render. ``realtime`` steps on a
wall-clock timer at ``rate`` (0: 1/dt) with the newest command not older than
``command_timeout``, and renders at most ``camera_rate`` frames per second (0: every step).
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import replace

import numpy as np
from aicon_msgs.msg import WheelCommandStamped
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point, Twist, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import CameraInfo, Image
from std_msgs.msg import UInt64
from std_srvs.srv import Trigger
from visualization_msgs.msg import Marker, MarkerArray

from aicon_ros import markers
from aicon_ros import messages as msgs
from aicon_ros.params import ParamSpec, declare_params
from sim_node.lockstep import LockstepWorld

P = ParamSpec
MUJOCO_PARAMS = (
    P("scenario", "base", "scenario: a name from config/scenarios/ or a YAML path (it must map "
      "onto a MuJoCo scene: aicon_ros/mujoco/scene.py)"),
    P("seed", -1, "seed of episode 0 (episode i uses seed + i); -1: the scenario's seed",
      -1, 2**31 - 1),
    P("mode", "lockstep", "'lockstep' (one control period per command answering the current "
      "step) or 'realtime' (wall-clock timer at rate)", choices=("lockstep", "realtime")),
    P("rate", 0.0, "Hz (wall clock), realtime mode: control periods per second; 0: 1/dt",
      0.0, 10000.0),
    P("episode_steps", 0, "steps per episode before episode_end; 0: the scenario's", 0, 10**9),
    P("auto_reset", False, "start the next episode right after episode_end"),
    P("command_timeout", 0.5, "s (simulated), realtime mode: an older command stops the robot",
      1e-3, 3600.0),
    P("lockstep_timeout", 0.0, "s (wall), lockstep mode: advance an unanswered step with the "
      "robot stopped after this long; 0: wait for ever", 0.0, 3600.0),
    P("resend_period", 1.0, "s (wall), lockstep mode: re-send unanswered measurements this "
      "often; 0: never", 0.0, 3600.0),
    P("start_settle", 0.3, "s (wall), lockstep mode: after a command publisher appears, wait "
      "this long before publishing step 0", 0.0, 60.0),
    P("start_subscribers", 0, "lockstep mode: step 0 also waits until both ground-truth topics "
      "have at least this many subscribers", 0, 1000),
    P("start_time", 1.0, "s: simulated time of the first step (> 0)", 1e-3, 1e9),
    P("camera_width", 320, "px, camera image width", 8, 8192),
    P("camera_height", 240, "px, camera image height", 8, 8192),
    P("camera_hfov_deg", 120.0, "deg, the camera's horizontal opening when the scenario's "
      "view is unrestricted (a restricted sensors.fov_deg is the opening)", 1.0, 179.0),
    P("camera_rate", 0.0, "Hz, realtime mode: frames per second at most; 0: one per control "
      "period (lockstep: always one per period)", 0.0, 1000.0),
    P("stamped", True, "cmd_vel is TwistStamped (true) or Twist (false)"),
    P("world_frame", "world", "frame of ground truth"),
    P("odom_frame", "odom", "frame of the odometry pose (the episode's start pose)"),
    P("base_frame", "base_link", "robot body frame (odometry child frame)"),
    P("camera_frame", "camera_optical", "frame_id of image and camera_info"),
    P("publish_markers", True, "publish ground_truth/markers every step"),
    P("qos_depth", 10, "queue depth of publishers and the command subscription", 1, 10000),
)
MUJOCO_PARAMS = tuple(replace(p, read_only=True) for p in MUJOCO_PARAMS)  # start-up only


class MujocoNode(LockstepWorld, Node):
    """The MuJoCo world node; ValueError (SceneError) on a scenario that does not map,
    MujocoUnavailable without MuJoCo or offscreen rendering."""

    def __init__(self, **node_kwargs):
        from aicon_ros.mujoco.scene import scene_config
        from aicon_ros.mujoco.world import MujocoWorld
        from sim_node.scenario import load_scenario, resolve_scenario_path

        node_kwargs.setdefault("node_name", "aicon_mujoco")
        super().__init__(**node_kwargs)
        self.p = p = declare_params(self, MUJOCO_PARAMS)
        t0 = time.monotonic()
        sc = load_scenario(resolve_scenario_path(p["scenario"]))
        cfg = scene_config(sc, p["camera_width"], p["camera_height"], p["camera_hfov_deg"])
        self.world = MujocoWorld(cfg)
        self.scenario, self.cfg = sc, cfg
        self.seed = sc.seed if p["seed"] < 0 else p["seed"]
        self.episode_steps = p["episode_steps"] or sc.episode_steps
        self.dt_ns = int(round(cfg.dt * 1e9))
        self.actuation = sc.params.static.actuation
        self.episode = -1
        self.base_ns = int(round(p["start_time"] * 1e9))
        self.counts = {"stale": 0, "future": 0, "non_finite": 0, "timeout": 0,
                       "after_end": 0, "resent": 0}
        self._warned = set()
        self._make_io()
        self._reset_episode()
        self.episode_over = False
        self.latest = None  # realtime: (stamp_ns, sim time received, command)
        self._controller_seen_at = None
        self._started = p["mode"] == "realtime"
        self._published_at = self._sent_at = time.monotonic()
        self._frame_at = -math.inf
        self.get_logger().info(
            f"scenario {sc.name} on the MuJoCo {cfg.robot} ({self.world.substeps} physics steps "
            f"of {self.world.model.opt.timestep * 1e3:g} ms per {cfg.dt:g} s), camera "
            f"{cfg.width}x{cfg.height} {math.degrees(cfg.hfov):g} deg, seed {self.seed}, mode "
            f"{p['mode']}, {self.episode_steps} steps/episode; ready in "
            f"{time.monotonic() - t0:.1f} s")
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        if p["mode"] == "realtime":
            self._publish_step()
            self.timer = self.create_timer(1.0 / (p["rate"] or 1e9 / self.dt_ns),
                                           self._on_tick, clock=steady)
        else:
            self.watch = self.create_timer(0.02, self._on_watch, clock=steady)

    # ---- set-up ----------------------------------------------------------------------

    def _make_io(self):
        depth = self.p["qos_depth"]
        qos = QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE)
        latched = QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.clock_pub = self.create_publisher(ClockMsg, "/clock", qos)
        self.gt_robot_pub = self.create_publisher(Odometry, "ground_truth/robot", qos)
        self.gt_target_pub = self.create_publisher(Odometry, "ground_truth/target", qos)
        self.odom_pub = self.create_publisher(Odometry, "odom", qos)
        self.image_pub = self.create_publisher(Image, "camera/image_raw", qos)
        self.info_pub = self.create_publisher(CameraInfo, "camera/camera_info", qos)
        self.markers_pub = (self.create_publisher(MarkerArray, "ground_truth/markers", qos)
                            if self.p["publish_markers"] else None)
        self.end_pub = self.create_publisher(UInt64, "episode_end", latched)
        self.stats_pub = self.create_publisher(DiagnosticStatus, "episode_stats", latched)
        if self.actuation == "diffdrive":
            typ, topic = WheelCommandStamped, "wheel_cmd"
        else:
            typ, topic = (TwistStamped if self.p["stamped"] else Twist), "cmd_vel"
        self.cmd_sub = self.create_subscription(typ, topic, self._on_command, qos)
        self.reset_srv = self.create_service(Trigger, "reset", self._on_reset)
        self._info = CameraInfo()
        self._image = Image()

    def _warn_once(self, key, text):
        if key not in self._warned:
            self._warned.add(key)
            self.get_logger().warning(text + " (reported once; counted)")

    @property
    def now_ns(self) -> int:
        return self.base_ns + self.world.k * self.dt_ns

    def _reset_episode(self):
        if self.episode >= 0:
            self.base_ns = self.now_ns + self.dt_ns  # time goes on
        self.episode += 1
        self.world.reset(self.seed + self.episode)

    # ---- the lock-step protocol's hooks (sim_node/lockstep.py) ------------------------

    def _stop_command(self):
        return np.full(self.world.command_dim, np.nan)

    def _resend(self, now):
        period = self.p["resend_period"]
        if period > 0 and now - self._sent_at >= period:
            self.counts["resent"] += 1
            self._publish_clock()
            self._publish_sensors(force_frame=True)  # ground truth is not repeated

    def _advance(self, cmd):
        self.world.step(cmd)
        self._publish_step()
        if self.world.k >= self.episode_steps:
            self.get_logger().info(f"episode {self.episode} ended after {self.world.k} "
                                   f"steps; counts {self.counts}")
            self.stats_pub.publish(self._episode_stats())
            self.end_pub.publish(UInt64(data=self.episode))
            if self.p["auto_reset"]:
                self._reset_episode()
                self._publish_step()
            else:
                self.episode_over = True

    def _episode_stats(self) -> DiagnosticStatus:
        values = {"episode": self.episode, "steps": self.world.k,
                  "first_stamp_ns": self.base_ns, "dt_ns": self.dt_ns,
                  **{f"ignored_{k}": v for k, v in self.counts.items()}}
        return DiagnosticStatus(level=DiagnosticStatus.OK, name=self.get_fully_qualified_name(),
                                message=f"episode {self.episode} ended",
                                values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])

    # ---- publishing ------------------------------------------------------------------

    def _publish_clock(self):
        clock = ClockMsg()
        msgs.set_stamp(clock.clock, self.now_ns)
        self.clock_pub.publish(clock)

    def _publish_step(self):
        self._publish_clock()
        self._publish_truth()
        self._publish_sensors()
        self._published_at = time.monotonic()

    def _publish_truth(self):
        tr, ns, p = self.world.truth(), self.now_ns, self.p
        wf, bf = p["world_frame"], p["base_frame"]
        odo = Odometry()
        msgs.fill_odometry(odo, ns, wf, bf, tr["robot_pose"], tr["robot_vel_body"])
        self.gt_robot_pub.publish(odo)
        tgt = Odometry()
        msgs.fill_odometry(tgt, ns, wf, "target", (*tr["target_pos"], 0.0),
                           (*tr["target_vel"], 0.0))
        self.gt_target_pub.publish(tgt)
        if self.markers_pub is not None:
            arr = MarkerArray()
            obstacles = [(float(x), float(y), float(r)) for (x, y), r in
                         zip(tr["obstacle_pos"], tr["obstacle_radius"])]
            markers.truth_markers(arr, Marker, Point, ns, wf, tuple(tr["robot_pose"]),
                                  float(self.cfg.params.robot.radius),
                                  tuple(float(v) for v in tr["target_pos"]),
                                  float(tr["target_radius"]), obstacles)
            self.markers_pub.publish(arr)

    def _publish_sensors(self, force_frame: bool = False):
        ns, p = self.now_ns, self.p
        vel, var = self.world.odometry()
        odo = Odometry()
        msgs.fill_odometry(odo, ns, p["odom_frame"], p["base_frame"], self.world.odometry_pose,
                           vel)
        cov = [0.0] * 36
        cov[0], cov[7], cov[35] = (float(v) if v > 0 else 0.0 for v in var)
        odo.twist.covariance = cov
        self.odom_pub.publish(odo)
        self._publish_frame(ns, force_frame)
        self._sent_at = time.monotonic()

    def _publish_frame(self, ns, force: bool):
        """CameraInfo and the rendered image of the current state (realtime: at most
        camera_rate per wall second)."""
        rate = self.p["camera_rate"]
        now = time.monotonic()
        if (self.p["mode"] == "realtime" and rate > 0 and not force
                and now - self._frame_at < 1.0 / rate):
            return
        self._frame_at = now
        frame = self.p["camera_frame"]
        self.world.camera.fill_camera_info(self._info, ns, frame)
        rgb = self.world.render()
        img = self._image
        msgs.set_header(img.header, ns, frame)
        img.height, img.width = rgb.shape[:2]
        img.encoding, img.is_bigendian, img.step = "rgb8", 0, rgb.shape[1] * 3
        img.data = rgb.tobytes()
        self.info_pub.publish(self._info)
        self.image_pub.publish(img)


def main(args: list[str] | None = None) -> int:
    """Console script ``aicon-mujoco`` (a SingleThreadedExecutor, as aicon-sim)."""
    from rclpy.executors import SingleThreadedExecutor

    from aicon_ros.params import help_requested
    from aicon_ros.rosutil import run_node

    argv = sys.argv if args is None else args
    if help_requested(argv):
        print(mujoco_help())
        return 0
    return run_node(MujocoNode, argv, executor_factory=SingleThreadedExecutor)


def mujoco_help() -> str:
    from aicon_ros.params import format_help, format_params

    summary = "\n\n".join(__doc__.split("\n\n")[:2])
    return format_help("aicon-mujoco", summary, [("parameters", format_params(MUJOCO_PARAMS))])


if __name__ == "__main__":
    sys.exit(main())
