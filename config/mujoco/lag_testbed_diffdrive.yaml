# The 2-D testbed with the MuJoCo differential drive's servo (config/mujoco/diffdrive.xml, read
# off its open-loop step responses: lags 0.085 s forward, 0.08 s in yaw, at most 4.2 m/s^2 and
# 20 rad/s^2) and the camera's 120 degree view: where e2_diffdrive_lagged's look-ahead is
# chosen, so that the MuJoCo runs judge it out of sample. Not in the scenario suite.
# aicon-experiment scenarios config/mujoco/lag_testbed_diffdrive.yaml --model e2_diffdrive_lagged --first-seed 100
extends: ../scenarios/e2_diffdrive.yaml
name: lag_testbed_diffdrive
description: differential drive, wheels with 0.085 s lag and torque limits, 120 degree view
robot:
  actuation_lag: [0.085, 0.085, 0.08]
  accel_limit: 4.2
  yaw_accel_limit: 20.0
sensors:
  fov_deg: 120.0
