"""AICON core benchmark (base model, float64, CPU): prints its figures.

Targets (issue 3): one control step (filter + action gradient + action) median <= 200 us;
100 trials x 300 steps batched (vmap + scan) <= 1 s after compile; first compile <= 5 s.
Also: the step as aicon_node calls it, back to back and after 10 / 50 ms idle, beside plain
Python work of about its length under the same pauses (what idling costs on this machine
whatever the code), the step with per-regularity contributions, the closed loop with the
world, peak RSS.

    python benchmarks/bench_core.py [--model base] [--calls 2000] [--trials 100] [--steps 300]
                                    [--pin CPU] [--xla-threads N]

--pin runs the whole process on one core (os.sched_setaffinity), as a deployed controller may:
on a loaded 2-core box XLA's worker thread otherwise competes with other processes.

Run it on an otherwise idle machine: on the shared 2-core box, other processes inflate every
wall-clock figure (the CPU time per call is printed too).
"""

import argparse
import os
import resource
import sys
import time
from pathlib import Path

os.environ.setdefault("JAX_PLATFORMS", "cpu")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import aicon_ros.core as core  # noqa: E402
from aicon_ros.jaxsetup import configure_jax  # noqa: E402

jax.config.update("jax_enable_compilation_cache", False)


def measurements(theta, d, v):
    """Exact channels of a static unit-radius target; works on arrays (vmap) too."""
    v_lat = -jnp.sin(theta) * v[0] + jnp.cos(theta) * v[1]
    v_lon = jnp.cos(theta) * v[0] + jnp.sin(theta) * v[1]
    eta = 1.0 / d
    meas = {
        "vel": v,
        "target/theta": theta,
        "target/phi": 2 * jnp.arcsin(eta),
        "target/theta_dot": -v_lat / d - v[2],
        "target/phi_dot": 2 * eta / jnp.sqrt(1 - eta**2) * v_lon / d,
        "target/vel": jnp.zeros(2),
        "target/edges": jnp.zeros(2),
        "target/edges_dot": jnp.zeros(2),
    }
    return meas, {k: jnp.asarray(True) for k in meas}


def _python_work(n=6000):
    """Plain Python arithmetic of roughly a step's duration (~0.3 ms on this machine)."""
    total = 0.0
    for i in range(n):
        total += i * 0.5
    return total


def python_reference():
    """The step's pauses around plain Python work of about its length: what idling costs on
    this machine whatever the code (CPU wake-up, caches), the floor for the step's figures.
    Measured before JAX starts: after JAX calls the same loop reads up to 2x slow."""
    for _ in range(300):  # a busy start: right after sleeps, back to back reads slow a while
        _python_work()
    out = []
    for pause in (0.0, 0.01, 0.05):
        ts, _ = timed_calls(_python_work, (), 100, pause=pause)
        out.append(f"{np.median(ts) * 1e6:.0f} us"
                   + (f" after {pause * 1e3:.0f} ms" if pause else " back to back"))
    return ", ".join(out)


def timed_calls(fn, args, n, pause=0.0):
    jax.block_until_ready(fn(*args))
    ts = np.empty(n)
    c0 = time.process_time()
    for i in range(n):
        if pause:
            time.sleep(pause)
        t0 = time.perf_counter()
        jax.block_until_ready(fn(*args))
        ts[i] = time.perf_counter() - t0
    cpu = (time.process_time() - c0) / n
    return ts, cpu


def for_model(model, meas, mask):
    """The model's channels of `measurements`; any other (E4's sighting flag: seen) from the
    model's own empty set."""
    empty, off = model.empty_measurements()
    meas = {k: meas[k] if k in meas else empty[k] for k in model.channels}
    mask = {k: mask[k] if k in mask else off[k] for k in model.channels}
    if "target/visible" in model.channels:
        meas["target/visible"], mask["target/visible"] = jnp.ones(1), jnp.asarray(True)
    return meas, mask


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default="base")
    ap.add_argument("--calls", type=int, default=2000)
    ap.add_argument("--trials", type=int, default=100)
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--pin", type=int, default=None, help="run on this CPU only")
    ap.add_argument("--xla-threads", type=int, default=0,
                    help="XLA CPU pool threads (aicon_node's xla_threads, default 1 there); 0: "
                    "XLA's default, one per CPU, which the batched runs use; an environment's "
                    "PJRT_NPROC or NPROC wins, as in the node")
    ap.add_argument("--async-dispatch", action="store_true",
                    help="keep JAX's asynchronous CPU dispatch (aicon_node turns it off: a "
                    "controller waits for every result, and the hand-off to XLA's thread costs "
                    "more than the step on 2 cores)")
    args = ap.parse_args()
    reference = python_reference()
    # the node's own settings (before JAX's CPU backend starts: the first array); an
    # environment's PJRT_NPROC / NPROC wins there as here
    threads, _ = configure_jax(args.xla_threads)
    if args.async_dispatch:
        jax.config.update("jax_cpu_enable_async_dispatch", True)
    if args.pin is not None:
        os.sched_setaffinity(0, {args.pin})

    print(
        f"jax {jax.__version__}, {jax.devices()[0].platform}, {os.cpu_count()} CPUs (using "
        f"{sorted(os.sched_getaffinity(0))}), load average {os.getloadavg()[0]:.2f}, "
        f"model {args.model!r}, CPU dispatch {'async' if args.async_dispatch else 'sync'}, "
        f"{threads}"
    )
    model = core.load_model(args.model)
    params = model.default_params()
    state = model.init_state(params)
    meas, mask = measurements(jnp.asarray(0.4), jnp.asarray(15.0), jnp.asarray([1.0, 2.0, 0.1]))
    meas, mask = for_model(model, meas, mask)

    t0 = time.perf_counter()
    compiled = model.step.lower(state, meas, mask, params).compile()
    t_compile = time.perf_counter() - t0
    jax.block_until_ready(compiled(state, meas, mask, params))
    t_first = time.perf_counter() - t0
    print(
        f"first compile of step: {t_compile:.2f} s (trace+lower+compile; first result "
        f"{t_first:.2f} s)   target <= 5 s"
    )
    # On CPU the step's cost follows its number of XLA kernels (docs/design.md "Performance").
    entry = compiled.as_text().split("\nENTRY", 1)[-1]
    print(f"XLA kernels of the step: {entry.count(' fusion(')} fusions")

    ts, cpu = timed_calls(model.step, (state, meas, mask, params), args.calls)
    print(
        f"step (jitted, dict in/out): median {np.median(ts) * 1e6:.0f} us, p10 "
        f"{np.percentile(ts, 10) * 1e6:.0f}, p90 {np.percentile(ts, 90) * 1e6:.0f}, "
        f"CPU {cpu * 1e6:.0f} us/call   target median <= 200 us"
    )
    try:  # the node's own call: flat inputs, one flat output (aicon_ros.nodes.runtime)
        from aicon_ros.nodes.runtime import CompiledTick
    except ImportError:
        CompiledTick = None
    if CompiledTick is not None:
        tick = CompiledTick(model, contributions=False)
        z = np.concatenate([np.atleast_1d(np.asarray(meas[c], np.float64)) for c in model.channels])
        var = np.full(z.shape, np.nan)
        valid = np.ones(len(model.channels), dtype=bool)
        z, var, valid = jnp.asarray(z), jnp.asarray(var), jnp.asarray(valid)
        ts, cpu = timed_calls(tick, (state, z, var, valid, params), args.calls)
        print(
            f"step as aicon_node calls it (flat inputs, one output): median "
            f"{np.median(ts) * 1e6:.0f} us, p10 {np.percentile(ts, 10) * 1e6:.0f}, p90 "
            f"{np.percentile(ts, 90) * 1e6:.0f}, CPU {cpu * 1e6:.0f} us/call"
        )
        # Between a node's ticks the CPU caches go cold (docs/design.md "Latency after idle").
        idle = []
        for pause in (0.01, 0.05):
            ts, _ = timed_calls(tick, (state, z, var, valid, params), 100, pause=pause)
            idle.append(f"{np.median(ts) * 1e6:.0f} us after {pause * 1e3:.0f} ms")
        print(f"the same call after idle (median of 100): {', '.join(idle)}")
        print(f"reference, plain Python work (median of 100, before any JAX work): {reference}")
    ts, cpu = timed_calls(
        model.step_with_contributions, (state, meas, mask, params), max(200, args.calls // 4)
    )
    print(f"step with contributions: median {np.median(ts) * 1e6:.0f} us, CPU {cpu * 1e6:.0f} us")

    # Batched: trials x steps of the core alone, each trial its own static geometry and noise.
    def trial(key):
        k1, k2, k3 = jax.random.split(key, 3)
        theta = jax.random.uniform(k1, (), minval=-3.0, maxval=3.0)
        d = jax.random.uniform(k2, (), minval=8.0, maxval=25.0)
        noise = 0.01 * jax.random.normal(k3, (args.steps, 3))

        def body(st, n):
            m, k = measurements(theta, d, st.action + n)
            m, k = for_model(model, m, k)
            st, action, info = model.step_fn(st, m, k, params)
            return st, info["goal"]

        return jax.lax.scan(body, model.init_state(params), noise)[1]

    keys = jax.random.split(jax.random.PRNGKey(0), args.trials)
    batched = core.jit(jax.vmap(trial), batched=True)
    t0 = time.perf_counter()
    jax.block_until_ready(batched(keys))
    t_bc = time.perf_counter() - t0
    runs = []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(batched(keys))
        runs.append(time.perf_counter() - t0)
    print(
        f"batched core {args.trials} trials x {args.steps} steps (vmap+scan): median "
        f"{np.median(runs):.3f} s, min {min(runs):.3f} s (compile {t_bc:.1f} s)   target <= 1 s"
    )

    try:
        from aicon_ros.experiment import episode_batch
        from sim_node import world as W
    except ImportError:
        W = None
    if W is not None and args.model == "base":
        wp = W.default_params()
        run = episode_batch(model, args.steps)

        def closed(keys):
            return run(keys, params, wp)["d"]

        t0 = time.perf_counter()
        jax.block_until_ready(closed(keys))
        t_cc = time.perf_counter() - t0
        runs = []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            d = jax.block_until_ready(closed(keys))
            runs.append(time.perf_counter() - t0)
        err = np.abs(np.asarray(d)[:, 100:] - 10.0).mean()
        print(
            f"closed loop core+world {args.trials} x {args.steps}: median {np.median(runs):.3f} s "
            f"(compile {t_cc:.1f} s); mean |d - d*| steps 100-300 = {err:.3f} m"
        )

    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"peak memory (max RSS of this process): {peak:.0f} MiB")


if __name__ == "__main__":
    main()
