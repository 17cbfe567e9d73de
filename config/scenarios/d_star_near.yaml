# A near desired distance: d* = 3 m (target radius 1 m), start 20 m away.
extends: base.yaml
description: d* = 3 m
desired_distance: 3.0
criterion:
  task_error: 0.15            # 0.05 d*
