# E5 camera-like measurements: edge bearings replace theta and phi; R3 and R4 become one
# interconnection over both edge rates (regularities/e5_edges.py).
extends: base
name: e5_camera
description: camera edges, combined R3+R4 interconnection
interconnections:
  - vel
  - {name: edges, constraint: e5_edges.edges, estimators: [target], channels: [target/edges], noise: sigma_edges, adapt_noise: true}
  - {name: R3R4, constraint: e5_edges.parallax_and_divergence, estimators: [robot, target], channels: [target/edges_dot], noise: sigma_edges_dot, floor: floor_edges_dot}
params:
  sigma_edges: [0.02, 0.02]      # where the message reports no variance
  sigma_edges_dot: [0.002, 0.002]
  floor_edges_dot: [0.002, 0.002]
