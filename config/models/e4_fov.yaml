# E4 restricted field of view (paper Sec. "Systematic Variations", E4): a visibility estimator
# p_visible, tied to the target's bearing relative to the FOV and to the sighting flag, weights
# the visual interconnections (their noise variance is divided by p): out of view they fall
# silent, and in the look-ahead an action that loses the target promises less information,
# which the distance-uncertainty terms of the goal penalise (regularities/e4_visibility.py).
# A tick with no sighting conditions the bearing on "not in view" (unseen: below), and the
# look-ahead counts the weighted interconnections then too, so turning the target back into
# view pays off. No goal term of its own. half_fov is the sensor's: aicon-run and
# aicon-experiment set it from the scenario's sensors.fov_deg; the value below serves runs by
# hand.
extends: base
name: e4_fov
description: restricted field of view, visibility estimate weighting the visual interconnections

# The look-ahead spans 5 ticks (0.25 s): a one-tick look-ahead sees the bearing's drift
# towards the FOV edge only once the target sits on the soft edge, too late to turn back
# (e4_e5 lost the target in 3 of 10 seeds; docs/design.md "Core").
action:
  horizon: 5
  labels: [vx, vy, wz]
  limits:
    - {indices: [0, 1], param: v_max}      # xy speed norm
    - {indices: [2], param: omega_max}     # |yaw rate|

channel_sizes:
  target/visible: 1

estimators:
  - robot
  - target
  - name: visibility
    labels: [p]
    forward: e4_visibility.visibility
    inputs: [target]
    process_noise: q_visibility
    prior: {mean: prior_mean_visibility, std: prior_std_visibility}

interconnections:
  - vel
  # a tick with no sighting also tells the bearing "not in view" (negative information)
  - {name: visible, constraint: e4_visibility.sighting, estimators: [visibility], channels: [target/visible], noise: sigma_visible,
     unseen: {estimator: target, label: theta, half_angle: half_fov, miss: p_miss}}
  - {name: theta, constraint: direct.bearing, estimators: [target], channels: [target/theta], noise: sigma_theta, weighted_by: visibility.p, adapt_noise: true}
  - {name: phi, constraint: direct.visual_angle, estimators: [target], channels: [target/phi], noise: sigma_phi, weighted_by: visibility.p, adapt_noise: true}
  - {name: R3, constraint: r3_motion_parallax.motion_parallax, estimators: [robot, target], channels: [target/theta_dot], noise: sigma_theta_dot, floor: floor_theta_dot, weighted_by: visibility.p}
  - {name: R4, constraint: r4_visual_divergence.visual_divergence, estimators: [robot, target], channels: [target/phi_dot], noise: sigma_phi_dot, floor: floor_phi_dot, weighted_by: visibility.p}

params:
  half_fov: 0.7853981633974483   # rad, half the sensor's opening angle (90 deg)
  fov_edge: 0.05                 # rad, softness of the FOV edge in the visibility forward model
  visibility_memory: 0.5         # lambda: share of p carried over per tick
  sigma_visible: 0.3             # std of the sighting constraint
  p_miss: 0.05                   # detector misses a target in view 1 in 20 ticks (assumed, not fit)
  weight_floor: 0.01             # smallest weight (largest noise inflation, 100x variance)
  q_visibility: [0.1]
  prior_mean_visibility: [1.0]
  prior_std_visibility: [0.3]
