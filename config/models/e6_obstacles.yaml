# E6 obstacles: one estimator per obstacle with the target's forward model and interconnections,
# and a safety goal E[max(0, d_safety - (d_i - r_i))^2] per obstacle, on the clearance from the
# obstacle's surface (the paper prints min(0, d_safety - d_i)^2: see docs/design.md "Core"). `foreach` expands an entry once per value, replacing {i}.
extends: base
name: e6_obstacles
description: three obstacles (config/scenarios/e6_obstacles.yaml), safety margin goal
channel_sizes:
  foreach: {var: i, values: [0, 1, 2]}
  "obstacle{i}/theta": 1
  "obstacle{i}/phi": 1
  "obstacle{i}/theta_dot": 1
  "obstacle{i}/phi_dot": 1
estimators:
  - robot
  - target
  - name: "obstacle{i}"
    foreach: {var: i, values: [0, 1, 2]}
    labels: [theta, d, vx, vy, r]
    forward: r2_target_frame.object_in_robot_frame
    inputs: [robot]
    angles: [theta]
    process_noise: q_obstacle
    manoeuvre: manoeuvre_obstacle
    prior: {mean: prior_mean_obstacle, std: prior_std_obstacle}
interconnections:
  - vel
  - theta
  - phi
  - R3
  - R4
  - {name: "obstacle{i}/theta", foreach: {var: i, values: [0, 1, 2]}, constraint: direct.bearing, estimators: ["obstacle{i}"], channels: ["obstacle{i}/theta"], noise: sigma_theta}
  - {name: "obstacle{i}/phi", foreach: {var: i, values: [0, 1, 2]}, constraint: direct.visual_angle, estimators: ["obstacle{i}"], channels: ["obstacle{i}/phi"], noise: sigma_phi}
  - {name: "obstacle{i}/R3", foreach: {var: i, values: [0, 1, 2]}, constraint: r3_motion_parallax.motion_parallax, estimators: [robot, "obstacle{i}"], channels: ["obstacle{i}/theta_dot"], noise: sigma_theta_dot, floor: floor_theta_dot}
  - {name: "obstacle{i}/R4", foreach: {var: i, values: [0, 1, 2]}, constraint: r4_visual_divergence.visual_divergence, estimators: [robot, "obstacle{i}"], channels: ["obstacle{i}/phi_dot"], noise: sigma_phi_dot, floor: floor_phi_dot}
goals:
  - distance_error
  - distance_variance
  - distance_std
  - {name: "obstacle{i}/safety", foreach: {var: i, values: [0, 1, 2]}, fn: safety_margin, weight: w_safety, args: {estimator: "obstacle{i}", label: d, reference: d_safety, radius_index: 4}}
params:
  d_safety: 0.7             # m from the obstacle surface (radius_index 4 = r): robot 0.3 + 0.4 slack (0.6: 1 of 20 seeds collided; 0.7: 0 of 100)
  w_safety: 250.0           # large: an obstacle still uncertain at the start repels (20-seed sweep over d_safety, w_safety)
  # Obstacles: the target's 5-state model without a size rate (obstacles keep their size).
  q_obstacle: [0.0001, 0.001, 0.05, 0.05, 0.001]
  manoeuvre_obstacle: [0.01, 0.1, 0.5, 0.5, 0.05]
  prior_mean_obstacle: [0.0, 15.0, 0.0, 0.0, 1.0]
  prior_std_obstacle: [3.14159, 10.0, 0.5, 0.5, 1.0]
