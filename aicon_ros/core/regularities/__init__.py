"""One module per regularity (paper Sec. "Implementation in AICON" and "Systematic Variations").

Forward models: f(x, inputs, params) -> x'. Constraints: c(states, z, params) -> residual,
with `states` the connected estimators' means in the configured order and `z` the configured
channels concatenated; every constraint is affine in z. Sign conventions: docs/design.md.
"""
