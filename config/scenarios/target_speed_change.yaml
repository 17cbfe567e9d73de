# Speed changes of a target moving in a fixed (random) world direction: 1 -> 4 -> 2 m/s.
extends: base.yaml
description: target speed changes 1 -> 4 -> 2 m/s, random heading
target:
  motion: scripted
  random_heading: true
  segments:
    - {t: 0.0, vel: [1.0, 0.0], frame: world}
    - {t: 5.0, vel: [4.0, 0.0], frame: world}
    - {t: 10.0, vel: [2.0, 0.0], frame: world}
criterion:
  task_error: 0.5
