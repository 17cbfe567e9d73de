# Target manipulation: the target grows from radius 1 m to 3 m during 4-10 s.
extends: base.yaml
description: target radius 1 -> 3 m over [4, 10] s
target:
  size_profile: [[4.0, 1.0], [10.0, 3.0]]   # [t (s), radius (m)], piecewise linear
criterion:
  task_error: 0.5
