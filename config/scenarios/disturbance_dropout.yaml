# Disturbance: measurement drop-outs. 30 % of the visual deliveries are lost at random, all visual
# measurements are lost for [6, 9) s, and velocity arrives at 5 Hz only.
extends: base.yaml
description: random and scripted visual drop-outs, slow velocity sensor
sensors:
  visual:
    dropout_rate: 0.3
    dropout_windows: [[6.0, 9.0]]
  velocity:
    rate_hz: 5.0
criterion:
  task_error: 0.5
