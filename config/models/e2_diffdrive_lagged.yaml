# E2 (differential drive) whose wheels lag their commands: R1 predicts the body velocity that
# the wheel commands' forward kinematics ask for, approached as 1 - exp(-t/tau) within
# acceleration limits (r1_robot_velocity.lagged_differential_drive). The default for the MuJoCo
# differential drive. Its servo values are the scene's (config/mujoco/diffdrive.xml), read off
# open-loop step responses of the MuJoCo robot (test_mujoco_world.py holds them to it), not
# fitted to any task run.
extends: e2_diffdrive
name: e2_diffdrive_lagged
description: differential-drive robot, wheel-speed commands through lagged, torque-limited wheels
# The iterated update's covariance at the prior mean (docs/design.md "Iterated EKF with a line
# search"): chosen on the 2-D stand-ins in config/mujoco/ (seeds 100-119), where the last
# iterate's grew sure of a wrong distance once the robot lags, never on MuJoCo runs.
filter:
  iterations: 2
  covariance_at: prior
estimators:
  - name: robot
    labels: [vx, vy, wz]
    forward: r1_robot_velocity.lagged_differential_drive
    inputs: [action]
    process_noise: q_robot
    agility: agility_robot
    prior: {mean: prior_mean_robot, std: prior_std_robot}
  - like: target           # moves with the robot's mean velocity over the tick (it lags)
    forward: r2_target_frame.object_in_robot_frame_tick_mean
    inputs: [robot, robot@before]
params:
  actuation_lag: [0.085, 0.085, 0.08]  # s; first tick of a small step (chassis + wheel inertia / kv)
  actuation_accel_max: 4.2       # m/s^2; torque limit 3 N m per wheel of radius 0.1 m, 13.4 kg
  actuation_yaw_accel_max: 20.0  # rad/s^2
