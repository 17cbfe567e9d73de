"""Closed loop for E6 (three obstacles between start and target): task error below 0.1 d*, no
collision in any seed, and without the safety goal the robot does collide (the term matters)."""

import numpy as np
import pytest

import aicon_ros.core as core
from sim_node.scenario import load_scenario, resolve_scenario_path
from test_closed_loop_extensions import run_closed_loop


@pytest.mark.xfail(reason="issue 9: E6 model not yet updated to the joint-covariance filter")
def test_obstacle_model_keeps_distance_without_collisions():
    model = core.load_model("e6_obstacles")
    scen = load_scenario(resolve_scenario_path("e6_obstacles"))
    out = run_closed_loop(model, scen)
    err = np.abs(out["d"][:, 100:] - scen.desired_distance).mean(axis=1)
    print(
        f"e6_obstacles: mean |d - d*| over steps 100-300 = {err.mean():.3f} m (worst seed "
        f"{err.max():.3f}), collided {out['collided'][:, -1].mean():.2f}"
    )
    assert err.mean() < 0.1 * scen.desired_distance
    assert not out["collided"][:, -1].any()
    assert not out["reset"].any()
    blind = run_closed_loop(model, scen, w_safety=0.0)
    assert blind["collided"][:, -1].any()
