# A far desired distance: d* = 25 m, start 10 m away (inside d*).
extends: base.yaml
description: d* = 25 m, start 10 m away
desired_distance: 25.0
start:
  distance: 10.0
criterion:
  task_error: 1.25            # 0.05 d*
