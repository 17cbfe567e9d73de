"""Sweep of the hand-designed baselines' gains and thresholds on the STATIONARY target.

How the gains in aicon_ros/baselines/hand.py were chosen (Parallax-Only's `DEFAULT_POLICY`, which
the paper's Fixed-Strategy shares, and `OWN_POLICY`, the best for the `base` estimators, used
only by the comparison's extra row "Fixed-Strategy, own gains"): for each estimator set
(Parallax-Only = `no_r4` estimators, Fixed-Strategy = `base` estimators) every setting of the
grid below runs 20 seeds x 300 steps of config/scenarios/base.yaml (seeds 5000.., not the
tests' seeds); kept are the settings that (1) converge: every seed's mean |d - d*| over steps
100-300 is below 0.1 d*, and (2) are explore-then-exploit, as the paper defines the policy: over
steps 100-300 the robot explores (sigma_d > sigma_explore, lateral motion) at most half of the
time. Among them the lowest mean error wins. The moving target is never looked at. Prints the
best settings and the current default's figures.

Why (2): the filter's sigma_d does not fall below ~0.13 m even at full lateral speed, so every
threshold below that explores forever, and without (2) the sweep picks a permanent full-speed
orbit (k_lat at the grid's top), which is no longer the paper's explore-then-exploit baseline
(`--no-exploit-rule` shows those settings).

    python benchmarks/sweep_hand_baselines.py [--seeds 20] [--baseline parallax_only ...]

Re-run it whenever the filter (aicon_ros/core, config/models) changes. One compile per
baseline; all settings of a chunk run in one vmapped call.
"""

import argparse
import itertools
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("JAX_PLATFORMS", "cpu")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from tqdm import tqdm  # noqa: E402

from aicon_ros import core  # noqa: E402
from aicon_ros.baselines.hand import DEFAULT_POLICY, MODELS, HandBaseline, HandParams  # noqa: E402
from aicon_ros.baselines.hand import OWN_POLICY, policy_params  # noqa: E402
from aicon_ros.experiment import episode  # noqa: E402
from sim_node.scenario import load_scenario, resolve_scenario_path  # noqa: E402

GRID = {
    "k_lat": [1.0, 2.0, 4.0, 8.0, 16.0, 32.0],
    "sigma_explore": [0.1, 0.2, 0.3, 0.5, 1.0],
    "k_lon": [0.5, 1.0, 2.0, 4.0, 8.0],
    "sigma_soft": [0.1, 0.3, 1.0],
    "k_yaw": [2.0],
}
SEED0 = 5000


def sweep(name, seeds, steps, chunk, scen, exploit_rule=True):
    hb = HandBaseline(name)
    d_star = scen.desired_distance
    mp = hb.model.default_params(d_desired=d_star, dt=float(scen.params.dt))
    keys = jax.vmap(jax.random.PRNGKey)(jnp.arange(seeds) + SEED0)
    one = episode(hb.controller, steps)
    # settings x seeds in one call: policy params batched, model params shared
    axes = HandParams(None, 0)
    run = core.jit(jax.vmap(jax.vmap(one, (0, None, None)), (None, axes, None)), batched=True)
    names = list(GRID)
    settings = list(itertools.product(*GRID.values()))
    mean, worst, explore = [], [], []
    for i in tqdm(range(0, len(settings), chunk), desc=name, unit="chunk"):
        block = np.asarray(settings[i:i + chunk])
        pad = chunk - len(block)
        block = np.concatenate([block, np.repeat(block[-1:], pad, 0)])
        pp = policy_params(**{k: jnp.asarray(block[:, j]) for j, k in enumerate(names)})
        out = run(keys, HandParams(mp, pp), scen.params)
        err = np.abs(np.asarray(out["d"])[..., 100:] - d_star).mean(axis=-1)  # (chunk, seeds)
        mean += list(err.mean(axis=1)[: chunk - pad])
        worst += list(err.max(axis=1)[: chunk - pad])
        thr = block[:, names.index("sigma_explore"), None, None]
        frac = (np.asarray(out["sigma_d"])[..., 100:] > thr).mean(axis=(1, 2))
        explore += list(frac[: chunk - pad])
    mean, worst, explore = np.asarray(mean), np.asarray(worst), np.asarray(explore)
    ok = worst < 0.1 * d_star
    print(f"\n{name}: {ok.sum()} of {len(settings)} settings converge on every seed, "
          f"{(ok & (explore <= 0.5)).sum()} of them explore at most half of steps 100-{steps}")
    if exploit_rule:
        ok &= explore <= 0.5
    order = [i for i in np.argsort(mean) if ok[i]]
    print(f"{name} ({MODELS[name]} estimators), best by mean |d - d*| (steps 100-{steps}):")

    def show(i, label=""):
        desc = ", ".join(f"{k}={v:g}" for k, v in zip(names, settings[i]))
        print(f"  {label}{mean[i]:.3f} m (worst seed {worst[i]:.3f}, exploring "
              f"{100 * explore[i]:.0f} %)  {desc}")

    for i in order[:8]:
        show(i)
    shipped = [("current default: ", DEFAULT_POLICY[name])]
    if name == "fixed_strategy":  # the paper's gains are Parallax-Only's; the sweep's are "own"
        shipped.append(("own gains (OWN_POLICY): ", OWN_POLICY))
    for label, policy in shipped:
        current = tuple(policy[k] for k in names)
        if current in settings:
            show(settings.index(current), label)
    return dict(zip(names, settings[order[0]])) if order else None


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--chunk", type=int, default=25, help="settings per vmapped call")
    ap.add_argument("--baseline", nargs="*", default=sorted(MODELS))
    ap.add_argument("--no-exploit-rule", action="store_true",
                    help="drop condition (2): best error whatever the exploration")
    args = ap.parse_args()
    scen = load_scenario(resolve_scenario_path("base"))
    for name in args.baseline:
        t0 = time.perf_counter()
        best = sweep(name, args.seeds, args.steps, args.chunk, scen,
                     exploit_rule=not args.no_exploit_rule)
        print(f"  best: {best}  ({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
