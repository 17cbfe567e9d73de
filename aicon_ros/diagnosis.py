"""Online diagnosis of an unobservable direction in the filter's joint belief (ROS-free,
numpy; used by aicon_node's diagnostics and by the scenario suite alike).

When the encoded regularities cannot pin a combination of states, no measurement carries
information about it, while prediction keeps adding process noise. The paper's one failure
is of this kind: with acceleration control and no velocity measurement (E1 without z^vel), a
common velocity of robot and target changes no measurement (R3 and R4 see only their
difference), so that combination, the integration constant of the acceleration, drifts
without bound.

Rule (:class:`UnobservableMonitor`), evaluated once per period (aicon_node: its diagnostics
period) from
- the joint covariance P at the end of the period, and
- W, the Fisher information of every measurement update of the period summed (the core's
  info["information"], H^T (G R G^T)^-1 H per interconnection):
the eigenvalues mu of P^(1/2) W P^(1/2) are the shares of variance the period's measurements
remove along its eigen-directions. The directions with mu < `seen` (numerically zero: no
measurement depends on them at all) form the unseen subspace; it is unobservable when it is
present in each of the last `window` + 1 periods and its variance at the end is at least
(1 + `growth`) times that at the start (default -0.5: no measurement reduces it, so it shrinks
by less than half; the unseen direction of E1 without velocity turns as the robot moves, so
its variance need not grow from one period to the next, while in every other scenario of the
suite no unseen direction exists at all), while every estimator it involves received
measurements (a target out of view is not observed, which is no fault of the regularities).
Only periods in which the robot moved count (at rest the distance is not observable either,
which is no failure of the model); a period at rest, or without any measurement, restarts the
count. The report names the direction by its dominant states.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

MIN_SPEED = 0.5  # m/s: mean robot speed over a period for it to count


@dataclass(frozen=True)
class Direction:
    """A direction in the joint state: the states that make it up and its variance."""

    components: tuple  # ((label, weight), ...) by decreasing |weight|, |weight| >= 0.25
    variance: float
    information: float  # share of its variance one period's measurements remove

    def describe(self) -> str:
        parts = []
        for i, (label, w) in enumerate(self.components):
            sign = "-" if w < 0 else ("+" if i else "")
            parts.append(f"{sign} {abs(w):.2f} {label}".strip())
        return " ".join(parts)


def unseen_subspace(cov, information, labels, seen, min_weight=0.25) -> Direction | None:
    """The directions of state space whose variance the accumulated `information` reduces by
    less than `seen` (relative to that variance), as one Direction: the combination of
    largest variance within them, with the subspace's total variance. None if there is none.
    (A common velocity of robot and target is two such directions, x and y.)"""
    p = np.asarray(cov, dtype=np.float64)
    w = np.asarray(information, dtype=np.float64)
    vals, vecs = np.linalg.eigh(0.5 * (p + p.T))
    root = vecs * np.sqrt(np.clip(vals, 0.0, None))  # P = root root^T
    m = root.T @ w @ root
    mu, u = np.linalg.eigh(0.5 * (m + m.T))
    k = int(np.sum(mu < seen))
    if k == 0:
        return None
    basis, _ = np.linalg.qr(root @ u[:, :k])  # orthonormal, in state coordinates
    sub = basis.T @ p @ basis
    lam, v = np.linalg.eigh(0.5 * (sub + sub.T))
    d = basis @ v[:, -1]
    d = d * np.sign(d[np.argmax(np.abs(d))])
    order = np.argsort(-np.abs(d))
    comps = tuple((labels[i], float(d[i])) for i in order if abs(d[i]) >= min_weight)
    return Direction(comps, float(np.trace(sub)), float(max(mu[k - 1], 0.0)))


class UnobservableMonitor:
    """Watches, period by period, for a direction no measurement sees whose variance grows."""

    def __init__(self, labels, window: int = 1, growth: float = -0.5, seen: float = 1e-9):
        self.labels = list(labels)
        self.window = int(window)
        self.growth = float(growth)
        self.seen = float(seen)
        self.history: deque[Direction] = deque(maxlen=self.window + 1)

    def reset(self) -> None:
        self.history.clear()

    def _measured(self, d: Direction, information) -> bool:
        """Whether every estimator of the direction got information this period."""
        names = {label.split(".", 1)[0] for label, _ in d.components}
        diag = np.diagonal(information)
        for name in names:
            idx = [i for i, lab in enumerate(self.labels) if lab.split(".", 1)[0] == name]
            if not np.any(diag[idx] > 0.0):
                return False
        return True

    def sample(self, cov, information, moving: bool = True) -> Direction | None:
        """Add one period: covariance at its end, information summed over it, whether the
        robot moved. Returns the unobservable direction, or None while all is well."""
        cov = np.asarray(cov, dtype=np.float64)
        information = np.asarray(information, dtype=np.float64)
        if (not moving or not np.any(information)
                or not (np.all(np.isfinite(cov)) and np.all(np.isfinite(information)))):
            self.reset()
            return None
        d = unseen_subspace(cov, information, self.labels, self.seen)
        if d is None or not self._measured(d, information):
            self.reset()
            return None
        self.history.append(d)
        if len(self.history) < self.window + 1:
            return None
        first, last = self.history[0], self.history[-1]
        if last.variance >= (1.0 + self.growth) * first.variance:
            return last
        return None
