"""The paper's baselines without ROS: hand-designed (Parallax-Only, Fixed-Strategy) and learned
(PPO, RecurrentPPO), each as a controller in the same jitted world loop as AICON
(aicon_ros.experiment), plus the gymnasium environment and a short training run.

Criterion on the stationary target as for AICON (test_closed_loop): mean |d - d*| over steps
100-300 below 0.1 d*, every seed.
"""

import json

import numpy as np
import pytest

import jax
import jax.numpy as jnp
from aicon_ros.baselines import features as F
from aicon_ros.baselines.hand import explore_exploit, policy_params
from aicon_ros.experiment import Controller, episode_batch, task_error
from sim_node.scenario import load_scenario, resolve_scenario_path

SEEDS, STEPS = 4, 300
# Parameter counts with our 8-dim observation and 3-D action (paper: ~870 / ~2,000; with a 2-D
# action these architectures have 885 / 2,037).
PARAMETERS = {"ppo": 903, "recurrent_ppo": 2055}


@pytest.fixture(scope="module")
def base():
    return load_scenario(resolve_scenario_path("base"))


def _keys(n=SEEDS, offset=0):
    return jax.vmap(jax.random.PRNGKey)(jnp.arange(n) + offset)


def _within_limits(action):
    speed = np.linalg.norm(action[..., :2], axis=-1)
    return np.all(np.isfinite(action)) and speed.max() <= 8.0 + 1e-9 \
        and np.abs(action[..., 2]).max() <= 3.0 + 1e-9


@pytest.mark.parametrize("name", ["parallax_only", "fixed_strategy"])
def test_hand_baseline_converges_on_stationary_target(name, base):
    from aicon_ros.baselines import make

    d_star = base.desired_distance
    controller, params = make(name, d_star=d_star)
    assert params.model["dt"] == base.params.dt
    out = jax.tree.map(np.asarray, episode_batch(controller, STEPS)(_keys(), params,
                                                                     base.params))
    assert np.allclose(out["d"][:, 0], 20.0, atol=0.5)
    err, per_seed = task_error(out, d_star)
    print(f"{name}: mean |d - d*| steps 100-300 = {err:.3f} m (worst seed {per_seed.max():.3f})")
    assert per_seed.max() < 0.1 * d_star
    assert not out["reset"].any()
    assert _within_limits(out["action"])
    assert np.isfinite(out["sigma_d"]).all()
    # it estimates: the belief of d is close to the truth once converged
    assert np.abs(out["d_hat"] - out["d"])[:, 100:].mean() < 0.1 * d_star


def test_explore_exploit_policy_switches_on_sigma():
    pp = policy_params(k_lat=2.0, sigma_explore=0.5, k_lon=1.0, sigma_soft=0.5, k_yaw=2.0)
    theta = 0.3  # target ahead-left
    e_r = np.array([np.cos(theta), np.sin(theta)])
    e_t = np.array([-np.sin(theta), np.cos(theta)])
    # uncertain, at the desired distance: lateral only, 2 * sigma
    a = np.asarray(explore_exploit(theta, 10.0, 1.0, 10.0, pp, 8.0, 3.0))
    assert a[:2] @ e_t == pytest.approx(2.0) and a[:2] @ e_r == pytest.approx(0.0, abs=1e-12)
    assert a[2] == pytest.approx(2.0 * theta)
    # certain: no lateral motion; longitudinal proportional to d - d*, inversely to sigma
    a1 = np.asarray(explore_exploit(theta, 12.0, 0.1, 10.0, pp, 8.0, 3.0))
    a2 = np.asarray(explore_exploit(theta, 12.0, 0.4, 10.0, pp, 8.0, 3.0))
    assert a1[:2] @ e_t == pytest.approx(0.0, abs=1e-12)
    assert a1[:2] @ e_r == pytest.approx(2.0 / 0.6) and a2[:2] @ e_r == pytest.approx(2.0 / 0.9)
    assert np.asarray(explore_exploit(theta, 8.0, 0.1, 10.0, pp, 8.0, 3.0))[:2] @ e_r < 0
    # limits
    a = np.asarray(explore_exploit(3.0, 100.0, 0.0, 10.0, pp, 8.0, 3.0))
    assert np.linalg.norm(a[:2]) == pytest.approx(8.0) and a[2] == pytest.approx(3.0)


# ----------------------------------------------------------------------------- learned


def test_env_passes_gymnasium_check_env():
    from gymnasium.utils.env_checker import check_env

    from aicon_ros.baselines.env import AiconWorldEnv

    env = AiconWorldEnv()
    check_env(env, skip_render_check=True)
    obs, _ = env.reset(seed=3)
    assert obs.shape == (F.OBS_DIM,) and obs[-1] == pytest.approx(1.0)  # d* = 10 m, scaled
    # same seed, same episode
    obs2, _ = env.reset(seed=3)
    np.testing.assert_array_equal(obs, obs2)
    # full speed towards the target (straight ahead at the start): the reward rises
    r = [env.step(np.array([1.0, 0.0, 0.0], np.float32))[1] for _ in range(10)]
    assert r[-1] > r[0] > -1.0


def test_vec_env_steps_many_worlds_and_resets_them():
    from aicon_ros.baselines.env import JaxVecEnv

    env = JaxVecEnv(n_envs=3, steps=5, seed=7)
    obs = env.reset()
    assert obs.shape == (3, F.OBS_DIM) and obs.dtype == np.float32
    assert len({tuple(o) for o in obs}) == 3  # different start bearings
    for k in range(5):
        obs, rew, done, infos = env.step(np.zeros((3, 3), np.float32))
        assert rew.shape == (3,) and np.all(rew < 0)
        assert bool(done.all()) == bool(done.any()) == (k == 4)
    for info in infos:
        assert info["TimeLimit.truncated"] and info["terminal_observation"].shape == (F.OBS_DIM,)
        assert info["task_error"] == pytest.approx(10.0, abs=0.1)  # never moved: 20 m away
    assert not np.allclose(obs, np.stack([i["terminal_observation"] for i in infos]))


def test_vec_env_draws_the_start_distance_per_episode():
    """Training episodes start where part A's trials do (15-25 m), not only at the file's 20 m."""
    from aicon_ros.baselines.env import JaxVecEnv

    env = JaxVecEnv(n_envs=8, steps=3, seed=3, start_distance=(15.0, 25.0))
    env.reset()
    for _ in range(3):
        _, _, _, infos = env.step(np.zeros((8, 3), np.float32))
    offsets = np.array([i["task_error"] for i in infos])  # never moved: d0 - d*
    assert np.all((offsets > 4.9) & (offsets < 15.1)) and np.ptp(offsets) > 2.0


@pytest.fixture(scope="module")
def learned():
    from aicon_ros.baselines.learned import LearnedBaseline

    return {algo: LearnedBaseline(algo) for algo in PARAMETERS}


def test_shipped_weights_are_installed_with_the_package():
    import importlib.metadata as md

    try:
        files = {str(f) for f in md.distribution("aicon_ros").files or []}
    except md.PackageNotFoundError:
        pytest.skip("aicon_ros is not installed (run make)")
    for algo in PARAMETERS:
        assert f"aicon_ros/baselines/weights/{algo}.zip" in files


@pytest.mark.parametrize("algo", sorted(PARAMETERS))
def test_parameter_counts(algo, learned):
    from aicon_ros.baselines.env import JaxVecEnv
    from aicon_ros.baselines.learned import trainable_parameters
    from aicon_ros.baselines.train import make_model

    assert trainable_parameters(learned[algo].sb3) == PARAMETERS[algo]
    fresh = make_model(algo, JaxVecEnv(n_envs=32, steps=5), seed=0)
    assert trainable_parameters(fresh) == PARAMETERS[algo]


@pytest.fixture(scope="module")
def zero_policy_error(base):
    """Task error of standing still (the robot stays 20 m away) on the same seeds."""

    def stand_still(state, meas, mask, params):
        return state, jnp.zeros(3), {"d_hat": jnp.nan, "sigma_d": jnp.nan,
                                     "reset": jnp.asarray(False)}

    zero = Controller("zero", lambda p: jnp.zeros(0), stand_still)
    out = episode_batch(zero, STEPS)(_keys(offset=100), None, base.params)
    return task_error(out, base.desired_distance)[0]


@pytest.mark.parametrize("algo", sorted(PARAMETERS))
def test_shipped_policy_acts_within_limits_and_beats_zero_policy(algo, learned, base,
                                                                 zero_policy_error):
    lb = learned[algo]
    d_star = base.desired_distance
    run = episode_batch(lb.controller, STEPS)
    out = jax.tree.map(np.asarray, run(_keys(offset=100), lb.default_params(d_star=d_star),
                                       base.params))
    err, per_seed = task_error(out, d_star)
    err0 = zero_policy_error
    print(f"{algo}: mean |d - d*| steps 100-300 = {err:.3f} m (worst seed {per_seed.max():.3f});"
          f" zero policy {err0:.3f} m")
    assert _within_limits(out["action"])
    assert err < 0.5 * err0
    assert np.isnan(out["d_hat"]).all()


@pytest.mark.parametrize("algo", sorted(PARAMETERS))
def test_jax_policy_matches_torch(algo, learned):
    """The JAX forward pass gives SB3's deterministic actions (and LSTM states) to 1e-6."""
    lb = learned[algo]
    params = lb.default_params()
    rng = np.random.default_rng(0)
    obs = rng.normal(scale=0.7, size=(40, F.OBS_DIM)).astype(np.float32)
    policy = jax.jit(lb.policy_fn)
    state = lb.init_state(params)
    torch_state = None
    for t, o in enumerate(obs):
        state, a = policy(state, jnp.asarray(o, jnp.float64), params)
        a_ref, torch_state = lb.sb3.predict(o, state=torch_state, episode_start=np.array([t == 0]),
                                            deterministic=True)
        np.testing.assert_allclose(np.asarray(a), a_ref, atol=1e-6)
        if lb.recurrent:
            h_ref, c_ref = torch_state
            np.testing.assert_allclose(np.asarray(state[0]), h_ref.reshape(-1), atol=1e-6)
            np.testing.assert_allclose(np.asarray(state[1]), c_ref.reshape(-1), atol=1e-6)
    # the un-clipped mean too (clipping would hide errors where the action saturates)
    from aicon_ros.baselines.learned import head

    if not lb.recurrent:
        import torch

        with torch.no_grad():
            mean = lb.sb3.policy.get_distribution(torch.as_tensor(obs)).distribution.mean.numpy()
        ours = jax.vmap(lambda o: head(params.weights, o, lb.layers))(jnp.asarray(obs,
                                                                                  jnp.float64))
        np.testing.assert_allclose(np.asarray(ours), mean, atol=1e-6)


def test_short_training_run_improves_its_policy(tmp_path):
    """A few thousand steps end to end (weights, curve, log) and the deterministic policy's
    return on fixed seeds gets better (the untrained one barely moves)."""
    from aicon_ros.baselines.learned import LearnedBaseline
    from aicon_ros.baselines.train import main

    assert main(["ppo", "--timesteps", "8192", "--n-envs", "8", "--out", str(tmp_path),
                 "--seed", "1"]) == 0
    for f in ("ppo.zip", "ppo_curve.png", "ppo_train.json"):
        assert (tmp_path / f).stat().st_size > 0
    log = json.loads((tmp_path / "ppo_train.json").read_text())
    assert log["timesteps"] >= 8192 and log["trainable_parameters"] == PARAMETERS["ppo"]
    assert log["wall_s"] > 0 and len(log["curve"]) >= 1
    from aicon_ros.baselines.protocol import START_DISTANCE

    assert log["start_distance"] == list(START_DISTANCE)  # the comparison's starts
    with pytest.raises(SystemExit):
        main(["ppo", "--start-distance", "25", "15", "--out", str(tmp_path)])

    from aicon_ros.baselines.env import JaxVecEnv
    from aicon_ros.baselines.train import make_model

    base = load_scenario(resolve_scenario_path("base"))
    untrained = LearnedBaseline("ppo", sb3_model=make_model("ppo", JaxVecEnv(32, steps=5), 1))
    trained = LearnedBaseline("ppo", path=str(tmp_path / "ppo.zip"))

    run = episode_batch(trained.controller, STEPS)  # same architecture: one compile for both

    def ret(lb):
        out = run(_keys(8, 300), lb.default_params(), base.params)
        return float(np.mean(F.reward(np.asarray(out["d"]), 10.0).sum(axis=1)))

    r0, r1 = ret(untrained), ret(trained)
    print(f"deterministic return on 8 seeds: untrained {r0:.1f}, after 8192 steps {r1:.1f}")
    assert r1 > r0
