"""The paper's empirical section in one run (`aicon-experiment paper`, `make paper`):

A. the baseline comparison (`compare`: the five methods and "Fixed-Strategy, own gains");
B. the uncertainty landscapes (`landscape`); C. the generalisation suite (`scenarios`, on
PAPER_SCENARIOS or every scenario); F4 / F6: the paper's behaviour figures 4 and 6 with a
number per caption (`reproduce`); W: worlds drawn from the evaluation split (`worlds`).

Every AICON run of the parts (A's AICON, B's closed loop, C, F4, F6, W) is planned up front and
batched per compiled runner (`batch`): one compile per model and episode length, compiling in
background threads from the start while A's baselines and B's landscapes run. Trials use
episode seeds from FIRST_SEED on (the tests use 0-9, the 20-seed tables 0-19, the hand gains'
sweep 5000-5019); W uses the drawn worlds' own seeds.

Writes OUT/{compare,landscape,generalisation,figure4,figure6,worlds,claims}.json, the figures
and the results document (default docs/results.md): the exact command, versions, wall times,
the parts' tables and figures, then every claim (one per sentence of the paper's results
section and figure captions, `claims.claim`) with its numeric reading, whether it holds and
its evidence, and a hypothesis for each miss (HYPOTHESES; for the claims about time, tested by
a longer run, `compare.horizon_check`). Everything in it is computed by the run.
"""

from __future__ import annotations

import json
import math
import os
import platform
import shlex
import subprocess
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from aicon_ros.experiments.reproduce import DISTURBANCES, EXTENSIONS, FIG4, TARGETS

PAPER_SCENARIOS = ("base",) + DISTURBANCES + TARGETS + EXTENSIONS
PARTS = ("A", "B", "C", "F4", "F6", "W")
FIRST_SEED = 100  # episode seeds of A, B's closed loop, C, F4, F6: 100, 101, ...
WORLDS_PER_FAMILY = 3  # W: drawn worlds per family of the evaluation split ...
WORLD_SEEDS = 20  # ... each run this many times (its own episode seeds)
HORIZON = 4  # the hypothesis test of a claim about time runs HORIZON x the steps ...
HORIZON_TRIALS = 20  # ... with this many trials

# Sentences of the results section and the captions that state no measurable result
# (interpretation, or the set-up): listed in the document so that none is silently skipped.
NOT_MEASURED = [
    ("Fig. 3 caption", "Shaded regions indicate 99% confidence intervals across 100 trials.",
     "the set-up: part A uses 99 % intervals over the trials"),
    ("Results: Composition Enables the Task", "zero-shot generalization arises because its "
     "structure mirrors the regularities governing the problem, rather than from training on "
     "hundreds of episodes using far greater number of parameters", "an explanation of the "
     "measured claims (AICON on the moving target, the learned baselines)"),
    ("Results: Composition Enables the Task", "These results establish that adaptive "
     "composition not only enables the task but provides both robustness to sensorimotor "
     "disturbances and generalization to novel target manipulations", "a summary of the Fig. 4 "
     "claims"),
    ("Fig. 5 caption", "This gradient directly specifies what action minimizes uncertainty for "
     "any configuration.", "the definition of the landscape (its gradient is the action "
     "gradient of the uncertainty term)"),
    ("Fig. 5 caption", "All analyses use identical robot-target configurations except for action "
     "and target size (panel c).", "the set-up: part B uses one configuration"),
    ("Results: Composition Adapts Automatically", "Neither compensatory strategy was "
     "designed---both emerge from gradient descent through the modified network.", "a statement "
     "about the design (no behaviour is coded per ablation: the models differ only in their "
     "interconnections, config/models/no_r3.yaml, no_r4.yaml)"),
    ("Results: Composition Adapts Automatically", "This makes physical sense: approaching a "
     "large object produces greater change in visual angle than approaching a small one",
     "physics (R4's gain grows as r/d), the reason for the measured size claims"),
    ("Results: Composition Adapts Automatically", "We did not anticipate this behavior during "
     "design---it emerges entirely from the interactions between regularities.", "a statement "
     "about the design"),
    ("Results: Composition Adapts Automatically", "These results demonstrate that adaptive "
     "composition is ... a dynamic process that automatically modulates the influence of each "
     "regularity based on its current utility.", "a summary of the part B claims"),
    ("Fig. 6 caption", "This failure confirms our proposition: composition enables "
     "generalization exactly to the extent that the encoded regularities capture the relevant "
     "structure.", "an interpretation of the E1-without-velocity claims"),
    ("Results: Generalization Persists Under Modified Regularities", "This failure is "
     "instructive: it occurs not because of a limitation in the composition mechanism, but "
     "because the encoded regularities are fundamentally insufficient.", "an interpretation "
     "(the diagnosis claim measures the unobservability)"),
    ("Results Summary", "This success stems from how adaptive composition exploits whatever "
     "regularities remain informative in each situation.", "an interpretation"),
]

# Hypotheses shown next to a claim that does not hold (by claim id, or its prefix before ":"),
# a string or a function of the run's summaries that quotes its figures. Starting points for an
# investigation, not findings.


def _horizon(ctx, method):
    h = (ctx.get("H") or {}).get("methods", {}).get(method)
    if not h:
        return ""
    return (f" Tested with {h['trials']} trials x {h['steps']} steps: last {50} steps "
            f"{h['last']:.3f} m [{h['last_ci99'][0]:.3f}, {h['last_ci99'][1]:.3f}], growth "
            f"{h['growth']:.2f}"
            + (f", estimation growth {h['estimate_growth']:.2f}" if h.get("estimate_growth")
               is not None else "") + ".")


def _lag(ctx, method):
    """(gains, sigma_d while tracking, target speed, lag): how far the hand policy's law
    v_lon = k_lon (d - d*) / (sigma_d + sigma_soft) trails a target receding at the moving
    condition's speed, with the sigma_d the run measured (steps 100-300)."""
    from aicon_ros.baselines.hand import DEFAULT_POLICY, OWN_POLICY
    from aicon_ros.experiments.compare import CONDITIONS
    from sim_node.scenario import load_scenario, resolve_scenario_path

    p = OWN_POLICY if method == "fixed_strategy_own" else DEFAULT_POLICY[method]
    speed = float(load_scenario(resolve_scenario_path(CONDITIONS["moving"])).config["target"]
                  .get("speed", 0.0))
    sig = (ctx.get("A") or {}).get(method, {}).get("moving", {}).get("sigma_d_mean") or 0.0
    return p, sig, speed, speed * (sig + p["sigma_soft"]) / p["k_lon"]


def _h_parallax_diverges(ctx):
    p, sig, v, lag = _lag(ctx, "parallax_only")
    return ("the error settles at a steady offset instead of growing: Parallax-Only's law "
            f"v_lon = k_lon (d - d*) / (sigma_d + sigma_soft) with k_lon {p['k_lon']:g}, "
            f"sigma_soft {p['sigma_soft']:g} trails a target receding at {v:g} m/s by "
            f"{v:g} x ({sig:.2f} + {p['sigma_soft']:g}) / {p['k_lon']:g} = {lag:.1f} m (sigma_d "
            f"{sig:.2f} m while tracking), and its filter keeps the distance (target-velocity "
            "states, and phi with the radius learned while exploring). The paper's divergence "
            "suggests a filter that loses d once the lateral exploration stops."
            + _horizon(ctx, "parallax_only"))


def _h_parallax_estimate(ctx):
    return ("Parallax-Only's estimate drifts more slowly than 300 steps show: once it stops "
            "exploring, parallax no longer informs d and the target-velocity states carry the "
            "estimate; the paper's divergence may be the same drift on a longer view or a filter "
            "that keeps less of it." + _horizon(ctx, "parallax_only"))


def _failed_scenarios(ctx, names=None):
    rows = [r for r in (ctx.get("C") or {}).get("scenarios", [])
            if not r["passed"] and (names is None or r["scenario"] in names)]
    return " ".join(f"{r['scenario']}: {r['why']}; {scenario_hypothesis(r)}" for r in rows) \
        or "see part C."


def _h_rebalance(ctx):
    a = (ctx.get("A") or {}).get("aicon", {}).get("moving", {})
    p = a.get("lateral_share_uncertain_vs_certain")
    nums = (f" (lateral share {p['a']:.3f} in the uncertain steps, {p['b']:.3f} in the certain "
            "ones)" if p else "")
    return ("while it tracks the moving target AICON hardly moves laterally" + nums + ": the "
            "target's own motion along the line of sight gives visual divergence (R4) enough "
            "to keep sigma_d low, so there is little exploration to rebalance; the claim may "
            "hold over the approach, where sigma_d changes most.")


def _h_same_shift(ctx):
    sw = dict((r, x) for r, x in (ctx.get("B") or {}).get("size_sweep", []))
    flat = (f" The base target's 1 m is already on the flat part of the size sweep ({sw[1.0]:.1f}"
            f" deg at 1 m, {sw[max(sw)]:.1f} deg at {max(sw):g} m), so the large target shifts "
            "the balance much less than the small one." if 1.0 in sw else "")
    return "one of the four shifts is not clear of 0 (see the evidence)." + flat


def _h_base_explores(ctx):
    r = ((ctx.get("F4") or {}).get("conditions") or {}).get("base")
    nums = (f"the approach's lateral share is {r['lateral_approach'][0]:.3f} "
            f"[{r['lateral_approach'][1][0]:.3f}, {r['lateral_approach'][1][1]:.3f}], at the "
            "declared 0.05: " if r else "")
    return (nums + "far from d* the distance term's gradient outweighs the uncertainty term's, "
            "so the robot closes in nearly straight at full speed (it arrives within about 25 "
            "steps) and explores little on the way.")


def _h_e2(ctx):
    r = ((ctx.get("F6") or {}).get("extensions") or {}).get("e2_diffdrive")
    nums = (f" Its heading offset is {r['heading_approach'][0]:.0f} deg while approaching and "
            f"{r['heading_hold'][0]:.0f} deg while holding." if r else "")
    return ("the differential-drive robot approaches head-on (the approach is fast and short "
            "for every model, see Fig. 4's base) and turns the target to its side only near d*."
            + nums)


def _h_e4(ctx):
    r = ((ctx.get("F6") or {}).get("extensions") or {}).get("e4_fov")
    spin = (f" It spins: commanded |yaw rate| {r['yaw_rate_hold'][0]:.1f} rad/s on average "
            f"while holding (limit {r['yaw_rate_limit']:g}), so a {r['fov_deg']:.0f} deg sensor "
            f"sees the target in {100 * r['in_view'][0]:.0f} % of the steps."
            if r and "yaw_rate_hold" in r else "")
    return ("the E4 goal has no visibility term of its own (docs/design.md, \"E4 visibility\"): "
            "the one-step look-ahead sees a turn's loss of sight only once the target is at the "
            "edge of the view, while turning is free in the goal." + spin)


def _learning_curve(algo):
    """The shipped training log's stationary task error: (mean over the last fifth of the
    curve, over the fifth before, timesteps) or None."""
    from aicon_ros.baselines.learned import WEIGHTS_DIR

    try:
        log = json.loads(Path(WEIGHTS_DIR, f"{algo}_train.json").read_text())
    except (OSError, ValueError):
        return None
    err = np.array([row[2] for row in log.get("curve", [])], float)
    k = len(err) // 5
    if k < 1:
        return None
    return float(err[-k:].mean()), float(err[-2 * k:-k].mean()), int(log["timesteps"])


def _h_rppo(ctx):
    curve = _learning_curve("recurrent_ppo")
    learn = (f" Its learning curve (the shipped training log, stationary episodes) had "
             f"flattened: task error {curve[1]:.3f} m over the fifth of {curve[2]:,} steps "
             f"before the last, {curve[0]:.3f} m over the last: more of the same training "
             "would likely change little." if curve else "")
    return ("the shipped RecurrentPPO (8 LSTM units, 2 M steps on the stationary target only) "
            "tracks the moving target at a larger steady offset than AICON: what it learns "
            "about motion from stationary episodes alone is limited and varies between training "
            "runs (`aicon-train recurrent_ppo --seed N`, 475 s each here, beyond `make paper`'s "
            "budget)." + learn + _horizon(ctx, "recurrent_ppo"))


HYPOTHESES = {
    "stationary_converges": "its worst trials never settle (see the worst trial): for a learned "
    "policy, start distances or bearings it rarely met in training.",
    "stationary_all_converge": "see the per-method claims above.",
    "moving_aicon_low": "the filter's tuning changed how the target-velocity states and the "
    "manoeuvre level follow a moving target.",
    "moving_fixed_plateaus_higher": lambda ctx: (
        "with Parallax-Only's gains the full estimators do not help the policy follow a moving "
        f"target: its law trails by about {_lag(ctx, 'fixed_strategy')[3]:.1f} m whatever the "
        "estimate; if it does not plateau above AICON, the estimate is what differs."),
    "moving_parallax_diverges": _h_parallax_diverges,
    "moving_parallax_estimate_diverges": _h_parallax_estimate,
    "moving_ppo_fixed_levels": "PPO's reactive policy and the hand policy lag a moving target "
    "by different amounts; both lags grow with the target's speed, so the levels meet only "
    "near the paper's speed and gains.",
    "moving_rppo_matches_asymptotically": _h_rppo,
    "estimates_accurate": "a moving target's velocity states lag, or the hand policy's motion "
    "is too little informative once it stops exploring.",
    "aicon_rebalances": _h_rebalance,
    "arrows_increasing_uncertainty": "the arrows are drawn from the model's gradient, the "
    "colours from sigma_d on the grid: a disagreement is a sign error or a grid too coarse "
    "where sigma_d is flat.",
    "ablation_no_r3_longitudinal": "with R3 removed, phi and R4 should only inform through "
    "approach; check the configuration's belief (velocity of the target uncertain?).",
    "ablation_no_r4_lateral": "with R4 removed, only parallax informs d; check the "
    "configuration's belief.",
    "no_r3_no_lateral_reduction": "without R3, lateral motion still changes the bearing, and "
    "the bearing's own measurement with R2 (the target's predicted drift across the view) "
    "informs d a little: the residual lateral term is that route, not R3.",
    "size_sweep_small_lateral_large_longitudinal": "the divergence gain grows as r/d, the "
    "parallax one does not depend on r: the crossing lies outside the swept sizes.",
    "size_resembles_ablation": "the ablated landscapes are extremes (one regularity entirely "
    "missing), the sizes only weaken one.",
    "size_sweep_continuous": "the angle saturates or turns at the ends of the range: the "
    "divergence gain grows as r/d, the parallax one does not depend on r.",
    "closed_loop_no_r3_longitudinal": "the closed loop spends most motion on the approach "
    "(longitudinal for every model); the share over the holding phase alone may separate them.",
    "closed_loop_no_r4_lateral": "as above: most commanded motion is the approach.",
    "closed_loop_size": "as above: most commanded motion is the approach.",
    "size_and_ablation_same_shift": _h_same_shift,
    "generalisation": _failed_scenarios,
    "fig4_base_holds_d_star": "see part C's base row.",
    "fig4_base_explores_while_uncertain": _h_base_explores,
    "fig4_unmodified_model_appropriate": lambda ctx: _failed_scenarios(ctx, FIG4),
    "fig4_disturbance_raises_sigma_and_action": "this disturbance leaves the filter's sigma_d "
    "as it is (its noise model already covers it, or it acts on a quantity the filter measures "
    "directly), or the action answers the error, not the uncertainty.",
    "fig4_small_more_lateral_than_large": lambda ctx: (
        "the approach is mostly longitudinal for both sizes; the sizes differ in exploration "
        "near d*, not on the way" + (
            f" (holding: small {r['small_target']['lateral_hold'][0]:.2f}, large "
            f"{r['large_target']['lateral_hold'][0]:.2f})."
            if (r := (ctx.get("F4") or {}).get("conditions", {})) and "small_target" in r
            and "large_target" in r else ".")),
    "fig4_size_change_shifts_balance": "after the change the robot holds d* with a known d: "
    "the exploration the size would favour is small next to the seed-to-seed spread.",
    "fig6_appropriate_behaviour": "see part C's rows of the extensions.",
    "fig6_e2_rotates_for_lateral_motion": _h_e2,
    "fig6_e4_keeps_target_in_view": _h_e4,
    "fig6_e6_approach_and_avoidance": "the safety term is a soft penalty: a fast approach can "
    "cut an obstacle's margin before its gradient grows.",
    "fig6_combinations": lambda ctx: "see the rows of E2+E6 and E4+E5; E4+E5 shares E4's "
    "field-of-view behaviour: " + _h_e4(ctx),
    "fig6_single_failure": "the failure did not show, or another extension missed too: see "
    "part C.",
    "fig6_e1_no_vel_diverges_and_is_reported": "the unobservable velocity is held by the "
    "prior or the process noise for the episode, or the monitor's growth threshold is not "
    "reached in 1-s samples.",
}


def scenario_hypothesis(r):
    """A hypothesis for a scenario that misses its criterion, from its own figures: whether the
    estimate or the behaviour is off, and which way the filter's confidence is wrong."""
    out = []
    why = r["why"]
    if r["criterion"]["expect"] == "fail":
        return ("the paper's failure case did not show: the unobservable quantity was held by "
                "another route (prior, process noise) for the whole episode.")
    if "task error" in why or "worst seed" in why:
        if r["estimate_error"] < 0.5 * r["task_error"]:
            out.append(f"the estimate is good ({r['estimate_error']:.3f} m) but the behaviour "
                       "does not hold d*: another goal term (safety margin, visibility) or the "
                       "actuation limits compete with the distance term, or the gain is too low "
                       "for this condition.")
        else:
            out.append(f"the distance estimate itself is off ({r['estimate_error']:.3f} m): the "
                       "model's noise or dynamics do not match this condition.")
    lo, hi = r["criterion"].get("nees") or (0.0, float("inf"))
    if "NEES" in why or "outside 3 sigma" in why:
        if lo <= r["nees"] <= hi:
            out.append(f"the mean NEES ({r['nees']:.2f}) is inside the band, but the errors "
                       "have heavy tails: in some phases or trials (a noise window, a "
                       "manoeuvre, the first approach) the estimate is several sigma off, "
                       "where a Gaussian belief is too narrow.")
        elif r["nees"] > hi:
            out.append("the filter is over-confident here (NEES above the band): process or "
                       "measurement noise too small for this condition.")
        else:
            out.append("the filter is under-confident here (NEES below the band): its noise "
                       "is larger than this condition needs.")
    if "collided" in why:
        out.append("the safety term does not keep every start clear of the obstacles.")
    if "unobservable" in why:
        out.append("the online diagnosis reports a growing unseen direction: a false alarm or "
                   "a real gap in the composition.")
    return " ".join(out) or "—"


def versions():
    import importlib.metadata as md

    out = {"python": platform.python_version()}
    for pkg in ("aicon_ros", "jax", "jaxlib", "numpy", "scipy", "matplotlib", "torch",
                "stable_baselines3", "sb3_contrib"):
        try:
            out[pkg] = md.version(pkg)
        except md.PackageNotFoundError:
            out[pkg] = None
    try:
        here = os.path.dirname(os.path.abspath(__file__))
        rev = subprocess.run(["git", "-C", here, "describe", "--always", "--dirty"],
                             capture_output=True, text=True, timeout=10)
        out["git"] = rev.stdout.strip() or None
    except (OSError, subprocess.SubprocessError):
        out["git"] = None
    return out


def _hypothesis_for_claim(cid, context=None):
    """The hypothesis shown next to a missed claim (HYPOTHESES by id or its prefix before
    ":"); a function of the run's summaries where it quotes figures."""
    h = HYPOTHESES.get(cid) or HYPOTHESES.get(cid.split(":")[0], "")
    return h(context or {}) if callable(h) else h


def _bar(total, desc, unit="batch"):
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit=unit, file=sys.stderr, disable=None, leave=False)


def _plain(x):
    """JSON-ready: numpy to lists/floats, keys starting with "_" dropped, inf/nan to None."""
    if isinstance(x, dict):
        return {k: _plain(v) for k, v in x.items() if not str(k).startswith("_")}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if isinstance(x, np.ndarray):
        return _plain(x.tolist())
    if isinstance(x, (np.floating, float)):
        return float(x) if math.isfinite(float(x)) else None
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def _write(path, obj):
    path.write_text(json.dumps(_plain(obj), indent=1) + "\n")


def part_compare(out, trials, steps, compiler_options=None, first_seed=0, aicon=None):
    """Part A: the comparison; `aicon`: a function () -> {condition: records} of AICON run
    elsewhere with the comparison's keys (`compare.aicon_jobs`), called after the baselines."""
    from aicon_ros.baselines import EXTRA, NAMES
    from aicon_ros.experiments import compare as C

    t0 = time.perf_counter()
    methods = [m for m in NAMES + EXTRA if aicon is None or m != "aicon"]
    bar = _bar(len(methods) * len(C.CONDITIONS), "A compare")

    def progress(m, c):
        bar.set_postfix_str(f"{m}/{c}")
        bar.update(1)

    res = C.run_compare(trials, steps, methods=methods, progress=progress,
                        compiler_options=compiler_options, first_seed=first_seed)
    bar.close()
    wait = 0.0
    if aicon is not None:
        t1 = time.perf_counter()
        recs = aicon()
        wait = time.perf_counter() - t1
        res["records"] = {"aicon": recs, **res["records"]}
        res["timing"] = {"aicon": {"compile_s": 0.0, "run_s": 0.0, "batched_elsewhere": True,
                                   "wait_s": wait}, **res["timing"]}
    summary = C.summarise(res)
    C.figure(res, out / "compare.png")
    summary["run"]["wall_s"] = time.perf_counter() - t0 - wait  # its own work, not the wait
    _write(out / "compare.json", summary)
    return summary


def part_landscape(out, trials, steps, compiler_options=None, records=None, first_seed=0):
    from aicon_ros.experiments import landscape as L

    t0 = time.perf_counter()
    bar = _bar(len(L.ABLATIONS) + len(L.SIZES) + len(L.CLOSED_LOOP), "B landscape")

    def progress(what):
        bar.set_postfix_str(what)
        bar.update(1)

    res = L.run_landscape(trials, steps, progress=progress, compiler_options=compiler_options,
                          records=records, first_seed=first_seed)
    bar.close()
    L.figure(res, out / "landscape.png")
    summary = L.summary(res)
    summary["wall_s"] = time.perf_counter() - t0
    _write(out / "landscape.json", summary)
    return summary


def _suite_claims(plain):
    from aicon_ros.experiments.claims import SEC_SUM, claim

    ok = [r for r in plain if r["passed"]]
    return [claim("generalisation", SEC_SUM, "Across 17 tested scenarios, AICON generates "
                  "context-appropriate behavior in all but one case", "every scenario meets "
                  "its file's criterion, E1 without velocity measurements by failing as its "
                  "file expects (`expect: fail`)", len(ok) == len(plain),
                  f"{len(ok)}/{len(plain)} meet their criterion"
                  + ("; missed: " + ", ".join(r["scenario"] for r in plain if not r["passed"])
                     if len(ok) < len(plain) else ""))]


def part_generalisation(out, names, preps, records, trials, first_seed):
    """Part C from the batched records: each scenario judged by its file's criterion."""
    from aicon_ros.experiments import figures
    from aicon_ros.experiments import scenarios as S

    t0 = time.perf_counter()
    results = []
    for n in names:
        rec, covs = records[n]
        res = S.evaluate(preps[n], rec, covs)
        res["records"] = rec
        results.append(res)
    figures.suite_grid(results, out / "generalisation.png", [preps[n].scenario for n in names])
    plain = [{k: v for k, v in r.items() if k != "records"} for r in results]
    summary = {"scenarios": plain, "trials": trials, "first_seed": first_seed,
               "wall_s": time.perf_counter() - t0, "claims": _suite_claims(plain)}
    _write(out / "generalisation.json", summary)
    return summary


def evaluate_all(names, preps, records):
    """{name: scenarios.evaluate dict} of the batched records."""
    from aicon_ros.experiments import scenarios as S

    return {n: S.evaluate(preps[n], *records[n]) for n in names}


def part_figure4(out, preps, records, results):
    from aicon_ros.experiments import reproduce as R

    t0 = time.perf_counter()
    recs = {n: records[n][0] for n in R.FIG4 if n in records}
    rows = R.figure4_rows(recs, preps)
    cl = R.figure4_claims(rows, results)
    R.figure4(recs, preps, results, rows, out / "figure4.png")
    summary = {"conditions": rows, "claims": cl, "wall_s": time.perf_counter() - t0}
    _write(out / "figure4.json", summary)
    return summary


def part_figure6(out, preps, records, results, base_row=None):
    from aicon_ros.experiments import reproduce as R

    t0 = time.perf_counter()
    names = [n for n in R.EXTENSIONS if n in records]
    recs = {n: records[n][0] for n in names}
    covs = {n: records[n][1] for n in names}
    rows = R.figure6_rows(recs, covs, preps, results)
    cl = R.figure6_claims(rows, base_row)
    R.figure6(recs, preps, results, rows, out / "figure6.png")
    summary = {"extensions": rows, "claims": cl, "wall_s": time.perf_counter() - t0}
    _write(out / "figure6.json", summary)
    return summary


def part_worlds(out, worlds, preps, records, seeds, per_family):
    """W: the evaluation split's drawn worlds, judged by the shipped files' criteria, per
    family (`worlds.summarise`, `worlds.verdict`)."""
    from aicon_ros.experiments import scenarios as S
    from aicon_ros.experiments import worlds as Wd

    t0 = time.perf_counter()
    results = []
    for (family, name, _), prep in zip(worlds, preps):
        res = S.evaluate(prep, *records[f"W/{name}"])
        res["family"] = family
        results.append(res)
    table = Wd.summarise(results)
    met, sentence = Wd.verdict(results, table)
    summary = {"split": "eval", "per_family": per_family, "seeds": seeds,
               "worlds": len(results), "summary": table, "verdict": sentence, "met": met,
               "results": results, "wall_s": time.perf_counter() - t0}
    _write(out / "worlds.json", summary)
    return summary


def _time_claims_missed(a):
    """The A claims about time that missed: (methods to run longer, claim ids)."""
    ids = {c["id"]: c["holds"] for c in a["claims"]} if a else {}
    runs = {"moving_parallax_diverges": "parallax_only",
            "moving_parallax_estimate_diverges": "parallax_only",
            "moving_rppo_matches_asymptotically": "recurrent_ppo"}
    missed = [cid for cid in runs if cid in ids and not ids[cid]]
    return sorted({runs[c] for c in missed}), missed


def run_paper(argv, out="docs/results", doc="docs/results.md", trials=100, steps=300,
              suite_trials=None, all_scenarios=False, parts=PARTS, first_seed=FIRST_SEED,
              worlds_per_family=WORLDS_PER_FAMILY, world_seeds=WORLD_SEEDS,
              horizon=HORIZON):
    """Run the parts, write their outputs and the document; returns (summaries, walls).
    `horizon`: 0 skips the longer runs that test the hypotheses of missed claims about
    time."""
    from aicon_ros.experiments import batch
    from aicon_ros.experiments import scenarios as S

    t_start = time.perf_counter()
    unknown = [p for p in parts if p not in PARTS]
    if unknown:
        raise ValueError(f"unknown parts {unknown}; known: {', '.join(PARTS)}")
    out, doc = Path(out), Path(doc)
    out.mkdir(parents=True, exist_ok=True)
    doc.parent.mkdir(parents=True, exist_ok=True)
    vers = versions()  # before the parts write their figures (git would say "dirty")
    suite_trials = suite_trials or trials
    walls, sums = {}, dict.fromkeys(("A", "B", "C", "F4", "F6", "W", "H"))

    # 1. every AICON run, planned: one job per scenario (shared by C, F4, F6 and B's rows
    # with the covering model), A's two conditions, B's ablation runs, the drawn worlds
    names = []
    if "C" in parts:
        names += list(S.scenario_names() if all_scenarios else PAPER_SCENARIOS)
    if "F4" in parts:
        names += list(FIG4)
    if "F6" in parts:
        names += list(EXTENSIONS)
    if "B" in parts and suite_trials == trials:
        names += ["base", "small_target", "large_target"]
    names = list(dict.fromkeys(names))
    preps = {n: S.prepare(n) for n in names}
    jobs = [batch.Job(n, preps[n], batch.scenario_keys(preps[n], suite_trials, first_seed))
            for n in names]
    if "A" in parts:
        from aicon_ros.experiments import compare as C

        jobs += C.aicon_jobs(trials, steps, first_seed)
    closed = {}
    if "B" in parts:
        from aicon_ros.experiments import landscape as L

        for (scenario, model), (prep, _, _) in zip(L.CLOSED_LOOP, L.closed_loop_uses(trials,
                                                                                    None)):
            if scenario in preps and preps[scenario].model.name == model:
                closed[(scenario, model)] = scenario
            else:
                closed[(scenario, model)] = f"B/{scenario}/{model}"
                jobs.append(batch.Job(closed[(scenario, model)], prep,
                                      batch.scenario_keys(prep, trials, first_seed)))
    worlds, world_preps = [], []
    if "W" in parts:
        from aicon_ros.experiments import worlds as Wd

        worlds = Wd.draw("eval", worlds_per_family)
        world_preps = [p for _, p in Wd.prepare_all(worlds)]
        # a world whose episode length no other run of its model has runs as long as the
        # longest such world of that model, cut back after: one compile for those lengths
        shared = {(id(j.prep.model), j.episode_steps) for j in jobs}
        longest: dict = {}
        for p in world_preps:
            key = (id(p.model), int(p.scenario.episode_steps))
            if key not in shared:
                longest[id(p.model)] = max(longest.get(id(p.model), 0), key[1])
        jobs += [batch.Job(f"W/{name}", p, batch.scenario_keys(p, world_seeds),
                           run_steps=None if (id(p.model), int(p.scenario.episode_steps))
                           in shared else longest[id(p.model)])
                 for (_, name, _), p in zip(worlds, world_preps)]
    plan = batch.Plan(jobs)
    records = None
    t_plan = time.perf_counter()

    def get_records():
        nonlocal records
        if records is None:
            bar = _bar(len(plan.groups), "AICON runs", unit="runner")

            def progress(done, total, label):
                bar.set_postfix_str(label)
                bar.update(1)

            records = plan.run(progress)
            bar.close()
            walls["AICON runs of every part (compiling from the start, beside A and B)"] = \
                time.perf_counter() - t_plan
        return records

    # 2. the runners compile in background threads from the start, beside A and B's own work
    # (one thread while they run; `plan.run` compiles queued ones itself)
    with plan.compiling(workers=1 if ("A" in parts or "B" in parts) else S.COMPILE_WORKERS):
        if "A" in parts:
            def a_aicon():
                return {c: get_records()[f"A/{c}"][0] for c in ("stationary", "moving")}

            sums["A"] = part_compare(out, trials, steps, first_seed=first_seed, aicon=a_aicon)
            walls["A baselines"] = sums["A"]["run"]["wall_s"]
            print(f"A compare: baselines {walls['A baselines']:.0f} s (AICON batched with the "
                  f"other parts); claims hold: {sum(x['holds'] for x in sums['A']['claims'])}/"
                  f"{len(sums['A']['claims'])}", flush=True)
        if "B" in parts:
            # the landscapes first (no runner of the plan), then the closed loop's records
            from aicon_ros.experiments import landscape as L

            t0 = time.perf_counter()
            bar = _bar(len(L.ABLATIONS) + len(L.SIZES), "B landscape")
            res = L.run_landscape(trials, None, progress=lambda w: bar.update(1),
                                  closed_loop_cases=())
            bar.close()
            b_wall = time.perf_counter() - t0
            recs = get_records()
            t1 = time.perf_counter()
            res["closed_loop"] = L.closed_loop(trials, None, L.CLOSED_LOOP,
                                               records={k: recs[v][0] for k, v in
                                                        closed.items()})
            res["claims"] = L.claims(res)
            L.figure(res, out / "landscape.png")
            sums["B"] = L.summary(res)
            walls["B landscapes"] = b_wall + time.perf_counter() - t1
            sums["B"]["wall_s"] = walls["B landscapes"]
            _write(out / "landscape.json", sums["B"])
            print(f"B landscape: claims hold: {sum(x['holds'] for x in sums['B']['claims'])}/"
                  f"{len(sums['B']['claims'])}", flush=True)
        if names or worlds:
            recs = get_records()
    t0 = time.perf_counter()
    suite = {n: recs[n] for n in names} if names else {}
    results = evaluate_all(names, preps, suite) if names else {}
    if "C" in parts:
        c_names = list(S.scenario_names() if all_scenarios else PAPER_SCENARIOS)
        sums["C"] = part_generalisation(out, c_names, preps, suite, suite_trials, first_seed)
        print(f"C generalisation: {sums['C']['claims'][0]['evidence']}", flush=True)
    if "F4" in parts:
        sums["F4"] = part_figure4(out, preps, suite, results)
    if "F6" in parts:
        base_row = sums["F4"]["conditions"].get("base") if sums["F4"] else None
        sums["F6"] = part_figure6(out, preps, suite, results, base_row)
    if "W" in parts:
        sums["W"] = part_worlds(out, worlds, world_preps, recs, world_seeds, worlds_per_family)
        print(f"W drawn worlds: {sums['W']['verdict']}", flush=True)
    walls["judging and figures (C, F4, F6, W)"] = time.perf_counter() - t0
    if horizon and sums["A"]:
        methods, missed = _time_claims_missed(sums["A"])
        if methods:
            from aicon_ros.experiments import compare as C

            t0 = time.perf_counter()
            sums["H"] = {"claims": missed, "steps": horizon * steps, "trials": HORIZON_TRIALS,
                         "first_seed": first_seed,
                         "methods": C.horizon_check(methods, horizon * steps, HORIZON_TRIALS,
                                                    first_seed)}
            walls["hypothesis tests (longer runs)"] = time.perf_counter() - t0
            _write(out / "horizon.json", sums["H"])
    context = {k: v for k, v in sums.items() if v}
    every = [dict(c, hypothesis="" if c["holds"] else _hypothesis_for_claim(c["id"], context))
             for k in ("A", "B", "F4", "F6", "C") if sums[k] for c in sums[k]["claims"]]
    _write(out / "claims.json", every)
    fig_dir = os.path.relpath(out, doc.parent)
    command = shlex.join(["aicon-experiment"] + list(argv))  # --cache-dir "" stays visible
    # the whole run (loading scenarios and models, starting the background compiles, the
    # parts, this document), not only the parts; the interpreter's own start is not in it
    total = time.perf_counter() - t_start
    doc.write_text(document(command, vers, walls, sums, fig_dir, total=total, plan=plan))
    held = sum(c["holds"] for c in every)
    print(f"paper: {total:.0f} s in all; {held}/{len(every)} claims hold; wrote {doc} and "
          f"{out}/", flush=True)
    return sums, walls


def _cell(text):  # a "|" inside a claim (|x - y|) would end the table cell
    return str(text).replace("|", "\\|")


def _b(x, digits=3):
    """A band [mean, [lo, hi], n] as text."""
    if not x or x[0] is None or not math.isfinite(x[0]):
        return "–"
    m, (lo, hi) = x[0], x[1]
    return f"{m:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"


def _p(p, digits=3):
    return (f"{p['a']:.{digits}f} vs {p['b']:.{digits}f} (×{p['ratio']:.2f}; "
            f"{p['diff']:+.{digits}f} [{p['diff_ci99'][0]:+.{digits}f}, "
            f"{p['diff_ci99'][1]:+.{digits}f}])")


def claims_table(claims):
    lines = ["| # | where | the paper's words | numeric reading | holds | evidence |",
             "|---|---|---|---|---|---|"]
    for i, c in enumerate(claims, 1):
        lines.append(f"| {i} | {_cell(c['where'])} | {_cell(c['words'])} | "
                     f"{_cell(c['reading'])} | {'yes' if c['holds'] else '**no**'} | "
                     f"{_cell(c['evidence'])} |")
    return lines


def _doc_a(a, fig_dir, horizon):
    from aicon_ros.experiments.compare import LABELS, PAPER_METHODS, methods

    run = a["run"]
    lines = ["", "## A. Composition enables the task (baseline comparison)", "",
             f"{run['trials']} trials × {run['steps']} steps per method and condition, episode "
             f"seeds {run.get('first_seed', 0)}–{run.get('first_seed', 0) + run['trials'] - 1} "
             f"(the same for every method); random start bearing and start distance (uniform "
             f"{run['start_distance'][0]:g}–{run['start_distance'][1]:g} m, d* = "
             f"{run['d_star']:g} m); conditions "
             + ", ".join(f"{k} (`config/scenarios/{v}.yaml`)" for k, v in run["conditions"].items())
             + f". Task error: mean |d − d*| over steps {run['window'][0]}–{run['window'][1]}, "
             "99 % confidence interval over trials. Fixed-Strategy is the paper's: the full "
             "estimators (R1–R4) with Parallax-Only's policy and gains; *Fixed-Strategy, own "
             "gains* (ours, dashed in the figure) has gains swept for its own estimators on the "
             "stationary target (`benchmarks/sweep_hand_baselines.py`) and is not one of the "
             "paper's baselines.", "", f"![baseline comparison]({fig_dir}/compare.png)", "",
             "| method | stationary [m] | 99 % CI | moving [m] | 99 % CI | moving, last 50 "
             "steps [m] | moving: median / worst trial [m] | estimation error stationary / "
             "moving [m] |", "|---|---|---|---|---|---|---|---|"]
    for m, conds in methods(a).items():
        s, v = conds["stationary"], conds["moving"]
        est = (f"{s['estimate_error']:.3f} / {v['estimate_error']:.3f}"
               if "estimate_error" in s else "–")
        name = LABELS.get(m, m) if m in PAPER_METHODS else f"*{LABELS.get(m, m)}*"
        lines.append(f"| {name} | {s['task_error']:.3f} | [{s['ci99'][0]:.3f}, "
                     f"{s['ci99'][1]:.3f}] | {v['task_error']:.3f} | [{v['ci99'][0]:.3f}, "
                     f"{v['ci99'][1]:.3f}] | {v['last']:.3f} [{v['last_ci99'][0]:.3f}, "
                     f"{v['last_ci99'][1]:.3f}] | {v['median_trial']:.3f} / "
                     f"{v['worst_trial']:.3f} | {est} |")
    if horizon:
        lines += ["", f"Longer runs, testing the hypotheses of the missed claims about time "
                  f"({horizon['trials']} trials × {horizon['steps']} steps on the moving "
                  f"target, seeds from {horizon['first_seed']}):", "",
                  "| method | task error, last 50 steps [m] | growth (last / first quarter "
                  "of steps 100–end) | estimation growth |", "|---|---|---|---|"]
        for m, h in horizon["methods"].items():
            eg = h.get("estimate_growth")
            lines.append(f"| {LABELS.get(m, m)} | {h['last']:.3f} [{h['last_ci99'][0]:.3f}, "
                         f"{h['last_ci99'][1]:.3f}] | {h['growth']:.2f} | "
                         f"{'–' if eg is None else f'{eg:.2f}'} |")
    return lines


def _doc_b(b, fig_dir):
    lines = ["", "## B. Composition adapts automatically (uncertainty landscapes)", "",
             "σ_d after one look-ahead step of the model as a function of the commanded "
             "velocity relative to the target (target ahead at "
             f"{b['configuration']['distance_m']:g} m), arrows: directions of increasing "
             "uncertainty (the gradient, checked against the plotted field: "
             + ", ".join(f"{k} {100 * s:.0f} %" for k, (s, _) in b["arrows_up"].items())
             + " of the arrows point up it). Angle of the uncertainty gradient at the "
             f"reference command ({b['configuration']['reference_command_m_s'][0]:g} m/s "
             "lateral and longitudinal): 0° lateral, 90° longitudinal.", "",
             f"![uncertainty landscapes]({fig_dir}/landscape.png)", "",
             "| model | gradient angle | ∂σ²/∂v_lat at the reference |", "|---|---|---|"]
    lines += [f"| {m} | {x:.1f}° | {b['reference_gradient'][m][1]:.2e} |"
              for m, x in b["ablation"].items()]
    lines += ["", "Size sweep (base): " + ", ".join(f"{r:g} m → {x:.1f}°"
                                                     for r, x in b["size_sweep"]) + ".",
              "", "Closed loop, per trial the lateral share of the commanded motion (Σ v_lat² / "
              "Σ v², all steps), mean with 99 % CI:", "",
              "| scenario | model | trials | lateral share | task error [m] |",
              "|---|---|---|---|---|"]
    lines += [f"| {r['scenario']} | {r['model']} | {r['trials']} | "
              f"{_b([r['lateral_share'], r['lateral_ci99']])} | {r['task_error']:.3f} |"
              for r in b["closed_loop"]]
    return lines


def _doc_c(c, fig_dir):
    lines = ["", "## C. Generalisation (scenario suite)", "",
             f"{c['trials']} trials per scenario (episode seeds {c['first_seed']}–"
             f"{c['first_seed'] + c['trials'] - 1}), each run with the model that covers it and "
             "judged by the criterion its file declares (`config/scenarios/*.yaml`). Panels: "
             "the median trial's trajectory (start ○, end □), target path and true radius, d* "
             "ring, obstacles with their radii and the safety margin (dashed: radius + "
             "d_safety), field-of-view cone at the start, middle and end.", "",
             f"![generalisation]({fig_dir}/generalisation.png)", "",
             "| scenario | model | task error [m] | worst trial [m] | estimate error [m] | "
             "NEES | outside 3σ | collisions | result |", "|---|---|---|---|---|---|---|---|---|"]
    for r in c["scenarios"]:
        res = ("pass" if r["passed"] else f"**FAIL**: {r['why']}")
        if r["criterion"]["expect"] == "fail" and r["passed"]:
            res = "fails as expected"
        lines.append(f"| {r['scenario']} | {r['model']} | {r['task_error']:.3f} | "
                     f"{r['worst_seed']:.3f} | {r['estimate_error']:.3f} | {r['nees']:.2f} "
                     f"| {100 * r['frac_outside_3sigma']:.1f} % | {r['collisions']} | {res} |")
    missed = [r for r in c["scenarios"] if not r["passed"]]
    if missed:
        lines += ["", "Scenarios that disagree with the paper:", ""]
        lines += [f"- {r['scenario']}: {r['why']}. Hypothesis: {scenario_hypothesis(r)}"
                  for r in missed]
    return lines


def _doc_f4(f4, fig_dir):
    from aicon_ros.experiments.behaviour import ARRIVED, KICK_WINDOW_S

    rows = f4["conditions"]
    n = next(iter(rows.values()))["trials"] if rows else 0
    lines = ["", "## Fig. 4 reproduced: base, disturbances, target manipulations", "",
             f"The base model, unmodified, on the base scenario, four sensorimotor disturbances "
             f"({', '.join(f'`{d}`' for d in DISTURBANCES)}) and four target manipulations "
             f"({', '.join(f'`{t}`' for t in TARGETS)}), {n} trials each (part C's runs). Top: "
             "one representative trial (median task error) per condition, as the paper shows; "
             "below: σ_d and the commanded speed |a| (dotted: its lateral part) over time, mean "
             "with 99 % band, the base scenario's in grey; shaded: the disturbance window or the "
             "size change. Lateral share: per trial Σ v_lat² / Σ v² of the commanded motion "
             f"relative to the true line of sight, approaching (before |d − d*| ≤ {ARRIVED:g} "
             "d* first) and holding (after). Window: the steps in which the disturbance acts "
             f"({KICK_WINDOW_S:g} s after a kick; all steps for one that acts throughout), "
             "compared per trial with the base scenario's same steps and seed (mean vs mean, "
             "ratio; paired difference with 99 % CI).", "", f"![Fig. 4]({fig_dir}/figure4.png)",
             "", "| condition | lateral share approaching | holding | σ_d approaching [m] | "
             "holding [m] | window [s] | σ_d in window vs base [m] | \\|a\\| in window vs base "
             "[m/s] |", "|---|---|---|---|---|---|---|---|"]
    for name, r in rows.items():
        win = ", ".join(f"[{t0:g}, {'end' if t1 is None else f'{t1:g}'})"
                        for t0, t1 in r.get("windows_s", [])) or (
            f"size change from {r['after_change_s']:g} s: lateral share "
            + _p(r["lateral_after_change"]) if "after_change_s" in r else "–")
        lines.append(f"| {name} | {_b(r['lateral_approach'])} | {_b(r['lateral_hold'])} | "
                     f"{_b(r['sigma_approach'])} | {_b(r['sigma_hold'])} | {win} | "
                     + (f"{_p(r['sigma_window'])} | {_p(r['action_window'])} |"
                        if "sigma_window" in r else "– | – |"))
    return lines


def _doc_f6(f6, fig_dir):
    rows = f6["extensions"]
    n = next(iter(rows.values()))["trials"] if rows else 0
    lines = ["", "## Fig. 6 reproduced: extensions and combinations", "",
             f"Each extension with its model, {n} trials (part C's runs). Top: one "
             "representative trial (red: the expected failure); below: the behaviour its "
             "caption names, over time (mean with 99 % band): E2 the heading offset |bearing| "
             "of the target, E4 and E4+E5 the share of trials with the target's centre in view, "
             "E6 and E2+E6 the clearance between robot and obstacle discs (closest and median "
             "trial), E1 without velocity the estimation error and σ_d with the median time of "
             "the online diagnosis' report, the others the task error. Heading offset and "
             "lateral share per trial, approaching and holding as in Fig. 4 (commanded motion; "
             "E2: the wheels' mean along the heading; E1 commands accelerations: –).", "",
             f"![Fig. 6]({fig_dir}/figure6.png)", "",
             "| extension | model | task error [m] | estimate error [m] | heading offset "
             "approaching / holding [deg] | lateral share approaching | in view | min clearance "
             "[m] (median trial) | reported unobservable | result |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows.values():
        res = ("fails as expected" if r["expect"] == "fail" and r["passed"]
               else "pass" if r["passed"] else "**miss**")
        clear = (f"{r['min_clearance']:.2f} ({r['min_clearance_median']:.2f})"
                 if "min_clearance" in r else "–")
        rep = f"{100 * r['reported_share']:.0f} % of trials" + (
            f", median {r['report_time_median_s']:.0f} s" if r["report_time_median_s"] else "")
        lines.append(f"| {r['label']} | {r['model']} | {r['task_error']:.3f} | "
                     f"{r['estimate_error']:.3f} | {_b(r['heading_approach'], 1)} / "
                     f"{_b(r['heading_hold'], 1)} | {_b(r.get('lateral_approach'))} | "
                     f"{_b(r['in_view'])} ({r['fov_deg']:.0f}°) | {clear} | {rep} | {res} |")
    return lines


def _doc_w(w):
    lines = ["", "## W. Out of sample: drawn worlds (evaluation split)", "",
             f"{w['per_family']} worlds per family drawn from the evaluation split "
             f"(`worlds.draw(\"eval\", {w['per_family']})`: generator seeds no test or tuning "
             f"run uses), {w['seeds']} episodes each with the worlds' own episode seeds, each "
             "run with the model that covers it and judged by the shipped files' criteria "
             "(`aicon_ros/experiments/worlds.py`); batched with the parts above. "
             f"{w['verdict']}.", "",
             "| family | worlds | pass | task error (median) [m] | NEES d (median) | NEES "
             "target velocity (median) | confident failures | failing worlds (first reason) |",
             "|---|---|---|---|---|---|---|---|"]
    for row in w["summary"]:  # each failing world with the first reason (worlds.json: all)
        fails = "; ".join(f"{name.split('-')[-1]}: {why.split(';')[0]}"
                          for name, why in row["failures"]) or "–"
        lines.append(f"| {row['family']} | {row['worlds']} | {row['passed']} | "
                     f"{row['task_error_median']:.3f} | {row['nees']['d']:.2f} | "
                     f"{row['nees']['target_vel']:.2f} | {row['confident_failures']} | "
                     f"{_cell(fails)} |")
    return lines


def document(command, vers, walls, sums, fig_dir, total=None, plan=None):
    """The results document (markdown) from the parts' summaries (`sums`: {"A", "B", "C",
    "F4", "F6", "W", "H"}, None where not run). `total`: the whole run's wall time (default:
    the sum of the parts')."""
    if total is None:
        total = sum(walls.values())
    every = [c for k in ("A", "B", "F4", "F6", "C") if sums.get(k) for c in sums[k]["claims"]]
    lines = [
        "# Results: the paper's experiments, reproduced",
        "",
        "Generated by `" + command + "` (`make paper`); do not edit by hand — rerun to "
        "regenerate (the numbers follow the core's current tuning).",
        "",
        f"- date: {datetime.now(timezone.utc).strftime('%Y-%m-%d %H:%M UTC')}; machine: "
        f"{os.cpu_count()} CPUs, {platform.machine()}, load average at the end "
        f"{os.getloadavg()[0]:.1f}",
        "- versions: " + ", ".join(f"{k} {v}" for k, v in vers.items() if v),
        f"- wall time: {total:.0f} s in all, from the start of the run to this document — "
        + ", ".join(f"{k} {v:.0f} s" for k, v in walls.items()),
    ]
    if plan is not None and plan.groups:
        trials = sum(len(j.keys) for j in plan.jobs.values())
        comp = ", ".join(f"{k} {v:.0f} s" for k, v in sorted(plan.compile_s.items(),
                                                          key=lambda kv: -kv[1]))
        lines.append(f"- AICON: {len(plan.jobs)} runs ({trials:,} trials) batched into "
                     f"{len(plan.groups)} compiled runners (one per model and episode length), "
                     "compiled in background threads from the start; compile times (each in its "
                     f"own thread, so they overlap): {comp}; runs "
                     f"{sum(plan.timing.values()):.0f} s in all")
    lines.append(f"- seeds: episode seeds {FIRST_SEED}… in A, B's closed loop, C, Fig. 4 and "
                 "Fig. 6 — none of them used by the tests (0–9), the 20-seed tables (0–19) or "
                 "the hand gains' sweep (5000–5019); the learned baselines were trained on "
                 "their own episodes; W uses the evaluation split's own seeds")
    if every:
        held = [c for c in every if c["holds"]]
        lines += ["", f"**{len(held)} of {len(every)} claims hold** (one per sentence of the "
                  "paper's results section and figure captions, each with a numeric reading "
                  "declared before the run; the table is at the end). Misses: "
                  + (", ".join(f"#{every.index(c) + 1} {c['id']}" for c in every
                               if not c["holds"]) or "none") + "."]
    if sums.get("A"):
        lines += _doc_a(sums["A"], fig_dir, sums.get("H"))
    if sums.get("B"):
        lines += _doc_b(sums["B"], fig_dir)
    if sums.get("C"):
        lines += _doc_c(sums["C"], fig_dir)
    if sums.get("F4"):
        lines += _doc_f4(sums["F4"], fig_dir)
    if sums.get("F6"):
        lines += _doc_f6(sums["F6"], fig_dir)
    if sums.get("W"):
        lines += _doc_w(sums["W"])
    if every:
        lines += ["", "## Claims, sentence by sentence", "",
                  "Every sentence of the results section and the figure captions that states a "
                  "result, with the numeric reading it is judged by (also in "
                  f"`{fig_dir}/claims.json`). Brackets: words added to say what the sentence "
                  "refers to.", ""]
        lines += claims_table(every)
        missed = [c for c in every if not c["holds"]]
        if missed:
            lines += ["", "Misses, with a hypothesis each (a starting point, not a finding):", ""]
            lines += [f"- #{every.index(c) + 1} *{c['words']}*: "
                      f"{c.get('hypothesis') or _hypothesis_for_claim(c['id'], sums)}"
                      for c in missed]
        lines += ["", "Sentences of the results section and captions with no measurable "
                  "result of their own:", ""]
        lines += [f"- {where}: \"{text}\" — {why}." for where, text, why in NOT_MEASURED]
    return "\n".join(lines) + "\n"
