# Target motion tied to the robot: the target flees along the line of sight at 3 m/s from 2 s
# on (the robot must follow; the constant-velocity assumption holds only in the robot's eyes).
extends: base.yaml
description: target flees along the line of sight, 3 m/s
target:
  motion: scripted
  segments:
    - {t: 2.0, vel: [3.0, 0.0], frame: line_of_sight}
criterion:
  task_error: 0.5
