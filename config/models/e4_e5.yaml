# E4 + E5 (paper Fig. "extensions"): restricted field of view with camera-like measurements:
# the E5 edge interconnections, weighted by the E4 visibility estimate.
extends: e4_fov
name: e4_e5
description: restricted field of view and camera edges
interconnections:
  - vel
  - visible
  - {name: edges, constraint: e5_edges.edges, estimators: [target], channels: [target/edges], noise: sigma_edges, weighted_by: visibility.p, adapt_noise: true}
  - {name: R3R4, constraint: e5_edges.parallax_and_divergence, estimators: [robot, target], channels: [target/edges_dot], noise: sigma_edges_dot, floor: floor_edges_dot, weighted_by: visibility.p}
params:
  sigma_edges: [0.02, 0.02]
  sigma_edges_dot: [0.002, 0.002]
  floor_edges_dot: [0.002, 0.002]
