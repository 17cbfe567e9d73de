# Target moving across the line of sight (circling the robot counter-clockwise) at 3 m/s.
extends: base.yaml
description: target circles the robot across the line of sight, 3 m/s
target:
  motion: scripted
  segments:
    - {t: 2.0, vel: [0.0, 3.0], frame: line_of_sight}
criterion:
  task_error: 0.5
