"""Worlds drawn from distributions (aicon_ros.experiments.worlds): the splits are
reproducible and disjoint, every drawn world is a valid scenario file with a covering model,
its criterion follows the shipped files' rule, and batched runs equal single ones. No ROS."""

import jax
import numpy as np
import pytest

from aicon_ros.experiments import scenarios as S
from aicon_ros.experiments import worlds as Wd
from sim_node import world as W
from sim_node.scenario import load_scenario


@pytest.fixture(scope="module")
def tune():
    return Wd.draw("tune", 2)


def test_a_split_is_reproducible_and_the_splits_differ(tune):
    again = Wd.draw("tune", 2)
    assert [m for _, _, m in again] == [m for _, _, m in tune]
    other = Wd.draw("eval", 2)
    for (_, _, a), (_, _, b) in zip(tune, other):
        assert a != b


def test_episode_seeds_lie_outside_the_tests_and_the_other_split(tune):
    """The tests run the shipped files' seeds (PRNG keys 1000 * seed + 0..99); a drawn
    world's keys never meet those nor another world's."""
    import os

    from sim_node.scenario import read_scenario_dict, scenario_dir

    seeds = [read_scenario_dict(os.path.join(scenario_dir(), f"{n}.yaml")).get("seed", 0)
             for n in S.scenario_names()]
    shipped = {1000 * seed + k for seed in seeds for k in range(200)}
    keys = set()
    for split in ("tune", "eval"):
        for _, _, m in Wd.draw(split, 3):
            mine = {1000 * m["seed"] + k for k in range(100)}
            assert not mine & shipped and not mine & keys
            keys |= mine


def test_every_drawn_world_is_a_scenario_file_with_a_covering_model(tune, tmp_path):
    paths = Wd.write(tune, tmp_path)
    prepared = Wd.prepare_all(tune)
    for path, (family, prep), (_, name, mapping) in zip(paths, prepared, tune):
        again = load_scenario(path)
        assert again.name == name and again.seed == mapping["seed"]
        assert again.criterion == prep.scenario.criterion
        assert set(again.criterion["honest"]) == set(Wd.JUDGED)
        wanted = {"fov": "e4_fov", "accel_control": "e1_accel", "diffdrive": "e2_diffdrive",
                  "target_vel_sensor": "e3_target_vel", "camera": "e5_camera",
                  "fov_camera": "e4_e5", "obstacles": "e6_obstacles"}.get(family, "base")
        assert prep.model.name == wanted, family


def test_the_criterion_is_strict_only_for_a_plain_world():
    """0.01 d* for a stationary target of constant size, undisturbed, velocity control, a
    360 degree sensor (the shipped base scenario's kind); 0.05 d* for everything else."""
    for family, _, m in Wd.draw("tune", 4, ["starts", "target_speed", "sensor_noise", "fov"]):
        share = m["criterion"]["task_error"] / m["desired_distance"]
        assert share == pytest.approx(0.01 if family == "starts" else 0.05)
        a, b = m["criterion"]["window"]
        assert b == m["episode_steps"] and b - a == 200


def test_no_target_is_faster_than_90_percent_of_the_robot():
    for _, _, m in Wd.draw("tune", 10, ["target_speed", "accel_bursts", "stop_and_go"]):
        segs = m["target"]["segments"]
        assert max(np.hypot(*s["vel"]) for s in segs) <= Wd.FAST + 1e-9


def test_far_starts_get_longer_episodes():
    steps = {round(m["start"]["distance"]): m["episode_steps"]
             for _, _, m in Wd.draw("tune", 15, ["starts"])}
    far = [s for d, s in steps.items() if d > 60]
    near = [s for d, s in steps.items() if d < 25]
    assert far and near and min(far) > max(near)


def test_stacked_world_params_pad_schedules_with_inactive_rows(tune):
    prepared = Wd.prepare_all([w for w in tune if w[0] in ("accel_bursts", "kicks")])
    params = [p.scenario.params for _, p in prepared]
    stacked = W.stack_params(params)
    n = len(params)
    assert stacked.target.seg_times.shape[0] == n
    for i, p in enumerate(params):
        rows = np.asarray(p.target.seg_times).shape[0]
        assert np.all(np.isinf(np.asarray(stacked.target.seg_times)[i, rows:]))
        one = jax.tree.map(lambda x, i=i: x[i], stacked)
        key = jax.random.PRNGKey(3)
        a, b = W.init_world(key, p), W.init_world(key, one)
        for _ in range(40):
            a, ma, _ = W.world_step(a, np.array([1.0, 0.5, 0.1]), p)
            b, mb, _ = W.world_step(b, np.array([1.0, 0.5, 0.1]), one)
        np.testing.assert_allclose(np.asarray(a.target_pos), np.asarray(b.target_pos))
        np.testing.assert_allclose(np.asarray(a.pose), np.asarray(b.pose))


def test_a_batched_run_judges_each_world_as_a_single_run_would(tune):
    """Worlds of one model run batched (params and world params per trial); each world's
    figures equal its own run through the suite's runner, and every honesty block is
    reported."""
    few = [w for w in tune if w[0] in ("kicks", "size")][:3]
    results = Wd.run(few, seeds=3)
    for (family, name, mapping), res in zip(few, results):
        prep = Wd.prepare_all([(family, name, mapping)])[0][1]
        out, covs = S.run(prep, 3)
        alone = S.evaluate(prep, out, covs)
        assert res["family"] == family
        assert res["task_error"] == pytest.approx(alone["task_error"], rel=1e-9)
        assert res["nees"] == pytest.approx(alone["nees"], rel=1e-9)
        for block, _, _ in S.HONESTY_BLOCKS:
            assert np.isfinite(res["honesty"][block]["nees"])
    summary = Wd.summarise(results)
    assert sum(row["worlds"] for row in summary) == len(few)
    met, sentence = Wd.verdict(results, summary)
    assert isinstance(met, bool) and "pass" in sentence
