# E1 acceleration control: the robot estimator integrates commanded accelerations
# [a_x, a_y, alpha] (constant over dt); everything else as in the base model.
extends: base
name: e1_accel
description: acceleration-controlled holonomic robot
action:
  # Look-ahead of 20 steps (1 s) holding the candidate action. After one step the distance
  # depends on the acceleration only through dt^2 and on the velocity through dt, so the
  # gradient is a PD law whose damping-to-stiffness ratio is dt = 0.05 s whatever the gain: no
  # gain damps the double integrator (limit cycle at full acceleration, 2.3 m). Over T = 1 s
  # that ratio is T (docs/design.md "Core").
  horizon: 20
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
  # d g/d a ~ (T^2/2) d g/d d: gain 0.3 gives a ~ 1.7 (e - T v), damping ratio ~0.65; 0.1-0.6
  # all give <= 0.07 m (4 seeds); the update's own term 0.9 - k*2w(T^2/2)^2 leaves (-1, 1)
  # above ~0.7 (gain 10: full-acceleration cycling, 3 m). Yaw gain 0: no goal term depends on heading and a spun-up yaw rate never decays.
  gain: [0.3, 0.3, 0.0]
  q_robot: [0.2, 0.2, 0.2]  # velocity now integrates a known command
