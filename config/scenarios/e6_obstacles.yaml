# E6: circular obstacles between the robot's start and the target (start frame: origin at the
# target, x towards the robot's start, so the layout is the same for every random start).
extends: base.yaml
description: three obstacles between start and target (E6)
obstacles:
  - {position: [14.0, 0.5], radius: 1.0, frame: start}
  - {position: [9.0, -3.0], radius: 1.5, frame: start}
  - {position: [11.0, 4.0], radius: 0.8, velocity: [0.0, -0.3], frame: start}
criterion:
  task_error: 0.5
