"""The paper's baseline comparison (Sec. "Composition Enables the Task", Fig. "baseline
comparison"): five controllers x two conditions x many trials, batched.

    res = run_compare(trials=100, steps=300)      # per-step records and timings
    summary = summarise(res)                      # what DIR/compare.json holds
    figure(res, "compare.png")

Methods: `aicon_ros.baselines.NAMES` (AICON, Parallax-Only, Fixed-Strategy, PPO, RecurrentPPO).
Conditions: the stationary target (config/scenarios/base.yaml) and the target at constant
velocity (config/scenarios/moving_target.yaml), the same files the ROS graph runs, each with
the start distance drawn uniformly from `aicon_ros.baselines.protocol.START_DISTANCE` per trial
(the bearing is random in both files already). Trial k of a condition uses the same PRNG key
for every method, so all methods see the same starts and noise.

Per method and condition: task error |d - d*| per step, its mean over the window (steps
100-300) with a 99 % confidence interval over trials (Student t on the per-trial means), and
for the estimator-based methods the estimation error |d_hat - d|. `claims` turns the paper's
statements into checks on these numbers (`CLAIMS` documents each); nothing in them is fixed in
advance but the thresholds below.
"""

from __future__ import annotations

import time

import numpy as np

from aicon_ros.baselines.protocol import START_DISTANCE

CONDITIONS = {"stationary": "base", "moving": "moving_target"}
WINDOW = (100, 300)  # steps of the task error (the paper's: after the baselines converge)
LABELS = {"aicon": "AICON", "parallax_only": "Parallax-Only", "fixed_strategy": "Fixed-Strategy",
          "ppo": "PPO", "recurrent_ppo": "RecurrentPPO"}
ESTIMATORS = ("aicon", "parallax_only", "fixed_strategy")  # methods with an estimate of d

# Thresholds of the claims (fractions of d*, so they follow a scenario's d*).
CONVERGED = 0.05  # "converges": upper 99 % bound of the window's task error <= 0.05 d*
DIVERGES = 1.5  # "diverges": error over the window's last quarter >= 1.5 x its first quarter
PLATEAU = 1.25  # "plateaus": that ratio stays below 1.25 (not growing)
# Trial-steps per batch up to which the baselines compile with scenarios.QUICK_COMPILE: at 100
# x 300, Parallax-Only's compile 7.0 -> 2.2 s, its run 0.31 -> 0.95 s, PPO's 5.2 -> 1.2 s and
# 0.07 -> 0.20 s.
QUICK_TRIAL_STEPS = 100_000


def load_conditions(start_distance=START_DISTANCE):
    """{condition: Scenario} with the randomised start distance (episode length: the runner's
    `steps`, not the file's)."""
    from sim_node.scenario import load_scenario, resolve_scenario_path

    over = {"start": {"distance": list(start_distance)}}
    return {c: load_scenario(resolve_scenario_path(n), over) for c, n in CONDITIONS.items()}


def aicon_uses(trials, steps, conditions=None):
    """The AICON runner's runs in the comparison, as `scenarios.quick_for` takes them:
    [(prep, steps, trials)] per condition (`conditions`: load_conditions() by default)."""
    from aicon_ros.core import load_model
    from aicon_ros.experiments import scenarios as S

    scs = conditions or load_conditions()
    return [(S.Prepared(sc, load_model("base"), None), steps, trials) for sc in scs.values()]


def run_compare(trials=100, steps=300, methods=None, progress=None, seed=0,
                compiler_options=None):
    """Run every method on every condition. Returns {"records": {method: {condition:
    {"d", "d_hat", "sigma_d"} (trials, steps) numpy}}, "d_star", "trials", "steps",
    "timing": {method: {"compile_s", "run_s"}}, "criteria": {condition: criterion}}.
    The methods compile in COMPILE_WORKERS threads at once (XLA compiles without holding the
    GIL), so `compile_s`, each compile's own duration, may add up to more than the wall time.
    `progress(method, condition)` is called before each batch. `compiler_options`: AICON's
    (the scenario suite's runner; default `scenarios.quick_for` its runs here); the baselines
    compile quick up to QUICK_TRIAL_STEPS per batch."""
    import concurrent.futures

    import jax
    import jax.numpy as jnp

    from aicon_ros.baselines import NAMES, make
    from aicon_ros.core import load_model
    from aicon_ros.experiment import episode_batch
    from aicon_ros.experiments import scenarios as S

    methods = list(methods or NAMES)
    scs = load_conditions()
    d_star = scs["stationary"].desired_distance
    keys = jax.vmap(jax.random.PRNGKey)(jnp.arange(trials) + 1000 * seed)
    made = {name: make(name, d_star=d_star) for name in methods}  # loads weights: one by one
    base = load_model("base")
    if compiler_options is None:  # the compile level of AICON's runner, from its runs here
        compiler_options = S.quick_for(aicon_uses(trials, steps, scs))
    quick = S.QUICK_COMPILE if trials * steps <= QUICK_TRIAL_STEPS else None

    def compile_for(name, sc):
        """(executable, seconds, whether it returns the suite runner's (records, covs))."""
        ctrl, params = made[name]
        t0 = time.perf_counter()
        if name == "aicon":
            # the scenario suite's runner of the same model, episode length and batch (the
            # same program with more records): `make paper` compiles it once for A and C
            exe = S.compiled(S.Prepared(sc, base, params), trials, steps, compiler_options)[0]
        else:
            exe = episode_batch(ctrl, steps).lower(keys, params, sc.params).compile(quick)
        return exe, time.perf_counter() - t0, name == "aicon"

    def shapes(args):
        return (jax.tree.structure(args), [(np.shape(x), str(getattr(x, "dtype", type(x))))
                                           for x in jax.tree.leaves(args)])

    first = next(iter(scs.values()))
    records, timing = {}, {}
    with concurrent.futures.ThreadPoolExecutor(S.COMPILE_WORKERS,
                                               thread_name_prefix="compare") as pool:
        ahead = {name: pool.submit(compile_for, name, first) for name in methods}
        for name in methods:
            params = made[name][1]
            exe, compile_s, suite = ahead[name].result()
            compiled_for = shapes((keys, params, first.params))
            records[name], t = {}, {"compile_s": compile_s, "run_s": 0.0}
            for cond, sc in scs.items():
                if progress is not None:
                    progress(name, cond)
                args = (keys, params, sc.params)
                now = shapes(args)
                if now != compiled_for:  # conditions share a compile when shapes match
                    exe, dt, suite = compile_for(name, sc)
                    t["compile_s"] += dt
                    compiled_for = now
                t1 = time.perf_counter()
                out = jax.block_until_ready(exe(*args))
                t["run_s"] += time.perf_counter() - t1
                out = out[0] if suite else out
                records[name][cond] = {k: np.asarray(out[k]) for k in ("d", "d_hat", "sigma_d")}
            timing[name] = t
    return {"records": records, "d_star": d_star, "trials": trials, "steps": steps,
            "timing": timing, "criteria": {c: sc.criterion for c, sc in scs.items()}}


def _window(steps):
    a, b = WINDOW
    return min(a, steps - 1), min(b, steps)


def stats(rec, d_star, steps):
    """Figures of one method on one condition."""
    from aicon_ros.analysis.stats import scalar_band

    a, b = _window(steps)
    err = np.abs(rec["d"] - d_star)
    per_trial = err[:, a:b].mean(axis=1)
    mean, half, n = scalar_band(per_trial, 0.99)
    q = max(1, (b - a) // 4)
    early, late = float(err[:, a:a + q].mean()), float(err[:, b - q:b].mean())
    out = {"task_error": mean, "ci99": [mean - half, mean + half], "trials": n,
           "worst_trial": float(per_trial.max()), "median_trial": float(np.median(per_trial)),
           "initial_error": float(err[:, 0].mean()),
           "window_first_quarter": early, "window_last_quarter": late,
           "growth": late / max(early, 1e-12)}
    est = np.abs(rec["d_hat"] - rec["d"])
    if np.all(np.isfinite(est)):
        e_mean, e_half, _ = scalar_band(est[:, a:b].mean(axis=1), 0.99)
        out["estimate_error"] = e_mean
        out["estimate_ci99"] = [e_mean - e_half, e_mean + e_half]
        out["estimate_growth"] = float(est[:, b - q:b].mean()) / max(
            float(est[:, a:a + q].mean()), 1e-12)
    return out


def _fmt(s):
    lo, hi = s["ci99"]
    return f"{s['task_error']:.3f} m [{lo:.3f}, {hi:.3f}]"


def claims(table, d_star, criteria, window=WINDOW):
    """The paper's statements as checks: [{id, claim, holds, evidence}]. A method missing from
    `table` makes the claims about it hold False with that as the evidence."""
    out = []

    def add(key, claim, holds, evidence):
        out.append({"id": key, "claim": claim, "holds": bool(holds), "evidence": evidence})

    def get(m, c):
        return table.get(m, {}).get(c)

    conv = CONVERGED * d_star
    bound = (f"upper 99 % bound of the task error over steps {window[0]}-{window[1]} <= "
             f"{CONVERGED:g} d* = {conv:g} m")
    rows = [(m, get(m, "stationary")) for m in LABELS]
    for m, s in rows:
        add(f"stationary_converges:{m}", f"{LABELS[m]} converges on the stationary target "
            f"({bound})", s is not None and s["ci99"][1] <= conv,
            _fmt(s) + f", worst trial {s['worst_trial']:.3f} m" if s else "method missing")
    missing = [LABELS[m] for m, s in rows if s is None]
    add("stationary_all_converge", f"all five converge on the stationary target ({bound})",
        not missing and all(s["ci99"][1] <= conv for _, s in rows),
        "; ".join(f"{LABELS[m]} {_fmt(s)}" for m, s in rows if s is not None)
        + (f"; missing: {', '.join(missing)}" if missing else ""))

    ai, fs = get("aicon", "moving"), get("fixed_strategy", "moving")
    po, ppo, rppo = get("parallax_only", "moving"), get("ppo", "moving"), get(
        "recurrent_ppo", "moving")
    low = float(criteria["moving"]["task_error"])
    add("moving_aicon_low", "moving target: AICON stays low (upper 99 % bound <= the "
        f"moving_target criterion, {low:g} m)", ai is not None and ai["ci99"][1] <= low,
        f"AICON {_fmt(ai)}" if ai else "method missing")
    add("moving_fixed_plateaus_higher", "moving target: Fixed-Strategy plateaus higher than "
        f"AICON (99 % intervals disjoint, above; last/first quarter of the window < {PLATEAU:g})",
        bool(ai and fs) and fs["ci99"][0] > ai["ci99"][1] and fs["growth"] < PLATEAU,
        f"Fixed-Strategy {_fmt(fs)}, growth {fs['growth']:.2f}; AICON {_fmt(ai)}"
        if ai and fs else "method missing")
    add("moving_parallax_diverges", "moving target: Parallax-Only diverges (task or "
        f"estimation error over the window's last quarter >= {DIVERGES:g} x its first quarter)",
        bool(po) and max(po["growth"], po.get("estimate_growth", 0.0)) >= DIVERGES,
        f"Parallax-Only {_fmt(po)}, task growth {po['growth']:.2f}, estimation growth "
        f"{po.get('estimate_growth', float('nan')):.2f}" if po else "method missing")
    add("moving_ppo_no_better", "moving target: PPO is no better than Fixed-Strategy (PPO's "
        "upper 99 % bound is not below Fixed-Strategy's lower one)",
        bool(ppo and fs) and not ppo["ci99"][1] < fs["ci99"][0],
        f"PPO {_fmt(ppo)}; Fixed-Strategy {_fmt(fs)}" if ppo and fs else "method missing")
    add("moving_rppo_closer", "moving target: RecurrentPPO comes closer to AICON than PPO "
        "(|RecurrentPPO - AICON| < |PPO - AICON| in mean task error)",
        bool(ppo and rppo and ai)
        and abs(rppo["task_error"] - ai["task_error"]) < abs(ppo["task_error"] - ai["task_error"]),
        f"RecurrentPPO {_fmt(rppo)} (median trial {rppo['median_trial']:.3f} m); PPO "
        f"{_fmt(ppo)}; AICON {_fmt(ai)}" if ppo and rppo and ai else "method missing")
    return out


def summarise(res):
    """DIR/compare.json: {method: {condition: figures}, "claims": [...], "run": {trials,
    steps, window, start_distance, d_star, conditions, timing, trial_steps_per_s}}; the
    methods are the keys of LABELS (`methods(summary)`)."""
    table = {m: {c: stats(r, res["d_star"], res["steps"]) for c, r in conds.items()}
             for m, conds in res["records"].items()}
    run_s = sum(t["run_s"] for t in res["timing"].values())
    trial_steps = res["trials"] * res["steps"] * sum(len(c) for c in res["records"].values())
    return {
        **table,
        "claims": claims(table, res["d_star"], res["criteria"], _window(res["steps"])),
        "run": {
            "trials": res["trials"], "steps": res["steps"], "window": list(_window(res["steps"])),
            "start_distance": START_DISTANCE, "d_star": res["d_star"],
            "conditions": CONDITIONS,
            "timing": res["timing"],
            "trial_steps_per_s": trial_steps / max(run_s, 1e-9),
        },
    }


def methods(summary):
    """{method: {condition: figures}} of a summary (or a loaded compare.json)."""
    return {m: summary[m] for m in LABELS if m in summary}


def figure(res, path):
    """Task error over time (top) and estimation error of the estimator-based methods
    (bottom), mean with 99 % bands, one column per condition (log scale; a band reaching below
    the axis is cut there)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from aicon_ros.analysis.stats import mean_band

    conds = list(CONDITIONS)
    fig, axes = plt.subplots(2, len(conds), figsize=(11, 6.5), sharex=True, squeeze=False)
    floor = 1e-2
    for i, (m, per) in enumerate(res["records"].items()):
        for j, cond in enumerate(conds):
            rec = per[cond]
            t = np.arange(rec["d"].shape[1])
            rows = [(0, np.abs(rec["d"] - res["d_star"]))]
            if m in ESTIMATORS:
                rows.append((1, np.abs(rec["d_hat"] - rec["d"])))
            for r, x in rows:
                ax = axes[r, j]
                mean, half, _ = mean_band(x, 0.99)
                ax.plot(t, mean, color=f"C{i}", lw=1.2, label=LABELS.get(m, m))
                ax.fill_between(t, np.maximum(mean - half, floor), mean + half, color=f"C{i}",
                                alpha=0.2, lw=0)
    for j, cond in enumerate(conds):
        axes[0, j].set_title(f"{cond} target ({CONDITIONS[cond]}.yaml), {res['trials']} "
                             "trials, 99 % bands", fontsize=8)
        axes[1, j].set_xlabel("step")
        for r in range(2):
            ax = axes[r, j]
            ax.set_yscale("log")
            ax.set_ylim(bottom=floor)
            ax.axvspan(*WINDOW, color="0.93", zorder=0)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=6)
    axes[0, 0].set_ylabel("task error |d − d*| [m]")
    axes[1, 0].set_ylabel("estimation error |d̂ − d| [m]")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
