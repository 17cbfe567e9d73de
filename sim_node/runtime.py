"""sim_node's runtime, free of ROS: the world of one scenario (:mod:`sim_node.world`), jitted,
with integer-nanosecond simulated time.

Episode i starts from seed + i (the start a batched run with that seed gets). Time starts at
``start_ns``; on a reset it goes on (one step after the last) unless ``reset_clock``. A
non-finite command (:meth:`SimCore.stop_command`) stops the robot.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from sim_node import world as W


class HostLayout:
    """Moves a pytree of arrays to the host as ONE float64 buffer: a device-to-host copy costs
    ~10-30 us per array, and a step's measurements, masks and ground truth are 51 of them
    (SimCore.step 1.8-2.0 ms with a copy per array, 0.2-0.45 ms with one; the lock-step graph
    waits for it every step). Booleans and integers below 2^53 (a step count) are exact in
    float64. The layout is taken from the first traced call of `packed` (no extra trace);
    every later one must have the same structure."""

    def __init__(self):
        self.treedef = None
        self.parts = None

    def _record(self, treedef, leaves):
        parts, start = [], 0
        for leaf in leaves:
            dtype = np.dtype(leaf.dtype)
            if not (np.issubdtype(dtype, np.floating) or np.issubdtype(dtype, np.integer)
                    or dtype == np.bool_) or dtype.itemsize > 8:
                raise TypeError(f"HostLayout: {dtype} does not round-trip through float64")
            size = int(np.prod(leaf.shape, dtype=np.int64))
            parts.append((start, start + size, tuple(leaf.shape), dtype))
            start += size
        self.treedef, self.parts = treedef, parts

    def packed(self, out):
        """(state, tree) -> (state, the tree's leaves raveled into one float64 vector); inside
        jit."""
        state, tree = out
        leaves, treedef = jax.tree.flatten(tree)
        if self.treedef is None:
            self._record(treedef, leaves)
        elif treedef != self.treedef:
            raise ValueError("HostLayout: the output's structure changed")
        return state, jnp.concatenate([jnp.ravel(x).astype(jnp.float64) for x in leaves])

    def unpack(self, flat):
        """The tree of numpy arrays (original shapes and dtypes) from one packed vector; each a
        writable copy (the vector itself is a read-only view of the device buffer)."""
        flat = np.asarray(flat)
        return jax.tree.unflatten(self.treedef, [
            flat[a:b].reshape(shape).astype(dtype)
            for a, b, shape, dtype in self.parts])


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
            return s, (m, k, W.truth(s, params))

        def step_all(s, c):
            s, m, k = W.world_step(s, c, params)
            return s, (m, k, W.truth(s, params))

        self._host = HostLayout()  # its layout: from the first traced call
        self._init = jax.jit(lambda key: self._host.packed(init_all(key)))
        self._step = jax.jit(lambda s, c: self._host.packed(step_all(s, c)))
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
        s, flat = self._init(jax.random.PRNGKey(self.seed + self.episode))
        self.state = s
        self.last = self._host.unpack(flat)

    def step(self, command):
        s, flat = self._step(self.state, np.asarray(command, dtype=np.float64))
        self.state = s
        self.k += 1
        self.last = self._host.unpack(flat)

    @property
    def now_ns(self) -> int:
        return self.base_ns + self.k * self.dt_ns

    @property
    def objects(self) -> list[str]:
        """Channel prefixes of the world's objects: the target, then the obstacles."""
        return ["target"] + [f"obstacle{i}" for i in range(self.n_obstacles)]
