# E5: camera-like measurements: image bearings of the object's right and left edges and their
# rates instead of (theta, phi, theta_dot, phi_dot).
extends: base.yaml
description: camera-like edge measurements (E5)
sensors:
  visual:
    enabled: false
  camera:
    enabled: true
criterion:
  task_error: 0.5
