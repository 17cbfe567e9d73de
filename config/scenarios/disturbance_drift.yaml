# Disturbance: an external drift (current, wind) pushes the robot at 1.5 m/s for [4, 12) s;
# the velocity sensor (odometry-like) does not see it.
extends: base.yaml
description: external drift 1.5 m/s during [4, 12) s, unseen by the velocity sensor
disturbances:
  drift: [[4.0, 12.0, 1.5, 0.0]]         # [t0, t1, vx, vy] world frame, m/s
  drift_seen_by_velocity_sensor: false
criterion:
  task_error: 0.5
