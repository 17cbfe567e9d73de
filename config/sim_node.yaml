# sim_node parameters (a ROS 2 params file):
#   aicon-sim --ros-args --params-file config/sim_node.yaml
# The node declares every key with type, description and range (`ros2 param describe`).
# (read-only): fixed at start-up; the others may change at runtime (SetParameters service);
# invalid values are rejected with a reason and the old value stays. The world itself (sensors,
# targets, disturbances, dt, seed) is described by the scenario file: config/scenarios/base.yaml.
/**:
  ros__parameters:
    # scenario: a name from config/scenarios/ (base, e4_fov, ...) or a path to a YAML file.
    # (read-only)
    scenario: base
    # PRNG seed of episode 0; episode i uses seed + i (the same start as a batched run with that
    # seed). -1: the scenario's `seed`. Range [-1, 2147483647]. (read-only)
    seed: -1
    # 'lockstep': advance exactly one step when the command answering the current step arrives
    # (its header stamp = the stamp of the measurements it answers; deterministic, as fast as the
    # graph allows). 'realtime': a wall-clock timer at `rate`. (read-only)
    mode: lockstep
    # Hz (wall clock), realtime mode: steps per second; 0: 1/dt, i.e. real time.
    # Range [0, 10000]. (read-only)
    rate: 0.0
    # steps per episode; episode_stats (diagnostic_msgs/DiagnosticStatus, the node's own count)
    # and episode_end (std_msgs/UInt64, the episode index) are published after the last one. 0: the scenario's `episode_steps`. Range [0, 1e9]. (read-only)
    episode_steps: 0
    # start the next episode right after episode_end; false: wait for the `reset` service.
    auto_reset: false
    # s (simulated), realtime mode: a command older than this (by its stamp; unstamped: by its
    # arrival) stops the robot. Range [0.001, 3600].
    command_timeout: 0.5
    # s (wall), lockstep mode: an unanswered step is advanced with the robot stopped after this
    # long; 0: wait for ever (the deterministic choice). Range [0, 3600].
    lockstep_timeout: 0.0
    # s (wall), lockstep mode: unanswered measurements are re-sent this often (same stamp, so a
    # lost message cannot dead-lock the loop; receivers drop duplicates); 0: never.
    # Range [0, 3600].
    resend_period: 1.0
    # s (wall), lockstep mode: step 0 is published this long after a controller (a publisher on
    # the command topic) appears, so late-matching subscribers (a recorder) miss nothing.
    # Range [0, 60]. (read-only)
    start_settle: 0.3
    # lockstep mode: step 0 also waits until both ground-truth topics have at least this many
    # subscribers (aicon-run passes its watcher + recorder, so they see every step); 0: no wait.
    # Range [0, 1000]. (read-only)
    start_subscribers: 0
    # s: simulated time of the first step; > 0 because a zero stamp means "unstamped" in ROS.
    # Range [0.001, 1e9]. (read-only)
    start_time: 1.0
    # on reset, restart simulated time at start_time; false: time goes on (never backwards).
    reset_clock: false
    # cmd_vel type: TwistStamped (true) or geometry_msgs/Twist (false; in lockstep an unstamped
    # command answers the current step). (read-only)
    stamped: true
    # frame of ground truth (nav_msgs/Odometry) and root of the TF tree. (read-only)
    world_frame: world
    # robot body frame: frame_id of the measurements, child of odom_frame in the TF. (read-only)
    base_frame: base_link
    # odometry frame: /tf world_frame -> odom_frame -> base_frame. (read-only)
    odom_frame: odom
    # publish /tf world_frame -> odom_frame -> base_frame every step (odom -> base_link: dead
    # reckoning of the velocity sensor's readings; world -> odom: the rest, so world -> base_link
    # is the ground truth) and /tf_static base_frame -> camera_frame (optical axes). (read-only)
    publish_tf: true
    # publish ground_truth/markers (visualization_msgs/MarkerArray in world_frame: robot, target,
    # obstacles with their radii) every step. (read-only)
    publish_markers: true
    # virtual pinhole camera on the robot (optical axis = body x, level, at the origin):
    # camera/camera_info (sensor_msgs/CameraInfo) and camera/detection (sensor_msgs/RegionOfInterest:
    # the target's box from the true bearing and visual angle, edges with camera_pixel_noise, empty
    # when not wholly in the image) every step. (read-only)
    camera: false
    # px, virtual camera image width. Range [2, 100000]. (read-only)
    camera_width: 1280
    # px, virtual camera image height. Range [1, 100000]. (read-only)
    camera_height: 720
    # deg, virtual camera horizontal opening. Range [1, 179]. (read-only)
    camera_hfov_deg: 120.0
    # px, std of each box edge of the virtual detector. Range [0, 100]. (read-only)
    camera_pixel_noise: 0.5
    # frame_id of the virtual camera's messages. (read-only)
    camera_frame: camera_optical
    # queue depth of the publishers (reliable) and of the command subscription.
    # Range [1, 10000]. (read-only)
    qos_depth: 10
