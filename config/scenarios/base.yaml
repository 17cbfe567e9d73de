# Base scenario of the paper's testbed: holonomic velocity-controlled robot, 360° visual sensor,
# stationary target. Every key the simulator knows is listed here with its default; an empty
# scenario file gives exactly these values. Sources of the defaults: [paper] the paper's testbed
# section, [thesis] the thesis simulator (shared/notes/aicon-method.md), [ours] our choice where
# both are silent. Units: SI (m, s, rad) unless the key name says otherwise (fov_deg, rate_hz).
# Other scenarios start with `extends: base.yaml` and list only what differs (mappings merge key
# by key; lists replace). Unknown keys and out-of-range values are rejected with the key path.

name: base                    # label used in logs and results (default: file name)
description: stationary target, holonomic velocity control, 360 deg sensor
seed: 0                       # int >= 0; PRNG seed of the run (start bearing, noise, drop-outs)
dt: 0.05                      # s, (0, 10]; control/simulation step [thesis]
actuation: velocity           # velocity: command [vx, vy, wz] body frame (base)
                              # acceleration: command [ax, ay, alpha] body frame (E1)
                              # diffdrive: command [v_left, v_right] wheel velocities (E2)
episode_steps: 300            # int >= 1; steps per episode (sim_node publishes episode_end) [paper]
desired_distance: 10.0        # m, > 0; d* for the controller; the world itself ignores it [thesis]

robot:
  speed_limit: 8.0            # m/s, > 0; limit on the norm of (vx, vy) [thesis]
  yaw_rate_limit: 3.0         # rad/s, > 0; limit on |wz| (also for diffdrive) [thesis]
  accel_limit: 8.0            # m/s^2, > 0; E1: limit on the norm of (ax, ay); a lagged servo's
  yaw_accel_limit: 6.0        # rad/s^2, > 0;   acceleration limits too (actuation_lag) [ours]
  actuation_lag: 0.0          # s, >= 0, one number or [vx, vy, wz]; velocity and diffdrive:
                              # first-order lag of the velocity servo (MuJoCo's velocity
                              # actuators: mass / kv); 0 = the command at once [ours]
  wheel_separation: 0.5       # m, > 0; E2: distance between the wheels [ours]
  wheel_speed_limit: 8.0      # m/s, > 0; E2: limit on each wheel's velocity [ours]
  radius: 0.3                 # m, >= 0; robot disc for collision checks (0 = point) [ours]
  actuation_noise:            # Gaussian noise on the applied command, per component:
    abs_std: [0.0, 0.0, 0.0]  #   std = sqrt(abs_std^2 + (rel_std * |command|)^2); one number or
    rel_std: [0.0, 0.0, 0.0]  #   a list of 3 (diffdrive uses the first 2: left, right) [ours]

start:
  distance: 20.0              # m, > 0, or [min, max]: drawn uniformly per run; robot start
                              # distance from the target centre [thesis]
  bearing: random             # rad or `random` (uniform in (-pi, pi]): world direction from the
                              # target to the robot's start [thesis]
  yaw_offset: 0.0             # rad; start yaw = facing the target + yaw_offset [ours]
  yaw_offset_range: 0.0       # rad, [0, pi]; plus uniform random in [-range, range] (pi = random yaw)
  velocity: [0.0, 0.0, 0.0]   # initial body velocity [vx, vy, wz] (m/s, m/s, rad/s)

target:
  position: [0.0, 0.0]        # m, world position at t = 0
  radius: 1.0                 # m, > 0 [thesis]
  size_profile: []            # [[t, radius], ...]: radius piecewise linear in time, constant
                              # before the first and after the last point; overrides `radius`
  motion: stationary          # stationary | constant | scripted
  # motion: constant uses
  #   speed: 4.0              # m/s, >= 0 [thesis: moving targets at 4 m/s]
  #   heading: random         # rad (world frame) or `random` (uniform, drawn per run)
  # motion: scripted uses
  #   segments:               # piecewise-constant velocity; each lasts until the next one starts
  #     - {t: 0.0, vel: [2.0, 0.0], frame: world}
  #                           # t: start time (s), increasing; vel: [vx, vy] (m/s) in `frame`:
  #                           #   world; line_of_sight (x from the robot to the target: [2, 0]
  #                           #   flees, [0, 2] circles the robot counter-clockwise); robot_heading
  #                           #   (x along the robot's yaw). Before the first t the target rests.
  #   random_heading: false   # rotate world-frame segments by one random angle per run
  heading_oscillation:        # any motion: the velocity direction is rotated by
    amplitude: 0.0            #   amplitude * sin(2 pi frequency t + phase)   (rad)
    frequency: 0.0            #   Hz, >= 0
    phase: 0.0                #   rad

obstacles: []                 # E6: list of circular obstacles, each
                              #   {position: [x, y], radius: 1.0, velocity: [0, 0], frame: start}
                              # frame start (default): position and velocity in the start frame
                              # (origin at the target, x axis towards the robot's start position),
                              # so obstacles lie in the same place relative to a random start;
                              # frame world: world coordinates. Collisions (robot disc touching an
                              # object) are reported in ground truth, the robot passes through.

sensors:
  fov_deg: 360.0              # deg, (0, 360]; opening angle of the visual and camera sensors,
                              # centred on the robot's x axis (E4); an object is seen when its
                              # centre's bearing is inside; 360 = all around [paper]
  # Every sensor has the same keys. Noise per component x:
  #   x + bias(t) + scale(t) * sqrt(abs_std^2 + (rel_std * |x|)^2) * N(0, 1)
  # std/bias: one number or a list with one entry per component. A sensor delivers (mask True)
  # when enabled, due (rate_hz), not in a dropout window and not dropped at random; otherwise its
  # channels are masked and hold their last value. Windows are [t0, t1) in seconds.
  #   enabled: bool
  #   abs_std, rel_std, bias: per component (units of the component; rel_std is a fraction)
  #   dropout_rate: [0, 1], probability that a delivery is lost (visual, camera: per object)
  #   dropout_windows: [[t0, t1], ...]
  #   rate_hz: >= 0, update rate (0 = every step); between updates: masked
  #   noise_windows: [[t0, t1, scale], ...]: std multiplied by scale (>= 0) inside
  #   bias_windows: [[t0, t1, b_1, ..., b_C], ...]: bias added inside
  velocity:                   # robot body velocity [vx, vy, wz]; channel `vel`
    enabled: true
    abs_std: 0.01             # [ours; thesis silent]
    rel_std: 0.0
    bias: 0.0
    dropout_rate: 0.0
    dropout_windows: []
    rate_hz: 0.0
    noise_windows: []
    bias_windows: []
  visual:                     # per object [theta, phi, theta_dot, phi_dot]; channels
    enabled: true             # target/theta ... and obstacle{i}/theta ...
    abs_std: [0.02, 0.0, 0.0, 0.0]   # [thesis: 0.02 rad on theta]
    rel_std: [0.0, 0.02, 0.02, 0.02] # [thesis: 2 % on phi, theta_dot, phi_dot]
    bias: 0.0
    dropout_rate: 0.0
    dropout_windows: []
    rate_hz: 0.0
    noise_windows: []
    bias_windows: []
  camera:                     # E5: per object [right_edge, left_edge, right_rate, left_rate] with
    enabled: false            # right = theta - phi/2, left = theta + phi/2; channels
    abs_std: [0.02, 0.02, 0.0, 0.0]  # target/edges, target/edges_dot [ours, like theta]
    rel_std: [0.0, 0.0, 0.02, 0.02]  # [ours, like the rates]
    bias: 0.0
    dropout_rate: 0.0
    dropout_windows: []
    rate_hz: 0.0
    noise_windows: []
    bias_windows: []
  target_velocity:            # E3: the target's own velocity (world velocity rotated into the
    enabled: false            # robot's body frame, not relative); channel target/vel
    abs_std: 0.05             # m/s [ours]
    rel_std: 0.0
    bias: 0.0
    dropout_rate: 0.0
    dropout_windows: []
    rate_hz: 0.0
    noise_windows: []
    bias_windows: []

disturbances:
  drift: []                   # [[t0, t1, vx, vy], ...]: external world-frame velocity (m/s) added
                              # to the robot's motion inside [t0, t1) (current, wind, slip)
  drift_seen_by_velocity_sensor: false  # false: like wheel odometry, the velocity sensor reports
                              # only the actuated velocity; true: it reports the drift too
  kicks: []                   # [{t: 5.0, dx: 0.0, dy: 0.0, dyaw: 0.0, object: robot}, ...]:
                              # sudden displacement (world frame, m and rad) of the robot or the
                              # target (object: robot | target) at time t > 0

criterion:                    # success criterion, read by `aicon-experiment scenarios` and the tests
  expect: pass                # pass | fail (fail: the scenario demonstrates a known failure)
  task_error: 0.10            # m; pass: mean |d - d*| over `window` and seeds <= this
                              # (expect fail: the failure shows as an error > this)
  window: [100, 300]          # steps over which the errors are averaged
  worst_seed: null            # m or null; pass also needs every seed's mean error <= this
  collisions: 0               # number of seeds allowed to collide with anything
  nees: [0.3, 3.0]            # honest uncertainty: mean ((d_hat - d) / sigma_d)^2 inside
  outside_3sigma: 0.05        # and at most this share of steps with |d_hat - d| > 3 sigma_d
  honest: [d]                 # states judged by both honesty bounds (NEES per dimension; the
                              # 3-sigma tail of chi^2): d, theta, target_vel, radius, robot_vel
  unobservable: false         # expect fail: the online diagnosis must name an unobservable
                              # direction; expect pass: it must name none
