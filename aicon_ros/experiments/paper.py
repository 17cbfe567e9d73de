"""The paper's empirical section in one run (`aicon-experiment paper`, `make paper`):

A. the baseline comparison (`compare`), B. the uncertainty landscapes (`landscape`), C. the
generalisation suite (the scenario suite's `run_suite` on PAPER_SCENARIOS, or every scenario).
Writes OUT/{compare,landscape,generalisation}.{json,png} and the results document (default
docs/results.md): the exact command, versions, wall times at the top, then every claim with
whether it holds and its evidence, and for each claim or scenario that disagrees with the paper
a hypothesis (HYPOTHESES, chosen by what failed). Everything in it is computed by the run.
"""

from __future__ import annotations

import contextlib
import json
import os
import platform
import shlex
import subprocess
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

# The paper's generalisation figure: base, four sensorimotor disturbances, four target
# manipulations (its caption: target size variations), E1-E6 and the two combinations.
DISTURBANCES = ("disturbance_actuation", "disturbance_drift", "disturbance_kicks",
                "disturbance_noise")
TARGETS = ("small_target", "large_target", "size_grow", "size_shrink")
EXTENSIONS = ("e1_accel", "e1_accel_no_vel", "e2_diffdrive", "e3_target_vel", "e4_fov",
              "e5_camera", "e6_obstacles", "e2_e6", "e4_e5")
PAPER_SCENARIOS = ("base",) + DISTURBANCES + TARGETS + EXTENSIONS

# Hypotheses shown next to a claim that does not hold (by claim id; for a scenario that misses
# its criterion, `scenario_hypothesis` reads its figures). Starting points for an
# investigation, not findings.
HYPOTHESES = {
    "stationary_converges": "its worst trials never settle (see the worst trial): for a learned "
    "policy, start distances or bearings it rarely met in training.",
    "stationary_all_converge": "see the per-method claims above.",
    "moving_aicon_low": "the filter's retuning (issue 9) changed how the target-velocity states "
    "and the manoeuvre level follow a moving target.",
    "moving_fixed_plateaus_higher": "our Fixed-Strategy uses the same (current) filter, whose "
    "target-velocity states track a moving target well, and its gains were swept on the "
    "stationary target (benchmarks/sweep_hand_baselines.py): its law v_lon = k_lon (d - d*) / "
    "(sigma_d + sigma_soft) with k_lon 8, sigma_soft 0.3 lags a target receding at 4 m/s by "
    "about 4 x 0.35 / 8 = 0.17 m, within AICON's error. The paper's filter may have tracked "
    "motion less well, or its gains were lower.",
    "moving_parallax_diverges": "the error settles instead of growing (measured up to 1200 "
    "steps: 2.2-2.3 m, estimation error not growing). Parallax-Only's law v_lon = k_lon (d - "
    "d*) / (sigma_d + sigma_soft) with k_lon 2, sigma_soft 1 lags a target receding at 4 m/s "
    "by about 4 x 1.05 / 2 = 2.1 m, the offset seen; its filter keeps the distance (target-"
    "velocity states, and phi with the radius learned while exploring). The paper's divergence "
    "suggests a filter that loses d once the lateral exploration stops.",
    "moving_ppo_no_better": "PPO's reactive policy follows the target better than the "
    "explore-then-exploit rule; check Fixed-Strategy's gains against the current filter.",
    "moving_rppo_closer": "the shipped RecurrentPPO (8 LSTM units, 2 M steps on the stationary "
    "target only) loses a moving target in a share of trials (the mean is dominated by them, "
    "see the median); what it learns about motion from stationary episodes varies between "
    "training runs (`aicon-train recurrent_ppo --seed N`).",
    "ablation_no_r3_longitudinal": "with R3 removed, phi and R4 should only inform through "
    "approach; check the configuration's belief (velocity of the target uncertain?).",
    "ablation_no_r4_lateral": "with R4 removed, only parallax informs d; check the "
    "configuration's belief.",
    "size_sweep_continuous": "the angle saturates or turns at the ends of the range: the "
    "divergence gain grows as r/d, the parallax one does not depend on r.",
    "closed_loop_ablation": "the closed loop spends most steps on the approach (longitudinal "
    "for every model); the share over the exploration phase alone may separate them.",
    "closed_loop_size": "as above: most commanded motion is the approach.",
    "generalisation": "see the scenarios below.",
}


def _hypothesis_for_claim(cid):
    return HYPOTHESES.get(cid) or HYPOTHESES.get(cid.split(":")[0], "")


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


def _bar(total, desc):
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="batch", file=sys.stderr, disable=None,
                leave=False)


def part_compare(out, trials, steps, compiler_options=None):
    from aicon_ros.baselines import NAMES
    from aicon_ros.experiments import compare as C

    t0 = time.perf_counter()
    bar = _bar(len(NAMES) * len(C.CONDITIONS), "A compare")

    def progress(m, c):
        bar.set_postfix_str(f"{m}/{c}")
        bar.update(1)

    res = C.run_compare(trials, steps, progress=progress, compiler_options=compiler_options)
    bar.close()
    summary = C.summarise(res)
    C.figure(res, out / "compare.png")
    summary["run"]["wall_s"] = time.perf_counter() - t0
    (out / "compare.json").write_text(json.dumps(summary, indent=1) + "\n")
    return summary


def part_landscape(out, trials, steps, compiler_options=None):
    from aicon_ros.experiments import landscape as L

    t0 = time.perf_counter()
    bar = _bar(len(L.ABLATIONS) + len(L.SIZES) + len(L.CLOSED_LOOP), "B landscape")

    def progress(what):
        bar.set_postfix_str(what)
        bar.update(1)

    res = L.run_landscape(trials, steps, progress=progress, compiler_options=compiler_options)
    bar.close()
    L.figure(res, out / "landscape.png")
    summary = L.summary(res)
    summary["wall_s"] = time.perf_counter() - t0
    (out / "landscape.json").write_text(json.dumps(summary, indent=1) + "\n")
    return summary


def part_generalisation(out, trials, names, compiler_options=None):
    from aicon_ros.experiments import figures
    from aicon_ros.experiments import scenarios as S

    t0 = time.perf_counter()
    bar = _bar(len(names), "C generalisation")

    def progress(i, n, name):
        bar.set_postfix_str(f"{name} done")
        bar.update(1)

    results = S.run_suite(names, seeds=trials, progress=progress, keep_records=True,
                          workers=S.COMPILE_WORKERS, compiler_options=compiler_options)
    bar.close()
    scs = [S.prepare(name).scenario for name in names]
    figures.suite_grid(results, out / "generalisation.png", scs)
    steps = sum(r["records"]["d"].shape[0] * r["records"]["d"].shape[1] for r in results)
    plain = [{k: v for k, v in r.items() if k != "records"} for r in results]
    wall = time.perf_counter() - t0
    ok = [r for r in plain if r["passed"]]
    summary = {
        "scenarios": plain, "trials": trials, "wall_s": wall,
        "trial_steps_per_s": steps / max(wall, 1e-9),
        "claims": [{
            "id": "generalisation",
            "claim": "every scenario meets its declared criterion (the paper: all pass except "
                     "E1 without velocity measurements, whose criterion expects the failure)",
            "holds": len(ok) == len(plain),
            "evidence": f"{len(ok)}/{len(plain)} meet their criterion"
                        + ("; missed: " + ", ".join(r["scenario"] for r in plain
                                                     if not r["passed"])
                           if len(ok) < len(plain) else ""),
        }],
    }
    (out / "generalisation.json").write_text(json.dumps(summary, indent=1) + "\n")
    return summary


def _claims_md(claims):
    def cell(text):  # a "|" inside a claim (|x - y|) would end the table cell
        return text.replace("|", "\\|")

    lines = ["| claim | holds | evidence |", "|---|---|---|"]
    for c in claims:
        lines.append(f"| {cell(c['claim'])} | {'yes' if c['holds'] else '**no**'} | "
                     f"{cell(c['evidence'])} |")
    missed = [c for c in claims if not c["holds"]]
    if missed:
        lines += ["", "Disagreements with the paper, with a hypothesis each:", ""]
        lines += [f"- *{c['claim']}*: {_hypothesis_for_claim(c['id'])}" for c in missed]
    return lines


def document(command, vers, walls, a, b, c, fig_dir, total=None):
    """The results document (markdown) from the three parts' summaries. `total`: the whole
    run's wall time (default: the sum of the parts')."""
    if total is None:
        total = sum(walls.values())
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
        + ", ".join(
            f"{k} {v:.0f} s" for k, v in walls.items())
        + (" (B's closed-loop and C's runners compile in background threads from the start, "
           "beside A and B)" if c else ""),
    ]
    if a:
        run = a["run"]
        comp = sum(t["compile_s"] for t in run["timing"].values())
        ai = run["timing"].get("aicon", {}).get("run_s")
        per_method = run["trials"] * run["steps"] * len(run["conditions"])
        lines.append(f"- batched runner (part A, controller + world in one jitted scan): "
                     f"{run['trial_steps_per_s']:,.0f} trial-steps/s after compilation, all five "
                     "methods"
                     + (f"; AICON alone {per_method / ai:,.0f}" if ai else "")
                     + f" ({comp:.0f} s of compilation in part A, summed over compiles that run "
                     "in parallel threads; runners that run little compile without LLVM "
                     "optimisation, `scenarios.quick_for`)")
    if c:
        lines.append(f"- part C, compilation included: {c['trial_steps_per_s']:,.0f} "
                     "trial-steps/s")
    if a:
        lines += ["", "## A. Composition enables the task (baseline comparison)", "",
                  f"{run['trials']} trials × {run['steps']} steps per method and condition; "
                  f"random start bearing and start distance (uniform "
                  f"{run['start_distance'][0]:g}–{run['start_distance'][1]:g} m, d* = "
                  f"{run['d_star']:g} m); conditions "
                  + ", ".join(f"{k} (`config/scenarios/{v}.yaml`)"
                              for k, v in run["conditions"].items())
                  + f". Task error: mean |d − d*| over steps {run['window'][0]}–"
                  f"{run['window'][1]},"
                  " 99 % confidence interval over trials.", "",
                  f"![baseline comparison]({fig_dir}/compare.png)", "",
                  "| method | stationary [m] | 99 % CI | moving [m] | 99 % CI | moving: "
                  "median trial / worst trial [m] | estimation error stationary / moving [m] |",
                  "|---|---|---|---|---|---|---|"]
        from aicon_ros.experiments.compare import LABELS, methods

        for m, conds in methods(a).items():
            s, v = conds["stationary"], conds["moving"]
            est = (f"{s['estimate_error']:.3f} / {v['estimate_error']:.3f}"
                   if "estimate_error" in s else "–")
            lines.append(f"| {LABELS.get(m, m)} | {s['task_error']:.3f} | "
                         f"[{s['ci99'][0]:.3f}, {s['ci99'][1]:.3f}] | {v['task_error']:.3f} | "
                         f"[{v['ci99'][0]:.3f}, {v['ci99'][1]:.3f}] | {v['median_trial']:.3f} / "
                         f"{v['worst_trial']:.3f} | {est} |")
        lines += [""] + _claims_md(a["claims"])
    if b:
        lines += ["", "## B. Composition adapts automatically (uncertainty landscapes)", "",
                  "σ_d after one look-ahead step of the model as a function of the commanded "
                  "velocity relative to the target (target ahead at "
                  f"{b['configuration']['distance_m']:g} m), arrows: direction of increasing "
                  "uncertainty. Angle of the uncertainty gradient at the reference command "
                  f"({b['configuration']['reference_command_m_s'][0]:g} m/s lateral and "
                  "longitudinal): 0° lateral, 90° longitudinal.", "",
                  f"![uncertainty landscapes]({fig_dir}/landscape.png)", "",
                  "| model | gradient angle |", "|---|---|"]
        lines += [f"| {m} | {x:.1f}° |" for m, x in b["ablation"].items()]
        lines += ["", "Size sweep (base): " + ", ".join(f"{r:g} m → {x:.1f}°"
                                                         for r, x in b["size_sweep"]) + ".",
                  "", "Closed loop, lateral share of the commanded motion (Σ v_lat² / Σ v², "
                  "all steps):", "", "| scenario | model | trials | lateral share | task error "
                  "[m] |", "|---|---|---|---|---|"]
        lines += [f"| {r['scenario']} | {r['model']} | {r['trials']} | {r['lateral_share']:.3f}"
                  f" | {r['task_error']:.3f} |" for r in b["closed_loop"]]
        lines += [""] + _claims_md(b["claims"])
    if c:
        lines += ["", "## C. Generalisation (scenario suite)", "",
                  f"{c['trials']} trials per scenario, each run with the model that covers it "
                  "and judged by the criterion its file declares (`config/scenarios/*.yaml`). "
                  "Panels: the median trial's trajectory (start ○, end □), target path and true "
                  "radius, d* ring, obstacles with their radii and the safety margin (dashed: "
                  "radius + d_safety), field-of-view cone at the start, middle and end.", "",
                  f"![generalisation]({fig_dir}/generalisation.png)", "",
                  "| scenario | model | task error [m] | worst trial [m] | estimate error [m] | "
                  "NEES | outside 3σ | collisions | result |", "|---|---|---|---|---|---|---|---|"
                  "---|"]
        for r in c["scenarios"]:
            res = ("pass" if r["passed"] else f"**FAIL**: {r['why']}")
            if r["criterion"]["expect"] == "fail" and r["passed"]:
                res = "fails as expected"
            lines.append(f"| {r['scenario']} | {r['model']} | {r['task_error']:.3f} | "
                         f"{r['worst_seed']:.3f} | {r['estimate_error']:.3f} | {r['nees']:.2f} "
                         f"| {100 * r['frac_outside_3sigma']:.1f} % | {r['collisions']} | {res} |")
        lines += [""] + _claims_md(c["claims"])
        missed = [r for r in c["scenarios"] if not r["passed"]]
        if missed:
            lines += ["", "Scenarios that disagree with the paper:", ""]
            lines += [f"- {r['scenario']}: {r['why']}. Hypothesis: {scenario_hypothesis(r)}"
                      for r in missed]
    return "\n".join(lines) + "\n"


def run_paper(argv, out="docs/results", doc="docs/results.md", trials=100, steps=300,
              suite_trials=None, all_scenarios=False, parts=("A", "B", "C")):
    """Run the parts, write their outputs and the document; returns (summaries, walls)."""
    from aicon_ros.experiments import scenarios as S

    t_start = time.perf_counter()
    out, doc = Path(out), Path(doc)
    out.mkdir(parents=True, exist_ok=True)
    doc.parent.mkdir(parents=True, exist_ok=True)
    vers = versions()  # before the parts write their figures (git would say "dirty")
    walls, a = {}, None
    b = c = None
    names = list(S.scenario_names() if all_scenarios else PAPER_SCENARIOS)
    closed, suite = [], []
    uses = []  # every run of a scenario runner, for the compile level of each (quick_for)
    if "A" in parts:
        from aicon_ros.experiments import compare as C

        uses += C.aicon_uses(trials, steps)
    if "B" in parts:
        from aicon_ros.experiments import landscape as L

        closed_uses = L.closed_loop_uses(trials, steps)
        closed = [p for p, _, _ in closed_uses]
        uses += closed_uses
    if "C" in parts:
        suite = [S.prepare(n) for n in names]
        uses += [(p, None, suite_trials or trials) for p in suite]
    options = S.quick_for(uses)
    with contextlib.ExitStack() as background:
        # B's closed-loop and C's runners compile in background threads from the start, on
        # the core that A's and B's own work leaves (compilation is most of a cold run)
        if closed:
            background.enter_context(S.prefetch(closed, trials, 1, options, steps=steps))
        if suite:
            background.enter_context(S.prefetch(suite, suite_trials or trials, 1, options,
                                                biggest_first=True))
        if "A" in parts:
            a = part_compare(out, trials, steps, options)
            walls["A compare"] = a["run"]["wall_s"]
            print(f"A compare: {a['run']['wall_s']:.0f} s, "
                  f"{a['run']['trial_steps_per_s']:,.0f} trial-steps/s "
                  f"after compilation; claims hold: "
                  f"{sum(x['holds'] for x in a['claims'])}/{len(a['claims'])}", flush=True)
        if "B" in parts:
            b = part_landscape(out, trials, steps, options)
            walls["B landscape"] = b["wall_s"]
            print(f"B landscape: {b['wall_s']:.0f} s; claims hold: "
                  f"{sum(x['holds'] for x in b['claims'])}/{len(b['claims'])}", flush=True)
        if "C" in parts:
            c = part_generalisation(out, suite_trials or trials, names, options)
            walls["C generalisation"] = c["wall_s"]
            print(f"C generalisation: {c['wall_s']:.0f} s, {c['trial_steps_per_s']:,.0f} "
                  f"trial-steps/s (compilation included); {c['claims'][0]['evidence']}",
                  flush=True)
    fig_dir = os.path.relpath(out, doc.parent)
    command = shlex.join(["aicon-experiment"] + list(argv))  # --cache-dir "" stays visible
    # the whole run (loading scenarios and models, starting the background compiles, the
    # parts, this document), not only the parts; the interpreter's own start is not in it
    total = time.perf_counter() - t_start
    doc.write_text(document(command, vers, walls, a, b, c, fig_dir, total=total))
    print(f"paper: {total:.0f} s in all (parts {sum(walls.values()):.0f} s); wrote {doc} and "
          f"{out}/", flush=True)
    return {"A": a, "B": b, "C": c}, walls
