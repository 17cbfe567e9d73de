# Target running at the robot along the line of sight at 4 m/s (the robot must back off).
extends: base.yaml
description: target runs at the robot, 4 m/s
target:
  motion: scripted
  segments:
    - {t: 2.0, vel: [-4.0, 0.0], frame: line_of_sight}
criterion:
  task_error: 0.5
