"""The one config resolver (aicon_ros.config): search order, names, errors."""

import pytest

from aicon_ros.config import config_dirs, config_names, find_config


def test_source_tree_then_share(monkeypatch):
    monkeypatch.delenv("AICON_MODEL_PATH", raising=False)
    path = find_config("models", "base")
    assert path.name == "base.yaml" and path.parent == config_dirs("models")[0]
    assert find_config("models", "base.yaml") == path
    assert find_config("scenarios", "e4_fov").parent.name == "scenarios"
    assert find_config("params", "aicon_node").name == "aicon_node.yaml"
    assert {"aicon_node", "sim_node"} <= set(config_names("params"))
    assert {"base", "no_r3", "e5_camera"} <= set(config_names("models"))


def test_environment_path_comes_before_the_tree(tmp_path, monkeypatch):
    (tmp_path / "base.yaml").write_text("extends: [moving_target.yaml]\n")
    (tmp_path / "mine.yml").write_text("seed: 1\n")
    monkeypatch.setenv("AICON_SCENARIO_PATH", f"/nonexistent:{tmp_path}")
    assert find_config("scenarios", "base") == tmp_path / "base.yaml"
    assert config_dirs("scenarios")[0] == tmp_path
    assert "mine" in config_names("scenarios")
    assert find_config("scenarios", "mine.yml") == tmp_path / "mine.yml"
    # other kinds are not affected
    assert find_config("models", "base").parent != tmp_path


def test_explicit_paths(tmp_path, monkeypatch):
    f = tmp_path / "x.yaml"
    f.write_text("{}\n")
    assert find_config("models", str(f)) == f
    monkeypatch.chdir(tmp_path)
    assert find_config("scenarios", "x.yaml").resolve() == f  # an existing file as given
    with pytest.raises(FileNotFoundError, match="scenario file .*y.yaml not found"):
        find_config("scenarios", str(tmp_path / "y.yaml"))


def test_not_found_names_every_directory():
    with pytest.raises(FileNotFoundError, match=r"no model 'nope' \(looked in \[") as exc:
        find_config("models", "nope")
    for d in config_dirs("models"):
        assert str(d) in str(exc.value)
    with pytest.raises(ValueError, match="unknown config kind"):
        find_config("robots", "base")


def test_models_and_scenarios_resolve_through_it(tmp_path, monkeypatch):
    from aicon_ros.core.models import load_spec
    from sim_node.scenario import ScenarioError, resolve_scenario_path

    base = find_config("models", "base").read_text()
    (tmp_path / "my_model.yaml").write_text(base.replace("name: base", "name: my_model"))
    monkeypatch.setenv("AICON_MODEL_PATH", str(tmp_path))
    assert load_spec("my_model").name == "my_model"
    assert resolve_scenario_path("base") == str(find_config("scenarios", "base"))
    with pytest.raises(ScenarioError, match="no scenario 'nope'"):
        resolve_scenario_path("nope")
