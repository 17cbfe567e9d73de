# E3: the target reports its velocity (channel target/vel, robot body frame); the robot's own
# velocity is not measured (no z^vel constraint: the robot belief follows R1 and the network).
extends: base
name: e3_target_vel
description: target velocity measured, robot velocity not
interconnections:
  - {name: target_vel, constraint: direct.object_velocity, estimators: [target], channels: [target/vel], noise: sigma_target_vel, adapt_noise: true}
  - theta
  - phi
  - R3
  - R4
params:
  sigma_target_vel: [0.1, 0.1]   # m/s; the world's sensor adds 0.05
