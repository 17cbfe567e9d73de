# Noisier sensors (3x the base noise everywhere; the sensors report it).
extends: base.yaml
description: visual and velocity noise 3x
sensors:
  velocity:
    abs_std: 0.03
  visual:
    abs_std: [0.06, 0.0, 0.0, 0.0]
    rel_std: [0.0, 0.06, 0.06, 0.06]
criterion:
  task_error: 0.5
