"""Scenario files: every shipped file loads, base.yaml equals the code defaults, extends merges,
and bad files are rejected with the key path."""

import glob
import os

import jax
import numpy as np
import pytest

from sim_node import scenario as S
from sim_node import world as W

SCENARIOS = sorted(glob.glob(os.path.join(os.path.dirname(__file__), "..", "config",
                                          "scenarios", "*.yaml")))


def leaves_equal(a, b):
    la, lb = jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)
    return len(la) == len(lb) and all(
        np.shape(x) == np.shape(y) and np.array_equal(x, y, equal_nan=True)
        for x, y in zip(la, lb, strict=True))


def test_every_shipped_scenario_loads():
    names = {os.path.basename(p) for p in SCENARIOS}
    for required in ["base.yaml", "moving_target.yaml", "scripted_target.yaml", "e1_accel.yaml",
                     "e1_accel_no_vel.yaml", "e2_diffdrive.yaml", "e3_target_vel.yaml",
                     "e4_fov.yaml", "e5_camera.yaml", "e6_obstacles.yaml", "e2_e6.yaml",
                     "e4_e5.yaml"]:
        assert required in names
    for path in SCENARIOS:
        sc = S.load_scenario(path)
        assert sc.name == os.path.splitext(os.path.basename(path))[0]


def test_base_yaml_is_the_code_default():
    sc = S.load_scenario(os.path.join(S.scenario_dir(), "base.yaml"))
    assert leaves_equal(sc.params, W.default_params())
    assert leaves_equal(S.scenario_from_dict({}).params, W.default_params())
    assert (sc.seed, sc.episode_steps, sc.desired_distance) == (0, 300, 10.0)


def test_combinations_merge_both_parents():
    p = S.load_scenario(S.resolve_scenario_path("e2_e6")).params
    assert p.static.actuation == "diffdrive" and p.obstacles.radius.shape == (3,)
    p = S.load_scenario(S.resolve_scenario_path("e4_e5")).params
    assert float(p.fov) == pytest.approx(np.pi / 2)
    assert bool(p.camera_sensor.enabled) and not bool(p.visual_sensor.enabled)
    p = S.load_scenario(S.resolve_scenario_path("e1_accel_no_vel")).params
    assert p.static.actuation == "acceleration" and not bool(p.vel_sensor.enabled)


def test_overrides_and_values():
    sc = S.load_scenario(S.resolve_scenario_path("base"), {
        "seed": 7, "sensors": {"fov_deg": 120, "visual": {"abs_std": 0.1}},
        "target": {"motion": "constant", "speed": 2.0, "heading": 0.5}})
    p = sc.params
    assert sc.seed == 7 and float(p.fov) == pytest.approx(np.radians(120))
    np.testing.assert_allclose(p.visual_sensor.abs_std, [0.1] * 4)
    np.testing.assert_allclose(p.visual_sensor.rel_std, [0.0, 0.02, 0.02, 0.02])  # kept
    np.testing.assert_allclose(p.target.seg_vel[0], [2 * np.cos(0.5), 2 * np.sin(0.5)])


@pytest.mark.parametrize("cfg, message", [
    ({"robot": {"sped_limit": 3}}, r"robot\.sped_limit: unknown key"),
    ({"bogus": 1}, r"bogus: unknown key"),
    ({"dt": -0.1}, r"dt: must be in \(0, 10\]"),
    ({"dt": "fast"}, r"dt: must be a number"),
    ({"dt": float("nan")}, r"dt: must be finite"),
    ({"actuation": "legs"}, r"actuation: must be one of"),
    ({"sensors": {"visual": {"dropout_rate": 1.5}}}, r"sensors\.visual\.dropout_rate: must be in"),
    ({"sensors": {"visual": {"abs_std": [0.1, 0.2]}}}, r"visual\.abs_std: must be a list of 4"),
    ({"sensors": {"velocity": {"abs_std": -1}}}, r"sensors\.velocity\.abs_std: must be in"),
    ({"sensors": {"velocity": {"enabled": "yes"}}}, r"enabled: must be true or false"),
    ({"sensors": {"visual": {"dropout_windows": [[3, 1]]}}}, r"windows\[0\]: needs 0 <= t0"),
    ({"sensors": {"fov_deg": 400}}, r"sensors\.fov_deg: must be in"),
    ({"sensors": {"lidar": {}}}, r"sensors\.lidar: unknown key"),
    ({"target": {"motion": "scripted"}}, r"target\.segments: motion: scripted needs"),
    ({"target": {"speed": 3}}, r"target\.speed: only used with motion: constant"),
    ({"target": {"motion": "scripted", "segments": [{"t": 0, "vel": [1, 0], "frame": "moon"}]}},
     r"segments\[0\]\.frame: must be one of"),
    ({"target": {"motion": "scripted", "segments": [{"t": 2, "vel": [1, 0]},
                                                    {"t": 1, "vel": [0, 1]}]}},
     r"start times must increase"),
    ({"target": {"size_profile": [[0, 1], [1, -2]]}}, r"size_profile\[1\]: radius must be > 0"),
    ({"target": {"radius": 0}}, r"target\.radius: must be in \(0"),
    ({"obstacles": [{"radius": 1}]}, r"obstacles\[0\]: needs position"),
    ({"obstacles": {"a": 1}}, r"obstacles: must be a list"),
    ({"disturbances": {"kicks": [{"t": 1, "dz": 2}]}}, r"kicks\[0\]\.dz: unknown key"),
    ({"disturbances": {"drift": [[0, 1, 2]]}}, r"drift\[0\]: must be a list of 4"),
    ({"start": {"distance": 0.5}}, r"start\.distance: robot would start inside the target"),
    ({"seed": -1}, r"seed: must be in"),
])
def test_bad_values_are_rejected_with_the_key_path(cfg, message):
    with pytest.raises(S.ScenarioError, match=message):
        S.scenario_from_dict(cfg, source="bad.yaml")


def test_file_errors(tmp_path):
    (tmp_path / "a.yaml").write_text("extends: b.yaml\n")
    (tmp_path / "b.yaml").write_text("extends: a.yaml\n")
    with pytest.raises(S.ScenarioError, match="cycle"):
        S.load_scenario(str(tmp_path / "a.yaml"))
    (tmp_path / "c.yaml").write_text("dt: [1, 2\n")
    with pytest.raises(S.ScenarioError, match="not valid YAML"):
        S.load_scenario(str(tmp_path / "c.yaml"))
    (tmp_path / "d.yaml").write_text("robot:\n  radius: -1\n")
    with pytest.raises(S.ScenarioError, match=r"d\.yaml: robot\.radius"):
        S.load_scenario(str(tmp_path / "d.yaml"))
    with pytest.raises(S.ScenarioError, match="no scenario"):
        S.resolve_scenario_path("does_not_exist")
