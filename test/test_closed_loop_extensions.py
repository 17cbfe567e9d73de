"""Closed loop for the extension models E1-E5 with their world scenarios (fewer seeds than the
base test; same task error bound 0.1 d*); E4 must keep the target mostly in view. E6:
test_closed_loop_obstacles.py (its compile alone takes a while)."""

import numpy as np
import pytest

import aicon_ros.core as core
import jax
import jax.numpy as jnp
from aicon_ros.experiment import episode_batch
from sim_node.scenario import load_scenario, resolve_scenario_path

SEEDS, STEPS = 6, 300


def run_closed_loop(model, scen, **overrides):
    params = model.default_params(d_desired=scen.desired_distance, **overrides)
    keys = jax.vmap(jax.random.PRNGKey)(jnp.arange(SEEDS) + 7)
    fn = _compiled.get(model)
    if fn is None:  # params are an argument: other values reuse the compiled loop
        fn = _compiled[model] = episode_batch(model, STEPS)
    return jax.tree.map(np.asarray, fn(keys, params, scen.params))


_compiled = {}


@pytest.mark.parametrize(
    "name",
    [
        pytest.param("e1_accel", marks=pytest.mark.xfail(
            reason="issue 9: E1 gains not yet retuned for the joint-covariance filter")),
        "e2_diffdrive", "e3_target_vel", "e4_fov", "e5_camera",
    ],
)
def test_extension_model_keeps_desired_distance(name):
    model = core.load_model(name)
    scen = load_scenario(resolve_scenario_path(name))
    out = run_closed_loop(model, scen)
    err = np.abs(out["d"][:, 100:] - scen.desired_distance).mean(axis=1)
    print(
        f"{name}: mean |d - d*| over steps 100-300 = {err.mean():.3f} m (worst seed "
        f"{err.max():.3f}), collided {out['collided'][:, -1].mean():.2f}, target seen "
        f"{out['seen'].mean():.2f}"
    )
    assert err.mean() < 0.1 * scen.desired_distance
    assert not out["reset"].any()
    if name == "e4_fov":
        assert out["seen"].mean() > 0.9
