# The authors' thesis case: a target fleeing along the line of sight at 4 m/s.
extends: base.yaml
description: target flees along the line of sight, 4 m/s
target:
  motion: scripted
  segments:
    - {t: 2.0, vel: [4.0, 0.0], frame: line_of_sight}
criterion:
  task_error: 0.5
