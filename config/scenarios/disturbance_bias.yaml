# Disturbance: sensor bias. The velocity sensor reports vx 0.3 m/s too high throughout, and the
# bearing is off by 0.1 rad during [6, 12) s.
extends: base.yaml
description: constant velocity bias, temporary bearing bias
sensors:
  velocity:
    bias: [0.3, 0.0, 0.0]                 # m/s, m/s, rad/s
  visual:
    bias_windows: [[6.0, 12.0, 0.1, 0.0, 0.0, 0.0]]  # [t0, t1, theta, phi, theta_dot, phi_dot]
criterion:
  task_error: 0.5
