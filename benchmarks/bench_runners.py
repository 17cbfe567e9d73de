"""Batched scenario runners (the suite's and `make paper`'s): trace, compile and run times.

For each scenario, its model's runner (core + world in one jitted scan, `trials` episodes,
the scenario's own episode length) is traced and lowered, compiled and run `--repeats` times,
one scenario after the other in this process (an empty compilation cache). Prints seconds per
phase, trial-steps per second and the mean task error over steps 100-300.

    python benchmarks/bench_runners.py [scenario ...] [--trials 100] [--repeats 2]
                                       [--forward-gradient] [--no-group-updates]

--forward-gradient traces the action gradient in forward mode, as a single step does (the
default for batched runners is reverse mode, tracing.batched_tracing); --no-group-updates
applies `foreach` interconnections one by one instead of one lax.scan per run
(groups.update_groups). Run the variants one beside the other: the machine's speed varies
by +-30 % from hour to hour. Default scenarios: base, e1_accel, e6_obstacles.
"""

import argparse
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("JAX_PLATFORMS", "cpu")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import jax  # noqa: E402
import numpy as np  # noqa: E402

from aicon_ros.core import compile_model, load_spec, tracing  # noqa: E402
from aicon_ros.experiments import scenarios as S  # noqa: E402

jax.config.update("jax_enable_compilation_cache", False)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenarios", nargs="*", default=["base", "e1_accel", "e6_obstacles"])
    ap.add_argument("--trials", type=int, default=100)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--forward-gradient", action="store_true",
                    help="action gradient in forward mode in the batched runner")
    ap.add_argument("--no-group-updates", action="store_true",
                    help="foreach interconnections one by one, not one lax.scan per run")
    args = ap.parse_args()
    if args.trials < 1 or args.repeats < 1:
        ap.error("--trials and --repeats must be >= 1")
    tracing.BATCHED_REVERSE_GRADIENT = not args.forward_gradient
    print(f"jax {jax.__version__}, {os.cpu_count()} CPUs, load average "
          f"{os.getloadavg()[0]:.2f}; {args.trials} trials; action gradient "
          f"{'forward' if args.forward_gradient else 'reverse'} mode; foreach updates "
          f"{'one by one' if args.no_group_updates else 'grouped'}")
    print(f"{'scenario':18s} {'model':16s} {'trace':>7s} {'compile':>8s} {'run':>7s} "
          f"{'trial-steps/s':>14s} {'task [m]':>9s}")
    for name in args.scenarios:
        prep = S.prepare(name)
        if args.no_group_updates:
            model = compile_model(load_spec(prep.model.name), group_updates=False)
            prep = S.Prepared(prep.scenario, model, prep.params)
        sc = prep.scenario
        steps = int(sc.episode_steps)
        fn, run_args = S.runner_and_args(prep, args.trials)
        t0 = time.perf_counter()
        lowered = fn.lower(*run_args)
        t1 = time.perf_counter()
        exe = lowered.compile()
        t2 = time.perf_counter()
        runs = []
        for _ in range(args.repeats):
            r0 = time.perf_counter()
            out, _ = jax.block_until_ready(exe(*run_args))
            runs.append(time.perf_counter() - r0)
        run = float(np.median(runs))
        a, b = sc.criterion["window"]
        err = float(np.mean(np.abs(np.asarray(out["d"])[:, a:b] - sc.desired_distance)))
        print(f"{name:18s} {prep.model.name:16s} {t1 - t0:6.1f}s {t2 - t1:7.1f}s {run:6.2f}s "
              f"{args.trials * steps / run:14,.0f} {err:9.4f}", flush=True)


if __name__ == "__main__":
    main()
