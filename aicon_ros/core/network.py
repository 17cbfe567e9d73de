"""Declarative AICON model -> one jitted control step.

A model is a list of named estimators, interconnections and goal terms (spec.ModelSpec).
compile_model turns it into a CompiledModel whose `step(state, measurements, mask, params)`
runs, per tick t (docs/design.md, "Step order"):

1. predict every estimator in configuration order with the action issued at t-1 (estimators
   that take another estimator as input see its *predicted* state, noise included);
2. update with this tick's measurements: interconnections in configuration order, each an EKF
   update of the joint state (ekf.update), with the innovation check that inflates the
   covariance when an assumption breaks; then the adaptation state moves (adapt.py);
3. act: a_t = project(leak * a_{t-1} - gain * grad_a g), g evaluated after a look-ahead from the
   posterior (predict with soft_saturate(a), then every interconnection applied in 2, fed its
   expected measurement), gradient taken at a = a_{t-1}.

Beliefs: one mean per estimator and one joint covariance over all of them (state.NetworkState).
Goals and messages see each estimator's marginal belief (`state.beliefs`).

Structure (which estimators, interconnections, goals, channels) is static; every number is in
the params pytree (spec.PARAMS lists them), so changing gains, noise or d_desired never
retraces. Measurements and their reported noise: measurements.py.

Where the rest lives: the spec and parameter table (spec.py), the state and its adaptation
part (state.py), the adaptation rules (adapt.py), update runs compiled once (groups.py), how
functions are compiled (tracing.py).
"""

import functools

import jax
import jax.numpy as jnp
import numpy as np

from aicon_ros.core import action as action_mod
from aicon_ros.core import ekf
from aicon_ros.core import fastmath as fm
from aicon_ros.core import measurements as measure
from aicon_ros.core import spec as spec_mod
from aicon_ros.core.adapt import Adaptation, chi2_gate
from aicon_ros.core.gaussian import Belief, condition, condition_on_marginal, wrap_angle
from aicon_ros.core.regularities import e4_visibility
from aicon_ros.core.groups import roll_block, update_groups
from aicon_ros.core.packed import Packed, layout_of
from aicon_ros.core.spec import ACTION, ModelSpec, before_of
from aicon_ros.core.state import NetworkState
from aicon_ros.core.tracing import REVERSE_GRADIENT, Entry, jit


class CompiledModel:
    """A model compiled to jitted functions. See module docstring for the step order."""

    def __init__(self, spec: ModelSpec, group_updates: bool = True):
        spec_mod.validate_spec(spec)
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
        self._ic_weighted = np.array([ic.weight is not None for ic in spec.interconnections])
        self._ic_unseen = [(k, self.slices[ic.unseen[0]][0] + self.labels[ic.unseen[0]]
                            .index(ic.unseen[1]), *ic.unseen[2:])
                           for k, ic in enumerate(spec.interconnections) if ic.unseen is not None]
        # runs of same-shaped interconnections over consecutive estimators (foreach obstacles):
        # each run is applied as one lax.scan, so it is traced and compiled once (_update)
        self._groups = update_groups(spec, self.slices) if group_updates else []
        self.adaptation = Adaptation(spec)
        self.trace_count = 0  # incremented whenever a step function is traced (tests)
        defaults = {k: np.asarray(v, dtype=np.float64) for k, v in spec.params.items()}
        self.param_layout = layout_of(defaults)
        self.step = Entry(self, jit(self.step_fn), 3)
        self.step_with_contributions = Entry(
            self, jit(lambda s, m, k, p: self.step_fn(s, m, k, p, contributions=True)), 3
        )
        self.filter = Entry(self, jit(self.filter_fn), 3)
        self.observe = Entry(self, jit(self._observe), 2)
        self.lookahead_goal = Entry(self, jit(self._lookahead_goal), 4)
        self.goal_and_gradient = Entry(self, jit(self._goal_and_grad), 4)
        # Reverse mode, as an independent check of the forward-mode gradient the step uses.
        self.action_gradient = Entry(
            self, jit(jax.grad(lambda *a: self._lookahead_goal(*a)[0])), 4
        )

    def _range(self, name):
        s, n = self.slices[name]
        return s, s + n

    # ---- params and state -------------------------------------------------------------
    def default_params(self, **overrides):
        """Params pytree (single-leaf `Packed`) from the model's defaults, with overrides.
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
        """Raise ValueError for a non-finite value or one outside its range (spec.PARAMS)."""
        spec_mod.check_params(self.spec, params)

    def prior(self, params, xp=jnp):
        return {
            e.name: Belief(
                xp.asarray(params[e.prior_mean], dtype=np.float64),
                xp.diag(xp.asarray(params[e.prior_std], dtype=np.float64) ** 2),
            )
            for e in self.spec.estimators
        }

    def _prior_joint(self, params):
        mean = jnp.concatenate([jnp.asarray(params[e.prior_mean]) for e in self.spec.estimators])
        std = jnp.concatenate([jnp.asarray(params[e.prior_std]) for e in self.spec.estimators])
        return mean, jnp.diag(std**2)

    def init_state(self, params, xp=jnp):
        """The starting state: prior beliefs (no cross-covariance), zero action, the initial
        adaptation state. `xp=np` with a dict of numpy params builds it on the host (no device
        ops: a node's start-up compiles nothing for it)."""
        if xp is np:
            return self.state_from_beliefs(self.prior(params, np),
                                           np.zeros(len(self.action_labels)), params)
        mean, cov = self._prior_joint(params)
        return NetworkState(mean=mean, cov=cov, action=jnp.zeros(len(self.action_labels)),
                            adapt=self.adaptation.initial(params).pack(jnp),
                            blocks=self.blocks)

    def state_from_beliefs(self, beliefs, action, params=None):
        """A NetworkState from per-estimator beliefs (model order, no cross-covariance) with
        the initial adaptation state (of `params`, default the model's); numpy in, numpy out."""
        params = self.spec.params if params is None else params
        adapt = self.adaptation.initial(params, xp=np).pack(np)
        return NetworkState({n: beliefs[n] for n in self.estimator_names}, action, adapt=adapt)

    def empty_measurements(self):
        """Zero measurements and an all-False mask with the model's channel keys and shapes."""
        return measure.empty(self.channels)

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
            def before(name):
                s, n = self.slices[name]
                return x[s:s + n]

            out, parts = {}, []
            for e in self.spec.estimators:
                s, n = self.slices[e.name]
                inputs = tuple(action if i == ACTION else out[i] if before_of(i) is None
                               else before(before_of(i)) for i in e.inputs)
                xe = e.forward(x[s:s + n], inputs, params) + w[s:s + n]
                out[e.name] = xe
                parts.append(xe)
            return jnp.concatenate(parts)

        q = []
        for k, e in enumerate(self.spec.estimators):
            qe = jnp.asarray(params[e.process_noise]) ** 2
            if level is not None and e.agility is not None:
                qe = qe + self.adaptation.agility_variance(k, params, level)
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
        `memory`: per estimator, the memory of its last jump (adapt.Adaptation.jump_std).
        Returns (mean, cov, applied flags, nis, inflation, information, exceeded, signed
        normalised innovations)."""
        information = jnp.zeros((self.n_state, self.n_state))

        def one(k, mean, cov, z, std, on, persistent):
            ic = self.spec.interconnections[k]
            gate = chi2_gate(params["innovation_gate"], z.shape[0]) if innovation else None
            mean, cov, ok, nis_k, beta_k, info_k, sign_k = ekf.update(
                mean, cov, self._ic_index[k], ic.constraint, params, z,
                self._weighted(k, std, mean, params), on, params["cov_floor"],
                innovation=innovation, gate=gate,
                manoeuvre=self.adaptation.jump_std(ic, params, memory) if innovation else None,
                inflation_max=params["inflation_max"], break_nis=self.spec.break_nis,
                covariance_at=self.spec.covariance_at,
                iterations=self.spec.iterations if innovation else 1,
                persistent=persistent,
                jump_gate=chi2_gate(params["jump_gate"], z.shape[0]) if innovation else None,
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
            roll = functools.partial(roll_block, r0=r0, r1=r1, blk=blk)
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
    def _observe(self, meas, mask, params, floor_log=None):
        return measure.observe(self.name, self.channels, self.spec.interconnections, meas, mask,
                               params, floor_log)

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

        if REVERSE_GRADIENT.get():  # batched runners (batched_tracing)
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
        ad = self.adaptation.unpack(state.adapt)
        obs, enabled = self._observe(meas, mask, params, self.adaptation.floor_log(ad.noise))
        # A broken belief handed in is reset before it can spread through the joint update.
        mean, cov, reset_in = self._reset_unhealthy(state.mean, state.cov, params)
        # the adapted noise level scales the variance used here and in the look-ahead
        obs = obs.scaled(self.adaptation.noise_scale(ad.noise, params))
        pm, pc = self._predict(mean, cov, state.action, params, level=ad.level)
        mean, cov = self._condition_unseen(pm, pc, obs, enabled, params)
        mean, cov, applied, nis, beta, information, exceeded, sign = self._update(
            mean, cov, obs, enabled, params, innovation=True,
            outlier=jnp.where(ad.outlier > 0.5, ad.prev, 0.0), memory=ad.memory)
        mean = self._wrap(mean)
        mean, cov, reset = self._reset_unhealthy(mean, cov, params)
        reset = reset | reset_in
        ad = self.adaptation.advance(ad, nis, applied, exceeded, sign, beta, reset, params)
        post = NetworkState(mean=mean, cov=cov, action=state.action, adapt=ad.pack(jnp),
                            blocks=self.blocks)
        pred = NetworkState(mean=pm, cov=pc, action=state.action, adapt=state.adapt,
                            blocks=self.blocks)
        return post, pred, obs, {"applied": applied, "nis": nis, "inflation": beta,
                                 "outlier": exceeded & ~applied, "reset": reset,
                                 "manoeuvre": ad.level, "noise_level": ad.noise,
                                 "information": information}

    def _sensor_on(self, applied):
        """Whether the sighting interconnections ran this tick (the sensor works and reported
        a sighting or none)."""
        return jnp.all(applied[np.array([k for k, *_ in self._ic_unseen])])

    def _condition_unseen(self, mean, cov, obs, enabled, params):
        """E4 negative information: where a sighting interconnection reports none this tick,
        the bearing it names is conditioned on "not seen" (e4_visibility.unseen_bearing)."""
        for k, i, half, miss in self._ic_unseen:
            m, v = e4_visibility.unseen_bearing(mean[i], cov[i, i], params[half], params[miss])
            new_mean, new_cov = condition_on_marginal(mean, cov, i, m, v)
            unseen = enabled[k] & (obs.z[k][0] < 0.5)
            mean = jnp.where(unseen, new_mean, mean)
            cov = jnp.where(unseen, new_cov, cov)
        return mean, cov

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
        # the look-ahead counts a visibility-weighted interconnection as the sensor would
        # deliver it: measured whenever the target is in view, so weighted by the predicted p
        # also on a tick without a sighting (in the real update it is silent then)
        ahead_on = applied
        if self._ic_unseen:  # a model without a sighting interconnection: what ran
            ahead_on = applied | jnp.asarray(self._ic_weighted) & self._sensor_on(applied)
        (goal, terms), grad = self._goal_and_grad(prev, post, obs, ahead_on, params)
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
def _resolve_goal_args(goal, labels):
    args = dict(goal.args)
    if "label" in args:
        est = args["estimator"]
        if args["label"] not in labels[est]:
            raise ValueError(f"goal {goal.name!r}: {est!r} has no state {args['label']!r}")
        args["index"] = labels[est].index(args.pop("label"))
    return args


def compile_model(spec: ModelSpec, group_updates: bool = True) -> CompiledModel:
    return CompiledModel(spec, group_updates=group_updates)
