# Combination: restricted field of view (E4) with camera-like measurements (E5).
extends: [e4_fov.yaml, e5_camera.yaml]
description: 90 deg field of view with camera-like measurements (E4 + E5)
criterion:
  task_error: 0.5
