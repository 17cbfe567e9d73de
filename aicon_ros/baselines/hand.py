"""The paper's hand-designed baselines: AICON's estimators with a hand-made policy.

- **Parallax-Only**: the `no_r4` model's estimators (R1-R3: velocity, bearing, visual angle,
  motion parallax).
- **Fixed-Strategy**: the full `base` estimators (R1-R4) "with the same hand-crafted policy as
  above" (the paper): Parallax-Only's policy *and gains*, so the two differ only in estimation.
- **Fixed-Strategy, own gains** (`fixed_strategy_own`, ours, an extra row of the comparison):
  the `base` estimators with gains swept for them (`OWN_POLICY`), not the paper's baseline.

All use the same explicit explore-then-exploit policy of the posterior belief (paper,
"Baseline Controllers"), in the line-of-sight frame of the estimated bearing theta:

    lateral       v_lat = k_lat * sigma_d            while sigma_d > sigma_explore, else 0
    longitudinal  v_lon = k_lon * (d - d*) / (sigma_d + sigma_soft)
    yaw           wz    = k_yaw * theta              (keeps the target ahead)

(v_lon > 0 closes in; v_lat > 0 circles counter-clockwise.) `sigma_soft` keeps the
"inversely proportional to sigma_d" term finite once the distance is known. The body command is
`v_lon * e_r + v_lat * e_t`, its xy norm clipped to v_max and |wz| to omega_max (the model's
limits), and that clipped command is what the filter is told was applied.

A controller here = the model's filter (`model.filter_fn`) + this policy, with the same
interface as the AICON step (`aicon_ros.experiment.Controller`), so it runs inside the same
`lax.scan` as the world. Params = `HandParams(model=<model params>, policy=<PolicyParams>)`.

Parallax-Only's gains (`DEFAULT_POLICY`, also Fixed-Strategy's) and `OWN_POLICY` were chosen
on the stationary target only (config/scenarios/base.yaml) by benchmarks/sweep_hand_baselines.py:
a grid over the gains and thresholds, 20 seeds, the lowest mean |d - d*| over steps 100-300
among the settings whose every seed stays below 0.1 d*. Re-run it after the filter changes.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp

from aicon_ros import core
from aicon_ros.experiment import Controller, belief_record

# Controller name -> the AICON model whose estimators it uses.
MODELS = {"parallax_only": "no_r4", "fixed_strategy": "base"}


class PolicyParams(NamedTuple):
    """Gains and thresholds of the explore-then-exploit policy (float arrays; pytree)."""

    k_lat: jnp.ndarray  # lateral speed per metre of sigma_d (1/s)
    sigma_explore: jnp.ndarray  # m; explore (lateral motion) while sigma_d is above this
    k_lon: jnp.ndarray  # m/s; longitudinal speed per unit of (d - d*) / (sigma_d + sigma_soft)
    sigma_soft: jnp.ndarray  # m; softening of 1/sigma_d
    k_yaw: jnp.ndarray  # 1/s; yaw rate per rad of bearing


class HandParams(NamedTuple):
    model: object  # the model's params (Packed)
    policy: PolicyParams


def policy_params(k_lat=2.0, sigma_explore=0.1, k_lon=1.0, sigma_soft=0.5, k_yaw=2.0):
    return PolicyParams(*(jnp.asarray(v, dtype=jnp.float64)
                          for v in (k_lat, sigma_explore, k_lon, sigma_soft, k_yaw)))


# Chosen by benchmarks/sweep_hand_baselines.py on the stationary target only (see module
# docstring). Parallax-Only: 0.093 m (worst seed 0.15), exploring 6 % of steps 100-300; k_lat at
# the grid's top is saturated by v_max (32 * 0.2 m = 6.4 m/s at the threshold).
_PARALLAX_GAINS = dict(k_lat=32.0, sigma_explore=0.2, k_lon=2.0, sigma_soft=1.0, k_yaw=2.0)
DEFAULT_POLICY = {
    "parallax_only": _PARALLAX_GAINS,
    # the paper: "the same hand-crafted policy as above", gains included
    "fixed_strategy": dict(_PARALLAX_GAINS),
}
# The sweep's best for the base estimators: 0.092 m (worst seed 0.17), exploring 26 % of steps
# 100-300. Only the comparison's extra row "Fixed-Strategy, own gains" uses it.
OWN_POLICY = dict(k_lat=8.0, sigma_explore=0.2, k_lon=8.0, sigma_soft=0.3, k_yaw=2.0)
# Comparison variants: name -> (hand baseline, policy over its DEFAULT_POLICY)
VARIANTS = {"fixed_strategy_own": ("fixed_strategy", OWN_POLICY)}


def explore_exploit(theta, d, sigma_d, d_star, pp: PolicyParams, v_max, omega_max):
    """The hand-made policy: (theta, d, sigma_d) of the belief -> command [vx, vy, wz]."""
    v_lat = jnp.where(sigma_d > pp.sigma_explore, pp.k_lat * sigma_d, 0.0)
    v_lon = pp.k_lon * (d - d_star) / (sigma_d + pp.sigma_soft)
    c, s = jnp.cos(theta), jnp.sin(theta)
    v = jnp.stack([v_lon * c - v_lat * s, v_lon * s + v_lat * c])
    norm = jnp.sqrt(jnp.sum(v**2))
    v = v * jnp.minimum(1.0, v_max / jnp.maximum(norm, 1e-12))
    wz = jnp.clip(pp.k_yaw * theta, -omega_max, omega_max)
    return jnp.concatenate([v, wz[None]])


class HandBaseline:
    """A hand-designed baseline: `name` in MODELS. `controller` is its experiment.Controller."""

    def __init__(self, name: str, model=None):
        if name not in MODELS:
            raise ValueError(f"unknown hand baseline {name!r}; one of {sorted(MODELS)}")
        self.name = name
        self.model = model if model is not None else core.load_model(MODELS[name])
        if tuple(self.model.action_labels) != ("vx", "vy", "wz"):
            raise ValueError("hand baselines need a velocity-controlled model [vx, vy, wz]")
        labels = self.model.labels["target"]
        self._i_theta, self._i_d = labels.index("theta"), labels.index("d")
        self.controller = Controller(name, self.init_state, self.step_fn)

    def default_params(self, policy=None, **model_overrides) -> HandParams:
        """Model params (with overrides, e.g. d_desired) and policy params (DEFAULT_POLICY
        updated by the dict `policy`)."""
        pp = dict(DEFAULT_POLICY[self.name], **(policy or {}))
        return HandParams(self.model.default_params(**model_overrides), policy_params(**pp))

    def init_state(self, params: HandParams):
        return self.model.init_state(params.model)

    def act(self, state, params: HandParams):
        """The policy's command for a posterior NetworkState."""
        b = state.beliefs["target"]
        mp = params.model
        sigma_d = jnp.sqrt(jnp.clip(b.cov[self._i_d, self._i_d], 0.0))
        return explore_exploit(b.mean[self._i_theta], b.mean[self._i_d], sigma_d,
                               mp["d_desired"], params.policy, mp["v_max"], mp["omega_max"])

    def filter_and_act(self, state, meas, mask, params: HandParams):
        """Filter this tick's measurements (the previous command in `state.action`), then act:
        (state with the new action, action, the filter's info: per-estimator `reset`,
        measurement `information`; aicon_node's diagnostics read them)."""
        post, _pred, _obs, info = self.model.filter_fn(state, meas, mask, params.model)
        action = self.act(post, params)
        # A broken belief never produces a non-finite command: stop instead.
        action = jnp.where(jnp.all(jnp.isfinite(action)), action, 0.0)
        return post._replace(action=action), action, info

    def step_fn(self, state, meas, mask, params: HandParams):
        """`filter_and_act` with the experiment's record: (state, action, record) like the
        AICON step."""
        post, action, info = self.filter_and_act(state, meas, mask, params)
        return post, action, belief_record(post, self.model.labels["target"], info["reset"])
