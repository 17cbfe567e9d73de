# The paper's base model (Sec. "Implementation in AICON"): robot velocity estimator (R1),
# target estimator in the robot frame (R1 + R2), interconnections R3, R4 and the one-to-one
# constraints for z^vel, theta, phi; goal E[(d - d*)^2]. Conventions: docs/design.md.
name: base
description: holonomic velocity-controlled robot keeping distance d_desired to a target

filter:
  iterations: 2             # iterated EKF updates (Gauss-Newton); docs/design.md "Core"
  # break_nis: absent = a break's inflation leaves the NIS at the gate (the least jump passing
  # it); 1 = the jump's maximum-likelihood size (docs/design.md "Break size"; used by no model)
  # covariance_at: last (absent) = the iterated update's covariance at its last iterate; prior =
  # at the prior mean (docs/design.md "Iterated EKF with a line search"; the lagged models)

action:
  labels: [vx, vy, wz]
  limits:
    - {indices: [0, 1], param: v_max}      # xy speed norm
    - {indices: [2], param: omega_max}     # |yaw rate|

channel_sizes:
  vel: 3
  target/theta: 1
  target/phi: 1
  target/theta_dot: 1
  target/phi_dot: 1
  target/vel: 2
  target/edges: 2
  target/edges_dot: 2

estimators:
  - name: robot
    labels: [vx, vy, wz]
    forward: r1_robot_velocity.velocity_control
    inputs: [action]
    process_noise: q_robot
    agility: agility_robot        # actuation disturbances: noise that rises while innovations stay large
    prior: {mean: prior_mean_robot, std: prior_std_robot}
  - name: target
    labels: [theta, d, vx, vy, r, r_dot]
    forward: r2_target_frame.object_in_robot_frame
    inputs: [robot]          # the robot's *predicted* belief
    angles: [theta]
    process_noise: q_target
    manoeuvre: manoeuvre_target   # innovation check: what can change at once (ekf.py)
    manoeuvre_repeat: manoeuvre_repeat_target  # ... and at a break soon after another one
    agility: agility_target       # what keeps changing while innovations stay large
    prior: {mean: prior_mean_target, std: prior_std_target}

# Applied in this order at every tick (docs/design.md, "Step order"). floor: model-error std
# added to the noise; adapt_noise: the sensor's noise level adapts when it is noisier than it
# reports (docs/design.md "Core"; only for the visual one-to-one constraints); second_order:
# true (used by no shipped model) counts a curved constraint's linearisation error as noise
# (docs/design.md, "Linearisation error as noise"); match_floor: true (used by no shipped
# model) matches the floor to the innovations below its configured bound (docs/design.md,
# "Matched rate floor").
interconnections:
  - {name: vel, constraint: direct.robot_velocity, estimators: [robot], channels: [vel], noise: sigma_vel}
  - {name: theta, constraint: direct.bearing, estimators: [target], channels: [target/theta], noise: sigma_theta, adapt_noise: true}
  - {name: phi, constraint: direct.visual_angle, estimators: [target], channels: [target/phi], noise: sigma_phi, adapt_noise: true}
  - {name: R3, constraint: r3_motion_parallax.motion_parallax, estimators: [robot, target], channels: [target/theta_dot], noise: sigma_theta_dot, floor: floor_theta_dot, noise_like: theta}
  - {name: R4, constraint: r4_visual_divergence.visual_divergence, estimators: [robot, target], channels: [target/phi_dot], noise: sigma_phi_dot, floor: floor_phi_dot, noise_like: phi}

# g = sum of weight * term. w_distance_error = w_distance_variance gives the exact
# E[(d - d*)^2] (paper Eq. 8); distance_std is the thesis's sigma_d term.
goals:
  - {name: distance_error, fn: squared_error, weight: w_distance_error, args: {estimator: target, label: d, reference: d_desired}}
  - {name: distance_variance, fn: variance, weight: w_distance_variance, args: {estimator: target, label: d}}
  - {name: distance_std, fn: std, weight: w_distance_std, args: {estimator: target, label: d}}

params:
  dt: 0.05                  # s; thesis and issue
  d_desired: 10.0           # m; paper testbed / thesis
  v_max: 8.0                # m/s; thesis
  omega_max: 3.0            # rad/s; thesis
  leak: 0.9                 # thesis: a <- 0.9 a - k grad
  gain: [4.0, 4.0, 1.5]     # k (physical units); from the closed-loop sweep, docs/design.md "Core"
  saturation_knee: 0.9      # soft limit in the look-ahead is the identity below 90 % of a limit
  w_distance_error: 5.0     # thesis weight on (d - d*)^2
  w_distance_variance: 5.0  # same weight: exact E[(d - d*)^2]
  w_distance_std: 10.0      # thesis weight on sigma_d
  sigma_vel: [0.01, 0.01, 0.01]  # measurement std where a message reports none (0 or NaN)
  sigma_theta: 0.02
  sigma_phi: 0.005
  sigma_theta_dot: 0.002
  sigma_phi_dot: 0.002
  floor_theta_dot: 0.002
  floor_phi_dot: 0.001
  q_robot: [0.6, 0.6, 0.3]       # process noise density per sqrt(s) of the commanded velocity
  agility_robot: [1.0, 1.0, 0.5] # at the highest manoeuvre level: covers 0.3 m/s + 10 % actuation noise
  q_target: [0.0001, 0.0001, 0.014142, 0.014142, 0.0001, 0.000001]  # velocity: sqrt(2) x 0.01, the resting noise it had when the resting level still added agility
  manoeuvre_target: [0.05, 1.0, 0.6, 0.6, 0.01, 0.12]  # one jump: bearing, distance, velocity, size
  manoeuvre_repeat_target: [0.05, 1.0, 0.6, 0.6, 0.1, 0.12]  # within jump_memory of the last: the size too
  jump_memory: 1.0               # s; how long a jump makes the next one a repeat (decay time)
  agility_target: [0.0, 0.0, 1.0, 1.0, 0.0, 0.03]  # velocity and growth rate keep changing
  prior_mean_robot: [0.0, 0.0, 0.0]
  prior_std_robot: [0.5, 0.5, 0.5]
  prior_mean_target: [0.0, 15.0, 0.0, 0.0, 1.0, 0.0]
  prior_std_target: [3.14159, 10.0, 2.0, 2.0, 1.0, 0.0001]
  innovation_gate: 9.0           # NIS beyond which an innovation is an outlier (3 sigma in 1-D)
  jump_gate: 100.0               # beyond which it is a jump at once (10 sigma)
  inflation_max: 1.0e4           # largest manoeuvre-noise multiple beta of one update
  manoeuvre_adaptation: 0.05     # rate of the manoeuvre level (log variance per tick)
  manoeuvre_level_min: 0.0001    # lowest manoeuvre level (variance multiplier)
  manoeuvre_level_max: 1.0       # highest
  noise_adaptation: 0.05         # rate of the sensor noise level (log variance per tick)
  noise_level_max: 100.0         # largest variance multiple over the reported noise
  floor_level_min: 0.01          # match_floor only: smallest floor variance multiple (10 % in std)
  noise_jump: 1.0                # log level added at once by an excess right after one of the other sign
  shared_noise_deadzone: 0.75    # log level a rate channel's sensor must exceed before the rate shares it
  innovation_memory: 0.1         # averaging rate of the innovation sign statistics
  cov_floor: 1.0e-11             # jitter added to every covariance diagonal (keeps P > 0); 1e-9 was a random walk on r (docs/design.md)
  measurement_bound: 1.0e6       # |z| at or above: channel invalid
  state_bound: 1.0e4             # |mean| or std at or above: estimator reset to its prior
