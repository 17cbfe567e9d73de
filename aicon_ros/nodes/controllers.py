"""The paper's baselines behind aicon_node's inputs, watchdog and guard, free of ROS.

aicon_node's parameter ``controller`` picks what computes the command: ``aicon`` (the model,
:class:`aicon_ros.nodes.runtime.ControllerRuntime`) or one of the baselines
(:mod:`aicon_ros.baselines`), run by :func:`baseline_runtime`: a
:class:`~aicon_ros.nodes.runtime.TickRuntime` like the model's, so the node drives both alike.
Everything before (message intake, stamp and value rules, sets, timeout) and after the step
(final guard :func:`~aicon_ros.nodes.command.safe_command`, publishing) is the node's own and
therefore the same for every controller.

* **Model** (:func:`controller_model`): a hand baseline runs its filter model (Parallax-Only:
  ``no_r4``, Fixed-Strategy: ``base``); a learned one has no model and uses ``base`` only for
  its channel table and action limits. Either way the node declares that model's params as
  ``model_params.<key>``: ``d_desired`` is the learned policies' d*, ``v_max`` / ``omega_max``
  their command scale, and the runtime-safe ones may change while the node runs (no retrace).
* **Policy params** of the hand baselines: ``policy_params.<name>``
  (:data:`aicon_ros.nodes.params.POLICY_PARAMS`; defaults ``baselines.hand.DEFAULT_POLICY``).
* **Learned** policies load their actor weights from the shipped ``.npz`` (no torch) and see
  a masked channel as its last valid value, as the world they were trained in delivers it.
* **Tick output** (:meth:`HandTick.unpack`, :meth:`LearnedTick.unpack`): the command, then
  per-estimator resets and the measurement information of the filter, the posterior beliefs
  and joint covariance (hand baselines); a learned baseline has no beliefs (``cov`` None).
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from aicon_ros.nodes.runtime import TickRuntime, channel_dicts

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


class BaselineTick(ABC):
    """A baseline's compiled step on flat inputs: ``(state, z, var, valid, params) -> (state,
    out)`` with ``state = (controller state, held values)``; ``out`` starts with the action."""

    def __init__(self, model, impl):
        """``impl``: the :class:`~aicon_ros.baselines.hand.HandBaseline` or
        :class:`~aicon_ros.baselines.learned.LearnedBaseline`."""
        from aicon_ros.core.tracing import jit

        self.model, self.impl = model, impl
        self.channels = list(model.channels.items())
        self.n_action = len(model.action_labels)
        self.traces = 0  # counted while tracing: a change after warm-up means a recompile
        self._fn = jit(self._tick)

    def _tick(self, state, z, var, valid, params):
        import jax.numpy as jnp

        self.traces += 1
        ctrl_state, held = state
        sizes = [n for _, n in self.channels]
        per_elem = jnp.repeat(valid, np.asarray(sizes), total_repeat_length=sum(sizes))
        held = jnp.where(per_elem, z, held)  # masked channels: their last valid value
        meas, mask = channel_dicts(self.channels, held, var, valid)
        ctrl_state, parts = self._step(ctrl_state, meas, mask, params)
        return (ctrl_state, held), jnp.concatenate(parts)

    def __call__(self, state, z, var, valid, params):
        return self._fn(state, z, var, valid, params)

    @abstractmethod
    def _step(self, ctrl_state, meas, mask, params):
        """(new controller state, the parts of ``out``), traced."""

    @abstractmethod
    def unpack(self, host):
        """(action, info, {estimator: (mean, cov)}, joint cov or None) of a host ``out``."""


class HandTick(BaselineTick):
    """Filter and act; ``out`` = action, resets, information, mean, covariance."""

    def _step(self, ctrl_state, meas, mask, params):
        import jax.numpy as jnp

        ctrl_state, action, info = self.impl.filter_and_act(ctrl_state, meas, mask, params)
        return ctrl_state, [jnp.ravel(action), info["reset"].astype(jnp.float64),
                            jnp.ravel(info["information"]), ctrl_state.mean,
                            jnp.ravel(ctrl_state.cov)]

    def unpack(self, host):
        """(action, info {reset, information}, {estimator: (mean, cov)}, joint cov)."""
        n_a = self.n_action
        n, k = self.model.n_state, len(self.model.estimator_names)
        reset = host[n_a:n_a + k] > 0.5
        base = n_a + k
        information = host[base:base + n * n].reshape(n, n)
        base += n * n
        mean = host[base:base + n]
        cov = host[base + n:base + n + n * n].reshape(n, n)
        beliefs = {e: (mean[s:s + m], cov[s:s + m, s:s + m])
                   for e, (s, m) in self.model.slices.items()}
        return host[:n_a], {"reset": reset, "information": information}, beliefs, cov


class LearnedTick(BaselineTick):
    """The policy's step; ``out`` = action."""

    def _step(self, ctrl_state, meas, mask, params):
        import jax.numpy as jnp

        ctrl_state, action, _ = self.impl.step_fn(ctrl_state, meas, mask, params)
        return ctrl_state, [jnp.ravel(action)]

    def unpack(self, host):
        """(action, info {reset, information}: none, no beliefs, no joint cov)."""
        return host[:self.n_action], {"reset": np.zeros(0, bool), "information": None}, {}, None


class BaselineRuntime(TickRuntime):
    """Baseline ``name`` on its model: the state is (controller state, held channel values)."""

    def __init__(self, name: str, model, values: dict, tick: BaselineTick):
        self.name = name
        super().__init__(model, values, tick)

    def _prior(self, ctrl_prior):
        return ctrl_prior, np.zeros(sum(self.model.channels.values()))  # nothing held yet

    def _trace_count(self) -> int:
        return self.tick.traces


class HandRuntime(BaselineRuntime):
    """A hand baseline: its model's filter (prior as the node builds the model's: numpy, no
    eager JAX compiles at start-up) and its policy params."""

    def __init__(self, name: str, model, values: dict, policy: dict | None = None):
        from aicon_ros.baselines.hand import DEFAULT_POLICY, HandBaseline, policy_params

        self.policy = dict(DEFAULT_POLICY[name], **(policy or {}))
        self._policy_params = policy_params(**self.policy)
        super().__init__(name, model, values, HandTick(model, HandBaseline(name, model)))

    def _pack(self, values):
        from aicon_ros.baselines.hand import HandParams

        params = HandParams(self.model.pack_params(values), self._policy_params)
        return params, self._prior(self.model.init_state(values, xp=np))

    def _with_action(self, state, action):
        ctrl, held = state
        return ctrl._replace(action=action), held


class LearnedRuntime(BaselineRuntime):
    """A learned policy: its actor's weights (on the device once), ``d_desired`` its d*,
    ``v_max`` / ``omega_max`` its command scale; a zero LSTM state as prior."""

    def __init__(self, name: str, model, values: dict):
        from aicon_ros.baselines.learned import LearnedBaseline

        self.policy = {}  # no policy params
        impl = LearnedBaseline(name, actor=True)
        self._weights = impl.default_params().weights
        super().__init__(name, model, values, LearnedTick(model, impl))

    def _pack(self, values):
        from aicon_ros.baselines.learned import LearnedParams

        f, impl = np.float64, self.tick.impl
        params = LearnedParams(self._weights, f(values["d_desired"]), f(values["v_max"]),
                               f(values["omega_max"]))
        n = impl.lstm_size  # = LearnedBaseline.init_state
        return params, self._prior((np.zeros(n), np.zeros(n)) if impl.recurrent else np.zeros(0))

    def _with_action(self, state, action):
        return state  # a policy keeps no command of its own


def baseline_runtime(name: str, model, values: dict, policy: dict | None = None):
    """The runtime of baseline ``name`` on ``model`` (:func:`controller_model`) with validated
    host values and, for a hand baseline, policy params (defaults: ``DEFAULT_POLICY``)."""
    if name in HAND:
        return HandRuntime(name, model, values, policy)
    if name in LEARNED:
        return LearnedRuntime(name, model, values)
    raise ValueError(f"unknown baseline {name!r}; one of {list(HAND) + list(LEARNED)}")
