"""Offline re-filtering: run an AICON model's filter over a bag's measurements and commands.

The measurement topics are turned into the core's channel sets by aicon_node's own intake: the
message adapter (`aicon_ros.messages.measurement_values`) and its ROS-free rules
(`aicon_ros.nodes.inputs.MeasurementAssembler`: stamps, validity, sets), so a tick here sees
what the node saw. The action applied between ticks k−1 and k is the command recorded at
tick k−1 (`aicon/status` action, else `cmd_vel`), i.e. the robot's real commands, not the
re-filtering model's. All ticks run in one `lax.scan` over the model's jitted filter
(predict + update, docs/design.md steps 1–2); no action is generated.

With the recorded model this reproduces the recorded estimates; with an ablation (e.g.
`no_r4`) it answers "what would that model have believed on the same data".
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np

from aicon_ros import messages as msgs
from aicon_ros.bag.reader import iter_messages

from .runs import BELIEFS, GT_ROBOT, GT_TARGET, STATUS, _topic_key

CMD_VEL = 'cmd_vel'


@dataclass
class RefilterResult:
    model: str
    recorded_model: str
    t: np.ndarray  # s from the first tick
    stamps_ns: np.ndarray
    d_refiltered: np.ndarray
    sigma_refiltered: np.ndarray
    d_recorded: np.ndarray  # NaN where the bag has no belief at that tick
    sigma_recorded: np.ndarray
    d_true: np.ndarray  # NaN without ground truth
    applied: np.ndarray  # (T, n_interconnections) bool

    def summary(self) -> dict[str, float]:
        def rms(x):
            x = x[np.isfinite(x)]
            return float(np.sqrt(np.mean(x**2))) if x.size else math.nan

        return {
            'ticks': int(self.t.size),
            'rms_refiltered_minus_recorded': rms(self.d_refiltered - self.d_recorded),
            'max_abs_refiltered_minus_recorded': float(np.nanmax(np.abs(
                self.d_refiltered - self.d_recorded))) if np.any(np.isfinite(
                    self.d_recorded)) else math.nan,
            'rms_error_recorded': rms(self.d_recorded - self.d_true),
            'rms_error_refiltered': rms(self.d_refiltered - self.d_true),
        }


def extract_ticks(bag, channels: dict[str, int], *, namespace: str = '',
                  required=('velocity', 'visual_measurements'), estimator='target', label='d'):
    """(stamps, measurement list, mask list, previous actions, recorded d/σ, d_true) per tick."""
    from aicon_ros.nodes.inputs import MeasurementAssembler
    from aicon_ros.nodes.runtime import channel_dicts

    asm = MeasurementAssembler(channels, required_topics=tuple(required))
    ticks, meas_list, mask_list = [], [], []
    actions: dict[int, np.ndarray] = {}
    cmd_actions: dict[int, np.ndarray] = {}
    recorded: dict[int, tuple[float, float]] = {}
    gt: dict[str, dict[int, tuple[float, float]]] = {GT_ROBOT: {}, GT_TARGET: {}}
    recorded_model = ''
    wanted = {*msgs.TOPICS, STATUS, CMD_VEL, BELIEFS, GT_ROBOT, GT_TARGET}
    ns = namespace.strip('/')
    topics = [('/' + ns + '/' if ns else '/') + k for k in wanted]
    for topic, _, log_ns, msg in iter_messages(bag, topics):
        key = _topic_key(topic, namespace)
        if key in msgs.TOPICS:  # the node's own intake, message by message
            asm.add(key, msgs.header_ns(msg), log_ns, msgs.measurement_values(key, msg))
            done = asm.complete_stamp()
            if done is not None:
                taken = asm.take(done)
                meas, mask = channel_dicts(asm.channels, taken.z, taken.var, taken.valid)
                ticks.append(taken.stamp)
                meas_list.append(meas)
                mask_list.append(mask)
        elif key == STATUS:
            actions[msgs.header_ns(msg)] = np.asarray(msg.action, dtype=float)
            recorded_model = msg.model
        elif key == CMD_VEL:
            cmd_actions[msgs.header_ns(msg)] = np.array(msgs.twist_values(msg))
        elif key == BELIEFS:
            v = msgs.belief_entry(msg, estimator, label)
            if v is not None:
                recorded[msgs.header_ns(msg)] = v
        elif key in gt:
            gt[key][msgs.header_ns(msg)] = msgs.odometry_xy(msg)
    return ticks, meas_list, mask_list, actions or cmd_actions, recorded, gt, recorded_model


def refilter(bag: str | os.PathLike[str], model_name: str = 'base', *, namespace: str = '',
             params_overrides: dict | None = None, estimator: str = 'target',
             label: str = 'd') -> RefilterResult:
    import jax
    import jax.numpy as jnp

    from aicon_ros.core import load_model
    from aicon_ros.core.tracing import jit

    model = load_model(model_name)
    params = model.default_params(**(params_overrides or {}))
    ticks, meas_list, mask_list, actions, recorded, gt, recorded_model = extract_ticks(
        bag, model.channels, namespace=namespace, estimator=estimator, label=label)
    if not ticks:
        raise ValueError(f'{bag}: no complete measurement sets (velocity + visual_measurements)')
    n_a = len(model.action_labels)
    # action applied during (tick k-1, tick k]: newest recorded command stamped before tick k
    stamps_a = np.array(sorted(actions), dtype=np.int64)
    prev = np.zeros((len(ticks), n_a))
    for k, stamp in enumerate(ticks):
        i = np.searchsorted(stamps_a, stamp, side='left') - 1
        if i >= 0:
            a = actions[int(stamps_a[i])]
            prev[k, :min(n_a, a.size)] = a[:n_a]
    xs = (jax.tree.map(lambda *v: jnp.asarray(np.stack(v)), *meas_list),
          jax.tree.map(lambda *v: jnp.asarray(np.stack(v)), *mask_list),
          jnp.asarray(prev))
    e = model.labels[estimator].index(label)

    def body(state, x):
        meas, mask, a_prev = x
        # the un-jitted filter: the compiled entry points may not be nested in another jit
        post, _pred, _obs, info = model.filter_fn(state._replace(action=a_prev), meas, mask,
                                                  params)
        b = post.beliefs[estimator]
        return post, (b.mean[e], jnp.sqrt(b.cov[e, e]), info["applied"])

    run = jit(lambda s0, xs: jax.lax.scan(body, s0, xs))
    _, (d, s, applied) = run(model.init_state(params), xs)
    ticks_arr = np.asarray(ticks, dtype=np.int64)
    rec = np.array([recorded.get(int(t), (math.nan, math.nan)) for t in ticks_arr])
    d_true = np.full(len(ticks), math.nan)
    for k, t in enumerate(ticks_arr):
        r, g = gt[GT_ROBOT].get(int(t)), gt[GT_TARGET].get(int(t))
        if r is not None and g is not None:
            d_true[k] = math.hypot(g[0] - r[0], g[1] - r[1])
    return RefilterResult(model_name, recorded_model or '?', (ticks_arr - ticks_arr[0]) / 1e9,
                          ticks_arr, np.asarray(d), np.asarray(s), rec[:, 0], rec[:, 1], d_true,
                          np.asarray(applied))
