"""Closed-loop episodes without ROS: the AICON core and the testbed world in one `lax.scan`.

The batched experiments (many seeds, one compile) and the closed-loop tests and benchmark share
this one loop, so they all measure the same thing. Pure JAX; no rclpy.

    run = episode_batch(model, steps=300)          # jitted f(keys, params, world_params)
    out = run(keys, model.default_params(), scenario.params)
    out["d"]      # (seeds, steps) true distance when the controller acted
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from aicon_ros import core
from sim_node import world as W


def episode(model, steps: int):
    """f(key, params, world_params) -> per-step record of one episode (not jitted).

    Record keys: `d` true target distance and `d_hat` its estimate at the step the controller
    acted, `action` the command, `reset` any estimator reset, `seen` the target's bearing (or
    E5 edges) valid, `collided` any collision so far.
    """
    d_index = model.labels["target"].index("d")

    def run(key, params, wp):
        ws = W.init_world(key, wp)
        meas, mask = W.observe(ws, wp)

        def body(carry, _):
            ws, st, meas, mask = carry
            st, action, info = model.step_fn(st, meas, mask, params)
            out = {
                "d": W.truth(ws)["target_distance"],
                "d_hat": st.beliefs["target"].mean[d_index],
                "action": action,
                "reset": jnp.any(info["reset"]),
                "seen": mask.get("target/theta", False) | mask.get("target/edges", False),
                "collided": jnp.any(ws.ever_collided),
            }
            ws, meas, mask = W.world_step(ws, action, wp)
            return (ws, st, meas, mask), out

        init = (ws, model.init_state(params), meas, mask)
        return jax.lax.scan(body, init, None, length=steps)[1]

    return run


def episode_batch(model, steps: int):
    """Jitted f(keys, params, world_params): `episode` vmapped over PRNG keys (one per seed).
    Params and world params are arguments, so other values reuse the compiled loop."""
    return core.jit(jax.vmap(episode(model, steps), (0, None, None)))
