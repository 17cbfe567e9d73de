# E2 + E6 (paper Fig. "extensions"): the differential-drive robot of e2_diffdrive with the
# obstacle estimators and safety goals of e6_obstacles. `extends` takes one parent, so the E2
# parts (action, robot forward model, wheel parameters) are restated from e2_diffdrive.yaml.
extends: e6_obstacles
name: e2_e6
description: differential-drive robot among three obstacles
# The look-ahead spans 2 ticks: within one tick a differential drive's position does not depend
# on its yaw rate, so a one-tick look-ahead lets the obstacle terms only brake, never steer
# (the robot met the first obstacle at full speed: 32 of 300 trials collided). Two ticks are
# the shortest span in which turning moves the robot (docs/design.md "Core").
action:
  horizon: 2
  labels: [v_left, v_right]
  limits:
    - {indices: [0], param: wheel_speed_max}
    - {indices: [1], param: wheel_speed_max}
estimators:
  - name: robot
    labels: [vx, vy, wz]
    forward: r1_robot_velocity.differential_drive
    inputs: [action]
    process_noise: q_robot
    agility: agility_robot
    prior: {mean: prior_mean_robot, std: prior_std_robot}
  - target
  - obstacle0
  - obstacle1
  - obstacle2
params:
  # with the 2-tick look-ahead, 300 seeds: 0.8 m collided once in 100, 0.85 and 0.9 m never
  # (task error 0.23 / 0.25 m), 1.0 m stalls longer (0.31 m in 100); 0.9 m keeps a margin
  d_safety: 0.9
  wheel_separation: 0.5
  wheel_speed_max: 8.0
  gain: [2.0, 2.0]
