"""Parameters of aicon_node: the tables, validation, and the runtime path to the core's params.

Three tables, the single source of every parameter the node declares:

* node parameters (:data:`NODE_PARAMS`): typed, described, range-checked; ``read_only`` ones are
  fixed at start-up (they change the node's structure: model, topics, QoS, publisher types);
* model parameters ``model_params.<key>`` (:data:`MODEL_PARAMS`, derived from the core's one
  table ``aicon_ros.core.spec.PARAMS``): one per entry of the selected model's params
  (config/models/<model>.yaml), declared with the model file's value. Because every number of
  the core lives there, changing one never recompiles the step. The table says whether a key
  may change at runtime (desired distance, goal weights, gains, leak, limits) and its range;
  the rest (dt, noise, priors) are read-only so that filter and world cannot drift apart. A key
  the table does not list (a user's own model) gets its role's rule, else it is read-only.
* policy parameters ``policy_params.<name>`` (:data:`POLICY_PARAMS`): the hand baselines' gains
  and thresholds, declared only with ``controller`` parallax_only / fixed_strategy, with that
  baseline's defaults (``baselines.hand.DEFAULT_POLICY``); read-only.

Validation is plain Python and returns a reason string on rejection; the node hands it back to
the caller unchanged. A runtime change is validated once (:func:`check_changes`, in the node's
on-set callback) and applied as validated (post-set callback).
"""

from __future__ import annotations

import numpy as np

from aicon_ros.core import spec as core_spec
from aicon_ros.params import ParamSpec, check_specs


P = ParamSpec
CONTROLLERS = ("aicon", "parallax_only", "fixed_strategy", "ppo", "recurrent_ppo")
NODE_PARAMS = (
    P("controller", "aicon", "what computes the command behind the same inputs, watchdog and "
      "guard: 'aicon' (the model) or a baseline of the paper (parallax_only, fixed_strategy: "
      "their filter model + hand-made policy; ppo, recurrent_ppo: the shipped learned "
      "policies); baselines fix the model themselves", choices=CONTROLLERS, read_only=True),
    P("managed", False, "a managed (lifecycle) node: starts unconfigured and is configured, "
      "activated, deactivated, cleaned up and shut down through the standard lifecycle "
      "services (aicon-lifecycle); false: a plain node, commanding from the start",
      read_only=True),
    P("model", "base", "AICON model: a name from config/models/ (base, no_r3, no_r4, "
      "extensions) or a path to a model YAML", read_only=True),
    P("velocity_input", "twist_stamped", "message type on 'velocity': 'twist_stamped' "
      "(geometry_msgs/TwistStamped, body frame) or 'odometry' (nav_msgs/Odometry: the twist, "
      "in the child frame; its covariance diagonal, where > 0, as the measurement noise)",
      choices=("twist_stamped", "odometry"), read_only=True),
    P("trigger", "measurements", "what starts a control tick: 'measurements' (a complete "
      "measurement set with one stamp; lock-step and lowest latency), 'visual' (each visual "
      "measurement set, for sensors not stamped together: velocity and target velocity sampled "
      "at its stamp, see velocity_max_age) or 'timer' (fixed rate on the node clock)",
      choices=("measurements", "visual", "timer"), read_only=True),
    P("velocity_max_age", 0.1, "s of stamp, trigger 'visual': the velocity (and target "
      "velocity) of a tick is interpolated between the messages just before and after the "
      "visual stamp when both are at most this far from it, else the nearer one within it is "
      "used; none within it: the tick runs without that measurement", 1e-4, 10.0),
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
    P("raw_messages", True, "measurements read from and commands written as CDR bytes "
      "(aicon_ros/cdr.py: no rclpy message objects on the latency path); false: rclpy's "
      "conversion", read_only=True),
    P("publish_beliefs", True, "publish aicon/beliefs every tick"),
    P("publish_status", True, "publish aicon/status every tick"),
    P("publish_markers", True, "publish aicon/markers (visualization_msgs/MarkerArray in "
      "frame_id: target estimate, its 2-sigma ellipse, the d* circle, the command) every tick"),
    P("contributions", False, "compute per-regularity gradient contributions (slower step) for "
      "aicon/status", read_only=True),
    P("xla_threads", 1, "threads of XLA's CPU pool for the step, set before JAX's CPU backend "
      "starts (0: one per CPU); the environment's PJRT_NPROC or NPROC wins. One is fastest "
      "for the step's chain of tiny kernels (docs/design.md, 'Latency after idle')", 0, 256,
      read_only=True),
    P("jax_cache_dir", "~/.cache/aicon_ros/jax", "JAX persistent compilation cache directory; "
      "'' disables it", read_only=True),
    P("diagnostics_period", 1.0, "s on the node clock between /diagnostics messages", 0.05, 3600.0,
      read_only=True),
    P("step_time_warn", 0.005, "s: median core step time above which diagnostics WARN",
      1e-6, 10.0),
    P("step_time_error", 0.025, "s: median core step time above which diagnostics ERROR",
      1e-6, 10.0),
    P("unobservable_window", 1, "diagnostics periods in which a combination of states no "
      "measurement informs must grow before it is reported unobservable", 1, 1000,
      read_only=True),
    P("unobservable_growth", -0.5, "relative change of the unseen combination's variance over "
      "the window that still counts (-0.5: it may shrink by less than half)",
      -1.0, 1e6, read_only=True),
    P("unobservable_error_variance", 1e4, "variance of an unobservable combination at which "
      "WARN becomes ERROR", 1e-12, 1e300, read_only=True),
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
POLICY_PREFIX = "policy_params."

# Hand baselines' policy (aicon_ros/baselines/hand.py); declared only for those controllers,
# with the baseline's default from hand.DEFAULT_POLICY.
POLICY_PARAMS = (
    P("k_lat", None, "1/s: lateral (exploring) speed per metre of sigma_d", 0.0, read_only=True),
    P("sigma_explore", None, "m: explore while sigma_d is above this", 0.0, read_only=True),
    P("k_lon", None, "m/s: longitudinal speed per unit of (d - d*) / (sigma_d + sigma_soft)",
      0.0, read_only=True),
    P("sigma_soft", None, "m: softening of 1/sigma_d", 0.0, read_only=True, min_exclusive=True),
    P("k_yaw", None, "1/s: yaw rate per rad of bearing", 0.0, read_only=True),
)


def validate_node_set(values: dict) -> str | None:
    """Cross-parameter rules for a set of (new) node values merged with the current ones."""
    if values.get("controller", "aicon") != "aicon" and values.get("model", "base") != "base":
        return "model is fixed by the baseline controller: leave it at its default"
    if values["step_time_warn"] > values["step_time_error"]:
        return "step_time_warn must not exceed step_time_error"
    return None


# ---- model parameters ---------------------------------------------------------------------

# Runtime-changeable only where the model limits its action with them (safe_model_keys).
ACTION_LIMITS = ("v_max", "omega_max", "accel_max", "yaw_accel_max", "wheel_speed_max")


def _model_param(rule) -> ParamSpec:
    """A model param's node entry from the core's table (aicon_ros.core.spec.PARAMS): default
    None (the model file gives it), range and runtime flag as the table says."""
    return ParamSpec(rule.key, None, f"{rule.unit}: {rule.description}", rule.lo, rule.hi,
                     read_only=not rule.runtime, min_exclusive=rule.lo_open)


MODEL_PARAMS = tuple(_model_param(rule) for rule in core_spec.PARAMS)
MODEL_PARAM_BY_NAME = {p.name: p for p in MODEL_PARAMS}


def model_param_spec(key: str, model=None) -> ParamSpec:
    """The node entry of a model param: the core table's, else (with `model`) the rule of the
    role the model's spec gives the key; a key neither knows is read-only."""
    spec = MODEL_PARAM_BY_NAME.get(key)
    if spec is None and model is not None:
        rule = core_spec.param_rules(model.spec).get(key)
        spec = None if rule is None else _model_param(rule)
    return spec if spec is not None else ParamSpec(
        key, None, "model parameter not in the core's table, read-only", read_only=True)


def safe_model_keys(model) -> set[str]:
    """Model params that may change at runtime: those :data:`MODEL_PARAMS` marks so, action
    limits only where this model's action limits use them (elsewhere, e.g. ``omega_max`` in the
    differential-drive forward model, they are constants of the robot)."""
    limits = {lim.param for lim in model.spec.limits}
    return {k for k in model.spec.params if not model_param_spec(k, model).read_only
            and (k not in ACTION_LIMITS or k in limits)}


def model_param_default(value):
    """ROS-typed default of one model param: float, or list[float] for arrays."""
    arr = np.asarray(value, dtype=np.float64)
    return float(arr) if arr.ndim == 0 else [float(x) for x in arr.ravel()]


def _range_reason(spec: ParamSpec, arr) -> str | None:
    lo, hi, name = spec.min, spec.max, MODEL_PREFIX + spec.name
    if lo is not None and hi is not None:
        if np.any(arr < lo) or np.any(arr > hi):
            return f"{name} must be in [{lo:g}, {hi:g}]"
    elif lo is not None and spec.min_exclusive:
        if np.any(arr <= lo):
            return f"{name} must be > {lo:g}"
    elif lo is not None and np.any(arr < lo):
        return f"{name} must be >= {lo:g}"
    return None


def validate_model_param(model, params: dict, key: str, value) -> tuple[object, str | None]:
    """Check a new value for model param ``key`` against shape, finiteness, the table's range
    and the model's own rules (model.check_params on the candidate params). ``params``: the
    current host values. Returns (array, reason or None)."""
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
    reason = _range_reason(model_param_spec(key, model), arr)
    if reason:
        return None, reason
    candidate = dict(params)
    candidate[key] = arr
    try:
        model.check_params(candidate)
    except ValueError as e:
        return None, f"{MODEL_PREFIX}{key}: {e}"
    return arr, None


def check_changes(node_values: dict, model, model_values: dict, changes) -> tuple:
    """Validate one batch of parameter changes ``[(name, value)]``, each once.

    Returns (reason or None, node updates, model updates as validated arrays). Names that are
    not ours (use_sim_time, ...) pass; read-only ones are refused.
    """
    reason, node_up = check_specs(NODE_PARAM_BY_NAME, changes)
    if reason:
        return reason, {}, {}
    model_up = {}
    for name, value in changes:
        if name.startswith(MODEL_PREFIX):
            key = name[len(MODEL_PREFIX):]
            if key in model_values and key not in safe_model_keys(model):
                return f"{name} is read-only (set at start-up)", {}, {}
            arr, reason = validate_model_param(model, {**model_values, **model_up}, key, value)
            if reason:
                return reason, {}, {}
            model_up[key] = arr
    reason = validate_node_set({**node_values, **node_up})
    if reason:
        return reason, {}, {}
    return None, node_up, model_up


# ---- ROS glue (imports rcl_interfaces lazily) ---------------------------------------------

def model_descriptor(key: str, safe: bool):
    from rcl_interfaces.msg import ParameterDescriptor

    what = "runtime-safe" if safe else "read-only (set at start-up)"
    return ParameterDescriptor(
        description=f"core model parameter {key!r}: {model_param_spec(key).description} "
                    f"({what}); default from the model YAML", read_only=not safe)


def policy_specs(controller: str) -> tuple[ParamSpec, ...]:
    """The policy params a hand baseline declares (``policy_params.<name>``, its defaults);
    none for other controllers."""
    from dataclasses import replace

    from aicon_ros.baselines.hand import DEFAULT_POLICY

    defaults = DEFAULT_POLICY.get(controller)
    if defaults is None:
        return ()
    return tuple(replace(p, name=POLICY_PREFIX + p.name, default=float(defaults[p.name]))
                 for p in POLICY_PARAMS)


def node_help(prog: str, summary: str) -> str:
    """``--help`` of aicon_node: every parameter of the tables, the model params with the base
    model's values (another model declares its own keys with its file's values)."""
    from aicon_ros.core import load_model
    from aicon_ros.params import format_help, format_params

    base = load_model("base").spec.params
    shown = {k: model_param_default(v) for k, v in base.items()}
    return format_help(prog, summary, [
        ("node parameters", format_params(NODE_PARAMS)),
        ("model parameters (model_params.<name>; default: the base model's value; the selected "
         "model declares only its own keys, with its file's values)",
         format_params(MODEL_PARAMS, MODEL_PREFIX,
                       {k: shown.get(k) for k in MODEL_PARAM_BY_NAME})),
        ("policy parameters of controller parallax_only / fixed_strategy (policy_params.<name>"
         "; defaults of parallax_only)", format_params(policy_specs("parallax_only"))),
    ])
