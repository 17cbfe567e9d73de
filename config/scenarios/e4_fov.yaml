# E4: restricted field of view; outside it no visual measurement of the object arrives.
extends: base.yaml
description: 90 deg field of view (E4)
sensors:
  fov_deg: 90.0
criterion:
  task_error: 0.5
