"""The learned baselines (PPO, RecurrentPPO) as JAX controllers, from SB3 weights.

SB3 / sb3-contrib train and save the policies (`aicon-train`); for batched evaluation inside
the same `lax.scan` as the world, the deterministic actor is re-implemented here in JAX from
the saved torch weights (tested to match torch's `predict(deterministic=True)`):

- PPO `MlpPolicy`: obs -> Linear-Tanh-Linear-Tanh (net_arch [16, 16]) -> action_net -> mean.
- RecurrentPPO `MlpLstmPolicy`: obs -> actor LSTM (8 units; torch gate order i, f, g, o) ->
  the same head. The LSTM state starts at zero (SB3 resets it at episode start).

The action is the Gaussian's mean, clipped to [-1, 1] (what SB3's `predict` does), then
`features.command`. Params of a controller: `LearnedParams(weights, d_star, v_max,
omega_max)`. Loading the `.zip` needs torch and SB3 (it holds a torch state dict); the actor's
weights are also shipped as `<algo>_actor.npz` (`save_actor`, written by `aicon-train` next to
the zip), which `LearnedBaseline(algo, actor=True)` loads with numpy alone (aicon_node does, to
start without torch); stepping needs only JAX.
"""

from __future__ import annotations

import os
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from aicon_ros.baselines import features as F
from aicon_ros.experiment import Controller

ALGOS = ("ppo", "recurrent_ppo")
WEIGHTS_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "weights")


class LearnedParams(NamedTuple):
    weights: dict  # name -> float64 array (see `actor_weights`)
    d_star: jnp.ndarray
    v_max: jnp.ndarray
    omega_max: jnp.ndarray


def weights_path(algo: str) -> str:
    """The shipped weights of `algo` (installed with the package)."""
    if algo not in ALGOS:
        raise ValueError(f"unknown learned baseline {algo!r}; one of {ALGOS}")
    return os.path.join(WEIGHTS_DIR, f"{algo}.zip")


def actor_path(algo: str) -> str:
    """The shipped actor weights of `algo` as .npz (exported from its .zip)."""
    return weights_path(algo)[: -len(".zip")] + "_actor.npz"


def save_actor(weights: dict, path: str) -> None:
    """Write `actor_weights` as an uncompressed .npz (float64, exact)."""
    np.savez(path, **weights)


def load_actor(algo: str, path: str | None = None) -> dict:
    """The actor's weights from an .npz written by `save_actor` (default: the shipped one)."""
    with np.load(path or actor_path(algo)) as f:
        return {k: np.asarray(f[k], dtype=np.float64) for k in f.files}


def load_sb3(algo: str, path: str | None = None):
    """The SB3 model (PPO or RecurrentPPO) from `path` (default: the shipped weights)."""
    path = path or weights_path(algo)
    if algo == "ppo":
        from stable_baselines3 import PPO as cls
    elif algo == "recurrent_ppo":
        from sb3_contrib import RecurrentPPO as cls
    else:
        raise ValueError(f"unknown learned baseline {algo!r}; one of {ALGOS}")
    return cls.load(path, device="cpu")


def actor_weights(policy) -> dict:
    """The deterministic actor's weights of an SB3 policy as float64 numpy arrays: `pi{k}_w`,
    `pi{k}_b` per hidden layer, `out_w`, `out_b` (action_net) and, for the recurrent policy,
    `lstm_wi`, `lstm_wh`, `lstm_b` (b_ih + b_hh)."""
    sd = {k: v.detach().cpu().numpy().astype(np.float64) for k, v in policy.state_dict().items()}
    w = {}
    k = 0
    for name in sorted(n for n in sd if n.startswith("mlp_extractor.policy_net.")
                       and n.endswith(".weight")):
        w[f"pi{k}_w"] = sd[name]
        w[f"pi{k}_b"] = sd[name[: -len("weight")] + "bias"]
        k += 1
    w["out_w"], w["out_b"] = sd["action_net.weight"], sd["action_net.bias"]
    if "lstm_actor.weight_ih_l0" in sd:
        if "lstm_actor.weight_ih_l1" in sd:
            raise ValueError("only one LSTM layer is supported")
        w["lstm_wi"] = sd["lstm_actor.weight_ih_l0"]
        w["lstm_wh"] = sd["lstm_actor.weight_hh_l0"]
        w["lstm_b"] = sd["lstm_actor.bias_ih_l0"] + sd["lstm_actor.bias_hh_l0"]
    activation = type(policy.activation_fn()).__name__ if hasattr(policy, "activation_fn") else ""
    if activation != "Tanh":
        raise ValueError(f"only Tanh policies are supported, got {activation!r}")
    return w


def n_hidden(weights) -> int:
    return sum(1 for k in weights if k.startswith("pi") and k.endswith("_w"))


def lstm_cell(w, x, h, c):
    """One torch nn.LSTM step (gate order i, f, g, o)."""
    z = w["lstm_wi"] @ x + w["lstm_wh"] @ h + w["lstm_b"]
    i, f, g, o = jnp.split(z, 4)
    c = jax.nn.sigmoid(f) * c + jax.nn.sigmoid(i) * jnp.tanh(g)
    return jax.nn.sigmoid(o) * jnp.tanh(c), c


def head(w, x, layers):
    """MLP head -> the Gaussian's mean (unclipped action)."""
    for k in range(layers):
        x = jnp.tanh(w[f"pi{k}_w"] @ x + w[f"pi{k}_b"])
    return w["out_w"] @ x + w["out_b"]


class LearnedBaseline:
    """A learned baseline as an experiment.Controller (`controller`); `default_params` carries
    the weights, so one compiled loop serves other weights of the same shapes."""

    def __init__(self, algo: str, path: str | None = None, sb3_model=None, actor: bool = False):
        """Weights from `sb3_model`, else with `actor` from the .npz at `path` (default: the
        shipped one; no torch), else from the SB3 .zip at `path` (default: the shipped one)."""
        if algo not in ALGOS:
            raise ValueError(f"unknown learned baseline {algo!r}; one of {ALGOS}")
        self.name = algo
        if actor and sb3_model is None:
            self.sb3 = None
            self.weights = load_actor(algo, path)
        else:
            self.sb3 = sb3_model if sb3_model is not None else load_sb3(algo, path)
            self.weights = actor_weights(self.sb3.policy)
        self.recurrent = "lstm_wi" in self.weights
        if self.recurrent != (algo == "recurrent_ppo"):
            raise ValueError(f"weights do not fit {algo!r}")
        self.layers = n_hidden(self.weights)
        self.lstm_size = self.weights["lstm_wh"].shape[1] if self.recurrent else 0
        self.controller = Controller(algo, self.init_state, self.step_fn)

    def default_params(self, d_star=10.0, v_max=8.0, omega_max=3.0) -> LearnedParams:
        f = lambda v: jnp.asarray(v, dtype=jnp.float64)  # noqa: E731
        return LearnedParams({k: f(v) for k, v in self.weights.items()}, f(d_star), f(v_max),
                             f(omega_max))

    def init_state(self, params: LearnedParams):
        """(h, c) of the actor LSTM (zeros), or an empty array for the feed-forward policy."""
        n = self.lstm_size
        return (jnp.zeros(n), jnp.zeros(n)) if self.recurrent else jnp.zeros(0)

    def policy_fn(self, state, obs, params: LearnedParams):
        """(state, scaled observation) -> (state, action in [-1, 1]^3)."""
        w = params.weights
        x = obs
        if self.recurrent:
            h, c = lstm_cell(w, x, *state)
            state, x = (h, c), h
        return state, jnp.clip(head(w, x, self.layers), -1.0, 1.0)

    def step_fn(self, state, meas, mask, params: LearnedParams):
        obs = F.observation(meas, params.d_star)
        state, a = self.policy_fn(state, obs, params)
        action = F.command(a, params.v_max, params.omega_max)
        nan = jnp.full((), jnp.nan)
        return state, action, {"d_hat": nan, "sigma_d": nan, "reset": jnp.asarray(False)}


def trainable_parameters(sb3_model) -> int:
    return int(sum(p.numel() for p in sb3_model.policy.parameters() if p.requires_grad))
