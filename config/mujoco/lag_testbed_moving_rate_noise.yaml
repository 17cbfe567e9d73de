# The holonomic stand-in with the camera's rate noise (lag_testbed_rate_noise.yaml) and the
# MuJoCo moving-target case's target (moving_target_2ms.yaml: constant 2 m/s, random heading).
# Not in the scenario suite.
# aicon-experiment scenarios config/mujoco/lag_testbed_moving_rate_noise.yaml --model e4_fov_lagged --first-seed 100
extends: lag_testbed_rate_noise.yaml
name: lag_testbed_moving_rate_noise
description: lag testbed with the camera's rate noise, target moving at 2 m/s
target:
  motion: constant
  speed: 2.0
  heading: random
criterion:
  task_error: 1.0
