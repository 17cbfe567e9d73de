"""Parameters of aicon_node: declarations, validation, and the runtime path to the core's params.

Two families:

* node parameters (:data:`NODE_PARAMS`): typed, described, range-checked; ``read_only`` ones are
  fixed at start-up (they change the node's structure: model, topics, QoS, publisher types);
* model parameters ``model_params.<key>``: one per entry of the selected model's params pytree
  (config/models/<model>.yaml), declared with the model's default. Because every number of the
  core lives in that pytree, changing one never recompiles the step. Only the *safe* ones may
  change at runtime (:func:`safe_model_keys`: desired distance, goal weights, gains, leak,
  limits); the rest (dt, noise, priors) are read-only so filter and world cannot drift apart.

Validation (:func:`validate`, :func:`validate_model_param`) is plain Python and returns a reason
string on rejection; the node's on-set callback hands it back to the caller unchanged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ParamSpec:
    name: str
    default: object  # bool, int, float, str or list[str]; fixes the ROS type
    description: str
    min: float | None = None
    max: float | None = None
    choices: tuple = ()
    read_only: bool = False  # set at start-up only


P = ParamSpec
NODE_PARAMS = (
    P("model", "base", "AICON model: a name from config/models/ (base, no_r3, no_r4, "
      "extensions) or a path to a model YAML", read_only=True),
    P("trigger", "measurements", "what starts a control tick: 'measurements' (a complete "
      "measurement set with one stamp; lock-step and lowest latency) or 'timer' (fixed rate on "
      "the node clock)", choices=("measurements", "timer"), read_only=True),
    P("rate", 20.0, "Hz: control timer in trigger 'timer'; input-timeout watchdog otherwise",
      0.1, 1000.0, read_only=True),
    P("partial_set_timeout", 0.05, "s (wall clock): how long a measurement set may wait for its "
      "missing topics before the tick runs with what arrived", 0.0, 10.0),
    P("required_inputs", [""], "topics a complete set needs; [''] derives them from the model's "
      "channels", read_only=True),
    P("input_timeout", 0.5, "s on the node clock without a required input -> zero commands "
      "until stopped, then silence", 0.01, 3600.0),
    P("stop_speed", 0.05, "m/s and rad/s: measured speed below which the robot counts as stopped",
      0.0, 100.0),
    P("stop_ticks", 10, "zero commands sent at most before going quiet on input timeout",
      1, 100000),
    P("stamped", True, "publish cmd_vel as TwistStamped (true) or Twist (false)", read_only=True),
    P("frame_id", "base_link", "frame_id of published commands"),
    P("qos_reliability", "best_effort", "measurement subscriptions: 'best_effort' (sensor data) "
      "or 'reliable'", choices=("best_effort", "reliable"), read_only=True),
    P("qos_depth", 5, "measurement subscription queue depth", 1, 1000, read_only=True),
    P("publish_beliefs", True, "publish aicon/beliefs every tick"),
    P("publish_status", True, "publish aicon/status every tick"),
    P("contributions", False, "compute per-regularity gradient contributions (slower step) for "
      "aicon/status", read_only=True),
    P("jax_cache_dir", "~/.cache/aicon_ros/jax", "JAX persistent compilation cache directory; "
      "'' disables it", read_only=True),
    P("diagnostics_period", 1.0, "s on the node clock between /diagnostics messages", 0.05, 3600.0,
      read_only=True),
    P("step_time_warn", 0.005, "s: median core step time above which diagnostics WARN",
      1e-6, 10.0),
    P("step_time_error", 0.025, "s: median core step time above which diagnostics ERROR",
      1e-6, 10.0),
    P("unobservable_window", 5, "diagnostics periods of uninterrupted variance growth before a "
      "state is reported unobservable", 2, 1000, read_only=True),
    P("unobservable_growth", 0.2, "relative variance growth over the window that counts",
      0.0, 1e6, read_only=True),
    P("unobservable_error_variance", 1e4, "variance of a growing state at which WARN becomes "
      "ERROR", 1e-12, 1e300, read_only=True),
    P("max_input_speed", 100.0, "m/s: |velocity component| above this is rejected as a sensor "
      "fault", 0.0, 1e6, read_only=True),
    P("max_input_yaw_rate", 100.0, "rad/s: |yaw rate| above this is rejected", 0.0, 1e6,
      read_only=True),
    P("max_input_angle_rate", 100.0, "rad/s: |bearing/visual-angle rate| above this is rejected",
      0.0, 1e6, read_only=True),
    P("max_objects", 64, "objects per visual message; larger messages are dropped", 1, 100000,
      read_only=True),
    P("reset_after_out_of_order", 5, "consecutive older stamps after which the source counts as "
      "restarted (filter reset)", 1, 100000, read_only=True),
)
NODE_PARAM_BY_NAME = {p.name: p for p in NODE_PARAMS}

MODEL_PREFIX = "model_params."


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def validate(spec: ParamSpec, value) -> str | None:
    """None if ``value`` is acceptable for ``spec``, else the reason."""
    d = spec.default
    if isinstance(d, bool):
        if not isinstance(value, bool):
            return f"{spec.name} must be a bool"
    elif isinstance(d, int):
        if isinstance(value, bool) or not isinstance(value, int):
            return f"{spec.name} must be an integer"
    elif isinstance(d, float):
        if not _is_number(value):
            return f"{spec.name} must be a number"
        if not math.isfinite(value):
            return f"{spec.name} must be finite"
    elif isinstance(d, str):
        if not isinstance(value, str):
            return f"{spec.name} must be a string"
    elif isinstance(d, list):
        if not isinstance(value, (list, tuple)) or not all(isinstance(x, str) for x in value):
            return f"{spec.name} must be a list of strings"
    if spec.min is not None and value < spec.min:
        return f"{spec.name}={value} below the minimum {spec.min}"
    if spec.max is not None and value > spec.max:
        return f"{spec.name}={value} above the maximum {spec.max}"
    if spec.choices and value not in spec.choices:
        return f"{spec.name}={value!r} not one of {list(spec.choices)}"
    return None


def validate_node_set(values: dict) -> str | None:
    """Cross-parameter rules for a set of (new) node values merged with the current ones."""
    if values["step_time_warn"] > values["step_time_error"]:
        return "step_time_warn must not exceed step_time_error"
    return None


# ---- model parameters ---------------------------------------------------------------------

def safe_model_keys(model) -> set[str]:
    """Model params that may change at runtime: goal weights and targets, gain, leak, limits."""
    spec = model.spec
    keys = {"gain", "leak", "saturation_knee"}
    keys |= {lim.param for lim in spec.limits}
    keys |= {g.weight for g in spec.goals}
    keys |= {k for k in spec.params if "desired" in k}
    return keys & set(spec.params)


def model_param_default(value):
    """ROS-typed default of one model param: float, or list[float] for arrays."""
    arr = np.asarray(value, dtype=np.float64)
    return float(arr) if arr.ndim == 0 else [float(x) for x in arr.ravel()]


def validate_model_param(model, params: dict, key: str, value) -> tuple[object, str | None]:
    """Check a new value for model param ``key`` against shape, finiteness and the model's own
    rules (model.check_params on the candidate pytree). Returns (array, reason or None)."""
    if key not in params:
        return None, f"model {model.name!r} has no parameter {key!r}"
    old = np.asarray(params[key])
    if isinstance(value, bool) or isinstance(value, str):
        return None, f"{MODEL_PREFIX}{key} must be numeric"
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        return None, f"{MODEL_PREFIX}{key} must be numeric"
    if arr.size != old.size:
        return None, f"{MODEL_PREFIX}{key}: {arr.size} values, expected {old.size}"
    arr = arr.reshape(old.shape)
    if not np.all(np.isfinite(arr)):
        return None, f"{MODEL_PREFIX}{key} must be finite"
    # Rules of the runtime-safe keys the core does not check itself.
    if "desired" in key and np.any(arr <= 0):
        return None, f"{MODEL_PREFIX}{key} must be > 0"
    if key == "leak" and not np.all((arr >= 0) & (arr <= 1)):
        return None, f"{MODEL_PREFIX}leak must be in [0, 1]"
    if (key == "gain" or key.startswith("w_")) and np.any(arr < 0):
        return None, f"{MODEL_PREFIX}{key} must be >= 0"
    candidate = dict(params)
    candidate[key] = arr
    try:
        model.check_params(candidate)
    except ValueError as e:
        return None, f"{MODEL_PREFIX}{key}: {e}"
    return arr, None


# ---- ROS glue (imports rcl_interfaces lazily) ---------------------------------------------

def descriptor(spec: ParamSpec):
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

    desc = ParameterDescriptor(description=spec.description, read_only=spec.read_only)
    if spec.choices:
        desc.additional_constraints = f"one of {list(spec.choices)}"
    d = spec.default
    if isinstance(d, float) and spec.min is not None and spec.max is not None:
        desc.floating_point_range = [FloatingPointRange(
            from_value=float(spec.min), to_value=float(spec.max), step=0.0)]
    elif isinstance(d, int) and not isinstance(d, bool) and spec.min is not None:
        desc.integer_range = [IntegerRange(
            from_value=int(spec.min), to_value=int(spec.max), step=1)]
    return desc


def model_descriptor(key: str, safe: bool):
    from rcl_interfaces.msg import ParameterDescriptor

    what = "runtime-safe" if safe else "read-only (set at start-up)"
    return ParameterDescriptor(
        description=f"core model parameter {key!r} ({what}); default from the model YAML",
        read_only=not safe,
    )
