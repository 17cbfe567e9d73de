# Ablation (paper Sec. "Composition Adapts Automatically"): motion parallax removed.
extends: base
name: no_r3
description: base without the R3 motion-parallax interconnection
interconnections: [vel, theta, phi, R4]
