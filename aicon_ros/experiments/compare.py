"""The paper's baseline comparison (Sec. "Composition Enables the Task", Fig. "baseline
comparison"): the five controllers, plus Fixed-Strategy with its own gains, x two conditions x
many trials, batched.

    res = run_compare(trials=100, steps=300)      # per-step records and timings
    summary = summarise(res)                      # what DIR/compare.json holds
    figure(res, "compare.png")

Methods: `aicon_ros.baselines.NAMES` (AICON, Parallax-Only, Fixed-Strategy, PPO, RecurrentPPO)
and `EXTRA` ("Fixed-Strategy, own gains": the base estimators with gains swept for them, not
the paper's baseline; the paper's Fixed-Strategy has Parallax-Only's policy and gains).
Conditions: the stationary target (config/scenarios/base.yaml) and the target at constant
velocity (config/scenarios/moving_target.yaml), the same files the ROS graph runs, each with
the start distance drawn uniformly from `aicon_ros.baselines.protocol.START_DISTANCE` per trial
(the bearing is random in both files already). Trial k of a condition uses the same PRNG key
for every method (PRNGKey(first_seed + k)), so all methods see the same starts and noise.

Per method and condition: task error |d - d*| per step, its mean over the window (steps
100-300) with a 99 % confidence interval over trials (Student t on the per-trial means), the
same over the last LAST steps, and for the estimator-based methods the estimation error
|d_hat - d|. `claims` turns the paper's sentences into checks on these numbers (each with its
numeric reading); nothing in them is fixed in advance but the thresholds below.
"""

from __future__ import annotations

import time

import numpy as np

from aicon_ros.baselines.protocol import START_DISTANCE

CONDITIONS = {"stationary": "base", "moving": "moving_target"}
WINDOW = (100, 300)  # steps of the task error (the paper's: after the baselines converge)
LABELS = {"aicon": "AICON", "parallax_only": "Parallax-Only", "fixed_strategy": "Fixed-Strategy",
          "ppo": "PPO", "recurrent_ppo": "RecurrentPPO",
          "fixed_strategy_own": "Fixed-Strategy, own gains"}
PAPER_METHODS = ("aicon", "parallax_only", "fixed_strategy", "ppo", "recurrent_ppo")
# methods with an estimate of d
ESTIMATORS = ("aicon", "parallax_only", "fixed_strategy", "fixed_strategy_own")

# Thresholds of the claims (fractions of d*, so they follow a scenario's d*), declared before
# the runs they judge.
CONVERGED = 0.05  # "converges", "accurate": upper 99 % bound of the window's error <= 0.05 d*
DIVERGES = 1.5  # "diverges": error over the window's last quarter >= 1.5 x its first quarter
PLATEAU = 1.25  # "plateaus": that ratio stays below 1.25 (not growing)
LEVELS = (0.67, 1.5)  # "at X's level": 99 % intervals overlap or the ratio of means inside
LAST = 50  # "asymptotically": the last 50 steps of the episode ...
MATCHES = 0.10  # ... mean inside the other's 99 % interval there, or within 10 % of its mean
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


def aicon_jobs(trials, steps, first_seed=0, conditions=None):
    """AICON's runs as `experiments.batch` jobs ("A/<condition>"), with the keys every method
    gets: a caller that batches them with others passes the records back (`aicon_records`)."""
    from aicon_ros.core import load_model
    from aicon_ros.experiments import batch
    from aicon_ros.experiments import scenarios as S

    base = load_model("base")
    scs = conditions or load_conditions()
    keys = batch.trial_keys(first_seed, trials)
    return [batch.Job(f"A/{c}", S.Prepared(sc, base, S.scenario_params(base, sc)), keys, steps)
            for c, sc in scs.items()]


def run_compare(trials=100, steps=300, methods=None, progress=None, seed=0,
                compiler_options=None, first_seed=0, aicon_records=None, conditions=None,
                quick=None):
    """Run every method on every condition. Returns {"records": {method: {condition:
    {"d", "d_hat", "sigma_d"} (trials, steps) numpy}}, "d_star", "trials", "steps",
    "first_seed", "timing": {method: {"compile_s", "run_s"}}, "criteria": {condition:
    criterion}}. Trial k's key is PRNGKey(first_seed + 1000 seed + k) for every method.
    The methods compile in COMPILE_WORKERS threads at once (XLA compiles without holding the
    GIL), so `compile_s`, each compile's own duration, may add up to more than the wall time;
    Fixed-Strategy and its own-gains row share one compiled program (params are arguments).
    `progress(method, condition)` is called before each batch. `compiler_options`: AICON's
    (the scenario suite's runner; default `scenarios.quick_for` its runs here); the baselines
    compile quick up to QUICK_TRIAL_STEPS per batch (or as `quick` says). `aicon_records`:
    {condition: records} of AICON run elsewhere with these keys (`aicon_jobs`); then AICON is
    not run here. `conditions`: {condition: Scenario} (default load_conditions())."""
    import concurrent.futures

    import jax
    import jax.numpy as jnp

    from aicon_ros.baselines import EXTRA, NAMES, make
    from aicon_ros.baselines.hand import VARIANTS
    from aicon_ros.core import load_model
    from aicon_ros.experiment import episode_batch
    from aicon_ros.experiments import scenarios as S

    methods = list(methods or NAMES + EXTRA)
    scs = conditions or load_conditions()
    d_star = next(iter(scs.values())).desired_distance  # both conditions have one d*
    keys = jax.vmap(jax.random.PRNGKey)(jnp.arange(trials) + 1000 * seed + first_seed)
    made = {}
    for name in methods:  # loads weights: one by one
        shared = VARIANTS.get(name, (None,))[0]
        made[name] = make(name, d_star=d_star)
        if shared in made:  # the same program with other params: one compile
            made[name] = (made[shared][0], made[name][1])
    program = {name: next(m for m in methods if made[m][0] is made[name][0]) for name in methods}
    base = load_model("base")
    if compiler_options is None:  # the compile level of AICON's runner, from its runs here
        compiler_options = S.quick_for(aicon_uses(trials, steps, scs))
    if quick is None:
        quick = trials * steps <= QUICK_TRIAL_STEPS
    quick = S.QUICK_COMPILE if quick else None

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
    if aicon_records is not None and "aicon" in methods:
        records["aicon"] = {c: aicon_records[c] for c in scs}
        timing["aicon"] = {"compile_s": 0.0, "run_s": 0.0, "batched_elsewhere": True}
    todo = [m for m in methods if m not in records]
    with concurrent.futures.ThreadPoolExecutor(S.COMPILE_WORKERS,
                                               thread_name_prefix="compare") as pool:
        ahead = {name: pool.submit(compile_for, name, first) for name in todo
                 if program[name] == name}
        for name in todo:
            params = made[name][1]
            exe, compile_s, suite = ahead[program[name]].result()
            if program[name] != name:
                compile_s = 0.0  # counted under the method that owns the program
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
                keep = ("d", "d_hat", "sigma_d") + (("action", "pose", "target") if suite else ())
                records[name][cond] = {k: np.asarray(out[k]) for k in keep}
            timing[name] = t
    records = {m: records[m] for m in methods}
    return {"records": records, "d_star": d_star, "trials": trials, "steps": steps,
            "first_seed": first_seed + 1000 * seed, "timing": timing,
            "criteria": {c: sc.criterion for c, sc in scs.items()}}


def horizon_check(methods, steps, trials=20, first_seed=0, condition="moving"):
    """The hypothesis tests of the claims about time ("diverges", "asymptotically"): `methods`
    on one condition for a longer episode (`steps`), quick compiles. Returns {method: {"last":
    mean |d - d*| over the last LAST steps with its 99 % interval, "growth": last quarter /
    first quarter of steps 100-steps, "estimate_growth" where it estimates d}}."""
    res = run_compare(trials, steps, methods=list(methods), first_seed=first_seed,
                      conditions={condition: load_conditions()[condition]}, quick=True)
    out = {}
    for m, conds in res["records"].items():
        s = stats(conds[condition], res["d_star"], steps, window=(WINDOW[0], steps))
        out[m] = {"steps": steps, "trials": trials, "last": s["last"], "last_ci99": s["last_ci99"],
                  "growth": s["growth"], "estimate_growth": s.get("estimate_growth")}
    return out


def _window(steps):
    a, b = WINDOW
    return min(a, steps - 1), min(b, steps)


def stats(rec, d_star, steps, window=None):
    """Figures of one method on one condition (`window`: default WINDOW, cut to `steps`)."""
    from aicon_ros.analysis.stats import scalar_band

    a, b = window or _window(steps)
    err = np.abs(rec["d"] - d_star)
    per_trial = err[:, a:b].mean(axis=1)
    mean, half, n = scalar_band(per_trial, 0.99)
    q = max(1, (b - a) // 4)
    early, late = float(err[:, a:a + q].mean()), float(err[:, b - q:b].mean())
    last = err[:, max(0, steps - LAST):steps].mean(axis=1)
    l_mean, l_half, _ = scalar_band(last, 0.99)
    out = {"task_error": mean, "ci99": [mean - half, mean + half], "trials": n,
           "worst_trial": float(per_trial.max()), "median_trial": float(np.median(per_trial)),
           "initial_error": float(err[:, 0].mean()),
           "window_first_quarter": early, "window_last_quarter": late,
           "growth": late / max(early, 1e-12),
           "last": l_mean, "last_ci99": [l_mean - l_half, l_mean + l_half],
           "sigma_d_mean": _finite_mean(np.asarray(rec["sigma_d"])[:, a:b])}
    est = np.abs(rec["d_hat"] - rec["d"])
    if np.all(np.isfinite(est)):
        e_mean, e_half, _ = scalar_band(est[:, a:b].mean(axis=1), 0.99)
        out["estimate_error"] = e_mean
        out["estimate_ci99"] = [e_mean - e_half, e_mean + e_half]
        out["estimate_growth"] = float(est[:, b - q:b].mean()) / max(
            float(est[:, a:a + q].mean()), 1e-12)
    if "action" in rec and "pose" in rec:  # the suite runner's records (AICON)
        out.update(_rebalance(rec, a, b))
    return out


def _finite_mean(x):
    x = x[np.isfinite(x)]
    return float(x.mean()) if x.size else None


def _rebalance(rec, a, b):
    """Exploration against estimation quality over the window: per trial, the lateral share of
    the commanded motion in the steps with sigma_d above the trial's median there and in those
    below (experiments.behaviour)."""
    from aicon_ros.experiments import behaviour as B

    v_lon, v_lat = B.los_velocity(rec)
    sig = np.asarray(rec["sigma_d"])
    win = np.zeros(sig.shape[1], bool)
    win[a:b] = True
    med = np.median(sig[:, a:b], axis=1, keepdims=True)
    hi = B.lateral_share(v_lon, v_lat, win & (sig > med))
    lo = B.lateral_share(v_lon, v_lat, win & (sig <= med))
    return {"lateral_share_uncertain_vs_certain": B.paired(hi, lo)}


def _fmt(s):
    lo, hi = s["ci99"]
    return f"{s['task_error']:.3f} m [{lo:.3f}, {hi:.3f}]"


def _fmt_last(s):
    lo, hi = s["last_ci99"]
    return f"{s['last']:.3f} m [{lo:.3f}, {hi:.3f}]"


def _overlap(x, y):
    return x[0] <= y[1] and y[0] <= x[1]


def claims(table, d_star, criteria, window=WINDOW, steps=None):
    """The paper's sentences about the comparison as checks: [claims.claim(...)], each with its
    numeric reading. A method missing from `table` makes the claims about it hold False with
    that as the evidence."""
    from aicon_ros.experiments.claims import FIG3, SEC_A, claim

    out = []

    def add(*args):
        out.append(claim(*args))

    def get(m, c):
        return table.get(m, {}).get(c)

    conv = CONVERGED * d_star
    win = f"steps {window[0]}-{window[1]}"
    bound = f"upper 99 % bound of the task error over {win} <= {CONVERGED:g} d* = {conv:g} m"
    rows = [(m, get(m, "stationary")) for m in PAPER_METHODS]
    words = "For stationary targets (solid lines), all methods converge."
    for m, s in rows:
        add(f"stationary_converges:{m}", FIG3, f"{words} [{LABELS[m]}]", bound,
            s is not None and s["ci99"][1] <= conv,
            _fmt(s) + f", worst trial {s['worst_trial']:.3f} m" if s else "method missing")
    missing = [LABELS[m] for m, s in rows if s is None]
    add("stationary_all_converge", f"{FIG3}; {SEC_A}", words + " (\"300 timesteps, sufficient "
        "for baseline controllers to converge\")", f"each of the five: {bound}",
        not missing and all(s["ci99"][1] <= conv for _, s in rows),
        "; ".join(f"{LABELS[m]} {_fmt(s)}" for m, s in rows if s is not None)
        + (f"; missing: {', '.join(missing)}" if missing else ""))

    ai, fs = get("aicon", "moving"), get("fixed_strategy", "moving")
    po, ppo, rppo = get("parallax_only", "moving"), get("ppo", "moving"), get(
        "recurrent_ppo", "moving")
    low = float(criteria["moving"]["task_error"])
    add("moving_aicon_low", f"{FIG3}; {SEC_A}", "For moving targets (dotted lines), AICON "
        "maintains low task error", f"AICON's upper 99 % bound over {win} <= the moving_target "
        f"file's criterion, {low:g} m", ai is not None and ai["ci99"][1] <= low,
        f"AICON {_fmt(ai)}" if ai else "method missing")
    last = f"the last {LAST} steps"
    if ai and rppo:
        inside = ai["last_ci99"][0] <= rppo["last"] <= ai["last_ci99"][1]
        close = abs(rppo["last"] - ai["last"]) <= MATCHES * ai["last"]
        ev = (f"over {last}: RecurrentPPO {_fmt_last(rppo)}, AICON {_fmt_last(ai)} (difference "
              f"{100 * (rppo['last'] / ai['last'] - 1):+.0f} %)")
    else:
        inside = close = False
        ev = "method missing"
    add("moving_rppo_matches_asymptotically", f"{FIG3}; {SEC_A}", "RecurrentPPO matches "
        "AICON's performance asymptotically", f"moving target, task error over {last}: "
        f"RecurrentPPO's mean inside AICON's 99 % interval, or within {100 * MATCHES:.0f} % of "
        "AICON's mean", inside or close, ev)
    if ppo and fs:
        ratio = ppo["task_error"] / max(fs["task_error"], 1e-12)
        level = _overlap(ppo["ci99"], fs["ci99"]) or LEVELS[0] <= ratio <= LEVELS[1]
        ev = f"PPO {_fmt(ppo)}; Fixed-Strategy {_fmt(fs)}; ratio {ratio:.2f}"
    else:
        level, ev = False, "method missing"
    add("moving_ppo_fixed_levels", f"{FIG3}; {SEC_A}", "PPO [trained only on stationary "
        "targets] drops to Fixed-Strategy levels [when the target moves]", f"moving target, "
        f"{win}: the 99 % intervals of PPO and Fixed-Strategy overlap, or the ratio of their "
        f"means lies in [{LEVELS[0]:g}, {LEVELS[1]:g}]", level, ev)
    add("moving_parallax_diverges", f"{FIG3}; {SEC_A}", "Parallax-Only diverges [task error, "
        "moving target]", f"task error over the last quarter of {win} >= {DIVERGES:g} x over "
        "its first quarter", bool(po) and po["growth"] >= DIVERGES,
        f"Parallax-Only {_fmt(po)}, growth {po['growth']:.2f}" if po else "method missing")
    add("moving_fixed_plateaus_higher", SEC_A, "Fixed-Strategy plateaus at higher error "
        "[than AICON, moving target]", f"99 % intervals over {win} disjoint, Fixed-Strategy's "
        f"above AICON's, and its last quarter < {PLATEAU:g} x its first",
        bool(ai and fs) and fs["ci99"][0] > ai["ci99"][1] and fs["growth"] < PLATEAU,
        f"Fixed-Strategy {_fmt(fs)}, growth {fs['growth']:.2f}; AICON {_fmt(ai)}"
        if ai and fs else "method missing")
    est = [(m, c, get(m, c)) for m in ("aicon", "fixed_strategy") for c in CONDITIONS]
    ok = all(s is not None and "estimate_ci99" in s and s["estimate_ci99"][1] <= conv
             for _, _, s in est)
    add("estimates_accurate", FIG3, "AICON and Fixed-Strategy maintain accurate estimates in "
        "both conditions", f"estimation error |d_hat - d| over {win}: upper 99 % bound <= "
        f"{CONVERGED:g} d* = {conv:g} m for both methods in both conditions", ok,
        "; ".join(f"{LABELS[m]} {c} {s['estimate_error']:.3f} m [{s['estimate_ci99'][0]:.3f}, "
                  f"{s['estimate_ci99'][1]:.3f}]" if s and "estimate_ci99" in s
                  else f"{LABELS[m]} {c} missing" for m, c, s in est))
    g = po.get("estimate_growth") if po else None
    add("moving_parallax_estimate_diverges", FIG3, "Parallax-Only [estimation error] diverges "
        "for moving targets", f"estimation error over the last quarter of {win} >= "
        f"{DIVERGES:g} x over its first quarter", g is not None and g >= DIVERGES,
        f"Parallax-Only estimation error {po['estimate_error']:.3f} m, growth {g:.2f}"
        if g is not None else "method missing")
    rb = ai.get("lateral_share_uncertain_vs_certain") if ai else None
    add("aicon_rebalances", f"{FIG3}; {SEC_A}", "AICON's gradient-based action selection ... "
        "automatically rebalances exploration and exploitation based on current estimation "
        "quality", f"moving target, {win}, per trial: lateral share of the commanded motion in "
        "the steps with sigma_d above the trial's median > in those below (99 % interval of "
        "the paired difference above 0)", rb is not None and rb["diff_ci99"][0] > 0,
        f"uncertain steps {rb['a']:.3f}, certain {rb['b']:.3f}, difference {rb['diff']:+.3f} "
        f"[{rb['diff_ci99'][0]:+.3f}, {rb['diff_ci99'][1]:+.3f}]" if rb else
        "AICON's records without actions")
    return out


def summarise(res):
    """DIR/compare.json: {method: {condition: figures}, "claims": [...], "run": {trials,
    steps, window, start_distance, d_star, conditions, timing, trial_steps_per_s}}; the
    methods are the keys of LABELS (`methods(summary)`)."""
    table = {m: {c: stats(r, res["d_star"], res["steps"]) for c, r in conds.items()}
             for m, conds in res["records"].items()}
    here = [m for m, t in res["timing"].items() if not t.get("batched_elsewhere")]
    run_s = sum(res["timing"][m]["run_s"] for m in here)
    trial_steps = res["trials"] * res["steps"] * sum(len(res["records"][m]) for m in here)
    return {
        **table,
        "claims": claims(table, res["d_star"], res["criteria"], _window(res["steps"])),
        "run": {
            "trials": res["trials"], "steps": res["steps"], "window": list(_window(res["steps"])),
            "first_seed": res.get("first_seed", 0), "labels": LABELS,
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
                ax.plot(t, mean, color=f"C{i}", lw=1.2, label=LABELS.get(m, m),
                        ls="--" if m not in PAPER_METHODS else "-")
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
