# Target manipulation: a large target (visual divergence is the more informative regularity).
extends: base.yaml
description: target radius 3 m
target:
  radius: 3.0
