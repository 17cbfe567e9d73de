"""Gymnasium environments over the project's world (`sim_node.world`) for the learned baselines.

- `AiconWorldEnv`: one world, the gymnasium API (passes gymnasium's `check_env`).
- `JaxVecEnv`: an SB3 `VecEnv` stepping `n_envs` worlds in ONE jitted call (auto-reset inside
  the call), which is what makes training on 2 CPU cores fast enough.

Observation, action and reward: `features` (what AICON receives, scaled; [vx, vy, wz] in
[-1, 1]^3 scaled to the limits; -(d - d*)^2 / d*^2 with d the true distance after the step).
An episode is `episode_steps` of the scenario (300) and then truncated (never terminated: the
task has no terminal state). Training uses the stationary target (scenario `base`) only.

Each episode's info at its end carries `task_error`: mean |d - d*| from step 100 on (the
paper's task error), so the learning curve shows it in metres.
"""

from __future__ import annotations

import gymnasium as gym
import jax
import jax.numpy as jnp
import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from aicon_ros import core
from aicon_ros.baselines import features as F
from sim_node import world as W
from sim_node.scenario import load_scenario, resolve_scenario_path

ERROR_FROM = 100  # task error: mean |d - d*| from this step on (paper)


class Sim:
    """Pure functions of one world for the environments: reset, step (vmap-able)."""

    def __init__(self, scenario="base", d_star=None, steps=None, start_distance=None):
        # start_distance: [min, max] drawn per episode, replacing the scenario's (the paper's
        # comparison trials randomise it; training on one distance left the recurrent policy
        # slow from 25 m: 7 of 100 stationary trials 4-5 m off over steps 100-300)
        over = {} if start_distance is None else {"start": {"distance": list(start_distance)}}
        self.scenario = load_scenario(resolve_scenario_path(scenario), over)
        if self.scenario.params.static.actuation != "velocity":
            raise ValueError("the learned baselines drive velocity-controlled robots")
        self.wp = self.scenario.params
        self.d_star = float(self.scenario.desired_distance if d_star is None else d_star)
        self.steps = int(self.scenario.episode_steps if steps is None else steps)
        # task error from step 100 on (from the start in episodes shorter than that)
        self.error_from = ERROR_FROM if self.steps > ERROR_FROM else 0
        self.v_max = float(self.wp.robot.speed_limit)
        self.omega_max = float(self.wp.robot.yaw_rate_limit)

    def reset(self, key):
        """-> (carry, obs). carry = (world state, step, sum of |d - d*| from error_from)."""
        ws = W.init_world(key, self.wp)
        meas, _ = W.observe(ws, self.wp)
        return (ws, jnp.zeros((), jnp.int64), jnp.zeros(())), F.observation(meas, self.d_star)

    def step(self, carry, action):
        """-> (carry, obs, reward, truncated, task_error of the episode so far)."""
        ws, k, err = carry
        cmd = F.command(action, self.v_max, self.omega_max)
        ws, meas, _ = W.world_step(ws, cmd, self.wp)
        d = W.truth(ws)["target_distance"]
        k = k + 1
        err = err + jnp.where(k >= self.error_from, jnp.abs(d - self.d_star), 0.0)
        mean_err = err / jnp.maximum(k - max(self.error_from, 1) + 1, 1)
        return ((ws, k, err), F.observation(meas, self.d_star), F.reward(d, self.d_star),
                k >= self.steps, mean_err)


def _spaces():
    obs = spaces.Box(-F.OBS_CLIP, F.OBS_CLIP, (F.OBS_DIM,), np.float32)
    act = spaces.Box(-1.0, 1.0, (F.ACTION_DIM,), np.float32)
    return obs, act


class AiconWorldEnv(gym.Env):
    """One world of `scenario` as a gymnasium environment (see module docstring)."""

    metadata = {"render_modes": []}

    def __init__(self, scenario="base", d_star=None, steps=None, start_distance=None):
        super().__init__()
        self.sim = Sim(scenario, d_star, steps, start_distance)
        self.observation_space, self.action_space = _spaces()
        self._reset = core.jit(self.sim.reset)
        self._step = core.jit(self.sim.step)
        self._carry = None

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        key = jax.random.PRNGKey(int(self.np_random.integers(0, 2**31 - 1)))
        self._carry, obs = self._reset(key)
        return np.asarray(obs, np.float32), {}

    def step(self, action):
        if self._carry is None:
            raise RuntimeError("call reset() first")
        self._carry, obs, rew, trunc, err = self._step(self._carry,
                                                       jnp.asarray(action, jnp.float64))
        info = {"task_error": float(err)} if bool(trunc) else {}
        return np.asarray(obs, np.float32), float(rew), False, bool(trunc), info


class JaxVecEnv(VecEnv):
    """`n_envs` worlds stepped in one jitted, vmapped call; a finished world is reset inside
    the same call (SB3 convention: the returned obs is the new episode's first, the last one is
    in `info["terminal_observation"]`, `info["TimeLimit.truncated"]` is True)."""

    def __init__(self, n_envs=32, scenario="base", d_star=None, steps=None, seed=0,
                 start_distance=None):
        self.sim = Sim(scenario, d_star, steps, start_distance)
        self.render_mode = None
        obs_space, act_space = _spaces()
        super().__init__(n_envs, obs_space, act_space)
        sim = self.sim

        def reset_all(keys):
            return jax.vmap(sim.reset)(keys)

        def step_all(carry, keys, actions):
            def one(c, key, a):
                c, obs, rew, done, err = sim.step(c, a)
                k_reset, k_next = jax.random.split(key)
                c0, obs0 = sim.reset(k_reset)
                c = jax.tree.map(lambda new, old: jnp.where(done, new, old), c0, c)
                return c, jnp.where(done, obs0, obs), obs, rew, done, err, k_next

            return jax.vmap(one)(carry, keys, actions)

        self._reset_all = core.jit(reset_all)
        self._step_all = core.jit(step_all)
        self._keys = None
        self._carry = None
        self._actions = None
        self.seed(seed)

    def reset(self):
        seeds = [s if s is not None else int(np.random.randint(0, 2**31 - 1)) for s in self._seeds]
        keys = jax.vmap(jax.random.PRNGKey)(jnp.asarray(seeds))
        self._carry, obs = self._reset_all(keys)
        # Keys for later resets: independent of the ones that drew the first episodes.
        self._keys = jax.vmap(lambda k: jax.random.fold_in(k, 1))(keys)
        self._reset_seeds()
        self._reset_options()
        return np.asarray(obs, np.float32)

    def step_async(self, actions):
        self._actions = jnp.asarray(np.asarray(actions, np.float64).reshape(self.num_envs, -1))

    def step_wait(self):
        self._carry, obs, last, rew, done, err, self._keys = self._step_all(
            self._carry, self._keys, self._actions)
        obs, last, rew, done, err = (np.asarray(x) for x in (obs, last, rew, done, err))
        infos = [{} for _ in range(self.num_envs)]
        for i in np.flatnonzero(done):
            infos[i] = {"terminal_observation": last[i].astype(np.float32),
                        "TimeLimit.truncated": True, "task_error": float(err[i])}
        return obs.astype(np.float32), rew.astype(np.float32), done, infos

    def close(self):
        pass

    def get_attr(self, attr_name, indices=None):
        return [getattr(self, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name, value, indices=None):
        setattr(self, attr_name, value)

    def env_method(self, method_name, *method_args, indices=None, **method_kwargs):
        return [getattr(self, method_name)(*method_args, **method_kwargs)
                for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None):
        return [False for _ in self._get_indices(indices)]
