# The paper's moving-target condition: the target moves at constant velocity (4 m/s [thesis]) in a
# direction drawn at random per run.
extends: base.yaml
description: target at constant velocity 4 m/s, random heading
target:
  motion: constant
  speed: 4.0                  # m/s
  heading: random             # rad (world) or random
criterion:
  task_error: 0.5
