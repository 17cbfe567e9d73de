# E1: acceleration control. Commands are body accelerations [ax, ay, alpha], integrated under
# constant acceleration over each step, limited by robot.accel_limit / yaw_accel_limit and then
# by the speed limits. Velocity measurements stay available.
extends: base.yaml
description: acceleration control (E1)
actuation: acceleration
criterion:
  task_error: 0.5
