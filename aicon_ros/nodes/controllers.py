"""The paper's baselines behind aicon_node's inputs, watchdog and guard, free of ROS.

aicon_node's parameter ``controller`` picks what computes the command: ``aicon`` (the model,
:class:`aicon_ros.nodes.runtime.ControllerRuntime`) or one of the baselines
(:mod:`aicon_ros.baselines`), run by :class:`BaselineRuntime`, which offers the node the same
interface. Everything before (message intake, stamp and value rules, sets, timeout) and after
the step (final guard :func:`~aicon_ros.nodes.command.safe_command`, publishing) is the node's
own and therefore the same for every controller.

* **Model** (:func:`controller_model`): a hand baseline runs its filter model (Parallax-Only:
  ``no_r4``, Fixed-Strategy: ``base``); a learned one has no model and uses ``base`` only for
  its channel table and action limits. Either way the node declares that model's params as
  ``model_params.<key>``: ``d_desired`` is the learned policies' d*, ``v_max`` / ``omega_max``
  their command scale, and the runtime-safe ones may change while the node runs (no retrace).
* **Policy params** of the hand baselines: ``policy_params.<name>``
  (:data:`aicon_ros.nodes.params.POLICY_PARAMS`; defaults ``baselines.hand.DEFAULT_POLICY``).
* **Learned** policies load their actor weights from the shipped ``.npz`` (no torch) and see
  a masked channel as its last valid value, as the world they were trained in delivers it.
* **Tick output** (:meth:`BaselineTick.unpack`): the command, per-estimator resets and the
  measurement information of the filter, the posterior beliefs and joint covariance (hand
  baselines); a learned baseline has no beliefs (``cov`` None).
"""

from __future__ import annotations

import time

import numpy as np

from aicon_ros.nodes.command import safe_command

HAND = ("parallax_only", "fixed_strategy")  # aicon_ros.baselines.hand.MODELS
LEARNED = ("ppo", "recurrent_ppo")  # aicon_ros.baselines.learned.ALGOS
LEARNED_MODEL = "base"  # channels and limits of the testbed the learned policies act in


def controller_model_name(name: str) -> str:
    """The config/models/ name of the model that baseline ``name`` runs on."""
    if name in HAND:
        from aicon_ros.baselines.hand import MODELS

        return MODELS[name]
    if name in LEARNED:
        return LEARNED_MODEL
    raise ValueError(f"unknown baseline {name!r}; one of {list(HAND) + list(LEARNED)}")


def controller_model(name: str):
    """The model whose channels, params and limits the node uses for baseline ``name``."""
    from aicon_ros.core import load_model

    return load_model(controller_model_name(name))


class BaselineTick:
    """The baseline's compiled step on flat inputs: ``(state, z, var, valid, params) ->
    (state, out)``, ``out`` = action, then (hand) resets, information, mean, covariance."""

    def __init__(self, name: str, model, impl):
        """``impl``: the :class:`~aicon_ros.baselines.hand.HandBaseline` or
        :class:`~aicon_ros.baselines.learned.LearnedBaseline`."""
        from aicon_ros.core.network import jit

        self.name, self.model, self.impl = name, model, impl
        self.hand = name in HAND
        self.channels = list(model.channels.items())
        self.n_action = len(model.action_labels)
        self.n_est = len(model.estimator_names)
        self.traces = 0  # counted while tracing: a change after warm-up means a recompile
        self._fn = jit(self._tick)

    def _tick(self, state, z, var, valid, params):
        import jax.numpy as jnp

        from aicon_ros.nodes.runtime import channel_dicts

        self.traces += 1
        ctrl_state, held = state
        sizes = [n for _, n in self.channels]
        per_elem = jnp.repeat(valid, np.asarray(sizes), total_repeat_length=sum(sizes))
        held = jnp.where(per_elem, z, held)  # masked channels: their last valid value
        meas, mask = channel_dicts(self.channels, held, var, valid)
        if self.hand:
            ctrl_state, action, info = self.impl.filter_and_act(ctrl_state, meas, mask, params)
        else:
            ctrl_state, action, _ = self.impl.step_fn(ctrl_state, meas, mask, params)
        parts = [jnp.ravel(action)]
        if self.hand:
            parts += [info["reset"].astype(jnp.float64), jnp.ravel(info["information"]),
                      ctrl_state.mean, jnp.ravel(ctrl_state.cov)]
        return (ctrl_state, held), jnp.concatenate(parts)

    def __call__(self, state, z, var, valid, params):
        return self._fn(state, z, var, valid, params)

    def unpack(self, host):
        """(action, info {reset, information}, {estimator: (mean, cov)}, joint cov or None)."""
        n_a = self.n_action
        if not self.hand:
            return host[:n_a], {"reset": np.zeros(0, bool), "information": None}, {}, None
        n, k = self.model.n_state, self.n_est
        reset = host[n_a:n_a + k] > 0.5
        base = n_a + k
        information = host[base:base + n * n].reshape(n, n)
        base += n * n
        mean = host[base:base + n]
        cov = host[base + n:base + n + n * n].reshape(n, n)
        beliefs = {e: (mean[s:s + m], cov[s:s + m, s:s + m])
                   for e, (s, m) in self.model.slices.items()}
        return host[:n_a], {"reset": reset, "information": information}, beliefs, cov


class BaselineRuntime:
    """Baseline ``name`` with host-side params, prior and compiled tick: the interface of
    :class:`~aicon_ros.nodes.runtime.ControllerRuntime` that aicon_node uses."""

    def __init__(self, name: str, model, values: dict, policy: dict | None = None):
        self.name, self.model = name, model
        self.n_action = len(model.action_labels)
        self.values = {k: np.asarray(v, dtype=np.float64) for k, v in values.items()}
        if name in HAND:
            from aicon_ros.baselines.hand import DEFAULT_POLICY, HandBaseline, policy_params

            self._impl = HandBaseline(name, model)
            self.policy = dict(DEFAULT_POLICY[name], **(policy or {}))
            self._policy_params = policy_params(**self.policy)
        else:
            from aicon_ros.baselines.learned import LearnedBaseline

            self._impl = LearnedBaseline(name, actor=True)
            self.policy = {}
            self._weights = self._impl.default_params().weights  # on the device once
        self.tick = BaselineTick(name, model, self._impl)
        self._limit_params = [(tuple(lim.indices), lim.param) for lim in model.spec.limits]
        self._to_device()
        self.state = self.prior
        self.traces_after_warmup = None

    def _to_device(self) -> None:
        """Pack the host values once; derive the limit groups and the prior from them."""
        v = self.values
        if self.name in HAND:
            from aicon_ros.baselines.hand import HandParams
            from aicon_ros.nodes.runtime import prior_state

            self.params = HandParams(self.model.pack_params(v), self._policy_params)
            # = HandBaseline.init_state, built with numpy (no eager JAX compiles at start-up)
            first = prior_state(self.model, v)
        else:
            from aicon_ros.baselines.learned import LearnedParams

            f = np.float64
            self.params = LearnedParams(self._weights, f(v["d_desired"]), f(v["v_max"]),
                                        f(v["omega_max"]))
            n = self._impl.lstm_size  # = LearnedBaseline.init_state: zero LSTM state
            first = (np.zeros(n), np.zeros(n)) if self._impl.recurrent else np.zeros(0)
        self.limit_groups = [(idx, float(v[key])) for idx, key in self._limit_params]
        size = sum(self.model.channels.values())
        self.prior = (first, np.zeros(size))

    def set_values(self, changed: dict) -> None:
        self.values.update({k: np.asarray(v, dtype=np.float64) for k, v in changed.items()})
        self._to_device()

    def _trace_count(self) -> int:
        return self.tick.traces

    def warm_up(self, runs: int = 2) -> None:
        z = np.concatenate([np.full(n, 0.1) for n in self.model.channels.values()])
        var = np.full(z.shape, np.nan)
        valid = np.ones(len(self.model.channels), dtype=bool)
        for _ in range(runs):
            _, out = self.tick(self.prior, z, var, valid, self.params)
            self.tick.unpack(np.asarray(out))
        self.traces_after_warmup = self._trace_count()

    @property
    def recompiled(self) -> bool:
        return self.traces_after_warmup is not None and (
            self._trace_count() != self.traces_after_warmup)

    def reset(self) -> None:
        self.state = self.prior

    def zero_action(self) -> None:
        """Forget the previous command (a hand baseline's filter predicts with it)."""
        ctrl, held = self.state
        if self.name in HAND:
            self.state = (ctrl._replace(action=np.zeros(self.n_action)), held)

    def control(self, z, var, valid):
        """One tick: (command, guard event, host copy of the tick's output, step time in s)."""
        t0 = time.perf_counter()
        state, out = self.tick(self.state, z, var, valid, self.params)
        host = np.asarray(out)
        step_time = time.perf_counter() - t0
        cmd, event = safe_command(host[:self.n_action], self.n_action, self.limit_groups)
        if self.name in HAND and event in ("non_finite", "clipped"):
            ctrl, held = state
            state = (ctrl._replace(action=cmd), held)
        self.state = state
        return cmd, event, host, step_time
