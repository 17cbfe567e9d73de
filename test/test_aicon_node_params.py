"""aicon_node parameter rules without ROS: types, ranges, choices, model params."""

import numpy as np
import pytest

from aicon_ros.core import load_model, model_names
from aicon_ros.nodes.params import (
    MODEL_PARAM_BY_NAME,
    NODE_PARAM_BY_NAME,
    NODE_PARAMS,
    check_changes,
    safe_model_keys,
    validate_model_param,
    validate_node_set,
)
from aicon_ros.nodes.runtime import host_defaults
from aicon_ros.params import validate


def test_every_param_is_documented_and_its_default_valid():
    for spec in NODE_PARAMS:
        assert len(spec.description) > 10, spec.name
        assert validate(spec, spec.default) is None, spec.name


@pytest.mark.parametrize("name,value,reason", [
    ("input_timeout", -1.0, "below the minimum"),
    ("input_timeout", float("nan"), "finite"),
    ("input_timeout", "fast", "number"),
    ("rate", 1e9, "above the maximum"),
    ("stop_ticks", 2.5, "integer"),
    ("stop_ticks", True, "integer"),
    ("trigger", "sometimes", "not one of"),
    ("stamped", 1, "bool"),
    ("required_inputs", [1, 2], "list of strings"),
])
def test_rejections_carry_a_reason(name, value, reason):
    assert reason in validate(NODE_PARAM_BY_NAME[name], value)


def test_ints_are_numbers_for_float_params():
    assert validate(NODE_PARAM_BY_NAME["input_timeout"], 2) is None


def test_cross_rule():
    assert validate_node_set({"step_time_warn": 0.01, "step_time_error": 0.005})
    assert validate_node_set({"step_time_warn": 0.001, "step_time_error": 0.005}) is None


def test_model_params():
    model = load_model("base")
    params = model.default_params()
    safe = safe_model_keys(model)
    assert {"d_desired", "gain", "leak", "v_max", "omega_max"} <= safe
    assert "dt" not in safe and "sigma_theta" not in safe
    arr, reason = validate_model_param(model, params, "d_desired", 7)
    assert reason is None and arr.shape == () and float(arr) == 7.0
    arr, reason = validate_model_param(model, params, "gain", [0.2, 0.2, 1.0])
    assert reason is None and np.allclose(arr, [0.2, 0.2, 1.0])
    for key, value, why in [
        ("gain", [1.0, 2.0], "expected 3"),
        ("v_max", -1.0, "must be > 0"),
        ("v_max", float("inf"), "finite"),
        ("d_desired", 0.0, "> 0"),
        ("leak", 1.5, "[0, 1]"),
        ("gain", [0.1, -0.1, 1.0], ">= 0"),
        ("d_desired", "ten", "numeric"),
        ("nonsense", 1.0, "no parameter"),
    ]:
        arr, reason = validate_model_param(model, params, key, value)
        assert arr is None and why in reason, (key, reason)


@pytest.mark.parametrize("name", model_names())
def test_every_model_param_has_an_entry_in_the_table(name):
    model = load_model(name)
    missing = set(model.spec.params) - set(MODEL_PARAM_BY_NAME)
    assert not missing, f"classify {sorted(missing)} in nodes.params.MODEL_PARAMS"
    for key in safe_model_keys(model):  # runtime keys carry a described range or core rule
        assert not MODEL_PARAM_BY_NAME[key].read_only and MODEL_PARAM_BY_NAME[key].description


def test_action_limits_are_runtime_safe_only_as_the_models_limits():
    assert {"v_max", "omega_max"} <= safe_model_keys(load_model("base"))
    diffdrive = safe_model_keys(load_model("e2_diffdrive"))
    assert "wheel_speed_max" in diffdrive and "omega_max" not in diffdrive  # forward model's


def test_check_changes_validates_a_batch_once():
    model = load_model("base")
    values = host_defaults(model)
    node = {spec.name: spec.default for spec in NODE_PARAMS}
    reason, node_up, model_up = check_changes(node, model, values, [
        ("model_params.d_desired", 8.0), ("input_timeout", 2), ("use_sim_time", True)])
    assert reason is None and node_up == {"input_timeout": 2}
    assert list(model_up) == ["d_desired"] and float(model_up["d_desired"]) == 8.0
    assert float(values["d_desired"]) == 10.0  # nothing applied yet
    for changes, why in [
        ([("model_params.dt", 0.1)], "read-only"),
        ([("model", "no_r3")], "read-only"),
        ([("model_params.d_desired", 8.0), ("model_params.leak", 2.0)], "[0, 1]"),
        ([("step_time_warn", 1.0)], "must not exceed"),
    ]:
        reason, node_up, model_up = check_changes(node, model, values, changes)
        assert reason and why in reason and not node_up and not model_up, (changes, reason)


def test_yaml_has_every_key_commented_with_the_declared_default():
    import yaml

    from aicon_ros.config import find_config

    path = find_config("params", "aicon_node")
    text = path.read_text().splitlines()
    values = yaml.safe_load(path.read_text())["/**"]["ros__parameters"]
    for spec in NODE_PARAMS:
        assert values[spec.name] == spec.default, spec.name
        i = next(k for k, line in enumerate(text) if line.strip().startswith(f"{spec.name}:"))
        assert text[i - 1].strip().startswith("#"), f"{spec.name} has no comment"
    model = load_model("base")
    for key, value in values["model_params"].items():
        assert key in model.default_params()
        assert validate_model_param(model, model.default_params(), key, value)[1] is None


_POOL_PROBE = """
import collections, os, sys
sys.path.insert(0, sys.argv[1])
from aicon_ros.jaxsetup import configure_jax
if sys.argv[2] == "after_start":  # the backend starts first
    import jax.numpy as jnp
    (jnp.ones(2) + 1).block_until_ready()
line, _ = configure_jax(int(sys.argv[3]))
import jax.numpy as jnp
(jnp.ones(2) + 1).block_until_ready()
names = collections.Counter(open(f"/proc/self/task/{t}/comm").read().strip()
                            for t in os.listdir("/proc/self/task"))
print(line)
print(sum(n for name, n in names.items() if "XLAEigen" in name))
"""


@pytest.mark.parametrize("env,when,threads,line,pool", [
    ({}, "before_start", 1, "XLA CPU threads: 1", 1),
    ({"PJRT_NPROC": "2"}, "before_start", 1, "PJRT_NPROC=2 from the environment", 2),
    ({}, "after_start", 1, "has no effect", None),
])
def test_xla_threads_sizes_the_cpu_pool_before_the_backend_starts(env, when, threads, line,
                                                                   pool):
    """xla_threads reaches XLA's CPU pool only before the backend starts; the environment's
    own setting wins; too late is said, not silently ignored."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    clean = {k: v for k, v in os.environ.items() if k not in ("PJRT_NPROC", "NPROC")}
    out = subprocess.run(
        [sys.executable, "-c", _POOL_PROBE, str(Path(__file__).resolve().parents[1]), when,
         str(threads)], env={**clean, **env, "JAX_PLATFORMS": "cpu"}, check=True,
        capture_output=True, text=True, timeout=120).stdout.splitlines()
    assert line in out[-2]
    if pool is not None:
        assert int(out[-1]) == pool
