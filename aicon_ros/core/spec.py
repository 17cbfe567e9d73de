"""What a model is, declaratively, and its parameters: one table.

A model (ModelSpec) is a list of named estimators, interconnections and goal terms plus action
limits; models.py builds one from YAML, network.py compiles it. Every number lives in the
params mapping, so changing one never retraces.

PARAMS is the single table of model parameters: key, unit, range, whether it may change while a
node runs, what it means, and when a model must define it. Keys that a spec names itself (an
estimator's process noise, an interconnection's noise, a goal's weight, a limit) are required by
that naming; the table still gives their range. A key of a user's own model that the table does
not list gets its role's rule (ROLE_RULES) or, failing that, only the finiteness check.
Derived from it: `validate_spec` (structure and required keys), `check_params` (ranges), and
aicon_node's `model_params.*` declarations (aicon_ros/nodes/params.py).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

ACTION = "action"
BEFORE = "@before"  # input suffix: that estimator's belief before this tick's predict


def before_of(name: str) -> str | None:
    """The estimator named by an `<estimator>@before` input, else None."""
    return name[:-len(BEFORE)] if name.endswith(BEFORE) else None


@dataclass(frozen=True)
class EstimatorSpec:
    name: str
    labels: tuple
    forward: Callable  # f(x, inputs: tuple, params) -> x'
    inputs: tuple  # "action", names of estimators earlier in the list (their predicted
    #                belief) and/or "<estimator>@before" (any one's belief before the predict)
    process_noise: str  # params key: std density per sqrt(s), shape (n,)
    prior_mean: str  # params key, shape (n,)
    prior_std: str  # params key, shape (n,)
    angles: tuple = ()  # labels whose mean is wrapped to (-pi, pi]
    manoeuvre: str | None = None  # params key: manoeuvre jump shape per state (ekf.update)
    agility: str | None = None  # params key: sustained manoeuvre noise density per state at
    #                             level 1 (the adapted manoeuvre level scales it)
    # params key: the jump shape of a break that follows another within `jump_memory` s (what
    # a first jump leaves out: a size change is first taken for a velocity change, and is
    # only one when the constraints stay broken); None: every jump uses `manoeuvre`
    manoeuvre_repeat: str | None = None


@dataclass(frozen=True)
class InterconnectionSpec:
    name: str
    constraint: Callable  # c(states: tuple, z, params) -> (m,), affine in z
    estimators: tuple
    channels: tuple
    noise: str  # params key: measurement std, shape (size of z,)
    # (estimator, label) of a probability in [0, 1] that weights this interconnection: its
    # measurement variance is divided by it (E4 visibility). None: unweighted.
    weight: tuple | None = None
    # params key: model-error std added in quadrature to the measurement noise (the constraint
    # is not exact: linearisation, discretisation), shape (size of z,). None: no floor.
    floor: str | None = None
    # whether its sensor's noise level adapts (adapt.py): only for a sensor measured by a
    # one-to-one constraint whose estimator is not driven by the command
    adapt_noise: bool = False
    # whether its model-error floor is matched to its innovations (adapt.py): the configured
    # floor is then the model error's upper bound, not its value. Needs a floor; not with
    # adapt_noise (both would move the same level).
    match_floor: bool = False
    # name of an adapting interconnection whose noise level this one uses (a rate channel of
    # the same sensor: a noisier camera makes its rates noisier too). None: its own level.
    noise_like: str | None = None
    # whether the update counts the constraint's linearisation error as noise (ekf.update's
    # second_order: 1/2 tr(C P C P), C its Hessian); for a curved constraint such as phi
    second_order: bool = False
    # (estimator, label, half-angle param, miss-probability param) of a bearing that a tick
    # with this interconnection's measurement 0 (no sighting) conditions on "not seen"
    # (e4_visibility.unseen_bearing). None: a non-sighting tells nothing beyond the constraint.
    unseen: tuple | None = None


@dataclass(frozen=True)
class GoalSpec:
    name: str
    fn: Callable  # fn(beliefs, params, **args) -> scalar
    weight: str  # params key (scalar)
    args: tuple = ()  # (key, value) pairs, static


@dataclass(frozen=True)
class LimitSpec:
    indices: tuple
    param: str


@dataclass(frozen=True)
class ModelSpec:
    name: str
    action_labels: tuple
    limits: tuple
    estimators: tuple
    interconnections: tuple
    goals: tuple
    channels: tuple  # (name, size) pairs
    params: dict = field(default_factory=dict, compare=False, hash=False)
    features: tuple = ()  # world features this model covers (models.FEATURES)
    iterations: int = 1  # Gauss-Newton iterations of every real update (1: plain EKF)
    break_nis: float | None = None  # NIS per dimension a break's inflation leaves (None: the gate)
    covariance_at: str = "last"  # iterated update's covariance: "last" iterate or the "prior" mean
    horizon: int = 1  # look-ahead steps holding the candidate action (1: the paper's one step)


# ---- the parameter table ------------------------------------------------------------------

@dataclass(frozen=True)
class Param:
    """One model parameter. Range: lo/hi (None: unbounded), each bound open or closed.
    `runtime`: a running node may change it (it changes neither structure nor the filter's
    agreement with its world). `required`: when a model must define it (None: only where a
    spec names it or a regularity reads it)."""

    key: str
    unit: str
    description: str
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    runtime: bool = False
    required: Callable[[ModelSpec], bool] | None = None

    def violation(self, value) -> str | None:
        """Why `value` (array) is out of range, or None."""
        arr = np.asarray(value, dtype=np.float64)
        lo, hi = self.lo, self.hi
        if lo is not None and (np.any(arr <= lo) if self.lo_open else np.any(arr < lo)):
            return f"must be {'>' if self.lo_open else '>='} {lo:g}"
        if hi is not None and (np.any(arr >= hi) if self.hi_open else np.any(arr > hi)):
            return f"must be {'<' if self.hi_open else '<='} {hi:g}"
        return None

    def range_text(self) -> str:
        if self.lo is None and self.hi is None:
            return "any"
        left = "-inf" if self.lo is None else f"{self.lo:g}"
        right = "inf" if self.hi is None else f"{self.hi:g}"
        return (f"{'(' if self.lo_open or self.lo is None else '['}{left}, {right}"
                f"{')' if self.hi_open or self.hi is None else ']'}")


def _always(spec):
    return True


def _any_noise_like(spec):
    return any(ic.noise_like is not None for ic in spec.interconnections)


def _any_match_floor(spec):
    return any(ic.match_floor for ic in spec.interconnections)


def _any_weight(spec):
    return any(ic.weight is not None for ic in spec.interconnections)


def _any_unseen(spec):
    return any(ic.unseen is not None for ic in spec.interconnections)


def _any_repeat(spec):
    return any(e.manoeuvre_repeat is not None for e in spec.estimators)


def _any_lagged(spec):
    return any(getattr(e.forward, "__name__", "").startswith("lagged_") for e in spec.estimators)


_POS = {"lo": 0.0, "lo_open": True}
_NONNEG = {"lo": 0.0}
_FIXED = "read-only: filter and world must agree"

PARAMS = (
    # the robot, its task and the gradient step (paper Eqs. 3, 8)
    Param("dt", "s", "control period, " + _FIXED, **_POS, required=_always),
    Param("d_desired", "m", "desired distance to the target (goal)", **_POS, runtime=True),
    Param("gain", "action units per goal-gradient unit", "gradient-step gain k per action "
          "component", **_NONNEG, runtime=True, required=_always),
    Param("leak", "1", "leak lambda of the previous action", 0.0, 1.0, runtime=True,
          required=_always),
    Param("saturation_knee", "1", "fraction of a limit where the look-ahead's soft limit starts",
          0.0, 1.0, hi_open=True, runtime=True, required=_always),
    *(Param(k, unit, "action limit (norm of its components)", **_POS, runtime=True)
      for k, unit in (("v_max", "m/s"), ("omega_max", "rad/s"), ("accel_max", "m/s^2"),
                      ("yaw_accel_max", "rad/s^2"), ("wheel_speed_max", "m/s"))),
    *(Param(k, "goal units", "goal weight", **_NONNEG, runtime=True)
      for k in ("w_distance_error", "w_distance_variance", "w_distance_std", "w_safety")),
    Param("d_safety", "m", "E6: clearance from an obstacle's surface the goal keeps, " + _FIXED,
          **_NONNEG),
    Param("half_fov", "rad", "E4: half the sensor's opening angle, " + _FIXED, 0.0, np.pi,
          lo_open=True),
    Param("wheel_separation", "m", "E2: distance between the wheels, " + _FIXED, **_POS),
    Param("actuation_lag", "s", "time constant of the robot's velocity servo (lagged R1), "
          + _FIXED, **_POS, required=_any_lagged),
    *(Param(k, unit, "acceleration limit of the robot's velocity servo (lagged R1), " + _FIXED,
            **_POS, required=_any_lagged)
      for k, unit in (("actuation_accel_max", "m/s^2"), ("actuation_yaw_accel_max", "rad/s^2"))),
    # measurement noise where a message reports none, model-error floors
    *(Param(k, "channel units", "measurement noise std where a message reports none, " + _FIXED,
            **_POS)
      for k in ("sigma_vel", "sigma_theta", "sigma_phi", "sigma_theta_dot", "sigma_phi_dot",
                "sigma_target_vel", "sigma_edges", "sigma_edges_dot", "sigma_visible")),
    *(Param(k, "channel units", "model-error std added to the measurement noise, " + _FIXED,
            **_NONNEG)
      for k in ("floor_theta_dot", "floor_phi_dot", "floor_edges_dot")),
    # estimators: process noise, priors, manoeuvre model
    *(Param(k, "state units per sqrt(s)", "process noise density of an estimator, " + _FIXED,
            **_NONNEG)
      for k in ("q_robot", "q_target", "q_obstacle", "q_visibility")),
    *(Param(k, "state units", "prior mean of an estimator, " + _FIXED)
      for k in ("prior_mean_robot", "prior_mean_target", "prior_mean_obstacle",
                "prior_mean_visibility")),
    *(Param(k, "state units", "prior std of an estimator, " + _FIXED, **_POS)
      for k in ("prior_std_robot", "prior_std_target", "prior_std_obstacle",
                "prior_std_visibility")),
    *(Param(k, "state units", "manoeuvre jump std per state (innovation check), " + _FIXED,
            **_NONNEG)
      for k in ("manoeuvre_robot", "manoeuvre_target", "manoeuvre_obstacle",
                "manoeuvre_repeat_target")),
    *(Param(k, "state units per sqrt(s)", "sustained manoeuvre noise density at the highest "
            "manoeuvre level, " + _FIXED, **_NONNEG)
      for k in ("agility_robot", "agility_target")),
    Param("jump_memory", "s", "decay time after which a jump no longer makes the next one a "
          "repeat, " + _FIXED, **_POS, required=_any_repeat),
    # the adaptation rules (adapt.py)
    Param("innovation_gate", "NIS", "beyond which an innovation is an outlier (per dimension by "
          "chi^2), " + _FIXED, **_POS, required=_always),
    Param("jump_gate", "NIS", "beyond which an innovation is a jump at once, " + _FIXED, **_POS,
          required=_always),
    Param("inflation_max", "1", "largest manoeuvre-noise multiple of one update, " + _FIXED,
          **_NONNEG, required=_always),
    Param("manoeuvre_adaptation", "log variance per tick", "rate of the manoeuvre level, "
          + _FIXED, **_NONNEG, required=_always),
    Param("manoeuvre_level_min", "1", "lowest manoeuvre level (variance multiplier), " + _FIXED,
          **_POS, required=_always),
    Param("manoeuvre_level_max", "1", "highest manoeuvre level, " + _FIXED, **_POS,
          required=_always),
    Param("noise_adaptation", "log variance per tick", "rate of a sensor's noise level, "
          + _FIXED, **_NONNEG, required=_always),
    Param("noise_level_max", "1", "largest variance multiple over the reported noise, "
          + _FIXED, **_POS, required=_always),
    Param("noise_jump", "log variance", "noise level added at once by an excess right after "
          "one of the other sign, " + _FIXED, **_NONNEG, required=_always),
    Param("shared_noise_deadzone", "log variance", "noise level a rate channel's sensor must "
          "exceed before the rate shares it, " + _FIXED, **_POS, required=_any_noise_like),
    Param("floor_level_min", "1", "smallest multiple of a matched model-error floor's "
          "variance, " + _FIXED, 0.0, 1.0, lo_open=True, required=_any_match_floor),
    Param("innovation_memory", "1 per tick", "averaging rate of the innovation sign statistics, "
          + _FIXED, 0.0, 1.0, required=_always),
    # E4 visibility estimate
    Param("fov_edge", "rad", "E4: softness of the FOV edge in the visibility forward model, "
          + _FIXED, **_POS),
    Param("visibility_memory", "1", "E4: share of the visibility belief carried over per tick, "
          + _FIXED, 0.0, 1.0),
    Param("p_miss", "1", "E4: probability that the detector reports no sighting of a target "
          "in view (1 - the detection probability of PDA), " + _FIXED, 0.0, 1.0,
          required=_any_unseen),
    Param("weight_floor", "1", "E4: smallest visibility weight of an interconnection, " + _FIXED,
          0.0, 1.0, lo_open=True, required=_any_weight),
    # numerical safeguards
    Param("cov_floor", "state units^2", "jitter added to every covariance diagonal, " + _FIXED,
          **_POS, required=_always),
    Param("measurement_bound", "channel units", "|z| at or above which a channel is invalid, "
          + _FIXED, **_POS, required=_always),
    Param("state_bound", "state units", "|mean| or std at or above which an estimator is reset "
          "to its prior, " + _FIXED, **_POS, required=_always),
)
PARAM_BY_KEY = {p.key: p for p in PARAMS}

# The rule for a key a spec names that the table does not list (a user's own model).
ROLE_RULES = {
    "process_noise": Param("", "state units per sqrt(s)", "process noise density of an "
                           "estimator, " + _FIXED, **_NONNEG),
    "prior_mean": Param("", "state units", "prior mean of an estimator, " + _FIXED),
    "prior_std": Param("", "state units", "prior std of an estimator, " + _FIXED, **_POS),
    "manoeuvre": Param("", "state units", "manoeuvre jump std per state, " + _FIXED, **_NONNEG),
    "agility": Param("", "state units per sqrt(s)", "sustained manoeuvre noise density, "
                     + _FIXED, **_NONNEG),
    "noise": Param("", "channel units", "measurement noise std, " + _FIXED, **_POS),
    "floor": Param("", "channel units", "model-error std, " + _FIXED, **_NONNEG),
    "weight": Param("", "goal units", "goal weight", **_NONNEG, runtime=True),
    "limit": Param("", "action units", "action limit", **_POS, runtime=True),
}


def _named_keys(spec):
    """(key, role) for every params key the spec names."""
    for e in spec.estimators:
        for role, key in (("process_noise", e.process_noise), ("prior_mean", e.prior_mean),
                          ("prior_std", e.prior_std), ("manoeuvre", e.manoeuvre),
                          ("agility", e.agility), ("manoeuvre", e.manoeuvre_repeat)):
            if key is not None:
                yield key, role
    for ic in spec.interconnections:
        yield ic.noise, "noise"
        if ic.floor is not None:
            yield ic.floor, "floor"
    for g in spec.goals:
        yield g.weight, "weight"
    for lim in spec.limits:
        yield lim.param, "limit"


def param_rules(spec) -> dict[str, Param]:
    """The rule of every key this model defines or must define: the table's entry, else the
    role's rule for a key the spec names."""
    rules = {}
    for key, role in _named_keys(spec):
        rules[key] = PARAM_BY_KEY.get(key) or Param(key, **{
            f: getattr(ROLE_RULES[role], f) for f in ("unit", "description", "lo", "hi",
                                                      "lo_open", "hi_open", "runtime")})
    for p in PARAMS:
        if p.key in spec.params or (p.required is not None and p.required(spec)):
            rules.setdefault(p.key, p)
    return rules


def required_keys(spec) -> set[str]:
    named = {key for key, _ in _named_keys(spec)}
    return named | {p.key for p in PARAMS if p.required is not None and p.required(spec)}


def check_params(spec, params):
    """Raise ValueError if a value is not finite or outside its rule's range."""
    for k, v in params.items():
        if not np.all(np.isfinite(np.asarray(v))):
            raise ValueError(f"parameter {k!r} is not finite: {v}")
    rules = param_rules(spec)
    for k, v in params.items():
        rule = rules.get(k)
        why = rule.violation(v) if rule is not None else None
        if why:
            raise ValueError(f"parameter {k!r} {why}, got {v}")


def validate_spec(spec):
    """Raise ValueError where a spec is inconsistent or lacks a required parameter default."""
    names = set()
    labels = {}
    every = {e.name for e in spec.estimators}
    for e in spec.estimators:
        if e.name in names or e.name == ACTION:
            raise ValueError(f"estimator name {e.name!r} duplicated or reserved")
        for i in e.inputs:
            if before_of(i) is not None:
                if before_of(i) not in every:
                    raise ValueError(f"estimator {e.name!r}: input {i!r} names no estimator")
            elif i != ACTION and i not in names:
                raise ValueError(f"estimator {e.name!r}: input {i!r} must be listed before it")
        for a in e.angles:
            if a not in e.labels:
                raise ValueError(f"estimator {e.name!r}: angle label {a!r} not in labels")
        if e.manoeuvre_repeat is not None and e.manoeuvre is None:
            raise ValueError(f"estimator {e.name!r}: manoeuvre_repeat needs manoeuvre")
        names.add(e.name)
        labels[e.name] = tuple(e.labels)
    if int(spec.horizon) < 1:
        raise ValueError(f"action horizon must be >= 1 (got {spec.horizon})")
    channels = dict(spec.channels)
    seen = set()
    for ic in spec.interconnections:
        if ic.name in seen:
            raise ValueError(f"interconnection name {ic.name!r} duplicated")
        seen.add(ic.name)
        for n in ic.estimators:
            if n not in names:
                raise ValueError(f"interconnection {ic.name!r}: unknown estimator {n!r}")
        for ch in ic.channels:
            if ch not in channels:
                raise ValueError(f"interconnection {ic.name!r}: undeclared channel {ch!r}")
    by_name = {ic.name: ic for ic in spec.interconnections}
    for ic in spec.interconnections:
        if ic.noise_like is not None:
            src = by_name.get(ic.noise_like)
            if src is None or not src.adapt_noise or ic.adapt_noise:
                raise ValueError(f"interconnection {ic.name!r}: noise_like {ic.noise_like!r} "
                                 "must name another interconnection with adapt_noise (and "
                                 "this one must not adapt its own)")
        if ic.match_floor and (ic.floor is None or ic.adapt_noise):
            raise ValueError(f"interconnection {ic.name!r}: match_floor needs a floor and "
                             "excludes adapt_noise")
        if ic.weight is not None:
            est, lab = ic.weight
            if est not in labels or lab not in labels[est]:
                raise ValueError(f"interconnection {ic.name!r}: weight {est}.{lab} is no state")
        if ic.unseen is not None:
            est, lab = ic.unseen[:2]
            if est not in labels or lab not in labels[est]:
                raise ValueError(f"interconnection {ic.name!r}: unseen {est}.{lab} is no state")
            for key in ic.unseen[2:]:
                if key not in spec.params:
                    raise ValueError(f"interconnection {ic.name!r}: unseen needs parameter "
                                     f"{key!r}")
    missing = required_keys(spec) - set(spec.params)
    if missing:
        raise ValueError(f"model {spec.name!r}: missing parameter defaults {sorted(missing)}")
    n_a = len(spec.action_labels)
    if np.shape(spec.params["gain"]) != (n_a,):
        raise ValueError(f"gain must have one entry per action ({n_a})")
