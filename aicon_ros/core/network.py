"""Declarative AICON model -> one jitted control step.

A model is a list of named estimators, interconnections and goal terms (ModelSpec). compile_model
turns it into a CompiledModel whose `step(state, measurements, mask, params)` runs, per tick t
(docs/design.md, "Step order"):

1. predict every estimator in configuration order with the action issued at t-1 (estimators
   that take another estimator as input see its *predicted* state, noise included);
2. update with this tick's measurements: interconnections in configuration order, each an EKF
   update of the joint state (ekf.update), with the innovation check that inflates the
   covariance when an assumption breaks;
3. act: a_t = project(leak * a_{t-1} - gain * grad_a g), g evaluated after a look-ahead from the
   posterior (predict with soft_saturate(a), then every interconnection applied in 2, fed its
   expected measurement), gradient taken at a = a_{t-1}.

Beliefs: one mean per estimator and one joint covariance over all of them (NetworkState). Goals
and messages see each estimator's marginal belief (`state.beliefs`).

Structure (which estimators, interconnections, goals, channels) is static; every number is in
the params pytree, so changing gains, noise or d_desired never retraces.

Measurement noise: each interconnection has a configured std (params[noise]); a measurement
dict may carry a per-channel variance under "<channel>:var" (same shape as the channel; what
the message reports), used where finite and > 0, else the configured value.
"""

import contextlib
import contextvars
import functools
from dataclasses import dataclass, field
from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np

from aicon_ros.core import action as action_mod
from aicon_ros.core import ekf
from aicon_ros.core import fastmath as fm
from aicon_ros.core.gaussian import Belief, condition, wrap_angle
from aicon_ros.core.packed import Packed, layout_of

ACTION = "action"
VAR_SUFFIX = ":var"  # measurement key suffix of a channel's per-step noise variance

# XLA CPU options for every compiled AICON function: the classic (non-"fusion emitter") CPU
# code generator compiles this graph of many tiny ops ~4x faster (about 3 s instead of 12 s for
# the base step) and runs it as fast or faster (benchmarks/bench_core.py). Pass them to your own
# jax.jit around model.step_fn (e.g. world + controller in one lax.scan): `jit(fn)` below.
COMPILER_OPTIONS = {"xla_cpu_use_fusion_emitters": False}


# Whether the action gradient is traced in reverse mode (set by `batched_tracing`).
_REVERSE_GRADIENT = contextvars.ContextVar("aicon_reverse_gradient", default=False)
# What `batched_tracing` sets it to; False traces batched runners in forward mode too (the
# A/B of benchmarks/bench_runners.py --forward-gradient).
BATCHED_REVERSE_GRADIENT = True


@contextlib.contextmanager
def batched_tracing():
    """Trace for a function that vmaps the step over many trials: matrix products as XLA dots
    (`ekf.dot_products`) and the action gradient in reverse mode (one backward pass instead of
    a tangent per action component: about 30 % shorter runs at the same compile time,
    benchmarks/bench_runners.py; a single step is faster in forward mode, docs/design.md
    "Performance"). ContextVars: threads tracing other functions meanwhile are not
    affected."""
    token = _REVERSE_GRADIENT.set(BATCHED_REVERSE_GRADIENT)
    try:
        with ekf.dot_products():
            yield
    finally:
        _REVERSE_GRADIENT.reset(token)


def jit(fn, *, batched=False, compiler_options=None, **kwargs):
    """jax.jit with COMPILER_OPTIONS (and `compiler_options` on top). `batched=True` for a
    function that vmaps the step over many trials: it is traced inside `batched_tracing()`
    (XLA dots, reverse-mode action gradient; faster there, while a single step is faster
    without)."""
    if batched:
        inner = fn

        @functools.wraps(inner)
        def fn(*args, **kw):
            with batched_tracing():
                return inner(*args, **kw)

    return jax.jit(fn, compiler_options={**COMPILER_OPTIONS, **(compiler_options or {})},
                   **kwargs)


@dataclass(frozen=True)
class EstimatorSpec:
    name: str
    labels: tuple
    forward: Callable  # f(x, inputs: tuple, params) -> x'
    inputs: tuple  # "action" and/or names of estimators earlier in the list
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
    # whether its sensor's noise level adapts (network._adapt_noise): only for a sensor
    # measured by a one-to-one constraint whose estimator is not driven by the command
    adapt_noise: bool = False
    # name of an adapting interconnection whose noise level this one uses (a rate channel of
    # the same sensor: a noisier camera makes its rates noisier too). None: its own level.
    noise_like: str | None = None
    # whether the update counts the constraint's linearisation error as noise (ekf.update's
    # second_order: 1/2 tr(C P C P), C its Hessian); for a curved constraint such as phi
    second_order: bool = False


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
    horizon: int = 1  # look-ahead steps holding the candidate action (1: the paper's one step)


def _block_diag(blocks, xp):
    n = sum(b.shape[-1] for b in blocks)
    out = xp.zeros((n, n))
    s = 0
    for b in blocks:
        k = b.shape[-1]
        if xp is np:
            out[s:s + k, s:s + k] = b
        else:
            out = out.at[s:s + k, s:s + k].set(b)
        s += k
    return out


@jax.tree_util.register_pytree_node_class
class NetworkState:
    """The network's belief, the action issued at the previous tick and the filter's
    adaptation state, stored as ONE flat array (one pytree leaf: cheaper jit dispatch and scan
    carries): every estimator's mean (configuration order), the joint covariance over them,
    the action, and `adapt`: per estimator the log of its manoeuvre level, then per
    interconnection whether its last innovation exceeded the gate (network module docstring).

    `state.beliefs` gives each estimator's marginal Belief, `state.mean` / `state.cov` the joint.
    `NetworkState(beliefs, action)` builds a state from per-estimator beliefs with no
    cross-covariance and the given adaptation state (numpy in, numpy out: no device ops); the
    model's `init_state` and `state_from_beliefs` give its starting value.
    """

    __slots__ = ("flat", "blocks", "n_action")

    def __init__(self, beliefs=None, action=None, *, mean=None, cov=None, adapt=None,
                 blocks=None, flat=None, n_action=None):
        if flat is None:
            if beliefs is not None:
                blocks = tuple((k, int(np.shape(b.mean)[-1])) for k, b in beliefs.items())
                host = all(isinstance(b.mean, np.ndarray) and isinstance(b.cov, np.ndarray)
                           for b in beliefs.values()) and isinstance(action, np.ndarray)
                xp = np if host else jnp
                mean = xp.concatenate([xp.asarray(b.mean, dtype=np.float64)
                                       for b in beliefs.values()])
                cov = _block_diag([xp.asarray(b.cov, dtype=np.float64)
                                   for b in beliefs.values()], xp)
            else:
                xp = np if isinstance(mean, np.ndarray) and isinstance(cov, np.ndarray) else jnp
            if adapt is None:
                adapt = np.zeros(0)
            action = xp.asarray(action, dtype=np.float64)
            n_action = int(action.shape[-1])
            flat = xp.concatenate([xp.ravel(mean), xp.ravel(cov), xp.ravel(action),
                                   xp.ravel(xp.asarray(adapt, dtype=np.float64))])
        self.flat, self.blocks, self.n_action = flat, tuple(blocks), int(n_action)

    @property
    def n_state(self):
        return sum(n for _, n in self.blocks)

    @property
    def mean(self):
        return self.flat[..., : self.n_state]

    @property
    def cov(self):
        n = self.n_state
        return self.flat[..., n: n + n * n].reshape(self.flat.shape[:-1] + (n, n))

    @property
    def action(self):
        n = self.n_state
        return self.flat[..., n + n * n: n + n * n + self.n_action]

    @property
    def adapt(self):
        """The filter's adaptation state (manoeuvre levels, outlier flags)."""
        return self.flat[..., self.n_state * (self.n_state + 1) + self.n_action:]

    @property
    def beliefs(self):
        """Marginal belief per estimator (dict name -> Belief)."""
        mean, cov = self.mean, self.cov
        out, s = {}, 0
        for name, n in self.blocks:
            out[name] = Belief(mean[..., s:s + n], cov[..., s:s + n, s:s + n])
            s += n
        return out

    def _replace(self, action=None, mean=None, cov=None, adapt=None):
        return NetworkState(
            action=self.action if action is None else action,
            mean=self.mean if mean is None else mean,
            cov=self.cov if cov is None else cov,
            adapt=self.adapt if adapt is None else adapt,
            blocks=self.blocks,
        )

    def tree_flatten(self):
        return (self.flat,), (self.blocks, self.n_action)

    @classmethod
    def tree_unflatten(cls, aux, children):
        return cls(flat=children[0], blocks=aux[0], n_action=aux[1])

    def __repr__(self):
        return f"NetworkState(estimators={[b[0] for b in self.blocks]}, action={self.action})"


class Observed:
    """What the filter made of one tick's measurements, as the look-ahead reuses it: per
    interconnection the safe measurement vector `z` (invalid channels zeroed) and the noise std
    `std` its update used (reported or configured, model-error floor and noise scale included;
    the visibility weight is applied where the belief is). A pytree."""

    def __init__(self, z, std):
        self.z, self.std = tuple(z), tuple(std)

    def tree_flatten(self):
        return (self.z, self.std), None

    @classmethod
    def tree_unflatten(cls, aux, children):
        return cls(*children)


jax.tree_util.register_pytree_node_class(Observed)


class CompiledModel:
    """A model compiled to jitted functions. See module docstring for the step order."""

    def __init__(self, spec: ModelSpec, group_updates: bool = True):
        _validate_spec(spec)
        self.spec = spec
        self.name = spec.name
        self.features = tuple(spec.features)
        self.action_labels = tuple(spec.action_labels)
        self.estimator_names = tuple(e.name for e in spec.estimators)
        self.interconnection_names = tuple(i.name for i in spec.interconnections)
        self.goal_names = tuple(g.name for g in spec.goals)
        self.channels = dict(spec.channels)
        self.labels = {e.name: tuple(e.labels) for e in spec.estimators}
        self._limits = tuple((tuple(lim.indices), lim.param) for lim in spec.limits)
        self._goal_args = [_resolve_goal_args(g, self.labels) for g in spec.goals]
        # Joint state layout: estimators in configuration order.
        self.slices, s = {}, 0
        for e in spec.estimators:
            self.slices[e.name] = (s, len(e.labels))
            s += len(e.labels)
        self.n_state = s
        self.blocks = tuple((e.name, len(e.labels)) for e in spec.estimators)
        self.state_labels = tuple(f"{e.name}.{lab}" for e in spec.estimators for lab in e.labels)
        self._angle_idx = np.asarray(
            [self.slices[e.name][0] + e.labels.index(a) for e in spec.estimators
             for a in e.angles], dtype=np.int32)
        self._ic_index = []
        for ic in spec.interconnections:
            idx = np.concatenate([np.arange(*self._range(n)) for n in ic.estimators])
            self._ic_index.append((idx.astype(np.int32),
                                   tuple(self.slices[n][1] for n in ic.estimators)))
        self._ic_weight = [None if ic.weight is None else
                           self.slices[ic.weight[0]][0] + self.labels[ic.weight[0]]
                           .index(ic.weight[1]) for ic in spec.interconnections]
        # runs of same-shaped interconnections over consecutive estimators (foreach obstacles):
        # each run is applied as one lax.scan, so it is traced and compiled once (_update)
        self._groups = _update_groups(spec, self.slices) if group_updates else []
        names = [ic.name for ic in spec.interconnections]
        self._noise_src = np.asarray([j if ic.noise_like is None else names.index(ic.noise_like)
                                      for j, ic in enumerate(spec.interconnections)],
                                     dtype=np.int32)
        self.trace_count = 0  # incremented whenever a step function is traced (tests)
        defaults = {k: np.asarray(v, dtype=np.float64) for k, v in spec.params.items()}
        self.param_layout = layout_of(defaults)
        self.step = _Entry(self, jit(self.step_fn), 3)
        self.step_with_contributions = _Entry(
            self, jit(lambda s, m, k, p: self.step_fn(s, m, k, p, contributions=True)), 3
        )
        self.filter = _Entry(self, jit(self.filter_fn), 3)
        self.observe = _Entry(
            self, jit(self._observe), 2
        )
        self.lookahead_goal = _Entry(self, jit(self._lookahead_goal), 4)
        self.goal_and_gradient = _Entry(self, jit(self._goal_and_grad), 4)
        # Reverse mode, as an independent check of the forward-mode gradient the step uses.
        self.action_gradient = _Entry(
            self, jit(jax.grad(lambda *a: self._lookahead_goal(*a)[0])), 4
        )

    def _range(self, name):
        s, n = self.slices[name]
        return s, s + n

    # ---- params and state -------------------------------------------------------------
    def default_params(self, **overrides):
        """Params pytree (dict of float64 arrays) from the model's defaults, with overrides.
        Raises ValueError on unknown keys, wrong shapes, non-finite values or bad ranges."""
        values = {k: np.asarray(v, dtype=np.float64) for k, v in self.spec.params.items()}
        for k, v in overrides.items():
            if k not in values:
                raise ValueError(f"unknown parameter {k!r} for model {self.name!r}")
            arr = np.asarray(v, dtype=np.float64)
            if arr.shape != values[k].shape:
                raise ValueError(f"parameter {k!r}: shape {arr.shape}, expected {values[k].shape}")
            values[k] = arr
        self.check_params(values)
        return self.pack_params(values)

    def pack_params(self, mapping):
        """Params as the single-leaf `Packed` mapping the compiled functions take (numpy on the
        host: no device ops, no retrace). Every entry of the model must be present."""
        missing = set(self.param_layout.entries) - set(mapping)
        if missing:
            raise ValueError(f"missing parameters {sorted(missing)}")
        parts = []
        for k, (_, leaves) in self.param_layout.entries.items():
            arr = np.asarray(mapping[k], dtype=np.float64)
            if arr.shape != leaves[0][1]:
                raise ValueError(f"parameter {k!r}: shape {arr.shape}, expected {leaves[0][1]}")
            parts.append(arr.ravel())
        return Packed(jnp.asarray(np.concatenate(parts)), self.param_layout)

    def check_params(self, params):
        for k, v in params.items():
            if not np.all(np.isfinite(np.asarray(v))):
                raise ValueError(f"parameter {k!r} is not finite: {v}")
        positive = ["dt", "cov_floor", "measurement_bound", "state_bound", "innovation_gate"]
        positive += ["manoeuvre_level_min", "manoeuvre_level_max", "jump_gate"]
        positive += ["noise_level_max"]
        positive += [k for k in ["shared_noise_deadzone", "jump_memory"] if k in params]
        positive += [lim.param for lim in self.spec.limits]
        positive += [i.noise for i in self.spec.interconnections]
        positive += [e.prior_std for e in self.spec.estimators]
        for k in positive:
            if np.any(np.asarray(params[k]) <= 0):
                raise ValueError(f"parameter {k!r} must be > 0, got {params[k]}")
        nonneg = [e.process_noise for e in self.spec.estimators]
        nonneg += ["inflation_max", "manoeuvre_adaptation", "noise_adaptation", "noise_jump"]
        nonneg += [p for e in self.spec.estimators
                   for p in (e.manoeuvre, e.agility, e.manoeuvre_repeat) if p is not None]
        nonneg += [i.floor for i in self.spec.interconnections if i.floor is not None]
        for k in nonneg:
            if np.any(np.asarray(params[k]) < 0):
                raise ValueError(f"parameter {k!r} must be >= 0, got {params[k]}")
        if not 0.0 <= float(params["saturation_knee"]) < 1.0:
            raise ValueError("saturation_knee must be in [0, 1)")

    def prior(self, params):
        return {
            e.name: Belief(
                jnp.asarray(params[e.prior_mean]),
                jnp.diag(jnp.asarray(params[e.prior_std]) ** 2),
            )
            for e in self.spec.estimators
        }

    def _prior_joint(self, params):
        mean = jnp.concatenate([jnp.asarray(params[e.prior_mean]) for e in self.spec.estimators])
        std = jnp.concatenate([jnp.asarray(params[e.prior_std]) for e in self.spec.estimators])
        return mean, jnp.diag(std**2)

    def init_state(self, params):
        mean, cov = self._prior_joint(params)
        return NetworkState(mean=mean, cov=cov, action=jnp.zeros(len(self.action_labels)),
                            adapt=self._initial_adapt(params), blocks=self.blocks)

    def state_from_beliefs(self, beliefs, action, params=None):
        """A NetworkState from per-estimator beliefs (model order, no cross-covariance) with
        the lowest manoeuvre levels (of `params`, default the model's)."""
        floor = float(np.log((params or self.spec.params)["manoeuvre_level_min"]))
        n_ic = len(self.interconnection_names)
        n = len(self.estimator_names)
        adapt = np.concatenate([np.full(n, floor), np.zeros(4 * n_ic), np.ones(n_ic),
                                np.zeros(n)])
        return NetworkState({n: beliefs[n] for n in self.estimator_names}, action, adapt=adapt)

    def _lowest_levels(self, params):
        return jnp.full(len(self.estimator_names), jnp.log(params["manoeuvre_level_min"]))

    def _initial_adapt(self, params):
        n_ic = len(self.interconnection_names)
        return jnp.concatenate([self._lowest_levels(params), jnp.zeros(4 * n_ic),
                                jnp.ones(n_ic), jnp.zeros(len(self.estimator_names))])

    def _split_adapt(self, adapt):
        """(log manoeuvre levels per estimator; per interconnection: outlier flags, log noise
        levels, previous signed normalised innovation, its lag-1 product and square averages;
        per estimator the memory of its last jump, 1 at the jump, decaying with `jump_memory`)."""
        n, k = len(self.estimator_names), len(self.interconnection_names)
        parts = [adapt[n + i * k:n + (i + 1) * k] for i in range(5)]
        return (adapt[:n], parts[0] > 0.5, *parts[1:], adapt[n + 5 * k:n + 5 * k + n])

    def empty_measurements(self):
        """Zero measurements and an all-False mask with the model's channel keys and shapes."""
        meas = {ch: jnp.zeros(()) if n == 1 else jnp.zeros(n) for ch, n in self.channels.items()}
        return meas, {ch: jnp.asarray(False) for ch in self.channels}

    # ---- network pieces -----------------------------------------------------------------
    def marginals(self, mean, cov):
        out = {}
        for name, (s, n) in self.slices.items():
            out[name] = Belief(mean[s:s + n], cov[s:s + n, s:s + n])
        return out

    def _predict(self, mean, cov, action, params, level=None):
        """Joint predict with the action applied over the last interval (step 1). `level`: the
        estimators' log manoeuvre levels; their manoeuvre noise is added to the process noise
        (None: none, as in the look-ahead, which plans for the modelled world)."""

        def forward(x, w):
            out, parts = {}, []
            for e in self.spec.estimators:
                s, n = self.slices[e.name]
                inputs = tuple(action if i == ACTION else out[i] for i in e.inputs)
                xe = e.forward(x[s:s + n], inputs, params) + w[s:s + n]
                out[e.name] = xe
                parts.append(xe)
            return jnp.concatenate(parts)

        q = []
        for k, e in enumerate(self.spec.estimators):
            qe = jnp.asarray(params[e.process_noise]) ** 2
            if level is not None and e.agility is not None:
                # at the resting level none: a leak there (r_dot's random walk integrates into r)
                # made resting beliefs under-confident (design.md, "A break soon after another")
                rest = params["manoeuvre_level_min"]
                qe = qe + (jnp.exp(level[k]) - rest) * jnp.asarray(params[e.agility]) ** 2
            q.append(jnp.broadcast_to(qe, (len(e.labels),)))
        return ekf.predict(mean, cov, forward, jnp.concatenate(q) * params["dt"],
                           params["cov_floor"])

    def _wrap(self, mean):
        if self._angle_idx.size == 0:
            return mean
        return ekf.put(mean, self._angle_idx, wrap_angle(ekf.take(mean, self._angle_idx)))

    def _weighted(self, k, std, mean, params):
        """std of interconnection k divided by sqrt(weight) for a weighted interconnection."""
        if self._ic_weight[k] is None:
            return std
        w = fm.clip(mean[self._ic_weight[k]], params["weight_floor"], 1.0)
        return std * fm.recip(fm.sqrt(w))

    def _update(self, mean, cov, obs, enabled, params, innovation, outlier=None, memory=None):
        """Interconnections in configuration order (step 2, or the look-ahead's). `outlier`:
        per interconnection, its previous signed normalised innovation where that exceeded
        the gate, else 0 (ekf.update's `persistent`);
        `memory`: per estimator, the memory of its last jump (`_manoeuvre`).
        Returns (mean, cov, applied flags, nis, inflation, information, exceeded, signed
        normalised innovations)."""
        information = jnp.zeros((self.n_state, self.n_state))

        def one(k, mean, cov, z, std, on, persistent):
            ic = self.spec.interconnections[k]
            gate = _chi2_gate(params["innovation_gate"], z.shape[0]) if innovation else None
            mean, cov, ok, nis_k, beta_k, info_k, sign_k = ekf.update(
                mean, cov, self._ic_index[k], ic.constraint, params, z,
                self._weighted(k, std, mean, params), on, params["cov_floor"],
                innovation=innovation, gate=gate,
                manoeuvre=self._manoeuvre(ic, params, memory) if innovation else None,
                inflation_max=params["inflation_max"],
                iterations=self.spec.iterations if innovation else 1,
                persistent=persistent,
                jump_gate=_chi2_gate(params["jump_gate"], z.shape[0]) if innovation else None,
                signed=True, second_order=ic.second_order,
            )
            exceeded = nis_k > gate if gate is not None else jnp.asarray(False)
            return mean, cov, info_k, (ok, nis_k, beta_k, exceeded, sign_k)

        per_ic, k, groups = [], 0, {g[0]: g for g in self._groups}
        n_ic = len(self.spec.interconnections)
        while k < n_ic:
            if k not in groups:
                mean, cov, info_k, out = one(k, mean, cov, obs.z[k], obs.std[k], enabled[k],
                                             None if outlier is None else outlier[k])
                information = information + info_k
                per_ic.append(tuple(x[None] for x in out))
                k += 1
                continue
            # Member j of the run sits at the first member's place after j rolls of the
            # estimators' region by one block; K rolls restore the layout.
            _, size, r0, r1, blk = groups[k]
            roll = functools.partial(_roll_block, r0=r0, r1=r1, blk=blk)
            members = slice(k, k + size)
            xs = (jnp.stack(obs.z[members]), jnp.stack(obs.std[members]), enabled[members],
                  None if outlier is None else outlier[members])

            def body(carry, x, k=k, roll=roll):
                mean, cov, info = carry
                mean, cov, info_k, out = one(k, mean, cov, *x)
                return (roll(mean), roll(cov), roll(info + info_k)), out

            (mean, cov, information), out = jax.lax.scan(body, (mean, cov, information), xs)
            per_ic.append(out)
            k += size
        applied, nis, beta, exceeded, signs = (jnp.concatenate(parts) for parts in zip(*per_ic))
        return (mean, cov, applied, nis, beta, 0.5 * (information + information.T), exceeded,
                signs)

    def _manoeuvre(self, ic, params, memory=None):
        """Jump std per connected state: `manoeuvre`, blended towards `manoeuvre_repeat` (in
        variance) by the estimator's jump memory, so a break soon after another may also be
        what the first one left out."""
        parts = []
        for name in ic.estimators:
            k = self.estimator_names.index(name)
            e = self.spec.estimators[k]
            n = len(e.labels)
            if e.manoeuvre is None:
                parts.append(jnp.zeros(n))
                continue
            first = jnp.broadcast_to(jnp.asarray(params[e.manoeuvre]), (n,))
            if e.manoeuvre_repeat is None or memory is None:
                parts.append(first)
                continue
            repeat = jnp.broadcast_to(jnp.asarray(params[e.manoeuvre_repeat]), (n,))
            extra = jnp.maximum(repeat * repeat - first * first, 0.0)
            parts.append(fm.sqrt(first * first + memory[k] * extra))
        return jnp.concatenate(parts)

    def _jump_memory(self, memory, beta, reset, params):
        """1 for an estimator that an interconnection inflated this tick, else the old memory
        times exp(-dt / jump_memory); 0 after a reset. Only estimators with `manoeuvre_repeat`
        read it (`_manoeuvre`), so only theirs is kept (the others stay 0)."""
        if not any(e.manoeuvre_repeat is not None for e in self.spec.estimators):
            return memory
        decay = jnp.exp(-params["dt"] * fm.recip(params["jump_memory"]))
        out = []
        for k, e in enumerate(self.spec.estimators):
            if e.manoeuvre_repeat is None:
                out.append(memory[k])
                continue
            hit = [j for j, ic in enumerate(self.spec.interconnections) if e.name in ic.estimators]
            jumped = jnp.any(ekf.take(beta, np.asarray(hit)) > 0.0) if hit else False
            out.append(jnp.where(jumped, 1.0, memory[k] * decay))
        return jnp.where(reset, 0.0, jnp.stack(out))

    def _observe(self, meas, mask, params):
        """Channel validity, then per interconnection its measurement vector and noise std:
        the reported std where the message carries a usable variance, else the configured one;
        the model-error floor added in quadrature."""
        zs, valid, reported = {}, {}, {}
        for ch, n in self.channels.items():
            if ch not in meas or ch not in mask:
                raise ValueError(
                    f"model {self.name!r}: channel {ch!r} missing from measurements/mask"
                )
            z = jnp.ravel(jnp.asarray(meas[ch], dtype=jnp.float64))
            if z.size != n:
                raise ValueError(f"channel {ch!r}: size {z.size}, expected {n}")
            ok = (
                jnp.asarray(mask[ch], dtype=bool)
                & jnp.all(jnp.isfinite(z))
                & jnp.all(jnp.abs(z) < params["measurement_bound"])
            )
            valid[ch] = ok
            zs[ch] = jnp.where(ok, z, 0.0)
            var = meas.get(ch + VAR_SUFFIX)
            if var is None:
                reported[ch] = jnp.full((n,), jnp.nan)
            else:
                var = jnp.ravel(jnp.asarray(var, dtype=jnp.float64))
                if var.size != n:
                    raise ValueError(f"channel {ch + VAR_SUFFIX!r}: size {var.size}, expected {n}")
                good = jnp.isfinite(var) & (var > 0.0) & (var < params["measurement_bound"])
                reported[ch] = jnp.where(good, jnp.sqrt(jnp.where(good, var, 1.0)), jnp.nan)
        z_ic, std_ic = [], []
        for ic in self.spec.interconnections:
            z_ic.append(jnp.concatenate([zs[ch] for ch in ic.channels]))
            rep = jnp.concatenate([reported[ch] for ch in ic.channels])
            configured = jnp.broadcast_to(jnp.asarray(params[ic.noise]), rep.shape)
            std = jnp.where(jnp.isfinite(rep), rep, configured)
            if ic.floor is not None:
                std = jnp.sqrt(std**2 + jnp.asarray(params[ic.floor]) ** 2)
            std_ic.append(std)
        enabled = jnp.stack([jnp.all(jnp.stack([valid[ch] for ch in ic.channels]))
                             for ic in self.spec.interconnections])
        return Observed(z_ic, std_ic), enabled

    def _adapt_noise(self, noise, sign, prev, c_lag, c_sq, nis, measured, flipped, params):
        """Sensor noise larger than reported (e.g. a noisier camera) against a broken motion
        assumption: both raise the NIS, only the latter makes successive innovations agree in
        sign. Per interconnection, averages (rate `innovation_memory`) of s_t s_(t-1) and s_t^2
        of the signed normalised innovation s give rho = clip(mean lag product / mean square,
        0, 1); the uncorrelated share (1 - rho) of the excess (NIS/m - 1, NIS capped at the
        gate) moves the log noise level by `noise_adaptation`, within [0, log
        noise_level_max]: the measurement variance used is the reported one times
        exp(level), never less. `flipped`: an excess right after one of the other sign (below
        `jump_gate` the update's sign rule took it for another outlier, not a break; above it,
        a kick, it counts too); each adds `noise_jump` at once, since waiting for the averages
        let the first such ticks pass as breaks.
        Only interconnections with `adapt_noise` adapt. Returns (noise, prev, c_lag, c_sq,
        rho)."""
        mem = params["innovation_memory"]
        both = measured & (prev != 0.0)
        c_lag = jnp.where(both, (1.0 - mem) * c_lag + mem * sign * prev, c_lag)
        c_sq = jnp.where(measured, (1.0 - mem) * c_sq + mem * sign**2, c_sq)
        rho = jnp.clip(c_lag / jnp.maximum(c_sq, 1e-12), 0.0, 1.0)
        dims = [sum(self.channels[ch] for ch in ic.channels) for ic in self.spec.interconnections]
        gates = jnp.stack([jnp.asarray(_chi2_gate(params["innovation_gate"], m), jnp.float64)
                           for m in dims])
        excess = jnp.minimum(nis, gates) / jnp.asarray(dims, jnp.float64) - 1.0
        step = params["noise_adaptation"] * (1.0 - rho) * excess
        step = step + jnp.where(flipped, params["noise_jump"], 0.0)
        new = jnp.clip(noise + step, 0.0, jnp.log(params["noise_level_max"]))
        # Only interconnections marked adapt_noise: the excess of R3/R4 (rates of a moving
        # target) is model error, and that of the robot's velocity sensor is as often actuation
        # noise (process noise, as white as sensor noise: innovations cannot tell them apart).
        adapts = jnp.asarray([ic.adapt_noise for ic in self.spec.interconnections])
        noise = jnp.where(measured & adapts, new, noise)
        prev = jnp.where(measured, sign, 0.0)
        return noise, prev, c_lag, c_sq, rho

    def _adapt_manoeuvre(self, level, nis, applied, params, rho=None):
        """Manoeuvre level per estimator (log of a variance multiplier of its agility noise):
        moves by `manoeuvre_adaptation` times (mean NIS/m - 1) of the interconnections that
        touched it this tick (each NIS capped at the gate). Innovations larger than predicted,
        tick after tick (a target that keeps turning), raise the process noise until the
        filter's spread matches its errors; quiet ticks lower it to `manoeuvre_level_min`; at
        most `manoeuvre_level_max`."""
        out = []
        for k, e in enumerate(self.spec.estimators):
            if e.agility is None:
                out.append(level[k])
                continue
            terms, used = [], []
            for j, ic in enumerate(self.spec.interconnections):
                if e.name in ic.estimators:
                    m = sum(self.channels[ch] for ch in ic.channels)
                    gate = _chi2_gate(params["innovation_gate"], m)
                    r = jnp.minimum(nis[j], gate) / m
                    if rho is not None:  # only the correlated share is a manoeuvre
                        r = 1.0 + rho[j] * (r - 1.0)
                    terms.append(jnp.where(applied[j], r, 0.0))
                    used.append(applied[j])
            n = jnp.sum(jnp.stack(used))
            mean_nis = jnp.sum(jnp.stack(terms)) / jnp.maximum(n, 1)
            new = level[k] + params["manoeuvre_adaptation"] * (mean_nis - 1.0)
            new = jnp.clip(new, jnp.log(params["manoeuvre_level_min"]),
                           jnp.log(params["manoeuvre_level_max"]))
            out.append(jnp.where(n > 0, new, level[k]))
        return jnp.stack(out)

    def _goal_terms(self, beliefs, params):
        return {
            g.name: params[g.weight] * g.fn(beliefs, params, **args)
            for g, args in zip(self.spec.goals, self._goal_args)
        }

    def _joint(self, state):
        if isinstance(state, NetworkState):
            return state.mean, state.cov
        s = self.state_from_beliefs(state, jnp.zeros(len(self.action_labels)))
        return s.mean, s.cov

    def _lookahead_goal(self, action, state, obs, enabled, params):
        """Goal after the look-ahead driven by `action` from `state` (a NetworkState, or a dict
        of per-estimator beliefs): `spec.horizon` steps of predict + expected-measurement
        update, the action held; returns (goal, terms)."""
        mean, cov = self._joint(state)
        a = action_mod.soft_saturate(action, self._limits, params)

        def ahead(mc):
            m, c = self._predict(*mc, a, params)
            m, c, *_ = self._update(m, c, obs, enabled, params, innovation=False)
            return m, c

        if self.spec.horizon == 1:
            mean, cov = ahead((mean, cov))
        else:
            # Looped, not unrolled: compile time stays that of one step.
            mean, cov = jax.lax.fori_loop(0, self.spec.horizon, lambda _, mc: ahead(mc),
                                          (mean, cov))
        terms = self._goal_terms(self.marginals(mean, cov), params)
        return sum(terms.values()), terms

    def _goal_and_grad(self, action, state, obs, enabled, params):
        """Look-ahead goal, its terms and d goal / d action (forward mode)."""

        def f(a):
            return self._lookahead_goal(a, state, obs, enabled, params)

        if _REVERSE_GRADIENT.get():  # batched runners (batched_tracing)
            return jax.value_and_grad(f, has_aux=True)(action)
        # Forward mode: ONE linearisation (primal computed once), the tangents of all action
        # components batched through it. Each XLA kernel costs ~0.7 us here whatever its size,
        # so one batched tangent program beats one per component (docs/design.md, "Performance").
        (goal, terms), f_jvp = jax.linearize(f, action)
        n = action.shape[0]
        return (goal, terms), jax.vmap(lambda t: f_jvp(t)[0])(jnp.eye(n))

    def filter_fn(self, state, meas, mask, params):
        """Steps 1-2 only (not jitted; `model.filter` is the jitted entry point).
        Returns (posterior NetworkState, predicted NetworkState, Observed, enabled, info) with
        info: applied, nis, inflation (per interconnection), reset (per estimator)."""
        obs, enabled = self._observe(meas, mask, params)
        # A broken belief handed in is reset before it can spread through the joint update.
        mean, cov, reset_in = self._reset_unhealthy(state.mean, state.cov, params)
        level, outlier, noise, prev, c_lag, c_sq, memory = self._split_adapt(state.adapt)
        # the adapted noise level scales the variance used here and in the look-ahead
        # a rate channel takes its sensor's level only beyond a dead zone: the level's
        # ordinary wander (log level up to ~0.7 on clean sensors) would cost the rates their
        # information exactly where a fleeing target needs it
        used = noise
        own = self._noise_src == np.arange(len(self._noise_src))
        if not np.all(own):
            shared = jnp.maximum(ekf.take(noise, self._noise_src)
                                 - params["shared_noise_deadzone"], 0.0)
            used = jnp.where(own, noise, shared)
        obs = Observed(obs.z, [std * jnp.exp(0.5 * used[k]) for k, std in enumerate(obs.std)])
        pm, pc = self._predict(mean, cov, state.action, params, level=level)
        mean, cov, applied, nis, beta, information, exceeded, sign = self._update(
            pm, pc, obs, enabled, params, innovation=True,
            outlier=jnp.where(outlier, prev, 0.0), memory=memory)
        mean = self._wrap(mean)
        mean, cov, reset = self._reset_unhealthy(mean, cov, params)
        reset = reset | reset_in
        flipped = exceeded & outlier & (sign * prev < 0.0)
        noise, prev, c_lag, c_sq, rho = self._adapt_noise(
            noise, sign, prev, c_lag, c_sq, nis, applied | exceeded, flipped, params)
        level = self._adapt_manoeuvre(level, nis, applied | exceeded, params)
        level = jnp.where(reset, self._lowest_levels(params), level)
        memory = self._jump_memory(memory, beta, reset, params)
        adapt = jnp.concatenate([level, exceeded.astype(jnp.float64), noise, prev, c_lag,
                                 c_sq, memory])
        post = NetworkState(mean=mean, cov=cov, action=state.action, adapt=adapt,
                            blocks=self.blocks)
        pred = NetworkState(mean=pm, cov=pc, action=state.action, adapt=state.adapt,
                            blocks=self.blocks)
        return post, pred, obs, {"applied": applied, "nis": nis, "inflation": beta,
                                 "outlier": exceeded & ~applied, "reset": reset,
                                 "manoeuvre": level, "noise_level": noise,
                                 "information": information}

    def _reset_unhealthy(self, mean, cov, params):
        """An estimator whose block is non-finite, has a non-positive variance or leaves the
        state bound goes back to its prior, uncorrelated with the rest."""
        bound = params["state_bound"]
        prior_mean, prior_cov = self._prior_joint(params)
        var = jnp.diagonal(cov)
        # per state first (elementwise, one row reduction), then per estimator: few kernels
        state_ok = (jnp.isfinite(mean) & jnp.all(jnp.isfinite(cov), axis=1) & (var > 0.0)
                    & (jnp.abs(mean) < bound) & (var < bound * bound))
        member = np.zeros((len(self.estimator_names), self.n_state), bool)
        for k, name in enumerate(self.estimator_names):
            member[k, slice(*self._range(name))] = True
        ok = jnp.all(state_ok[None, :] | ~member, axis=1)
        keep = jnp.concatenate([jnp.broadcast_to(ok[k], (self.slices[name][1],))
                                for k, name in enumerate(self.estimator_names)])
        reset = [~ok[k] for k in range(len(self.estimator_names))]
        both = keep[:, None] & keep[None, :]
        neither = ~keep[:, None] & ~keep[None, :]
        cov = jnp.where(both, cov, jnp.where(neither, prior_cov, 0.0))
        mean = jnp.where(keep, mean, prior_mean)
        return mean, condition(cov, 0.0), jnp.stack(reset)

    def step_fn(self, state, meas, mask, params, contributions=False):
        """One control tick, not jitted (`model.step` is the jitted entry point); use this one
        inside your own jit (e.g. world + controller in one lax.scan)."""
        self.trace_count += 1
        post, pred, obs, finfo = self.filter_fn(state, meas, mask, params)
        applied = finfo["applied"]
        prev = jnp.where(jnp.all(jnp.isfinite(state.action)), state.action, 0.0)
        (goal, terms), grad = self._goal_and_grad(prev, post, obs, applied, params)
        new_action, grad_ok = action_mod.leaky_gradient_step(prev, grad, self._limits, params)
        post_std = jnp.sqrt(jnp.clip(jnp.diagonal(post.cov), 0.0))
        pred_std = jnp.sqrt(jnp.clip(jnp.diagonal(pred.cov), 0.0))
        info = {
            "goal": goal,
            "goal_terms": terms,
            "action_gradient": grad,
            "gradient_ok": grad_ok,
            "applied": applied,
            "reset": finfo["reset"],
            "nis": finfo["nis"],
            "inflation": finfo["inflation"],
            "manoeuvre": finfo["manoeuvre"],
            "noise_level": finfo["noise_level"],
            "outlier": finfo["outlier"],
            "std_predicted": {n: pred_std[s:s + k] for n, (s, k) in self.slices.items()},
            # Fisher information of this tick's measurements about the joint state: summed
            # over time it shows which directions the measurements never see (diagnosis.py)
            "information": finfo["information"],
            "std_posterior": {n: post_std[s:s + k] for n, (s, k) in self.slices.items()},
        }
        if contributions:
            n_ic = len(self.spec.interconnections)
            drop = applied[None, :] & ~jnp.eye(n_ic, dtype=bool)
            grad_fn = jax.grad(lambda a, en: self._lookahead_goal(a, post, obs, en, params)[0])
            loo = jax.vmap(lambda en: grad_fn(prev, en))(drop)
            info["contributions"] = grad[None, :] - loo
        # One output leaf instead of ~15 (dispatch cost); reads like the dict it packs.
        return post._replace(action=new_action), new_action, Packed.pack(info)


def _roll_block(x, r0, r1, blk):
    """x with the states [r0, r1) rotated by one block of `blk` (block 1 first, block 0 last),
    along every axis of size n: slices and a concatenation, which fuse."""
    for axis in range(x.ndim):
        parts = [jax.lax.slice_in_dim(x, a, b, axis=axis)
                 for a, b in ((0, r0), (r0 + blk, r1), (r0, r0 + blk), (r1, x.shape[axis]))
                 if b > a]
        x = jnp.concatenate(parts, axis=axis)
    return x


def _update_groups(spec, slices):
    """Runs (first index, length K >= 2, r0, r1, block size) of consecutive interconnections
    that differ only in one estimator, which steps through K consecutive, equally sized
    estimators stored in [r0, r1), with the same constraint, channel sizes, noise parameters
    and manoeuvre scale (what `foreach` generates for obstacles), and no other estimator in
    [r0, r1). Applying member j to the state rolled j blocks is then member 0's update."""
    ics, est = spec.interconnections, {e.name: e for e in spec.estimators}
    order = [e.name for e in spec.estimators]
    chan = dict(spec.channels)

    def key(ic):
        return (ic.constraint, tuple(chan[c] for c in ic.channels), ic.noise, ic.floor,
                ic.weight is None, ic.adapt_noise, ic.second_order, len(ic.estimators))

    def member(first, ic, j):
        """Whether ic is member j of a run that starts with `first` (and where it varies)."""
        if key(ic) != key(first) or first.weight is not None:
            return None
        diff = [p for p, (a, b) in enumerate(zip(first.estimators, ic.estimators)) if a != b]
        if len(diff) != 1:
            return None
        p = diff[0]
        a, b = est[first.estimators[p]], est[ic.estimators[p]]
        if (order.index(b.name) != order.index(a.name) + j or len(b.labels) != len(a.labels)
                or b.manoeuvre != a.manoeuvre or a.manoeuvre_repeat or b.manoeuvre_repeat):
            return None
        return p

    groups, k = [], 0
    while k < len(ics):
        size, pos = 1, None
        while k + size < len(ics):
            p = member(ics[k], ics[k + size], size)
            if p is None or (pos is not None and p != pos):
                break
            pos, size = p, size + 1
        if size >= 2:
            first = est[ics[k].estimators[pos]]
            blk = len(first.labels)
            r0 = slices[first.name][0]
            r1 = r0 + size * blk
            others = [slices[n] for q, n in enumerate(ics[k].estimators) if q != pos]
            if all(s + n <= r0 or s >= r1 for s, n in others):
                groups.append((k, size, r0, r1, blk))
                k += size
                continue
        k += 1
    return groups


def _chi2_gate(gate_1d, m):
    """The NIS threshold for an m-dimensional innovation at the tail probability that `gate_1d`
    has in one dimension (Wilson-Hilferty for m > 1; exact for m = 1)."""
    if m == 1:
        return gate_1d
    z = jnp.sqrt(gate_1d)
    c = 2.0 / (9.0 * m)
    return m * (1.0 - c + z * jnp.sqrt(c)) ** 3


class _Entry:
    """A compiled function taking params at position `pos`: a plain dict there is packed on the
    host first, so dict users get the same compiled code (no retrace) at some dispatch cost."""

    def __init__(self, model, jitted, pos):
        self._model, self._jitted, self._pos = model, jitted, pos

    def _args(self, args):
        p = args[self._pos]
        if not isinstance(p, Packed):
            args = list(args)
            args[self._pos] = self._model.pack_params(p)
        return args

    def __call__(self, *args):
        if isinstance(args[self._pos], Packed):
            return self._jitted(*args)
        return self._jitted(*self._args(args))

    def lower(self, *args):
        return self._jitted.lower(*self._args(args))


def _resolve_goal_args(goal, labels):
    args = dict(goal.args)
    if "label" in args:
        est = args["estimator"]
        if args["label"] not in labels[est]:
            raise ValueError(f"goal {goal.name!r}: {est!r} has no state {args['label']!r}")
        args["index"] = labels[est].index(args.pop("label"))
    return args


def _validate_spec(spec):
    names = set()
    labels = {}
    for e in spec.estimators:
        if e.name in names or e.name == ACTION:
            raise ValueError(f"estimator name {e.name!r} duplicated or reserved")
        for i in e.inputs:
            if i != ACTION and i not in names:
                raise ValueError(f"estimator {e.name!r}: input {i!r} must be listed before it")
        for a in e.angles:
            if a not in e.labels:
                raise ValueError(f"estimator {e.name!r}: angle label {a!r} not in labels")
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
        if ic.weight is not None:
            est, lab = ic.weight
            if est not in labels or lab not in labels[est]:
                raise ValueError(f"interconnection {ic.name!r}: weight {est}.{lab} is no state")
    required = {"dt", "leak", "gain", "saturation_knee", "cov_floor", "measurement_bound"}
    required |= {"state_bound", "innovation_gate", "jump_gate", "inflation_max"}
    required |= {"manoeuvre_adaptation", "noise_adaptation", "noise_jump", "noise_level_max",
                 "innovation_memory"}
    required |= {"manoeuvre_level_min", "manoeuvre_level_max"}
    required |= {lim.param for lim in spec.limits}
    required |= {i.noise for i in spec.interconnections}
    required |= {i.floor for i in spec.interconnections if i.floor is not None}
    required |= {g.weight for g in spec.goals}
    if any(i.noise_like is not None for i in spec.interconnections):
        required.add("shared_noise_deadzone")
    if any(ic.weight is not None for ic in spec.interconnections):
        required.add("weight_floor")
    for e in spec.estimators:
        required |= {e.process_noise, e.prior_mean, e.prior_std}
        required |= {p for p in (e.manoeuvre, e.agility, e.manoeuvre_repeat) if p is not None}
        if e.manoeuvre_repeat is not None:
            if e.manoeuvre is None:
                raise ValueError(f"estimator {e.name!r}: manoeuvre_repeat needs manoeuvre")
            required.add("jump_memory")
    missing = required - set(spec.params)
    if missing:
        raise ValueError(f"model {spec.name!r}: missing parameter defaults {sorted(missing)}")
    n_a = len(spec.action_labels)
    if np.shape(spec.params["gain"]) != (n_a,):
        raise ValueError(f"gain must have one entry per action ({n_a})")


def compile_model(spec: ModelSpec, group_updates: bool = True) -> CompiledModel:
    return CompiledModel(spec, group_updates=group_updates)
