"""Declarative AICON model -> one jitted control step.

A model is a list of named estimators, interconnections and goal terms (ModelSpec). compile_model
turns it into a CompiledModel whose `step(state, measurements, mask, params)` runs, per tick t
(docs/design.md, "Step order"):

1. predict every estimator in configuration order with the action issued at t-1 (estimators
   that take another estimator as input see its *predicted* belief);
2. update with this tick's measurements: interconnections in configuration order, each
   updating all its estimators at once from the same pre-update values (ekf.implicit_update);
3. act: a_t = project(leak * a_{t-1} - gain * grad_a g), g evaluated after a look-ahead from the
   posterior (predict with soft_saturate(a), then every interconnection applied in 2, fed its
   expected measurement), gradient taken at a = a_{t-1}.

Structure (which estimators, interconnections, goals, channels) is static; every number is in
the params pytree, so changing gains, noise or d_desired never retraces.
"""

from dataclasses import dataclass, field
from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np

from aicon_ros.core import action as action_mod
from aicon_ros.core import ekf
from aicon_ros.core.gaussian import Belief, is_healthy, std, wrap_angle
from aicon_ros.core.packed import Packed, layout_of

ACTION = "action"

# XLA CPU options for every compiled AICON function: the classic (non-"fusion emitter") CPU
# code generator compiles this graph of many tiny ops ~4x faster (about 3 s instead of 12 s for
# the base step) and runs it as fast or faster (benchmarks/bench_core.py). Pass them to your own
# jax.jit around model._step (e.g. world + controller in one lax.scan): `jit(fn)` below.
COMPILER_OPTIONS = {"xla_cpu_use_fusion_emitters": False}


def jit(fn, **kwargs):
    """jax.jit with COMPILER_OPTIONS."""
    return jax.jit(fn, compiler_options=COMPILER_OPTIONS, **kwargs)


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


@dataclass(frozen=True)
class InterconnectionSpec:
    name: str
    constraint: Callable  # c(states: tuple, z, params) -> (m,), affine in z
    estimators: tuple
    channels: tuple
    noise: str  # params key: measurement std, shape (size of z,)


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


@jax.tree_util.register_pytree_node_class
class NetworkState:
    """beliefs (estimator name -> Belief) and the action issued at the previous tick, stored
    as ONE flat array (one pytree leaf: cheaper jit dispatch and scan carries). Reads like the
    NamedTuple it replaces: `.beliefs`, `.action`, `._replace(...)`."""

    __slots__ = ("flat", "layout")

    def __init__(self, beliefs=None, action=None, *, flat=None, layout=None):
        if flat is None:
            packed = Packed.pack({"beliefs": dict(beliefs), "action": action})
            flat, layout = packed.flat, packed.layout
        self.flat, self.layout = flat, layout

    @property
    def beliefs(self):
        return Packed(self.flat, self.layout)["beliefs"]

    @property
    def action(self):
        return Packed(self.flat, self.layout)["action"]

    def _replace(self, beliefs=None, action=None):
        return NetworkState(
            self.beliefs if beliefs is None else beliefs,
            self.action if action is None else action,
        )

    def tree_flatten(self):
        return (self.flat,), self.layout

    @classmethod
    def tree_unflatten(cls, layout, children):
        return cls(flat=children[0], layout=layout)

    def __repr__(self):
        return f"NetworkState(estimators={list(self.beliefs)}, action={self.action})"


class CompiledModel:
    """A model compiled to jitted functions. See module docstring for the step order."""

    def __init__(self, spec: ModelSpec):
        _validate_spec(spec)
        self.spec = spec
        self.name = spec.name
        self.action_labels = tuple(spec.action_labels)
        self.estimator_names = tuple(e.name for e in spec.estimators)
        self.interconnection_names = tuple(i.name for i in spec.interconnections)
        self.goal_names = tuple(g.name for g in spec.goals)
        self.channels = dict(spec.channels)
        self.labels = {e.name: tuple(e.labels) for e in spec.estimators}
        self._limits = tuple((tuple(lim.indices), lim.param) for lim in spec.limits)
        self._goal_args = [_resolve_goal_args(g, self.labels) for g in spec.goals]
        self.trace_count = 0  # incremented whenever a step function is traced (tests)
        defaults = {k: np.asarray(v, dtype=np.float64) for k, v in spec.params.items()}
        self.param_layout = layout_of(defaults)
        self.step = _Entry(self, jit(self._step), 3)
        self.step_with_contributions = _Entry(
            self, jit(lambda s, m, k, p: self._step(s, m, k, p, contributions=True)), 3
        )
        self.filter = _Entry(self, jit(self._filter), 3)
        self.lookahead_goal = _Entry(self, jit(self._lookahead_goal), 4)
        self.goal_and_gradient = _Entry(self, jit(self._goal_and_grad), 4)
        # Reverse mode, as an independent check of the forward-mode gradient the step uses.
        self.action_gradient = _Entry(
            self, jit(jax.grad(lambda *a: self._lookahead_goal(*a)[0])), 4
        )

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
        positive = ["dt", "cov_floor", "measurement_bound", "state_bound"]
        positive += [lim.param for lim in self.spec.limits]
        positive += [i.noise for i in self.spec.interconnections]
        positive += [e.prior_std for e in self.spec.estimators]
        for k in positive:
            if np.any(np.asarray(params[k]) <= 0):
                raise ValueError(f"parameter {k!r} must be > 0, got {params[k]}")
        for k in [e.process_noise for e in self.spec.estimators]:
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

    def init_state(self, params):
        return NetworkState(self.prior(params), jnp.zeros(len(self.action_labels)))

    def empty_measurements(self):
        """Zero measurements and an all-False mask with the model's channel keys and shapes."""
        meas = {ch: jnp.zeros(()) if n == 1 else jnp.zeros(n) for ch, n in self.channels.items()}
        return meas, {ch: jnp.asarray(False) for ch in self.channels}

    # ---- network pieces -----------------------------------------------------------------
    def _predict(self, beliefs, action, params):
        out = {}
        floor = params["cov_floor"]
        for e in self.spec.estimators:
            inputs, covs = [], []
            for name in e.inputs:
                if name == ACTION:
                    inputs.append(action)
                    covs.append(None)
                else:
                    inputs.append(out[name].mean)
                    covs.append(out[name].cov)
            out[e.name] = ekf.predict(
                beliefs[e.name], e.forward, inputs, covs, params[e.process_noise], params, floor
            )
        return out

    def _wrap(self, beliefs):
        for e in self.spec.estimators:
            if e.angles:
                idx = jnp.asarray([e.labels.index(a) for a in e.angles])
                b = beliefs[e.name]
                beliefs[e.name] = Belief(b.mean.at[idx].set(wrap_angle(b.mean[idx])), b.cov)
        return beliefs

    def _update(self, beliefs, z, enabled, params, innovation):
        """Interconnections in configuration order; returns (beliefs, applied flags)."""
        beliefs = dict(beliefs)
        applied = []
        for k, ic in enumerate(self.spec.interconnections):
            zk = jnp.concatenate([jnp.reshape(z[ch], (-1,)) for ch in ic.channels])
            new, ok = ekf.implicit_update(
                tuple(beliefs[n] for n in ic.estimators),
                ic.constraint,
                zk,
                params[ic.noise],
                params,
                enabled[k],
                params["cov_floor"],
                innovation=innovation,
            )
            for n, b in zip(ic.estimators, new):
                beliefs[n] = b
            applied.append(ok)
        return beliefs, jnp.stack(applied)

    def _channel_validity(self, meas, mask, params):
        zs, valid = {}, {}
        for ch, n in self.channels.items():
            if ch not in meas or ch not in mask:
                raise ValueError(
                    f"model {self.name!r}: channel {ch!r} missing from measurements/mask"
                )
            z = jnp.asarray(meas[ch], dtype=jnp.float64)
            if z.size != n:
                raise ValueError(f"channel {ch!r}: size {z.size}, expected {n}")
            ok = (
                jnp.asarray(mask[ch], dtype=bool)
                & jnp.all(jnp.isfinite(z))
                & jnp.all(jnp.abs(z) < params["measurement_bound"])
            )
            valid[ch] = ok
            zs[ch] = jnp.where(ok, z, 0.0)
        return zs, valid

    def _goal_terms(self, beliefs, params):
        return {
            g.name: params[g.weight] * g.fn(beliefs, params, **args)
            for g, args in zip(self.spec.goals, self._goal_args)
        }

    def _lookahead_goal(self, action, beliefs, z, enabled, params):
        """Goal after one look-ahead step driven by `action`; returns (goal, terms)."""
        a = action_mod.soft_saturate(action, self._limits, params)
        pred = self._predict(beliefs, a, params)
        post, _ = self._update(pred, z, enabled, params, innovation=False)
        terms = self._goal_terms(post, params)
        return sum(terms.values()), terms

    def _goal_and_grad(self, action, beliefs, z, enabled, params):
        """Look-ahead goal, its terms and d goal / d action. Forward mode (one tangent per
        action component, batched): with 2-3 actions it needs fewer, better-fused XLA kernels
        than reverse mode, which matters more than flops at this size."""

        def f(a):
            return self._lookahead_goal(a, beliefs, z, enabled, params)

        # Forward mode, one tangent per action component applied to ONE linearisation (primal
        # computed once); not batched, so every intermediate stays a few hundred bytes and XLA
        # runs the step on the calling thread (see COMPILER_OPTIONS).
        (goal, terms), f_jvp = jax.linearize(f, action)
        n = action.shape[0]
        grad = [f_jvp(jnp.eye(n)[i])[0] for i in range(n)]
        return (goal, terms), jnp.stack(grad)

    def _filter(self, state, meas, mask, params):
        """Steps 1-2 only: (posterior beliefs, predicted beliefs, safe z, applied, reset)."""
        zs, valid = self._channel_validity(meas, mask, params)
        enabled = jnp.stack(
            [
                jnp.all(jnp.stack([valid[ch] for ch in ic.channels]))
                for ic in self.spec.interconnections
            ]
        )
        pred = self._predict(state.beliefs, state.action, params)
        post, applied = self._update(pred, zs, enabled, params, innovation=True)
        post = self._wrap(post)
        prior = self.prior(params)
        reset = []
        for name in self.estimator_names:
            ok = is_healthy(post[name], params["state_bound"])
            post[name] = jax.tree.map(
                lambda p, q, ok=ok: jnp.where(ok, p, q), post[name], prior[name]
            )
            reset.append(~ok)
        return post, pred, zs, applied, jnp.stack(reset)

    def _step(self, state, meas, mask, params, contributions=False):
        self.trace_count += 1
        post, pred, zs, applied, reset = self._filter(state, meas, mask, params)
        # A reset estimator has no valid linearisation for the look-ahead this tick.
        prev = jnp.where(jnp.all(jnp.isfinite(state.action)), state.action, 0.0)
        (goal, terms), grad = self._goal_and_grad(prev, post, zs, applied, params)
        new_action, grad_ok = action_mod.leaky_gradient_step(prev, grad, self._limits, params)
        info = {
            "goal": goal,
            "goal_terms": terms,
            "action_gradient": grad,
            "gradient_ok": grad_ok,
            "applied": applied,
            "reset": reset,
            "std_predicted": {n: std(b) for n, b in pred.items()},
            "std_posterior": {n: std(b) for n, b in post.items()},
        }
        if contributions:
            n_ic = len(self.spec.interconnections)
            drop = applied[None, :] & ~jnp.eye(n_ic, dtype=bool)
            grad_fn = jax.grad(lambda a, en: self._lookahead_goal(a, post, zs, en, params)[0])
            loo = jax.vmap(lambda en: grad_fn(prev, en))(drop)
            info["contributions"] = grad[None, :] - loo
        # One output leaf instead of ~13 (dispatch cost); reads like the dict it packs.
        return NetworkState(post, new_action), new_action, Packed.pack(info)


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
    required = {"dt", "leak", "gain", "saturation_knee", "cov_floor", "measurement_bound"}
    required |= {"state_bound"}
    required |= {lim.param for lim in spec.limits}
    required |= {i.noise for i in spec.interconnections}
    required |= {g.weight for g in spec.goals}
    for e in spec.estimators:
        required |= {e.process_noise, e.prior_mean, e.prior_std}
    missing = required - set(spec.params)
    if missing:
        raise ValueError(f"model {spec.name!r}: missing parameter defaults {sorted(missing)}")
    n_a = len(spec.action_labels)
    if np.shape(spec.params["gain"]) != (n_a,):
        raise ValueError(f"gain must have one entry per action ({n_a})")


def compile_model(spec: ModelSpec) -> CompiledModel:
    return CompiledModel(spec)
