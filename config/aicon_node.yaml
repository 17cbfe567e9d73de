# aicon_node parameters (a ROS 2 params file):
#   aicon-node --ros-args --params-file config/aicon_node.yaml
# The node declares every key with type, description and range (`ros2 param describe`).
# (read-only): fixed at start-up; the others may change at runtime (ros2 param set, or the
# SetParameters service); invalid values are rejected with a reason and the old value stays.
/**:
  ros__parameters:
    # what computes the command behind the same inputs, watchdog and guard: 'aicon' (the model)
    # or a baseline of the paper: parallax_only, fixed_strategy (their filter model + hand-made
    # policy), ppo, recurrent_ppo (the shipped learned policies); a baseline fixes its model
    # (leave `model` at base). Hand baselines also declare policy_params.<name> (k_lat,
    # sigma_explore, k_lon, sigma_soft, k_yaw; read-only; defaults per baseline from
    # aicon_ros/baselines/hand.py DEFAULT_POLICY, so not set here). (read-only)
    controller: aicon
    # a managed (lifecycle) node: starts unconfigured and is configured, activated, deactivated,
    # cleaned up and shut down through the standard lifecycle services (aicon-lifecycle); false: a
    # plain node, commanding from the start. (read-only)
    managed: false
    # AICON model: a name from config/models/ (base, no_r3, no_r4, extensions) or a path to a model
    # YAML. (read-only)
    model: base
    # message type on 'velocity': 'twist_stamped' (geometry_msgs/TwistStamped, body frame) or
    # 'odometry' (nav_msgs/Odometry: its twist in the child frame; its covariance diagonal, where
    # > 0, as the measurement noise). (read-only)
    velocity_input: twist_stamped
    # what starts a control tick: 'measurements' (a complete measurement set with one stamp; lock-
    # step and lowest latency), 'visual' (each visual measurement set; velocity and target
    # velocity sampled at its stamp: sensors not stamped together, a robot) or 'timer' (fixed
    # rate on the node clock). (read-only)
    trigger: measurements
    # s of stamp, trigger 'visual': a tick's velocity is interpolated between the messages just
    # before and after the visual stamp when both are at most this far from it, else the nearer
    # one within it is used; none within it: the tick runs without a velocity measurement.
    # Range [0.0001, 10].
    velocity_max_age: 0.1
    # Hz: control timer in trigger 'timer'; input-timeout watchdog otherwise. Range [0.1, 1000].
    # (read-only)
    rate: 20.0
    # s (wall clock): how long a measurement set may wait for its missing topics before the tick
    # runs with what arrived. Range [0, 10].
    partial_set_timeout: 0.05
    # topics a complete set needs; [''] derives them from the model's channels. (read-only)
    required_inputs: [""]
    # s on the node clock without a required input -> zero commands until stopped, then silence.
    # Range [0.01, 3600].
    input_timeout: 0.5
    # m/s and rad/s: measured speed below which the robot counts as stopped. Range [0, 100].
    stop_speed: 0.05
    # zero commands sent at most before going quiet on input timeout. Range [1, 100000].
    stop_ticks: 10
    # publish cmd_vel as TwistStamped (true) or Twist (false). (read-only)
    stamped: true
    # frame_id of published commands.
    frame_id: base_link
    # measurement subscriptions: 'best_effort' (sensor data) or 'reliable'. (read-only)
    qos_reliability: best_effort
    # measurement subscription queue depth. Range [1, 1000]. (read-only)
    qos_depth: 5
    # measurements read from and commands written as CDR bytes (aicon_ros/cdr.py: no rclpy
    # message objects on the latency path); false: rclpy's conversion. (read-only)
    raw_messages: true
    # publish aicon/beliefs every tick.
    publish_beliefs: true
    # publish aicon/status every tick.
    publish_status: true
    # publish aicon/markers (visualization_msgs/MarkerArray in frame_id: target estimate, its
    # 2-sigma ellipse, the d* circle, the command) every tick.
    publish_markers: true
    # compute per-regularity gradient contributions (slower step) for aicon/status. (read-only)
    contributions: false
    # threads of XLA's CPU pool for the step, set before JAX's CPU backend starts (0: one per
    # CPU); the environment's PJRT_NPROC or NPROC wins. One is fastest for the step's chain of
    # tiny kernels. Range [0, 256]. (read-only)
    xla_threads: 1
    # JAX persistent compilation cache directory; '' disables it. (read-only)
    jax_cache_dir: "~/.cache/aicon_ros/jax"
    # s on the node clock between /diagnostics messages. Range [0.05, 3600]. (read-only)
    diagnostics_period: 1.0
    # s: median core step time above which diagnostics WARN. Range [1e-06, 10].
    step_time_warn: 0.005
    # s: median core step time above which diagnostics ERROR. Range [1e-06, 10].
    step_time_error: 0.025
    # diagnostics periods in which a combination of states no measurement informs must grow
    # before it is reported unobservable. Range [1, 1000]. (read-only)
    unobservable_window: 1
    # relative change of the unseen combination's variance over the window that still counts
    # (-0.5: it may shrink by less than half). Range [-1, 1e+06]. (read-only)
    unobservable_growth: -0.5
    # variance of an unobservable combination at which WARN becomes ERROR. Range [1e-12, 1e+300].
    # (read-only)
    unobservable_error_variance: 10000.0
    # m/s: |velocity component| above this is rejected as a sensor fault. Range [0, 1e+06]. (read-
    # only)
    max_input_speed: 100.0
    # rad/s: |yaw rate| above this is rejected. Range [0, 1e+06]. (read-only)
    max_input_yaw_rate: 100.0
    # rad/s: |bearing/visual-angle rate| above this is rejected. Range [0, 1e+06]. (read-only)
    max_input_angle_rate: 100.0
    # objects per visual message; larger messages are dropped. Range [1, 100000]. (read-only)
    max_objects: 64
    # consecutive older stamps after which the source counts as restarted (filter reset). Range [1,
    # 100000]. (read-only)
    reset_after_out_of_order: 5
    # Core model parameters: every entry of config/models/<model>.yaml `params` is declared as
    # model_params.<name> with the model file's value as default. Runtime-safe (no recompile):
    # d_desired, the goal weights, gain, leak, saturation_knee and the action limits (v_max,
    # omega_max, ...); the others (dt, noise, priors) are read-only.
    model_params:
      # m: desired distance d* to the target (aicon-run sets it from the scenario).
      d_desired: 10.0
