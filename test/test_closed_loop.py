"""Closed loop without ROS: AICON core + the testbed world in one lax.scan, 20 seeds batched.

Paper / thesis condition: d* = 10 m, start 20 m away at a random bearing; task error = mean
|d_true - d*| over steps 100-300 must stay below 0.1 d*. Stationary target and a target at
constant velocity (4 m/s, random heading: config/scenarios/moving_target.yaml).
"""

import numpy as np
import pytest

import aicon_ros.core as core
import jax
import jax.numpy as jnp
from aicon_ros.experiment import episode_batch
from sim_node.scenario import load_scenario, resolve_scenario_path

SEEDS, STEPS = 20, 300


@pytest.fixture(scope="module")
def runner():
    model = core.load_model("base")
    return model, episode_batch(model, STEPS)


@pytest.mark.parametrize("scenario", ["base", "moving_target"])
def test_closed_loop_keeps_desired_distance(runner, scenario):
    model, run = runner
    scen = load_scenario(resolve_scenario_path(scenario))
    d_star = scen.desired_distance
    params = model.default_params(d_desired=d_star, dt=float(scen.params.dt))
    keys = jax.vmap(jax.random.PRNGKey)(jnp.arange(SEEDS) + 1000 * scen.seed)
    out = jax.tree.map(np.asarray, run(keys, params, scen.params))
    assert np.allclose(out["d"][:, 0], 20.0, atol=0.5)  # really started 20 m away
    err = np.abs(out["d"][:, 100:] - d_star)
    print(
        f"{scenario}: mean |d - d*| over steps 100-300 = {err.mean():.3f} m "
        f"(worst seed {err.mean(axis=1).max():.3f}); estimate error "
        f"{np.abs(out['d_hat'] - out['d'])[:, 100:].mean():.3f} m"
    )
    assert err.mean() < 0.1 * d_star
    assert err.mean(axis=1).max() < 0.1 * d_star  # every seed, not just on average
    assert not out["reset"].any()
    speed = np.linalg.norm(out["action"][..., :2], axis=-1)
    assert speed.max() <= 8.0 + 1e-9
