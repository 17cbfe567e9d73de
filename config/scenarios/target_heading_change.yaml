# Heading changes at constant speed 3 m/s: the target turns by 90 deg, then reverses.
extends: base.yaml
description: target turns 90 deg at 5 s and reverses at 10 s, 3 m/s
target:
  motion: scripted
  random_heading: true
  segments:
    - {t: 0.0, vel: [3.0, 0.0], frame: world}
    - {t: 5.0, vel: [0.0, 3.0], frame: world}
    - {t: 10.0, vel: [0.0, -3.0], frame: world}
criterion:
  task_error: 0.5
