# Combination: differential drive (E2) among obstacles (E6).
extends: [e2_diffdrive.yaml, e6_obstacles.yaml]
description: differential drive with obstacles (E2 + E6)
criterion:
  task_error: 0.5
