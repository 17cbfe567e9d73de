# Disturbance: sensor noise level changes over time (all visual channels and the velocity
# sensor five times noisier for 5-10 s).
extends: base.yaml
description: noise x5 on visual and velocity sensors during [5, 10) s
sensors:
  visual:
    noise_windows: [[5.0, 10.0, 5.0]]     # [t0, t1, std scale]
  velocity:
    noise_windows: [[5.0, 10.0, 5.0]]
criterion:
  task_error: 0.5
