"""Baselines benchmark (Parallax-Only, Fixed-Strategy, PPO, RecurrentPPO; AICON for context):
prints its figures.

- training: environment throughput (JaxVecEnv alone, steps/s), training throughput of each
  learned policy from a short live run (after one warm-up rollout that compiles), the wall time
  of a full default-length training extrapolated from it, and the shipped weights' own
  training log (weights/<algo>_train.json: its wall time, compile included);
- inference: one jitted controller step (median us; learned ones also through torch/SB3
  `predict`, what a torch-based node would pay);
- batched: 100 trials x 300 steps of each controller with the world in one scan (wall time
  after compile, compile time) and the task error, mean |d - d*| over steps 100-300, on the
  stationary target (`base`) and the moving target (`moving_target`, never trained on).

    python benchmarks/bench_baselines.py [--trials 100] [--steps 300] [--calls 1000]
                                         [--rollouts 4] [--skip-training]

On the shared 2-core machine other processes inflate every wall-clock figure.
"""

import argparse
import json
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("JAX_PLATFORMS", "cpu")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import aicon_ros.core as core  # noqa: E402
from aicon_ros.baselines import features as F  # noqa: E402
from aicon_ros.baselines.hand import HandBaseline  # noqa: E402
from aicon_ros.baselines.learned import ALGOS, WEIGHTS_DIR, LearnedBaseline  # noqa: E402
from aicon_ros.experiment import aicon_controller, episode_batch, task_error  # noqa: E402
from sim_node import world as W  # noqa: E402
from sim_node.scenario import load_scenario, resolve_scenario_path  # noqa: E402

jax.config.update("jax_enable_compilation_cache", False)


def controllers(d_star):
    model = core.load_model("base")
    out = [("aicon", aicon_controller(model), model.default_params(d_desired=d_star))]
    for name in ("parallax_only", "fixed_strategy"):
        hb = HandBaseline(name)
        out.append((name, hb.controller, hb.default_params(d_desired=d_star)))
    learned = {}
    for algo in ALGOS:
        lb = LearnedBaseline(algo)
        learned[algo] = lb
        out.append((algo, lb.controller, lb.default_params(d_star=d_star)))
    return out, learned


def median_us(fn, args, n):
    fn(*args)
    ts = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn(*args)
        ts.append(time.perf_counter() - t0)
    return np.median(ts) * 1e6


def jitted_step(step, state, meas, mask, params):
    return jax.block_until_ready(step(state, meas, mask, params))


def torch_predict(sb3, obs):
    return sb3.predict(obs, state=None, episode_start=np.array([True]), deterministic=True)


def bench_training(rollouts):
    import torch
    from stable_baselines3.common.vec_env import VecMonitor

    from aicon_ros.baselines.env import JaxVecEnv
    from aicon_ros.baselines.train import DEFAULT_N_ENVS, DEFAULT_TIMESTEPS, HYPER, make_model

    torch.set_num_threads(1)
    env = JaxVecEnv(n_envs=32)
    env.reset()
    zeros = np.zeros((32, 3), np.float32)
    env.step(zeros)
    n = 300
    t0 = time.perf_counter()
    for _ in range(n):
        env.step(zeros)
    dt = time.perf_counter() - t0
    print(f"JaxVecEnv, 32 worlds per jitted call: {n * 32 / dt:,.0f} env steps/s "
          f"({dt / n * 1e6:.0f} us per call)")
    for algo in ALGOS:
        n_envs = DEFAULT_N_ENVS[algo]
        model = make_model(algo, VecMonitor(JaxVecEnv(n_envs=n_envs)), seed=0)
        rollout = HYPER[algo]["n_steps"] * n_envs
        model.learn(rollout)  # warm-up: compiles the env, first update
        t0 = time.perf_counter()
        model.learn(rollouts * rollout, reset_num_timesteps=False)
        dt = time.perf_counter() - t0
        rate = rollouts * rollout / dt
        full = DEFAULT_TIMESTEPS[algo]
        line = (f"{algo}: training {rate:,.0f} env steps/s ({rollouts} rollouts of {rollout} "
                f"after warm-up) -> {full:,} steps extrapolated {full / rate:.0f} s")
        log = os.path.join(WEIGHTS_DIR, f"{algo}_train.json")
        if os.path.exists(log):
            with open(log) as f:
                s = json.load(f)
            line += (f"; shipped run's log: {s['timesteps']:,} steps in {s['wall_s']:.0f} s "
                     f"({s['steps_per_s']:,.0f} steps/s), final training task error "
                     f"{s['final_task_error_m']:.2f} m")
        print(line)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=100)
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--calls", type=int, default=1000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--rollouts", type=int, default=4, help="rollouts timed per training run")
    ap.add_argument("--skip-training", action="store_true")
    args = ap.parse_args()
    jax.config.update("jax_cpu_enable_async_dispatch", False)
    print(f"jax {jax.__version__}, {os.cpu_count()} CPUs, load average "
          f"{os.getloadavg()[0]:.2f}")
    if not args.skip_training:
        bench_training(args.rollouts)

    scen = {n: load_scenario(resolve_scenario_path(n)) for n in ("base", "moving_target")}
    d_star = scen["base"].desired_distance
    ctrls, learned = controllers(d_star)
    wp = scen["base"].params
    ws = jax.jit(W.init_world)(jax.random.PRNGKey(0), wp)
    meas, mask = jax.jit(W.observe)(ws, wp)

    print(f"\none controller step (jitted, one world's measurements), median of {args.calls}:")
    for name, ctrl, params in ctrls:
        step = core.jit(ctrl.step_fn)
        state = ctrl.init_state(params)
        us = median_us(jitted_step, (step, state, meas, mask, params), args.calls)
        line = f"  {name:15s} {us:8.0f} us"
        if name in learned:
            obs = np.asarray(F.observation(meas, d_star), np.float32)
            us_t = median_us(torch_predict, (learned[name].sb3, obs), args.calls)
            line += f"   (torch/SB3 predict: {us_t:.0f} us)"
        print(line)

    keys = jax.vmap(jax.random.PRNGKey)(jnp.arange(args.trials))
    print(f"\n{args.trials} trials x {args.steps} steps batched (controller + world, vmap + "
          f"scan); task error mean |d - d*| steps 100-{args.steps} (worst trial):")
    for name, ctrl, params in ctrls:
        run = episode_batch(ctrl, args.steps)
        t0 = time.perf_counter()
        jax.block_until_ready(run(keys, params, wp))
        t_compile = time.perf_counter() - t0
        errs = {}
        for sname, sc in scen.items():
            runs = []
            for _ in range(args.repeats):
                t0 = time.perf_counter()
                out = jax.block_until_ready(run(keys, params, sc.params))
                runs.append(time.perf_counter() - t0)
            e, per = task_error(jax.tree.map(np.asarray, out), d_star)
            errs[sname] = (e, per.max(), np.median(runs))
        (eb, wb, tb), (em, wm, _) = errs["base"], errs["moving_target"]
        print(f"  {name:15s} {tb:6.2f} s (compile + first {t_compile:5.1f} s)   stationary "
              f"{eb:.3f} m ({wb:.3f})   moving {em:.3f} m ({wm:.3f})")


if __name__ == "__main__":
    main()
