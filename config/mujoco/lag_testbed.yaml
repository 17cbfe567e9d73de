# The 2-D testbed with the MuJoCo holonomic base's servo (config/mujoco/holonomic.xml: lag
# m/kv = 0.1 s, at most 10 m/s^2 and ~22 rad/s^2) and the camera's 120 degree view: the world on
# which the lagged models' look-ahead and gains are chosen, so that the MuJoCo runs judge them
# out of sample (docs/design.md "MuJoCo world"). Not in the scenario suite.
# aicon-experiment scenarios config/mujoco/lag_testbed.yaml --model e4_fov_lagged --first-seed 100
extends: ../scenarios/base.yaml
name: lag_testbed
description: stationary target, velocity servo with 0.1 s lag and force limits, 120 degree view
robot:
  actuation_lag: 0.1
  accel_limit: 10.0
  yaw_accel_limit: 22.0
sensors:
  fov_deg: 120.0
