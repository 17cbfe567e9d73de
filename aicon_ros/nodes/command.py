"""The command side of aicon_node, free of ROS: the last check between a controller's step and
the publish, the same for the AICON model and every baseline.

* **Guard** (:func:`safe_command`): a command that is not finite, or not of the action's size,
  is never published: all zeros instead (event ``non_finite``). A finite one is held to the
  model's action limits once more (event ``clipped`` when that changed it beyond the core's
  own round-off, else ``ok``): a group of several components (xy speed) is bounded in norm, a
  single component (yaw rate, one wheel) in magnitude. A limit that is not finite and
  non-negative zeroes the command (``non_finite``).
* The runtime hands the guarded command back to its controller's state (the action the next
  prediction uses), so the filter predicts with what was published.
"""

from __future__ import annotations

import math

import numpy as np


def safe_command(action, n: int, limit_groups) -> tuple[np.ndarray, str]:
    """Final guard before publishing: returns (command, event) by the rules above.

    ``limit_groups``: [(indices, limit)] as in the model's action limits.
    Plain Python on purpose: it runs on every tick, between the step and the publish.
    """
    a = np.asarray(action, dtype=np.float64).ravel()
    if a.shape != (n,):
        return np.zeros(n), "non_finite"
    out = [float(x) for x in a]
    if not all(math.isfinite(x) for x in out):
        return np.zeros(n), "non_finite"
    event = "ok"
    for indices, limit in limit_groups:
        if not math.isfinite(limit) or limit < 0:
            return np.zeros(n), "non_finite"
        norm = math.sqrt(sum(out[i] * out[i] for i in indices))
        # The core projects too; tolerate its float round-off.
        if norm > limit * (1.0 + 1e-9):
            event = "clipped"
        if norm > limit:
            for i in indices:
                out[i] *= limit / norm
    return np.asarray(out), event
