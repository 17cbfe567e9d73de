# Stop and go: the target alternates between 3 m/s (random world heading) and rest.
extends: base.yaml
description: target stops and goes (3 m/s / rest, every 2.5 s)
target:
  motion: scripted
  random_heading: true
  segments:
    - {t: 0.0, vel: [3.0, 0.0], frame: world}
    - {t: 2.5, vel: [0.0, 0.0], frame: world}
    - {t: 5.0, vel: [3.0, 0.0], frame: world}
    - {t: 7.5, vel: [0.0, 0.0], frame: world}
    - {t: 10.0, vel: [-3.0, 0.0], frame: world}
    - {t: 12.5, vel: [0.0, 0.0], frame: world}
criterion:
  task_error: 0.5
