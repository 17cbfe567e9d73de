"""World step cost: one jitted step (dispatch included), and batched throughput (vmap over 100
worlds inside lax.scan). Prints the figures; no assertions.

    python benchmarks/bench_world.py [--scenario base] [--worlds 100] [--steps 300]
"""

import argparse
import os
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from sim_node import scenario as S  # noqa: E402
from sim_node import world as W  # noqa: E402


def best_of(fn, repeats):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn())
        times.append(time.perf_counter() - t0)
    return min(times), float(np.median(times))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="base")
    ap.add_argument("--worlds", type=int, default=100)
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()

    params = S.load_scenario(S.resolve_scenario_path(args.scenario)).params
    dim = W.COMMAND_DIM[params.static.actuation]
    cmd = jnp.full((dim,), 0.5)

    t0 = time.perf_counter()
    step = jax.jit(W.world_step)
    state = jax.jit(W.init_world)(jax.random.PRNGKey(0), params)
    jax.block_until_ready(step(state, cmd, params))
    compile_s = time.perf_counter() - t0

    n_single = 2000

    def single():
        s = state
        for _ in range(n_single):
            s, m, k = step(s, cmd, params)
        return s.pose

    best, med = best_of(single, args.repeats)
    print(f"scenario {args.scenario} ({params.static.actuation}, "
          f"{params.obstacles.radius.shape[0]} obstacles), device {jax.devices()[0].platform}")
    print(f"first jit (init + step compile): {compile_s:.2f} s")
    print(f"single jitted step, called from Python: {best * 1e6 / n_single:.1f} us/step "
          f"(median {med * 1e6 / n_single:.1f})")

    closed = jax.jit(lambda s, c: W.world_step(s, c, params))  # params baked in as constants
    jax.block_until_ready(closed(state, cmd))

    def single_closed():
        s = state
        for _ in range(n_single):
            s, m, k = closed(s, cmd)
        return s.pose

    best, med = best_of(single_closed, args.repeats)
    print(f"single jitted step, params closed over (as sim_node does): "
          f"{best * 1e6 / n_single:.1f} us/step (median {med * 1e6 / n_single:.1f})")

    def scan_one(s):
        def body(s, _):
            s, m, k = W.world_step(s, cmd, params)
            return s, m["target/theta"]
        return jax.lax.scan(body, s, None, length=args.steps)

    one = jax.jit(scan_one)
    jax.block_until_ready(one(state))
    best, med = best_of(lambda: one(state)[1], args.repeats)
    print(f"single world in lax.scan: {best * 1e6 / args.steps:.1f} us/step")

    keys = jax.random.split(jax.random.PRNGKey(1), args.worlds)
    states = jax.jit(jax.vmap(W.init_world, (0, None)))(keys, params)
    batched = jax.jit(jax.vmap(scan_one))
    jax.block_until_ready(batched(states))
    best, med = best_of(lambda: batched(states)[1], args.repeats)
    total = args.worlds * args.steps
    print(f"batched {args.worlds} worlds x {args.steps} steps in lax.scan: "
          f"{total / best:,.0f} world-steps/s ({best * 1e3:.1f} ms per batch, "
          f"{best * 1e6 / args.steps:.1f} us per batched step)")


if __name__ == "__main__":
    main()
