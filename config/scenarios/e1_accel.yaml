# E1: acceleration control. Commands are body accelerations [ax, ay, alpha], integrated under
# constant acceleration over each step, limited by robot.accel_limit / yaw_accel_limit and then
# by the speed limits. Velocity measurements stay available. An acceleration actuator is
# noisy (slip, torque ripple): 2 m/s^2 per component, so integrated commands alone drift; the
# velocity sensor gives them their reference (without it, e1_accel_no_vel, the paper's failure).
extends: base.yaml
description: acceleration control (E1), actuation noise 2 m/s^2
actuation: acceleration
robot:
  actuation_noise:
    abs_std: [2.0, 2.0, 0.0]
criterion:
  task_error: 0.5
