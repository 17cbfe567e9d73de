"""sim_node's runtime, free of ROS: the world of one scenario (:mod:`sim_node.world`), jitted,
with integer-nanosecond simulated time.

Episode i starts from seed + i (the start a batched run with that seed gets). Time starts at
``start_ns``; on a reset it goes on (one step after the last) unless ``reset_clock``. A
non-finite command (:meth:`SimCore.stop_command`) stops the robot.
"""

from __future__ import annotations

import jax
import numpy as np

from sim_node import world as W


class SimCore:
    """The world of one scenario with integer-nanosecond simulated time."""

    def __init__(self, scenario, seed: int, start_ns: int):
        self.scenario = scenario
        params = scenario.params
        self.seed = int(seed)
        self.dt_ns = int(round(float(params.dt) * 1e9))
        self.start_ns = int(start_ns)
        self.actuation = params.static.actuation
        self.n_obstacles = W.n_obstacles(params)
        self.command_dim = 2 if self.actuation == "diffdrive" else 3

        def init_all(key):
            s = W.init_world(key, params)
            m, k = W.observe(s, params)
            return s, m, k, W.truth(s, params)

        def step_all(s, c):
            s, m, k = W.world_step(s, c, params)
            return s, m, k, W.truth(s, params)

        self._init = jax.jit(init_all)
        self._step = jax.jit(step_all)
        self.episode = -1
        self.k = 0
        self.base_ns = self.start_ns
        self.state = None
        self.last = None  # (meas, mask, truth) as numpy

    def warm_up(self):
        """Compile and run both functions once (nothing is published from this)."""
        s, *_ = self._init(jax.random.PRNGKey(0))
        jax.block_until_ready(self._step(s, np.zeros(self.command_dim)))

    def stop_command(self) -> np.ndarray:
        return np.full(self.command_dim, np.nan)

    def reset(self, reset_clock: bool):
        if self.episode >= 0 and not reset_clock:
            self.base_ns = self.now_ns + self.dt_ns  # time goes on
        else:
            self.base_ns = self.start_ns
        self.episode += 1
        self.k = 0
        s, m, k, t = self._init(jax.random.PRNGKey(self.seed + self.episode))
        self.state = s
        self.last = jax.device_get((m, k, t))

    def step(self, command):
        s, m, k, t = self._step(self.state, np.asarray(command, dtype=np.float64))
        self.state = s
        self.k += 1
        self.last = jax.device_get((m, k, t))

    @property
    def now_ns(self) -> int:
        return self.base_ns + self.k * self.dt_ns

    @property
    def objects(self) -> list[str]:
        """Channel prefixes of the world's objects: the target, then the obstacles."""
        return ["target"] + [f"obstacle{i}" for i in range(self.n_obstacles)]
