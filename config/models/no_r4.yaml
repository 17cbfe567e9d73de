# Ablation: visual divergence removed.
extends: base
name: no_r4
description: base without the R4 visual-divergence interconnection
interconnections: [vel, theta, phi, R3]
