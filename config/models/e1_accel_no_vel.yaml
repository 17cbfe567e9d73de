# E1 without robot velocity measurements: the paper's one failure case. Integrated
# accelerations have no absolute velocity reference, so the robot's velocity (and with it the
# distance) is not observable; aicon_node's diagnostics report the growing variance.
# In our world (noise-free actuation, start at rest) the known accelerations still ground it
# and the robot keeps d* (0.08 m): docs/design.md "Core", look-ahead horizon.
extends: e1_accel
name: e1_accel_no_vel
description: acceleration control, no robot velocity measurement (expected failure)
interconnections: [theta, phi, R3, R4]
