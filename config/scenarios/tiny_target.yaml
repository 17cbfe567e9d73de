# The smallest target of the size family, 0.2 m.
extends: base.yaml
description: target radius 0.2 m
target:
  radius: 0.2
criterion:
  task_error: 0.5
