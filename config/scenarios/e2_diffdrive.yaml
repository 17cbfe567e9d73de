# E2: differential drive. Commands are wheel velocities [v_left, v_right] (m/s); forward
# kinematics v = (v_l + v_r)/2, wz = (v_r - v_l)/wheel_separation, vy = 0.
extends: base.yaml
description: differential-drive robot (E2)
actuation: diffdrive
robot:
  wheel_separation: 0.5       # m
  wheel_speed_limit: 8.0      # m/s per wheel
criterion:
  task_error: 0.5
