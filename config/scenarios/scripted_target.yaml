# General scripted target motion: rests, moves in the world, circles the robot (velocity
# relative to the line of sight), flees, with a heading oscillation on top.
extends: base.yaml
description: scripted piecewise target velocity with heading oscillation
target:
  motion: scripted
  segments:
    - {t: 2.0, vel: [3.0, 0.0], frame: world}          # 2-5 s: 3 m/s along a random direction
    - {t: 5.0, vel: [0.0, 2.0], frame: line_of_sight}  # 5-9 s: circles the robot, 2 m/s
    - {t: 9.0, vel: [1.5, 0.0], frame: line_of_sight}  # 9-12 s: flees from the robot
    - {t: 12.0, vel: [2.0, 0.0], frame: robot_heading} # from 12 s: along the robot's heading
  random_heading: true        # world-frame segments rotated by one random angle per run
  heading_oscillation: {amplitude: 0.4, frequency: 0.25, phase: 0.0}  # rad, Hz, rad
criterion:
  task_error: 0.5
