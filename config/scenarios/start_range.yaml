# Start distances from 2 m to 40 m (uniform per run), d* = 10 m: inside and far outside d*.
extends: base.yaml
description: start 2-40 m away (random per run), d* = 10 m
start:
  distance: [2.0, 40.0]
criterion:
  task_error: 0.5
  window: [200, 300]
  worst_seed: 0.5             # 0.05 d*: from every start distance
