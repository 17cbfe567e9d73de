"""sim_node: the testbed world (:mod:`sim_node.world`) as a ROS 2 node (console script
``aicon-sim``). Parameters: config/sim_node.yaml (every key commented).

Publishes (relative names, docs/design.md), every step, all stamped with the simulated time:
``/clock``; ``ground_truth/robot`` and ``ground_truth/target`` (nav_msgs/Odometry in
``world_frame``; twist in the child frame: robot body, target axes parallel to the world);
``velocity`` (TwistStamped, ``base_frame``), ``visual_measurements``, ``camera_measurements``
(E5) and ``target/velocity`` (E3), each only when its sensor is enabled in the scenario;
``ground_truth/markers`` (visualization_msgs/MarkerArray in ``world_frame``: robot, target,
obstacles with their radii; :mod:`aicon_ros.markers`); ``/tf`` ``world_frame`` →
``odom_frame`` → ``base_frame`` (odom → base_link: dead reckoning of the velocity sensor's
readings, the true body velocity where none is delivered; world → odom: the rest, so world →
base_link is the ground truth; :mod:`aicon_ros.frames`) and ``/tf_static`` ``base_frame`` →
``camera_frame`` (the camera at the body origin looking along body x, optical axes); with
``camera:=true`` a virtual pinhole camera's ``camera/camera_info`` and ``camera/detection``
(the input of ``aicon-vision``); ``episode_end`` (std_msgs/UInt64, the
episode index, reliable + transient local) after ``episode_steps`` steps, preceded by
``episode_stats`` (diagnostic_msgs/DiagnosticStatus, reliable + transient local): the node's own
count of the episode (keys ``episode``, ``steps``, ``first_stamp_ns``, ``dt_ns`` and the
ignored-command counts), so a receiver can tell a lost message from a step that never happened.
A measurement that is not delivered this step (drop-out, FOV, update rate) is sent as
``visible: false`` (visual, camera) or as NaN (velocity, target velocity, which the receiver
masks), so every enabled topic carries every stamp and a receiver's sets stay complete.

Subscribes to the command of the scenario's actuation only: ``cmd_vel`` (TwistStamped, or Twist
with ``stamped: false``), ``wheel_cmd`` (aicon_msgs/WheelCommandStamped, E2) or ``cmd_accel``
(AccelStamped, E1). A non-finite command stops the robot (velocity 0).

Modes:

* ``lockstep``: the world advances exactly one step when the command *for the current step*
  arrives: its header stamp equals the stamp of the measurements it answers (aicon_node does
  this). Other stamps are stale (or from the future): ignored and counted. An unstamped command
  (plain Twist, zero stamp) counts as the answer to the current step. Deterministic: the run
  depends only on the seed and the commands. The current measurements are re-sent every
  ``resend_period`` wall seconds while unanswered (a lost message cannot dead-lock the loop;
  receivers drop the duplicate stamp); with ``lockstep_timeout`` > 0 an unanswered step is
  advanced with the robot stopped after that many wall seconds.
* ``realtime``: a wall-clock timer at ``rate`` (0: 1/dt) advances one step per tick with the
  newest command; a command older than ``command_timeout`` (simulated seconds, by its stamp, or
  by its arrival for unstamped commands) or non-finite stops the robot.

Initial measurements are published at start and after each reset, before any command. In
lockstep mode the first step waits until a controller publishes on the command topic, plus
``start_settle`` wall seconds (and, with ``start_subscribers`` > 0, until both ground-truth
topics have that many subscribers: a runner that must see every step says how many it starts), so
that every subscriber already matched (ground truth and
``/clock`` are published once per step: a recorder must not miss step 0). Time
starts at ``start_time`` (> 0: a zero stamp means "unstamped" in ROS). ``reset``
(std_srvs/Trigger) starts the next episode (seed = scenario seed + episode index, the same
start a batched run with that seed gets); simulated time continues (never goes back) unless
``reset_clock``. After the last step of an episode the node waits for ``reset`` unless
``auto_reset``. The world step is jitted and run once before anything is published.
"""

from __future__ import annotations

import math
import sys
import time

import numpy as np
from aicon_msgs.msg import (
    CameraMeasurement,
    CameraMeasurementArray,
    VisualMeasurement,
    VisualMeasurementArray,
    WheelCommandStamped,
)
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from geometry_msgs.msg import AccelStamped, Point, Twist, TwistStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import UInt64
from sensor_msgs.msg import CameraInfo, RegionOfInterest
from std_srvs.srv import Trigger
from visualization_msgs.msg import Marker, MarkerArray

from aicon_ros import frames, markers
from aicon_ros import messages as msgs
from aicon_ros.frames import PlanarOdometry
from aicon_ros.errors import reading
from aicon_ros.params import ParamSpec, check_specs, declare_params
from aicon_ros.vision import Pinhole
from sim_node.lockstep import LockstepWorld
from sim_node.runtime import SimCore
from sim_node.scenario import load_scenario, resolve_scenario_path

try:
    from geometry_msgs.msg import TransformStamped
    from tf2_msgs.msg import TFMessage
except ImportError:  # /tf only when tf2_msgs is installed (make builds it where it is missing)
    TFMessage = None

# The optical frame (z forward, x right, y down) of a camera looking along body x: (x, y, z, w).
OPTICAL_ROTATION = (-0.5, 0.5, -0.5, 0.5)

P = ParamSpec
SIM_PARAMS = (
    P("scenario", "base", "scenario: a name from config/scenarios/ or a YAML path",
      read_only=True),
    P("seed", -1, "PRNG seed of episode 0 (episode i uses seed + i); -1: the scenario's seed",
      -1, 2**31 - 1, read_only=True),
    P("mode", "lockstep", "'lockstep' (one step per command answering the current step) or "
      "'realtime' (wall-clock timer at rate)", choices=("lockstep", "realtime"), read_only=True),
    P("rate", 0.0, "Hz (wall clock), realtime mode: steps per second; 0: 1/dt (real time)",
      0.0, 10000.0, read_only=True),
    P("episode_steps", 0, "steps per episode before episode_end; 0: the scenario's episode_steps",
      0, 10**9, read_only=True),
    P("auto_reset", False, "start the next episode right after episode_end (else wait for the "
      "reset service)"),
    P("command_timeout", 0.5, "s (simulated), realtime mode: an older command stops the robot",
      1e-3, 3600.0),
    P("lockstep_timeout", 0.0, "s (wall), lockstep mode: advance an unanswered step with the "
      "robot stopped after this long; 0: wait for ever", 0.0, 3600.0),
    P("resend_period", 1.0, "s (wall), lockstep mode: re-send unanswered measurements this often; "
      "0: never", 0.0, 3600.0),
    P("start_settle", 0.3, "s (wall), lockstep mode: after a command publisher appears, wait "
      "this long before publishing step 0 (lets discovery of all subscribers finish)",
      0.0, 60.0, read_only=True),
    P("start_subscribers", 0, "lockstep mode: step 0 also waits until both ground-truth topics "
      "have at least this many subscribers (a runner's watcher, a recorder)", 0, 1000,
      read_only=True),
    P("start_time", 1.0, "s: simulated time of the first step (must be > 0)", 1e-3, 1e9,
      read_only=True),
    P("reset_clock", False, "on reset, restart simulated time at start_time (else time goes on)"),
    P("stamped", True, "cmd_vel is TwistStamped (true) or Twist (false)", read_only=True),
    P("world_frame", "world", "frame of ground truth and TF parent", read_only=True),
    P("base_frame", "base_link", "robot body frame (measurements, TF child)", read_only=True),
    P("odom_frame", "odom", "odometry frame: /tf world_frame -> odom_frame -> base_frame",
      read_only=True),
    P("publish_tf", True, "publish /tf world_frame -> odom_frame -> base_frame every step (odom: "
      "dead reckoning of the velocity sensor) and /tf_static base_frame -> camera_frame",
      read_only=True),
    P("publish_markers", True, "publish ground_truth/markers (visualization_msgs/MarkerArray in "
      "world_frame: robot, target, obstacles with their radii) every step", read_only=True),
    P("camera", False, "virtual pinhole camera on the robot (optical axis = body x, level, at "
      "the origin): camera/camera_info (sensor_msgs/CameraInfo) and camera/detection "
      "(sensor_msgs/RegionOfInterest: the target's box from the true bearing and visual angle, "
      "edges with camera_pixel_noise, empty when not wholly in the image) every step",
      read_only=True),
    P("camera_width", 1280, "px, virtual camera image width", 2, 100000, read_only=True),
    P("camera_height", 720, "px, virtual camera image height", 1, 100000, read_only=True),
    P("camera_hfov_deg", 120.0, "deg, virtual camera horizontal opening", 1.0, 179.0,
      read_only=True),
    P("camera_pixel_noise", 0.5, "px, std of each box edge of the virtual detector", 0.0, 100.0,
      read_only=True),
    P("camera_frame", "camera_optical", "frame_id of the virtual camera's messages",
      read_only=True),
    P("qos_depth", 10, "queue depth of publishers and the command subscription", 1, 10000,
      read_only=True),
)
SIM_PARAM_BY_NAME = {p.name: p for p in SIM_PARAMS}


# Per measurement topic: message type and the scenario's sensor that feeds it; object items.
MEASUREMENT_TYPES = {msgs.VELOCITY: TwistStamped, msgs.VISUAL: VisualMeasurementArray,
                     msgs.CAMERA: CameraMeasurementArray, msgs.TARGET_VELOCITY: TwistStamped}
SENSOR_OF_TOPIC = {msgs.VELOCITY: "vel_sensor", msgs.VISUAL: "visual_sensor",
                   msgs.CAMERA: "camera_sensor", msgs.TARGET_VELOCITY: "target_vel_sensor"}
OBJECT_ITEM_TYPES = {msgs.VISUAL: VisualMeasurement, msgs.CAMERA: CameraMeasurement}
COMMAND_TYPES = {"velocity": TwistStamped, "acceleration": AccelStamped,
                 "diffdrive": WheelCommandStamped}


class SimNode(LockstepWorld, Node):
    """The simulator node. ``SimNode(**node_kwargs)`` (rclpy Node keyword arguments); raises
    ValueError on invalid start-up parameters or scenario."""

    def __init__(self, **node_kwargs):
        node_kwargs.setdefault("node_name", "sim_node")
        super().__init__(**node_kwargs)
        self.p = declare_params(self, SIM_PARAMS)
        with reading(self.p["scenario"]):  # one line naming the file on errors
            path = resolve_scenario_path(self.p["scenario"])
        with reading(path):
            sc = load_scenario(path)
        self.scenario = sc
        self.episode_steps = self.p["episode_steps"] or sc.episode_steps
        seed = sc.seed if self.p["seed"] < 0 else self.p["seed"]
        self.core = SimCore(sc, seed, int(round(self.p["start_time"] * 1e9)))
        t0 = time.monotonic()
        self.core.warm_up()  # compile before any publisher exists
        self.get_logger().info(
            f"scenario {sc.name} ({self.core.actuation}, {self.core.n_obstacles} obstacles), "
            f"seed {seed}, mode {self.p['mode']}, {self.episode_steps} steps/episode; "
            f"world compiled in {time.monotonic() - t0:.1f} s")
        self.counts = {"stale": 0, "future": 0, "non_finite": 0, "timeout": 0,
                       "after_end": 0, "resent": 0}
        self._warned = set()
        self.episode_over = False
        self.latest = None  # (stamp_ns, receive_ns, command) realtime mode
        self._make_io(sc)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.core.reset(self.p["reset_clock"])
        self._controller_seen_at = None  # lockstep: step 0 waits for a controller
        self._started = self.p["mode"] == "realtime"
        self._published_at = self._sent_at = time.monotonic()
        if self._started:
            self._publish_step()
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        if self.p["mode"] == "realtime":
            rate = self.p["rate"] or 1e9 / self.core.dt_ns
            self.timer = self.create_timer(1.0 / rate, self._on_tick, clock=steady)
        else:
            self.watch = self.create_timer(0.02, self._on_watch, clock=steady)

    # ---- set-up ----------------------------------------------------------------------

    def _make_io(self, sc):
        depth = self.p["qos_depth"]
        qos = QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE)
        latched = QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        prm = sc.params
        self.clock_pub = self.create_publisher(ClockMsg, "/clock", qos)
        self.gt_robot_pub = self.create_publisher(Odometry, "ground_truth/robot", qos)
        self.gt_target_pub = self.create_publisher(Odometry, "ground_truth/target", qos)
        self._meas_pubs = {t: self.create_publisher(MEASUREMENT_TYPES[t], t, qos)
                           for t, sensor in SENSOR_OF_TOPIC.items()
                           if bool(getattr(prm, sensor).enabled)}
        self._subs_seen = 0
        self.end_pub = self.create_publisher(UInt64, "episode_end", latched)
        self.camera = None
        if self.p["camera"]:
            self.camera = Pinhole.from_fov(self.p["camera_width"], self.p["camera_height"],
                                           math.radians(self.p["camera_hfov_deg"]))
            self.cam_info_pub = self.create_publisher(CameraInfo, "camera/camera_info", qos)
            self.detection_pub = self.create_publisher(RegionOfInterest, "camera/detection", qos)
            # its own generator: the world's random stream stays what it is without a camera
            self._camera_rng = np.random.default_rng(
                self.core.seed if self.p["seed"] < 0 else self.p["seed"])
            self._box = (None, None)  # (stamp, box) of the current step: re-sends repeat it
        self.markers_pub = (self.create_publisher(MarkerArray, "ground_truth/markers", qos)
                            if self.p["publish_markers"] else None)
        self._robot_radius = float(prm.robot.radius)
        self.stats_pub = self.create_publisher(DiagnosticStatus, "episode_stats", latched)
        self.tf_pub = None
        self._odom = PlanarOdometry()
        self._odom_step = None  # (episode, k, body velocity) of the step last published
        if self.p["publish_tf"]:
            if TFMessage is None:
                self.get_logger().info("tf2_msgs not installed: no /tf")
            else:
                # tf2's broadcaster QoS: /tf reliable depth 100; /tf_static latched, depth 1
                self.tf_pub = self.create_publisher(
                    TFMessage, "/tf", QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
                self.tf_static_pub = self.create_publisher(TFMessage, "/tf_static", QoSProfile(
                    depth=1, reliability=ReliabilityPolicy.RELIABLE,
                    durability=DurabilityPolicy.TRANSIENT_LOCAL))
                cam = TransformStamped()
                msgs.set_header(cam.header, self.core.now_ns, self.p["base_frame"])
                cam.child_frame_id = self.p["camera_frame"]
                r = cam.transform.rotation
                r.x, r.y, r.z, r.w = OPTICAL_ROTATION
                self.tf_static_pub.publish(TFMessage(transforms=[cam]))
        typ = COMMAND_TYPES[self.core.actuation]
        if self.core.actuation == "velocity" and not self.p["stamped"]:
            typ = Twist
        self.cmd_sub = self.create_subscription(typ, msgs.COMMANDS[self.core.actuation][0],
                                                self._on_command, qos)
        self.reset_srv = self.create_service(Trigger, "reset", self._on_reset)

    def _on_set_parameters(self, params):
        reason, updates = check_specs(SIM_PARAM_BY_NAME, [(p.name, p.value) for p in params])
        if reason:
            return SetParametersResult(successful=False, reason=reason)
        self.p.update(updates)
        return SetParametersResult(successful=True)

    def _warn_once(self, key, text):
        if key not in self._warned:
            self._warned.add(key)
            self.get_logger().warning(text + " (reported once; counted)")

    # ---- the lock-step protocol's hooks (sim_node/lockstep.py) ------------------------

    @property
    def now_ns(self) -> int:
        return self.core.now_ns

    @property
    def episode(self) -> int:
        return self.core.episode

    @property
    def seed(self) -> int:
        return self.core.seed

    def _stop_command(self):
        return self.core.stop_command()

    def _reset_episode(self):
        self.core.reset(self.p["reset_clock"])

    def _resend(self, now):
        # A new subscriber (e.g. the controller coming up after us) gets the unanswered
        # measurements at once instead of after a resend period.
        subs = sum(pub.get_subscription_count() for pub in self._meas_pubs.values())
        grew, self._subs_seen = subs > self._subs_seen, subs
        period = self.p["resend_period"]
        if grew or (period > 0 and now - self._sent_at >= period):
            self.counts["resent"] += 1
            self._publish_clock()  # same time again: harmless, and late joiners get it
            self._publish_measurements()  # ground truth is not repeated (bags stay clean)

    def _advance(self, cmd):
        self.core.step(cmd)
        self._publish_step()
        if self.core.k >= self.episode_steps:
            # log first: a runner may stop this process as soon as episode_end arrives
            self.get_logger().info(f"episode {self.core.episode} ended after "
                                   f"{self.core.k} steps; counts {self.counts}")
            self.stats_pub.publish(self._episode_stats())
            self.end_pub.publish(UInt64(data=self.core.episode))
            if self.p["auto_reset"]:
                self.core.reset(self.p["reset_clock"])
                self._publish_step()
            else:
                self.episode_over = True

    def _episode_stats(self) -> DiagnosticStatus:
        """This node's own count of the episode that just ended (ground truth went out at
        first_stamp_ns + i * dt_ns for i = 0..steps)."""
        values = {"episode": self.core.episode, "steps": self.core.k,
                  "first_stamp_ns": self.core.base_ns, "dt_ns": self.core.dt_ns,
                  **{f"ignored_{k}": v for k, v in self.counts.items()}}
        return DiagnosticStatus(level=DiagnosticStatus.OK, name=self.get_fully_qualified_name(),
                                message=f"episode {self.core.episode} ended",
                                values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])

    # ---- publishing ------------------------------------------------------------------

    def _publish_clock(self):
        clock = ClockMsg()
        msgs.set_stamp(clock.clock, self.core.now_ns)
        self.clock_pub.publish(clock)

    def _publish_step(self):
        self._publish_clock()
        self._publish_truth(self.core.now_ns)
        self._publish_measurements()
        self._published_at = time.monotonic()

    def _publish_truth(self, ns):
        _, _, tr = self.core.last
        wf, bf = self.p["world_frame"], self.p["base_frame"]
        x, y, yaw = (float(v) for v in tr["robot_pose"])
        vw = tr["robot_vel_world"]  # includes drift: the true motion
        c, s = math.cos(yaw), math.sin(yaw)
        odo = Odometry()  # twist in the body frame
        msgs.fill_odometry(odo, ns, wf, bf, (x, y, yaw),
                           (c * vw[0] + s * vw[1], -s * vw[0] + c * vw[1], vw[2]))
        self.gt_robot_pub.publish(odo)
        tgt = Odometry()  # target axes parallel to the world
        msgs.fill_odometry(tgt, ns, wf, "target", (*tr["target_pos"], 0.0),
                           (*tr["target_vel"], 0.0))
        self.gt_target_pub.publish(tgt)
        if self.markers_pub is not None:
            arr = MarkerArray()
            obstacles = [(float(px), float(py), float(r)) for (px, py), r in
                         zip(np.asarray(tr["obstacle_pos"]), np.asarray(tr["obstacle_radius"]))]
            markers.truth_markers(arr, Marker, Point, ns, wf, (x, y, yaw), self._robot_radius,
                                  tuple(float(v) for v in tr["target_pos"]),
                                  float(tr["target_radius"]), obstacles)
            self.markers_pub.publish(arr)
        if self.tf_pub is not None:
            body_vel = (c * vw[0] + s * vw[1], -s * vw[0] + c * vw[1], vw[2])
            odom = self._odometry(body_vel)
            world_odom = frames.compose((x, y, yaw), frames.inverse(odom))
            tfs = []
            for parent, child, pose in ((wf, self.p["odom_frame"], world_odom),
                                        (self.p["odom_frame"], bf, odom)):
                tf = TransformStamped()
                msgs.set_header(tf.header, ns, parent)
                tf.child_frame_id = child
                tf.transform.translation.x, tf.transform.translation.y = pose[0], pose[1]
                msgs.set_yaw(tf.transform.rotation, pose[2])
                tfs.append(tf)
            self.tf_pub.publish(TFMessage(transforms=tfs))

    def _odometry(self, true_body_vel):
        """The odometry pose of the current step: identity at an episode's step 0, else the
        last one advanced by the previous step's velocity reading (its true body velocity
        where the sensor delivered none) over dt."""
        meas, mask, _ = self.core.last
        k, episode = self.core.k, self.core.episode
        prev = self._odom_step
        if k == 0 or prev is None or prev[0] != episode:
            self._odom.reset()
        elif prev[1] == k - 1:
            self._odom.advance(prev[2], self.core.dt_ns * 1e-9)
        measured = "vel" in meas and bool(mask.get("vel", False))
        self._odom_step = (episode, k, np.asarray(meas["vel"], dtype=float) if measured
                           else np.asarray(true_body_vel, dtype=float))
        return self._odom.pose

    def _publish_measurements(self):
        meas, mask, _ = self.core.last
        ns, bf = self.core.now_ns, self.p["base_frame"]
        for topic, pub in self._meas_pubs.items():
            msg = MEASUREMENT_TYPES[topic]()
            msgs.set_header(msg.header, ns, bf)
            if topic in msgs.OBJECT_CHANNELS:
                msgs.fill_objects(msg, OBJECT_ITEM_TYPES[topic], topic, self.core.objects,
                                  meas, mask)
            else:  # not delivered this step: NaN, which the receiver masks
                ch = "vel" if topic == msgs.VELOCITY else "target/vel"
                msgs.set_twist(msg, *(meas[ch] if mask[ch] else np.full(np.size(meas[ch]),
                                                                         math.nan)))
            pub.publish(msg)
        if self.camera is not None:
            self._publish_camera(ns)
        self._sent_at = time.monotonic()

    def _publish_camera(self, ns):
        """CameraInfo, then the detection of the same frame (the box drawn once per step)."""
        if self._box[0] != ns:
            _, _, tr = self.core.last
            noise = self._camera_rng.normal(0.0, self.p["camera_pixel_noise"], 2)
            self._box = (ns, self.camera.box(float(tr["target_theta"]), float(tr["target_phi"]),
                                             noise))
        info = CameraInfo()
        self.camera.fill_camera_info(info, ns, self.p["camera_frame"])
        self.cam_info_pub.publish(info)
        roi = RegionOfInterest()  # all zero: no detection
        if self._box[1] is not None:
            roi.x_offset, roi.y_offset, roi.width, roi.height = self._box[1]
        self.detection_pub.publish(roi)


def main(args: list[str] | None = None) -> int:
    """Console script ``aicon-sim``. A SingleThreadedExecutor, not the EventsExecutor: the
    realtime mode needs its steady-clock timer, which the EventsExecutor did not fire reliably
    here (docs/design.md, Bags)."""
    from rclpy.executors import SingleThreadedExecutor

    from aicon_ros.params import help_requested
    from aicon_ros.rosutil import run_node

    argv = sys.argv if args is None else args
    if help_requested(argv):
        print(sim_help())
        return 0
    return run_node(SimNode, argv, executor_factory=SingleThreadedExecutor)


def sim_help() -> str:
    """``aicon-sim --help``: the module docstring's first paragraphs, every parameter of
    :data:`SIM_PARAMS` and the scenarios that resolve."""
    from aicon_ros.config import config_names
    from aicon_ros.params import format_help, format_params

    summary = "\n\n".join(__doc__.split("\n\n")[:3])
    return format_help("aicon-sim", summary, [
        ("parameters", format_params(SIM_PARAMS)),
        ("scenarios (parameter scenario)", "  " + ", ".join(config_names("scenarios"))),
    ])


if __name__ == "__main__":
    sys.exit(main())
