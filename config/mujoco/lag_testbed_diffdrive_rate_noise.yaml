# The differential-drive stand-in (lag_testbed_diffdrive.yaml: the MuJoCo drive's wheels, 120
# degree view) with the camera chain's rate error, white noise of 0.1 rad/s on theta_dot and
# phi_dot, reported (as lag_testbed_rate_noise.yaml). Not in the scenario suite.
# aicon-experiment scenarios config/mujoco/lag_testbed_diffdrive_rate_noise.yaml --model e2_diffdrive_lagged --allow-mismatch --first-seed 100
extends: lag_testbed_diffdrive.yaml
name: lag_testbed_diffdrive_rate_noise
description: differential-drive lag testbed with the camera's rate noise (0.1 rad/s on both rates)
sensors:
  visual:
    abs_std: [0.02, 0.0, 0.1, 0.1]
