"""Closed-loop episodes without ROS: a controller and the testbed world in one `lax.scan`.

The batched experiments (many seeds, one compile) and the closed-loop tests and benchmarks share
this one loop, so they all measure the same thing. Pure JAX; no rclpy.

A controller is anything with `init_state(params)` and `step_fn(state, meas, mask, params) ->
(state, action, record)` (`Controller`); an AICON `CompiledModel` is wrapped by
`aicon_controller`, the baselines (`aicon_ros.baselines`) build their own.

    run = episode_batch(model, steps=300)          # jitted f(keys, params, world_params)
    out = run(keys, model.default_params(), scenario.params)
    out["d"]      # (seeds, steps) true distance when the controller acted
"""

from __future__ import annotations

from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from aicon_ros import core
from sim_node import world as W


class Controller(NamedTuple):
    """What `episode` needs of a controller (all pure, un-jitted, traced inside the scan).

    `step_fn` returns `record`, a dict with at least `d_hat` (estimated target distance, NaN
    for a controller without an estimator), `sigma_d` (its std, NaN likewise) and `reset`
    (bool: an estimator was reset this tick). `params` is any pytree the controller takes.
    """

    name: str
    init_state: Callable
    step_fn: Callable


def belief_record(state, labels, reset):
    """`record` of a controller whose state is an AICON NetworkState (estimate of d, its std)."""
    i = labels.index("d")
    target = state.beliefs["target"]
    return {"d_hat": target.mean[i], "sigma_d": jnp.sqrt(jnp.clip(target.cov[i, i], 0.0)),
            "reset": jnp.any(reset)}


def aicon_controller(model) -> Controller:
    """The AICON step of `model` (a CompiledModel) as a Controller; params = model params."""
    labels = model.labels["target"]

    def step(state, meas, mask, params):
        state, action, info = model.step_fn(state, meas, mask, params)
        return state, action, belief_record(state, labels, info["reset"])

    return Controller(model.name, model.init_state, step)


def as_controller(obj) -> Controller:
    return obj if isinstance(obj, Controller) else aicon_controller(obj)


def episode(controller, steps: int):
    """f(key, params, world_params) -> per-step record of one episode (not jitted).

    `controller`: a Controller or an AICON CompiledModel. Record keys: `d` true target distance
    and `d_hat` its estimate at the step the controller acted (`sigma_d` its std; NaN for
    controllers without an estimator), `action` the command, `reset` any estimator reset,
    `seen` the target's bearing (or E5 edges) valid, `collided` any collision so far.
    """
    ctrl = as_controller(controller)
    one = episode_tick(ctrl)

    def run(key, params, wp):
        ws = W.init_world(key, wp)
        meas, mask = W.observe(ws, wp)

        def body(carry, _):
            return one(*carry, params, wp)

        init = (ws, ctrl.init_state(params), meas, mask)
        return jax.lax.scan(body, init, None, length=steps)[1]

    return run


def episode_tick(ctrl):
    """One tick of `episode`: f(ws, st, meas, mask, params, wp) -> ((ws, st, meas, mask),
    record)."""

    def tick(ws, st, meas, mask, params, wp):
        st, action, rec = ctrl.step_fn(st, meas, mask, params)
        out = {
            "d": W.truth(ws)["target_distance"],
            "d_hat": rec["d_hat"],
            "sigma_d": rec["sigma_d"],
            "action": action,
            "reset": rec["reset"],
            "seen": mask.get("target/theta", False) | mask.get("target/edges", False),
            "collided": jnp.any(ws.ever_collided),
        }
        ws, meas, mask = W.world_step(ws, action, wp)
        return (ws, st, meas, mask), out

    return tick


def episode_batch(controller, steps: int):
    """Jitted f(keys, params, world_params): `episode` for each PRNG key (one per seed), records
    (seeds, steps, ...). Params and world params are arguments, so other values reuse the
    compiled loop. The tick is vmapped inside the scan, not the episode around it: JAX's scan
    batching rule traces a batched body twice (docs/design.md, "The paper's experiments")."""
    ctrl = as_controller(controller)
    one = episode_tick(ctrl)

    def run(keys, params, wp):
        ws = jax.vmap(W.init_world, (0, None))(keys, wp)
        meas, mask = jax.vmap(W.observe, (0, None))(ws, wp)
        st = jax.vmap(lambda _: ctrl.init_state(params))(keys)
        tick = jax.vmap(lambda ws, st, meas, mask: one(ws, st, meas, mask, params, wp))

        def body(carry, _):
            return tick(*carry)

        out = jax.lax.scan(body, (ws, st, meas, mask), None, length=steps)[1]
        return jax.tree.map(lambda x: jnp.moveaxis(x, 0, 1), out)

    return core.jit(run, batched=True)


def task_error(out, d_star, start=100):
    """The paper's task error, mean |d - d*| from step `start` on: (overall, per seed)."""
    err = np.abs(np.asarray(out["d"])[:, start:] - d_star)
    return float(err.mean()), err.mean(axis=1)
