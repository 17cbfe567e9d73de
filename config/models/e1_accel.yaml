# E1 acceleration control: the robot estimator integrates commanded accelerations
# [a_x, a_y, alpha] (constant over dt); everything else as in the base model.
extends: base
name: e1_accel
description: acceleration-controlled holonomic robot
action:
  labels: [ax, ay, alpha]
  limits:
    - {indices: [0, 1], param: accel_max}
    - {indices: [2], param: yaw_accel_max}
estimators:
  - name: robot
    labels: [vx, vy, wz]
    forward: r1_robot_velocity.acceleration_control
    inputs: [action]
    process_noise: q_robot
    prior: {mean: prior_mean_robot, std: prior_std_robot}
  - target
params:
  accel_max: 8.0            # m/s^2, the world's default limit
  yaw_accel_max: 6.0        # rad/s^2, the world's default limit
  # d g/d a is ~dt times smaller than d g/d v and nothing damps velocity but the look-ahead's
  # v*dt term: a high gain makes it a near-deadbeat law (sweep: 1000-10000 all give ~0.45 m).
  # Yaw gain 0: no goal term depends on heading and a spun-up yaw rate never decays.
  gain: [1000.0, 1000.0, 0.0]
  q_robot: [0.2, 0.2, 0.2]  # velocity now integrates a known command
