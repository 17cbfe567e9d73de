# Starting inside d*: 4 m from the target with d* = 10 m (the robot must back off, and must
# not run away).
extends: base.yaml
description: start 4 m away, d* = 10 m
start:
  distance: 4.0
criterion:
  task_error: 0.5
  window: [200, 300]
  worst_seed: 0.5             # 0.05 d*: from every start
