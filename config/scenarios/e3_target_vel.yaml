# E3: the target reports its own velocity (IMU-equipped target) in the robot's body frame; the
# robot loses its own velocity measurements. The target moves so that its velocity matters.
extends: moving_target.yaml
description: target velocity measured, robot velocity not (E3)
sensors:
  velocity:
    enabled: false
  target_velocity:
    enabled: true
    abs_std: 0.05             # m/s
criterion:
  task_error: 0.5
