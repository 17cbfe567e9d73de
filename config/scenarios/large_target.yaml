# Target manipulation: a large target (visual divergence is the more informative regularity).
extends: base.yaml
description: target radius 3 m
target:
  radius: 3.0
criterion:
  task_error: 0.5
