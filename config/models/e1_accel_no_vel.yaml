# E1 without robot velocity measurements: the paper's one failure case. Integrated
# accelerations have no absolute velocity reference, so the robot's velocity (and with it the
# distance) is not observable; aicon_node's diagnostics report the growing variance.
# With noise-free actuation the known accelerations would still ground it (0.08 m); the E1
# scenarios' actuators are noisy (2 m/s^2), as real ones: docs/design.md "Core", look-ahead.
extends: e1_accel
name: e1_accel_no_vel
description: acceleration control, no robot velocity measurement (expected failure)
interconnections: [theta, phi, R3, R4]
