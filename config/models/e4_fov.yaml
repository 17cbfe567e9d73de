# E4 restricted field of view: interconnections are masked while the target is outside the FOV
# (the sensor sends nothing); a goal term penalises the belief's probability that the bearing
# lies outside the FOV, 1 - p_visible with p_visible = P(|theta| < fov/2) under N(mu, sigma^2)
# (a scalar visibility likelihood as in Mengers et al., kept to the goal).
extends: base
name: e4_fov
description: restricted field of view, visibility goal term
goals:
  - distance_error
  - distance_variance
  - distance_std
  - {name: out_of_view, fn: out_of_view, weight: w_out_of_view, args: {estimator: target, label: theta, reference: half_fov}}
params:
  half_fov: 0.7853981633974483   # rad: 90 deg FOV, config/scenarios/e4_fov.yaml
  w_out_of_view: 200.0
