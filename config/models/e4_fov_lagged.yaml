# E4 (restricted field of view) on a robot whose velocity servo lags its commands: R1 predicts
# the body velocity approaching the command as 1 - exp(-t/tau) within acceleration limits
# (r1_robot_velocity.lagged_velocity_control) instead of following it at once. The default for
# the MuJoCo holonomic base (aicon-mujoco-batch, aicon-run --world mujoco). Its servo values are
# the scene's physics (config/mujoco/holonomic.xml; test_mujoco_world.py holds them to the
# robot's open-loop step responses), not fitted to any task run.
extends: e4_fov
name: e4_fov_lagged
description: restricted field of view, robot velocity through a lagged, force-limited servo
# The iterated update's covariance at the prior mean (docs/design.md "Iterated EKF with a line
# search"): chosen on the 2-D stand-ins in config/mujoco/ (seeds 100-119), where the last
# iterate's grew sure of a wrong distance once the robot lags, never on MuJoCo runs.
filter:
  iterations: 2
  covariance_at: prior
# A look-ahead of 4 ticks (0.2 s, two lags): chosen on the 2-D testbed with this servo
# (config/mujoco/lag_testbed.yaml, seeds 100-119, mean |d - d*|: horizon 3 0.22 m, 4 0.068 m,
# 5 (e4_fov's) 0.12 m, 6 0.11 m, 8 0.17 m; e4_fov without the lag 0.7 m at horizon 3), never
# on MuJoCo runs.
action:
  horizon: 4
  labels: [vx, vy, wz]
  limits:
    - {indices: [0, 1], param: v_max}      # xy speed norm
    - {indices: [2], param: omega_max}     # |yaw rate|
estimators:
  - name: robot
    labels: [vx, vy, wz]
    forward: r1_robot_velocity.lagged_velocity_control
    inputs: [action]
    process_noise: q_robot
    agility: agility_robot
    prior: {mean: prior_mean_robot, std: prior_std_robot}
  - like: target           # moves with the robot's mean velocity over the tick (it lags)
    forward: r2_target_frame.object_in_robot_frame_tick_mean
    inputs: [robot, robot@before]
  - visibility
params:
  actuation_lag: [0.1, 0.1, 0.1]  # s; holonomic.xml: mass 10 kg / kv 100 N s/m; yaw 0.45 kg m^2 / 4.5
  actuation_accel_max: 10.0      # m/s^2; force range 100 N / 10 kg
  actuation_yaw_accel_max: 22.0  # rad/s^2; torque range / yaw inertia of the base
