"""The network's state: beliefs, the last action and the filter's adaptation, as ONE flat
array (one pytree leaf: cheaper jit dispatch and scan carries).

Layout of `NetworkState.flat`: every estimator's mean (configuration order), the joint
covariance over them (row-major), the action, then the adaptation state (`Adapt`).

`Adapt` names the adaptation's parts (the rules that move them are in adapt.py):

| field   | one per         | meaning                                                | start |
|---------|-----------------|--------------------------------------------------------|-------|
| level   | estimator       | log manoeuvre level, variance multiplier of agility | log level_min |
| outlier | interconnection | 1 where its last innovation exceeded the gate          | 0 |
| noise   | interconnection | log of its sensor's noise level (variance multiplier)  | 0 |
|         |                 | (with `match_floor`: of its model-error floor's)       |   |
| prev    | interconnection | its previous signed normalised innovation (0: none)    | 0 |
| c_lag   | interconnection | running mean of s_t s_(t-1) of that innovation         | 0 |
| c_sq    | interconnection | running mean of s_t^2                                  | 1 |
| memory  | estimator       | memory of its last jump: 1 at a jump, decaying         | 0 |

Everything here works on numpy arrays (host side: no device ops, no compiles at a node's
start-up) and on JAX arrays alike: pass `xp=np` or `xp=jnp`.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from aicon_ros.core.gaussian import Belief


def _xp(*arrays):
    """numpy when every array is a numpy array (or a Python number), else jax.numpy."""
    return np if all(isinstance(a, (np.ndarray, float, int)) for a in arrays) else jnp


class Adapt(NamedTuple):
    """The filter's adaptation state (module docstring); each field a 1-D array."""

    level: object
    outlier: object
    noise: object
    prev: object
    c_lag: object
    c_sq: object
    memory: object

    PER_ESTIMATOR = ("level", "memory")

    @classmethod
    def sizes(cls, n_estimators, n_interconnections):
        return tuple(n_estimators if f in cls.PER_ESTIMATOR else n_interconnections
                     for f in cls._fields)

    @classmethod
    def initial(cls, n_estimators, n_interconnections, manoeuvre_level_min, xp=jnp):
        """The state before the first tick."""
        lowest = xp.log(manoeuvre_level_min)
        z_e, z_i = xp.zeros(n_estimators), xp.zeros(n_interconnections)
        return cls(level=xp.full(n_estimators, lowest), outlier=z_i, noise=z_i, prev=z_i,
                   c_lag=z_i, c_sq=xp.ones(n_interconnections), memory=z_e)

    @classmethod
    def unpack(cls, flat, n_estimators, n_interconnections):
        parts, s = [], 0
        for n in cls.sizes(n_estimators, n_interconnections):
            parts.append(flat[..., s:s + n])
            s += n
        return cls(*parts)

    def pack(self, xp=None):
        xp = xp or _xp(*self)
        return xp.concatenate([xp.asarray(x, dtype=np.float64) for x in self], axis=-1)


def block_diag(blocks, xp):
    n = sum(b.shape[-1] for b in blocks)
    out = xp.zeros((n, n))
    s = 0
    for b in blocks:
        k = b.shape[-1]
        if xp is np:
            out[s:s + k, s:s + k] = b
        else:
            out = out.at[s:s + k, s:s + k].set(b)
        s += k
    return out


@jax.tree_util.register_pytree_node_class
class NetworkState:
    """The network's belief, the action issued at the previous tick and the adaptation state
    (module docstring: one flat array).

    `state.beliefs` gives each estimator's marginal Belief, `state.mean` / `state.cov` the joint,
    `state.adapt` the adaptation state as a flat array (`Adapt.unpack` names its parts).
    `NetworkState(beliefs, action)` builds a state from per-estimator beliefs with no
    cross-covariance and the given adaptation state (numpy in, numpy out: no device ops); the
    model's `init_state` and `state_from_beliefs` give its starting value.
    """

    __slots__ = ("flat", "blocks", "n_action")

    def __init__(self, beliefs=None, action=None, *, mean=None, cov=None, adapt=None,
                 blocks=None, flat=None, n_action=None):
        if flat is None:
            if beliefs is not None:
                blocks = tuple((k, int(np.shape(b.mean)[-1])) for k, b in beliefs.items())
                host = all(isinstance(b.mean, np.ndarray) and isinstance(b.cov, np.ndarray)
                           for b in beliefs.values()) and isinstance(action, np.ndarray)
                xp = np if host else jnp
                mean = xp.concatenate([xp.asarray(b.mean, dtype=np.float64)
                                       for b in beliefs.values()])
                cov = block_diag([xp.asarray(b.cov, dtype=np.float64)
                                  for b in beliefs.values()], xp)
            else:
                xp = np if isinstance(mean, np.ndarray) and isinstance(cov, np.ndarray) else jnp
            if adapt is None:
                adapt = np.zeros(0)
            action = xp.asarray(action, dtype=np.float64)
            n_action = int(action.shape[-1])
            flat = xp.concatenate([xp.ravel(mean), xp.ravel(cov), xp.ravel(action),
                                   xp.ravel(xp.asarray(adapt, dtype=np.float64))])
        self.flat, self.blocks, self.n_action = flat, tuple(blocks), int(n_action)

    @property
    def n_state(self):
        return sum(n for _, n in self.blocks)

    @property
    def mean(self):
        return self.flat[..., : self.n_state]

    @property
    def cov(self):
        n = self.n_state
        return self.flat[..., n: n + n * n].reshape(self.flat.shape[:-1] + (n, n))

    @property
    def action(self):
        n = self.n_state
        return self.flat[..., n + n * n: n + n * n + self.n_action]

    @property
    def adapt(self):
        """The filter's adaptation state as a flat array (`Adapt.unpack` names its parts)."""
        return self.flat[..., self.n_state * (self.n_state + 1) + self.n_action:]

    @property
    def beliefs(self):
        """Marginal belief per estimator (dict name -> Belief)."""
        mean, cov = self.mean, self.cov
        out, s = {}, 0
        for name, n in self.blocks:
            out[name] = Belief(mean[..., s:s + n], cov[..., s:s + n, s:s + n])
            s += n
        return out

    def _replace(self, action=None, mean=None, cov=None, adapt=None):
        return NetworkState(
            action=self.action if action is None else action,
            mean=self.mean if mean is None else mean,
            cov=self.cov if cov is None else cov,
            adapt=self.adapt if adapt is None else adapt,
            blocks=self.blocks,
        )

    def tree_flatten(self):
        return (self.flat,), (self.blocks, self.n_action)

    @classmethod
    def tree_unflatten(cls, aux, children):
        return cls(flat=children[0], blocks=aux[0], n_action=aux[1])

    def __repr__(self):
        return f"NetworkState(estimators={[b[0] for b in self.blocks]}, action={self.action})"
