"""aicon-train ppo|recurrent_ppo: train a learned baseline on the stationary target.

    aicon-train ppo [--seed 0] [--timesteps 2000000] [--out DIR] [--n-envs 32] [--threads 1]
                    [--start-distance 15 25]

Writes DIR/<algo>.zip (SB3 model, the file `learned.load` reads), DIR/<algo>_actor.npz (its
actor's weights for loading without torch: `learned.load_actor`), DIR/<algo>_curve.png (episode
return and task error over training) and DIR/<algo>_train.json (wall time, steps/s, final
figures, hyper-parameters, parameter count); prints the wall time. The shipped weights in
aicon_ros/baselines/weights/ were made by `aicon-train ALGO --out aicon_ros/baselines/weights`
with the defaults below (see their _train.json for the run).

Training episodes are the stationary condition of the paper's comparison (`experiments.compare`):
the base scenario with a random start bearing and the start distance drawn from
`baselines.protocol.START_DISTANCE` per episode, so the policies meet the starts they are
evaluated on.

Architectures (paper, "Baseline Controllers"): PPO `MlpPolicy` with net_arch [16, 16];
RecurrentPPO `MlpLstmPolicy` with one LSTM layer of 8 units (separate actor and critic LSTMs,
sb3-contrib's default) feeding the same [16, 16] head.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

ALGOS = ("ppo", "recurrent_ppo")

# Hyper-parameters (SB3 names): n_steps per env per rollout, minibatch size; the learning rate
# falls linearly from lr_start to lr_end over the run (with a constant rate the stationary error
# wandered between 0.08 and 0.25 m late in training: the reward barely sees the last 0.2 m).
HYPER = {
    "ppo": dict(n_steps=256, batch_size=1024, n_epochs=10, lr_start=1e-3, lr_end=1e-5,
                gamma=0.99, gae_lambda=0.95, ent_coef=0.0, clip_range=0.2),
    # sb3-contrib steps the LSTM one time step at a time through every sequence that holds an
    # episode start, so the cost grows with sequence length x minibatches: shorter rollouts
    # from more worlds and 2 minibatches per epoch (4x faster than 256 x 32 with 4).
    "recurrent_ppo": dict(n_steps=128, batch_size=4096, n_epochs=10, lr_start=1e-3,
                          lr_end=1e-5, gamma=0.99, gae_lambda=0.95, ent_coef=0.0,
                          clip_range=0.2),
}
POLICY_KWARGS = {
    "ppo": dict(net_arch=[16, 16], log_std_init=-0.5),
    # -1.0: with -0.5 the recurrent policy ended at action std 0.4 after 1.5M steps and its
    # deterministic actions (the mean) missed d* by 0.56 m where its noisy ones got 0.17 m
    "recurrent_ppo": dict(lstm_hidden_size=8, net_arch=[16, 16], log_std_init=-1.0),
}
DEFAULT_TIMESTEPS = {"ppo": 2_000_000, "recurrent_ppo": 2_000_000}
DEFAULT_N_ENVS = {"ppo": 32, "recurrent_ppo": 64}


def make_model(algo, env, seed, verbose=0):
    if algo == "ppo":
        from stable_baselines3 import PPO as cls
        policy = "MlpPolicy"
    elif algo == "recurrent_ppo":
        from sb3_contrib import RecurrentPPO as cls
        policy = "MlpLstmPolicy"
    else:
        raise ValueError(f"unknown algorithm {algo!r}; one of {ALGOS}")
    from stable_baselines3.common.utils import LinearSchedule

    hyper = dict(HYPER[algo])
    lr = LinearSchedule(hyper.pop("lr_start"), hyper.pop("lr_end"), 1.0)
    return cls(policy, env, policy_kwargs=POLICY_KWARGS[algo], seed=seed, verbose=verbose,
               device="cpu", learning_rate=lr, **hyper)


def _callback(total, progress=True):
    """Progress bar and learning curve (per rollout: steps, mean return and task error of the
    episodes that ended in it)."""
    from stable_baselines3.common.callbacks import BaseCallback
    from tqdm import tqdm

    class Curve(BaseCallback):
        def __init__(self):
            super().__init__()
            self.rows, self._ret, self._err = [], [], []

        def _on_training_start(self):
            self.bar = tqdm(total=total, unit="step", unit_scale=True, desc="training",
                            dynamic_ncols=True, disable=not progress)

        def _on_step(self):
            for info in self.locals["infos"]:
                ep = info.get("episode")
                if ep is not None:
                    self._ret.append(ep["r"])
                    self._err.append(info.get("task_error", float("nan")))
            self.bar.update(self.training_env.num_envs)
            return True

        def _on_rollout_end(self):
            if self._ret:
                self.rows.append((self.num_timesteps, float(sum(self._ret) / len(self._ret)),
                                  float(sum(self._err) / len(self._err))))
                self.bar.set_postfix(ret=f"{self.rows[-1][1]:.2f}",
                                     err=f"{self.rows[-1][2]:.2f} m")
            self._ret, self._err = [], []

        def _on_training_end(self):
            self.bar.close()

    return Curve()


def plot_curve(rows, path, title):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = [r[0] for r in rows]
    fig, (a, b) = plt.subplots(2, 1, figsize=(6, 5), sharex=True)
    a.plot(steps, [r[1] for r in rows])
    a.set_ylabel("episode return")
    a.set_title(title)
    b.plot(steps, [r[2] for r in rows])
    b.set_ylabel("mean |d - d*|, steps 100-300 (m)")
    b.set_xlabel("environment steps")
    b.set_yscale("log")
    for ax in (a, b):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def train(algo, timesteps, out, seed=0, n_envs=None, threads=1, scenario="base", quiet=False,
          start_distance=None):
    """Train, save <out>/<algo>.zip, curve PNG and JSON; return the JSON summary (dict).
    start_distance: [min, max] m per episode (default: the comparison's `START_DISTANCE`;
    `()` keeps the scenario's own)."""
    import torch
    from stable_baselines3.common.vec_env import VecMonitor

    from aicon_ros.baselines.env import JaxVecEnv
    from aicon_ros.baselines.learned import actor_weights, save_actor, trainable_parameters
    from aicon_ros.baselines.protocol import START_DISTANCE

    torch.set_num_threads(threads)
    os.makedirs(out, exist_ok=True)
    n_envs = n_envs or DEFAULT_N_ENVS[algo]
    if start_distance is None:
        start_distance = START_DISTANCE
    start_distance = list(start_distance) or None
    env = VecMonitor(JaxVecEnv(n_envs=n_envs, scenario=scenario, seed=seed,
                               start_distance=start_distance))
    model = make_model(algo, env, seed)
    cb = _callback(timesteps, progress=not quiet)
    t0 = time.perf_counter()
    model.learn(total_timesteps=timesteps, callback=cb)
    wall = time.perf_counter() - t0
    path = os.path.join(out, f"{algo}.zip")
    model.save(path)
    save_actor(actor_weights(model.policy), os.path.join(out, f"{algo}_actor.npz"))
    rows = cb.rows
    plot_curve(rows, os.path.join(out, f"{algo}_curve.png"),
               f"{algo} on {scenario} (seed {seed})")
    last = rows[-max(1, len(rows) // 10):] if rows else []
    summary = {
        "algo": algo, "scenario": scenario, "start_distance": start_distance, "seed": seed,
        "timesteps": int(model.num_timesteps),
        "n_envs": n_envs, "torch_threads": threads, "wall_s": round(wall, 1),
        "steps_per_s": round(model.num_timesteps / wall, 1),
        "trainable_parameters": trainable_parameters(model),
        "first_return": rows[0][1] if rows else None,
        "final_return": sum(r[1] for r in last) / len(last) if last else None,
        "first_task_error_m": rows[0][2] if rows else None,
        "final_task_error_m": sum(r[2] for r in last) / len(last) if last else None,
        "hyper": HYPER[algo], "policy_kwargs": POLICY_KWARGS[algo],
        "curve": [list(r) for r in rows],
        "versions": _versions(),
    }
    with open(os.path.join(out, f"{algo}_train.json"), "w") as f:
        json.dump(summary, f, indent=1)
    return summary


def _versions():
    import importlib.metadata as md

    return {p: md.version(p) for p in ("torch", "stable_baselines3", "sb3_contrib",
                                      "gymnasium", "jax")}


def main(argv=None):
    """Console script ``aicon-train``: bad input (a scenario file that cannot be read) gives one
    line naming the file and exit code 1 (:func:`aicon_ros.errors.guarded`)."""
    from aicon_ros.errors import guarded

    return guarded("aicon-train", _main, argv)


def _main(argv=None):
    ap = argparse.ArgumentParser(prog="aicon-train", description=__doc__.splitlines()[0])
    ap.add_argument("algo", choices=ALGOS)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--timesteps", type=int, default=None,
                    help=f"environment steps (default {DEFAULT_TIMESTEPS})")
    ap.add_argument("--out", default=None, help="output folder (default results/train-<algo>)")
    ap.add_argument("--n-envs", type=int, default=None,
                    help=f"worlds stepped in one jitted call (default {DEFAULT_N_ENVS})")
    ap.add_argument("--threads", type=int, default=1, help="torch threads")
    ap.add_argument("--scenario", default="base", help="training scenario (stationary target)")
    ap.add_argument("--start-distance", type=float, nargs=2, metavar=("MIN", "MAX"),
                    default=None, help="start distance drawn per episode, m (default: the "
                    "comparison's, baselines.protocol.START_DISTANCE)")
    args = ap.parse_args(argv)
    if args.start_distance is not None and not 0 < args.start_distance[0] <= args.start_distance[1]:
        ap.error("--start-distance needs 0 < MIN <= MAX")
    from aicon_ros.errors import reading
    from sim_node.scenario import load_scenario, resolve_scenario_path

    with reading(args.scenario):  # before any training: a bad file costs no time
        path = resolve_scenario_path(args.scenario)
    with reading(path):
        load_scenario(path)
    os.environ.setdefault("JAX_PLATFORMS", "cpu")
    steps = args.timesteps or DEFAULT_TIMESTEPS[args.algo]
    out = args.out or os.path.join("results", f"train-{args.algo}")
    s = train(args.algo, steps, out, seed=args.seed, n_envs=args.n_envs, threads=args.threads,
              scenario=args.scenario, start_distance=args.start_distance)
    print(f"{args.algo}: {s['timesteps']} steps in {s['wall_s']:.1f} s wall "
          f"({s['steps_per_s']:.0f} steps/s), {s['trainable_parameters']} trainable parameters; "
          f"mean episode return {s['first_return']:.2f} -> {s['final_return']:.2f}, task error "
          f"{s['first_task_error_m']:.2f} -> {s['final_task_error_m']:.2f} m")
    print(f"wrote {out}/{args.algo}.zip, {args.algo}_curve.png, {args.algo}_train.json")
    return 0


if __name__ == "__main__":
    sys.exit(main())
