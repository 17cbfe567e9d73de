# E1 without robot velocity measurements: the paper's single failure case (integrated
# acceleration has no absolute velocity reference).
extends: e1_accel.yaml
description: acceleration control without velocity measurements (E1, expected failure)
sensors:
  velocity:
    enabled: false
criterion:
  expect: fail
  task_error: 1.0             # the paper: behaviour fails
  unobservable: true          # and the diagnosis names the unobservable velocity
