# Disturbance: noisy actuation; the applied velocity differs from the command.
extends: base.yaml
description: actuation noise 0.3 m/s, 0.1 rad/s plus 10 % of the command
robot:
  actuation_noise:
    abs_std: [0.3, 0.3, 0.1]
    rel_std: 0.1
criterion:
  task_error: 0.5
