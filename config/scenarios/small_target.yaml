# Target manipulation: a small target (motion parallax is the more informative regularity).
extends: base.yaml
description: target radius 0.3 m
target:
  radius: 0.3
criterion:
  task_error: 0.5
