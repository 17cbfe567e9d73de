# Size changes while moving: a target at 2 m/s (random heading) grows 0.5 -> 2.5 m over
# [3, 8] s, then shrinks to 1 m over [10, 13] s.
extends: base.yaml
description: moving target (2 m/s) grows 0.5 -> 2.5 m and shrinks to 1 m
target:
  motion: constant
  speed: 2.0
  heading: random
  size_profile: [[0.0, 0.5], [3.0, 0.5], [8.0, 2.5], [10.0, 2.5], [13.0, 1.0]]
criterion:
  task_error: 0.5
