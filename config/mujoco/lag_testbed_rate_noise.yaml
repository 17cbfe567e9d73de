# The holonomic stand-in (lag_testbed.yaml: the MuJoCo base's servo, 120 degree view) with the
# camera chain's rate error: white noise of 0.1 rad/s on theta_dot and phi_dot, reported
# (aicon-mujoco-batch measured 0.1-0.5 rad/s rms from frame differences at 320x240;
# docs/notes/2026-12-24-mujoco-camera-rates.md). Not in the scenario suite.
# aicon-experiment scenarios config/mujoco/lag_testbed_rate_noise.yaml --model e4_fov_lagged --first-seed 100
extends: lag_testbed.yaml
name: lag_testbed_rate_noise
description: lag testbed with the camera's rate noise (0.1 rad/s on both rates)
sensors:
  visual:
    abs_std: [0.02, 0.0, 0.1, 0.1]
