"""sim_node's runtime (no ROS): the step's outputs reach the host as one buffer
(runtime.HostLayout) and come back exactly as a per-array copy gives them."""

from __future__ import annotations

import jax
import numpy as np
import pytest

from sim_node import world as W
from sim_node.runtime import HostLayout, SimCore
from sim_node.scenario import load_scenario, resolve_scenario_path


def _assert_same_tree(got, want):
    assert jax.tree.structure(got) == jax.tree.structure(want)
    for a, b in zip(jax.tree.leaves(got), jax.tree.leaves(want)):
        assert isinstance(a, np.ndarray)
        assert a.dtype == b.dtype and a.shape == b.shape
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("name", ["base", "e6_obstacles"])
def test_simcore_outputs_equal_a_copy_per_array(name):
    core = SimCore(load_scenario(resolve_scenario_path(name)), seed=3, start_ns=10**9)
    p = core.scenario.params

    def init_all(key):
        s = W.init_world(key, p)
        return s, (*W.observe(s, p), W.truth(s, p))

    def step_all(s, c):
        s, m, k = W.world_step(s, c, p)
        return s, (m, k, W.truth(s, p))

    init_ref, step_ref = jax.jit(init_all), jax.jit(step_all)
    core.reset(reset_clock=True)  # episode 0: seed 3
    state, out = init_ref(jax.random.PRNGKey(3))
    _assert_same_tree(core.last, jax.device_get(out))
    cmd = np.array([2.0, -1.0, 0.3])
    for _ in range(25):
        core.step(cmd)
        state, out = step_ref(state, cmd)
    _assert_same_tree(core.last, jax.device_get(out))
    # the booleans and the step count survive the float64 buffer
    assert core.last[2]["step"] == 25 and core.last[1]["target/theta"].dtype == np.bool_


def test_host_layout_refuses_what_float64_cannot_carry():
    with pytest.raises(TypeError, match="complex128"):
        HostLayout().packed((None, {"z": np.zeros(2, np.complex128)}))
    layout = HostLayout()
    layout.packed((None, {"a": np.zeros((2, 2))}))  # the first call fixes the layout
    with pytest.raises(ValueError, match="structure"):
        layout.packed((None, {"b": np.zeros((2, 2))}))
