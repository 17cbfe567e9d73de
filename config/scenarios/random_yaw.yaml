# Random start yaw: the robot does not start facing the target (360 deg sensor: it still sees it).
extends: base.yaml
description: random start yaw
start:
  yaw_offset_range: 3.14159
criterion:
  task_error: 0.5
