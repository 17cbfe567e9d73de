"""Online diagnosis of an unobservable direction in the filter's joint belief (ROS-free,
numpy; used by aicon_node's diagnostics and by the scenario suite alike).

When the encoded regularities cannot pin a combination of states, measurements remove nothing
from its variance while prediction keeps adding process noise: the largest eigenvalue of the
joint covariance grows at every sample. The paper's one failure is of this kind: with
acceleration control and no velocity measurement (E1 without z^vel), a common velocity of robot
and target changes no measurement, so "robot.vy + target.vy" (the integration constant of the
acceleration) drifts unboundedly.

Rule (:class:`UnobservableMonitor`): sample the joint covariance at a fixed period; if its
largest eigenvalue has grown at each of the last `window` samples and by more than `growth`
(relative) over them, report that eigenvector, named by its dominant states. Only periods in
which the network was *excited* count: the robot moved (a robot at rest cannot see its
distance either, which is no failure of the model) and its interconnections had data (a target
out of view is not observed, which is no failure either); a period without excitation restarts
the count.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Direction:
    """A direction in the joint state: the states that make it up and its variance."""

    components: tuple  # ((label, weight), ...) by decreasing |weight|, |weight| >= 0.25
    variance: float

    def describe(self) -> str:
        parts = []
        for i, (label, w) in enumerate(self.components):
            sign = "-" if w < 0 else ("+" if i else "")
            parts.append(f"{sign} {abs(w):.2f} {label}".strip())
        return " ".join(parts)


def dominant_direction(cov, labels, min_weight=0.25) -> Direction:
    """The eigenvector of the largest eigenvalue of `cov`, sign fixed so that its largest
    component is positive, with its states of weight at least `min_weight`."""
    vals, vecs = np.linalg.eigh(np.asarray(cov, dtype=np.float64))
    v = vecs[:, -1]
    v = v * np.sign(v[np.argmax(np.abs(v))])
    order = np.argsort(-np.abs(v))
    comps = tuple((labels[i], float(v[i])) for i in order if abs(v[i]) >= min_weight)
    return Direction(comps, float(vals[-1]))


MIN_SPEED = 0.5  # m/s: mean robot speed over a period for it to count as excited
MIN_DATA = 0.8  # share of ticks with every interconnection applied, for the same


def excited(speeds, applied) -> bool:
    """Whether a period excited the network: mean speed (m/s, per tick) above MIN_SPEED and
    every interconnection applied in at least MIN_DATA of the ticks (`applied`: ticks x
    interconnections, bool)."""
    speeds = np.asarray(speeds, dtype=np.float64)
    applied = np.asarray(applied, dtype=bool)
    if speeds.size == 0:
        return False
    return bool(speeds.mean() > MIN_SPEED and np.all(applied.mean(axis=0) >= MIN_DATA))


class UnobservableMonitor:
    """Watches sampled joint covariances for a direction whose variance keeps growing."""

    def __init__(self, labels, window: int = 3, growth: float = 0.1):
        self.labels = list(labels)
        self.window = int(window)
        self.growth = float(growth)
        self.history: deque[float] = deque(maxlen=self.window + 1)
        self.last: Direction | None = None

    def reset(self) -> None:
        self.history.clear()
        self.last = None

    def sample(self, cov, excited: bool = True) -> Direction | None:
        """Add one sample (`excited`: the robot moved and the interconnections had data over
        the period that ends here); returns the growing direction, or None while all is
        well."""
        cov = np.asarray(cov, dtype=np.float64)
        if not excited or not np.all(np.isfinite(cov)):
            self.reset()
            return None
        self.last = dominant_direction(cov, self.labels)
        self.history.append(self.last.variance)
        return self.growing()

    def growing(self) -> Direction | None:
        if len(self.history) < self.window + 1:
            return None
        h = np.asarray(self.history)
        if np.all(np.diff(h) > 0.0) and (h[-1] - h[0]) > self.growth * max(h[0], 1e-12):
            return self.last
        return None
