# E1 without robot velocity measurements: the paper's single failure case (integrated
# acceleration has no absolute velocity reference).
extends: e1_accel.yaml
description: acceleration control without velocity measurements (E1, expected failure)
sensors:
  velocity:
    enabled: false
