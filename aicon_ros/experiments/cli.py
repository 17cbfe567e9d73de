"""`aicon-experiment`: batched experiments without ROS.

    aicon-experiment scenarios [NAME ...] [--seeds 20] [--out results/scenarios]
                               [--model M [--allow-mismatch]] [--set KEY=VALUE ...]
                               [--cache-dir DIR]
    aicon-experiment compare   [--trials 100] [--steps 300] [--out results/compare]
    aicon-experiment landscape [--trials 100] [--out results/landscape]
    aicon-experiment paper     [--trials 100] [--out docs/results] [--doc docs/results.md]
                               [--all-scenarios] [--parts A B C F4 F6 W]
                               [--worlds-per-family 3] [--first-seed 100]

`scenarios` runs every scenario in config/scenarios (or those named) with the model that
covers it (aicon_ros.coverage), prints a table, and writes DIR/scenarios.json,
DIR/scenarios.md and DIR/scenarios.png (one representative trajectory per scenario). Exit
status 1 when a scenario misses its criterion. `--set KEY=VALUE` (repeatable; VALUE a number
or a YAML list) overrides a model parameter in every model that has it, for sweeps; the
results then name the overrides, since they are no longer the shipped models'.

`compare` (the paper's baseline comparison, aicon_ros.experiments.compare) writes
DIR/compare.json and compare.png; `landscape` (uncertainty landscapes, ablations, size sweep,
closed-loop lateral share; aicon_ros.experiments.landscape) DIR/landscape.json and
landscape.png; `paper` (aicon_ros.experiments.paper) runs both, the generalisation suite, the
paper's Figs. 4 and 6 with numbers and drawn worlds of the evaluation split, and writes the
results document with every claim. Their exit status is 0 whatever the claims say (the claims are
results, listed in the JSON with `holds`). All of them use JAX's persistent compilation cache
(--cache-dir, "" to switch it off), so a second run skips most compilation.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

COLUMNS = [("scenario", "{:<24}"), ("model", "{:<16}"), ("task_error", "{:>8.3f}"),
           ("worst_seed", "{:>8.3f}"), ("estimate_error", "{:>8.3f}"), ("nees", "{:>7.2f}"),
           ("frac_outside_3sigma", "{:>7.3f}"), ("collisions", "{:>5d}")]
HEADERS = {"scenario": "scenario", "model": "model", "task_error": "task [m]",
           "worst_seed": "worst", "estimate_error": "est [m]", "nees": "NEES",
           "frac_outside_3sigma": ">3σ", "collisions": "coll"}


def _row(res):
    cells = [fmt.format(res[key]) for key, fmt in COLUMNS]
    return " ".join(cells) + "  " + ("pass" if res["passed"] else "FAIL: " + res["why"])


def _header():
    widths = [len(fmt.format(0.0) if "f" in fmt else fmt.format(0 if "d" in fmt else ""))
              for _, fmt in COLUMNS]
    return " ".join(f"{HEADERS[k]:>{w}}" if i > 1 else f"{HEADERS[k]:<{w}}"
                    for i, ((k, _), w) in enumerate(zip(COLUMNS, widths))) + "  result"


def markdown(results, seeds, wall_s, overrides=None, first_seed=0):
    lines = [
        f"# Scenario suite ({seeds} seeds per scenario from seed {first_seed}, {wall_s:.0f} s)",
        "",
    ]
    if overrides:
        lines += ["Model parameters overridden (`--set`, in every model that has them): "
                  + ", ".join(f"`{k}={v}`" for k, v in overrides.items()), ""]
    lines += [
        "Task error: mean |d − d*| over the criterion's window (steps 100–300); NEES: mean "
        "((d̂ − d)/σ_d)² there; >3σ: share of steps outside 3σ_d; coll: seeds with a collision.",
        "",
        "| scenario | model | task error [m] | worst seed [m] | estimate error [m] | NEES | "
        "outside 3σ | collisions | criterion | result |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in results:
        c = r["criterion"]
        crit = (f"{'fail: >' if c['expect'] == 'fail' else '≤ '}{c['task_error']:g} m")
        result = "pass" if r["passed"] else f"**FAIL**: {r['why']}"
        if c["expect"] == "fail" and r["passed"]:
            result = "fails as expected"
            if r["unobservable"]:
                result += (f"; unobservable after {r['unobservable']['t']:.0f} s: "
                           f"{r['unobservable']['direction']}")
        lines.append(
            f"| {r['scenario']} | {r['model']} | {r['task_error']:.3f} | {r['worst_seed']:.3f} | "
            f"{r['estimate_error']:.3f} | {r['nees']:.2f} | {100 * r['frac_outside_3sigma']:.1f} %"
            f" | {r['collisions']} | {crit} | {result} |")
    return "\n".join(lines) + "\n"


def parse_overrides(items, known):
    """`KEY=VALUE` strings -> {key: value}; VALUE is YAML (a number or a list of numbers).
    Raises ValueError for a malformed item or a key no model in `known` has."""
    import yaml

    out = {}
    for item in items:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ValueError(f"--set {item!r}: expected KEY=VALUE")
        try:
            value = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            raise ValueError(f"--set {item!r}: value is not YAML ({exc})") from None
        flat = value if isinstance(value, list) else [value]
        if not flat or not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                               for v in flat):
            raise ValueError(f"--set {item!r}: value must be a number or a list of numbers")
        if key not in known:
            raise ValueError(f"--set {item!r}: no model has a parameter {key!r}")
        out[key] = value
    return out


def cmd_scenarios(args) -> int:
    from tqdm import tqdm

    from aicon_ros.core import load_model, model_names
    from aicon_ros.coverage import ModelMismatch
    from aicon_ros.experiments import figures
    from aicon_ros.experiments import scenarios as S

    try:
        known = {k for m in model_names() for k in load_model(m).spec.params}
        overrides = parse_overrides(args.set, known)
    except ValueError as exc:
        print(f"aicon-experiment: {exc}", file=sys.stderr)
        return 2
    names = args.names or S.scenario_names()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    preps, mine_of = [], []
    for name in names:  # every scenario and override checked before the first one runs
        try:
            prep = S.prepare(name, model=args.model, allow_mismatch=args.allow_mismatch)
        except ModelMismatch as exc:
            print(f"aicon-experiment: {exc} (pass --allow-mismatch to run it anyway)",
                  file=sys.stderr)
            return 2
        mine = {k: v for k, v in overrides.items() if k in prep.model.spec.params}
        if mine:
            try:
                prep = S.prepare(name, model=prep.model.name,
                                 allow_mismatch=args.allow_mismatch, **mine)
            except ValueError as exc:  # wrong shape or range for this model
                print(f"aicon-experiment: --set for {name} (model {prep.model.name}): {exc}",
                      file=sys.stderr)
                return 2
        preps.append(prep)
        mine_of.append(mine)
    results, scs = [], []
    bar = tqdm(list(zip(names, preps, mine_of)), unit="scenario", file=sys.stderr,
               disable=None)
    print(_header())
    # runners that run little compile quick (mostly with few seeds), the rest optimised
    options = S.quick_for([(p, None, args.seeds) for p in preps])
    with S.prefetch(preps, args.seeds, S.COMPILE_WORKERS, options, biggest_first=True):
        for name, prep, mine in bar:
            bar.set_description(name)
            t = time.perf_counter()
            rec, covs = S.run(prep, args.seeds, compiler_options=options,
                              first_seed=args.first_seed)
            res = S.evaluate(prep, rec, covs, wall_s=time.perf_counter() - t)
            res["overrides"] = mine
            res["records"] = rec
            results.append(res)
            scs.append(prep.scenario)
            tqdm.write(_row(res), file=sys.stdout)
    wall = time.perf_counter() - t0
    figures.suite_grid(results, out / "scenarios.png", scs)
    plain = [{k: v for k, v in r.items() if k != "records"} for r in results]
    (out / "scenarios.json").write_text(json.dumps(plain, indent=1) + "\n")
    (out / "scenarios.md").write_text(markdown(plain, args.seeds, wall, overrides,
                                                   args.first_seed))
    failed = [r["scenario"] for r in plain if not r["passed"]]
    print(f"{len(plain) - len(failed)}/{len(plain)} scenarios meet their criterion "
          f"({wall:.0f} s); wrote {out}/scenarios.json, scenarios.md, scenarios.png")
    if failed:
        print("missed: " + ", ".join(failed))
    return 1 if failed else 0


def worlds_markdown(split, seeds, summary, results, wall_s, verdict):
    """The random-world report: per family the pass share, median task error, median NEES per
    honesty block, confident failures; then every failing world with why."""
    from aicon_ros.experiments.scenarios import HONESTY_BLOCKS

    blocks = [b for b, _, _ in HONESTY_BLOCKS]
    n = len(results)
    passed = sum(r["passed"] for r in results)
    lines = [f"# Drawn worlds: {split} split ({n} worlds x {seeds} seeds, {wall_s:.0f} s)", "",
             f"{passed} of {n} worlds ({100 * passed / max(n, 1):.1f} %) meet their criterion. "
             + verdict, "",
             "NEES: median over the family's worlds of the mean NEES per dimension over each "
             "world's window (seeds and steps); >3σ: mean share of steps beyond the 3-sigma "
             "tail. Judged: d and the target's velocity.", "",
             "| family | worlds | pass | task error (median) [m] | "
             + " | ".join(f"NEES {b}" for b in blocks) + " | >3σ d | >3σ target_vel | "
             "confident failures |",
             "|---|---|---|---|" + "---|" * len(blocks) + "---|---|---|"]
    for row in summary:
        lines.append(
            f"| {row['family']} | {row['worlds']} | {100 * row['share']:.0f} % | "
            f"{row['task_error_median']:.3f} | "
            + " | ".join(f"{row['nees'][b]:.2f}" for b in blocks)
            + f" | {100 * row['outside_3sigma']['d']:.1f} % | "
            f"{100 * row['outside_3sigma']['target_vel']:.1f} % | {row['confident_failures']} |")
    failing = [r for r in results if not r["passed"]]
    if failing:
        lines += ["", "## Worlds that miss", "",
                  "| world | model | task error [m] | criterion [m] | NEES d | why |",
                  "|---|---|---|---|---|---|"]
        for r in failing:
            lines.append(f"| {r['scenario']} | {r['model']} | {r['task_error']:.3f} | "
                         f"{r['criterion']['task_error']:g} | {r['nees']:.2f} | {r['why']} |")
    return "\n".join(lines) + "\n"


def cmd_random(args) -> int:
    from tqdm import tqdm

    from aicon_ros.experiments import worlds as Wd

    out = Path(args.out)
    worlds = Wd.draw(args.split, args.per_family, args.families or None)
    paths = Wd.write(worlds, out / args.split)
    print(f"drew {len(worlds)} worlds ({args.split} split, {args.per_family} per family); "
          f"scenario files under {out / args.split}/")
    if args.write_only:
        return 0
    t0 = time.perf_counter()
    bar = tqdm(total=len(worlds), unit="world", file=sys.stderr, disable=None)

    def progress(done, total):
        bar.n = done
        bar.refresh()

    results = Wd.run(worlds, seeds=args.seeds, progress=progress)
    bar.close()
    wall = time.perf_counter() - t0
    for r, path in zip(results, paths):
        r["file"] = path
    summary = Wd.summarise(results)
    verdict_ok, verdict = Wd.verdict(results, summary)
    (out / f"worlds-{args.split}.json").write_text(
        json.dumps({"split": args.split, "seeds": args.seeds, "wall_s": wall,
                    "summary": summary, "results": results}, indent=1, default=str) + "\n")
    md = worlds_markdown(args.split, args.seeds, summary, results, wall, verdict)
    (out / f"worlds-{args.split}.md").write_text(md)
    for row in summary:
        print(f"{row['family']:<20} {row['passed']:>3}/{row['worlds']:<3} "
              f"task {row['task_error_median']:.3f} m  NEES d {row['nees']['d']:.2f}  "
              f"v {row['nees']['target_vel']:.2f}  confident {row['confident_failures']}")
    print(verdict)
    print(f"wrote {out}/worlds-{args.split}.json and .md ({wall:.0f} s)")
    return 0 if verdict_ok else 1


def _cache(args):
    if args.cache_dir:
        from aicon_ros.jaxsetup import enable_compilation_cache

        enable_compilation_cache(args.cache_dir)


def _print_claims(claims):
    for c in claims:
        print(f"  [{'holds' if c['holds'] else 'FAILS'}] {c['claim']}: {c['evidence']}")


def cmd_compare(args) -> int:
    from aicon_ros.experiments import paper

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    s = paper.part_compare(out, args.trials, args.steps)
    _print_claims(s["claims"])
    print(f"compare: {s['run']['wall_s']:.0f} s, {s['run']['trial_steps_per_s']:,.0f} "
          "trial-steps/s after "
          f"compilation; wrote {out}/compare.json, compare.png")
    return 0


def cmd_landscape(args) -> int:
    from aicon_ros.experiments import paper

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    s = paper.part_landscape(out, args.trials, args.steps)
    _print_claims(s["claims"])
    print(f"landscape: {s['wall_s']:.0f} s; wrote {out}/landscape.json, landscape.png")
    return 0


def cmd_paper(args, argv) -> int:
    from aicon_ros.experiments import paper

    paper.run_paper(argv, out=args.out, doc=args.doc, trials=args.trials, steps=args.steps,
                    all_scenarios=args.all_scenarios, parts=tuple(args.parts),
                    first_seed=args.first_seed, worlds_per_family=args.worlds_per_family)
    return 0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="aicon-experiment", description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="command", required=True)
    s = sub.add_parser("scenarios", help="the scenario suite (every scenario with its model)")
    s.add_argument("names", nargs="*", help="scenario names or files (default: all)")
    s.add_argument("--seeds", type=int, default=20, help="episodes per scenario (default 20)")
    s.add_argument("--first-seed", type=int, default=0,
                   help="first episode seed (default 0; the tests use 0-9: an out-of-sample "
                   "report starts beyond, e.g. --first-seed 100)")
    s.add_argument("--out", default="results/scenarios", help="output directory")
    s.add_argument("--model", default=None,
                   help="run every scenario with this model (must cover it)")
    s.add_argument("--allow-mismatch", action="store_true",
                   help="with --model: run even where the model does not cover the scenario")
    s.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a model parameter in every model that has it (repeatable; "
                   "VALUE a number or a YAML list, e.g. --set leak=0.8 --set gain=[8,8,1.5])")
    s.add_argument("--cache-dir", default="~/.cache/aicon_ros/jax",
                   help='JAX compilation cache ("" = off); a rerun, also with other --set '
                   'values, then skips the compiles')
    for name, out, what in (("compare", "results/compare", "the baseline comparison"),
                            ("landscape", "results/landscape", "the uncertainty landscapes"),
                            ("paper", "docs/results", "A + B + the generalisation suite")):
        c = sub.add_parser(name, help=what)
        c.add_argument("--trials", type=int, default=100, help="trials per case (default 100)")
        c.add_argument("--steps", type=int, default=300,
                       help="steps per trial (default 300; part C: each scenario's own)")
        c.add_argument("--out", default=out, help=f"output directory (default {out})")
        c.add_argument("--cache-dir", default="~/.cache/aicon_ros/jax",
                       help='JAX compilation cache ("" = off)')
        if name == "paper":
            c.add_argument("--doc", default="docs/results.md", help="results document")
            from aicon_ros.experiments.paper import FIRST_SEED, PARTS, WORLDS_PER_FAMILY

            c.add_argument("--all-scenarios", action="store_true",
                           help="part C on every scenario, not only the paper's figure")
            c.add_argument("--parts", nargs="+", choices=PARTS, default=list(PARTS),
                           help="which parts (default all): A compare, B landscape, C "
                           "generalisation, F4 / F6 the paper's Figs. 4 and 6, W drawn worlds")
            c.add_argument("--first-seed", type=int, default=FIRST_SEED,
                           help=f"first episode seed (default {FIRST_SEED}: none the tests or "
                           "the tuning use)")
            c.add_argument("--worlds-per-family", type=int, default=WORLDS_PER_FAMILY,
                           help="W: drawn worlds per family of the evaluation split (default "
                           f"{WORLDS_PER_FAMILY})")
    r = sub.add_parser("random", help="worlds drawn from distributions (tuning/evaluation split)")
    r.add_argument("--split", choices=("tune", "eval"), default="tune",
                   help="which generator seeds: tune (tests and sweeps) or eval (report only)")
    r.add_argument("--per-family", type=int, default=15, help="worlds per family (default 15)")
    r.add_argument("--families", nargs="*", default=[], help="only these families")
    r.add_argument("--seeds", type=int, default=20, help="episodes per world (default 20)")
    r.add_argument("--out", default="results/worlds", help="output directory")
    r.add_argument("--write-only", action="store_true",
                   help="write the scenario files, run nothing")
    r.add_argument("--cache-dir", default="~/.cache/aicon_ros/jax",
                   help='JAX compilation cache ("" = off)')
    argv = sys.argv[1:] if argv is None else list(argv)
    args = p.parse_args(argv)
    if args.command == "random":
        if args.per_family < 1 or args.seeds < 1:
            p.error("--per-family and --seeds must be >= 1")
        from aicon_ros.experiments.worlds import FAMILY_BY_NAME

        unknown = [f for f in args.families if f not in FAMILY_BY_NAME]
        if unknown:
            p.error(f"unknown families {unknown} (known: {', '.join(FAMILY_BY_NAME)})")
        _cache(args)
        return cmd_random(args)
    if args.command != "scenarios":
        if args.trials < 2 or args.steps < 2:
            p.error("--trials and --steps must be >= 2")
        if args.command == "paper" and (args.first_seed < 0 or args.worlds_per_family < 1):
            p.error("--first-seed must be >= 0 and --worlds-per-family >= 1")
        _cache(args)
        if args.command == "compare":
            return cmd_compare(args)
        if args.command == "landscape":
            return cmd_landscape(args)
        return cmd_paper(args, argv)
    if args.seeds < 1 or args.first_seed < 0:
        p.error("--seeds must be >= 1 and --first-seed >= 0")
    if args.allow_mismatch and not args.model:
        p.error("--allow-mismatch only makes sense with --model")
    _cache(args)
    return cmd_scenarios(args)



def console_main(argv=None) -> int:
    """``aicon-experiment``: :func:`main` behind :func:`aicon_ros.errors.guarded` (bad input gives
    one line and exit code 1)."""
    from aicon_ros.errors import guarded

    return guarded("aicon-experiment", main, argv)


if __name__ == "__main__":
    sys.exit(console_main())
