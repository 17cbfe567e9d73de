# The moving-target condition at 2 m/s (issue 36's acceptance case for the MuJoCo world):
# moving_target.yaml (constant velocity, random heading) at half its speed. Kept beside the
# MuJoCo scenes, not in config/scenarios/, so the testbed's scenario suite is unchanged.
# aicon-run config/mujoco/moving_target_2ms.yaml --world mujoco
extends: ../scenarios/moving_target.yaml
name: moving_target_2ms
description: target at constant velocity 2 m/s, random heading
target:
  speed: 2.0
criterion:
  task_error: 1.0
