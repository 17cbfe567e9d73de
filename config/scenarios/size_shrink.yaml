# Target manipulation: the target shrinks from radius 1 m to 0.3 m during 4-10 s.
extends: base.yaml
description: target radius 1 -> 0.3 m over [4, 10] s
target:
  size_profile: [[4.0, 1.0], [10.0, 0.3]]
criterion:
  task_error: 0.5
