# Disturbance: sudden displacements ("kicks") of the robot and of the target.
extends: base.yaml
description: robot kicked at 5 s and 10 s, target kicked at 12 s
disturbances:
  kicks:
    - {t: 5.0, dx: 4.0, dy: 0.0, dyaw: 0.0, object: robot}     # m, m, rad, world frame
    - {t: 10.0, dx: 0.0, dy: -4.0, dyaw: 0.8, object: robot}
    - {t: 12.0, dx: 5.0, dy: 5.0, object: target}
criterion:
  task_error: 0.5
