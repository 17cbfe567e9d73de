"""The paper's comparison protocol, where the learned baselines' training and the comparison
(:mod:`aicon_ros.experiments.compare`) must agree: a policy meets the starts it is evaluated on.

* **Start distance** (:data:`START_DISTANCE`): drawn uniformly from [15, 25] m per episode or
  trial (d* = 10 m; the base scenario file starts at 20 m); the start bearing is random in the
  scenario files already.
"""

START_DISTANCE = [15.0, 25.0]  # m, [min, max]
