"""Runs the benchmarks under benchmarks/ and writes docs/benchmarks.md (`make bench`).

Each benchmark script runs alone as before and prints its figures; this runs them one after
the other, each in its own process, reads the headline figures out of what they print (the
patterns in BENCHMARKS below), and writes one table, command | figure | target, with the date,
the machine (CPU model, cores, load) and the versions, followed by every script's full output.
The paper's wall time is read from docs/results.md (`make paper` writes it; not rerun here).

    python benchmarks/report.py [--out docs/benchmarks.md] [--only NAME ...] [--quick]
                                [--logs DIR] [--from-logs DIR]

--only runs only the named scripts (e.g. bench_core; any script under benchmarks/, such as
sweep_hand_baselines, which is a tuning sweep and not part of the default set). --quick runs
each script with small sizes, to try this generator: its figures are not comparable with the
targets, and the page says so. --logs DIR keeps each script's output as DIR/NAME.json;
--from-logs DIR writes the page from such files without running anything.
"""

from __future__ import annotations

import argparse
import datetime
import importlib.metadata as md
import json
import os
import platform
import re
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
HERE = Path(__file__).resolve().parent
TIMEOUT_S = 3600  # per script


def _num(text):
    return float(text.replace(",", ""))


@dataclass
class Row:
    """One headline figure: `pattern` (a regex with named groups, searched in the script's
    output with re.S | re.M) and `figure` (a format string over those groups) give the
    figure; `check` (groups -> bool) says whether it meets `target`."""

    what: str
    pattern: str
    figure: str
    target: str = "–"
    check: object = None

    def read(self, text):
        m = re.search(self.pattern, text, re.S | re.M)
        if not m:
            return None, None
        groups = m.groupdict()
        met = None
        if self.check is not None:
            try:
                met = bool(self.check({k: _num(v) for k, v in groups.items()
                                       if re.fullmatch(r"[\d,.]+", v or "")}))
            except (KeyError, ValueError):
                met = None
        return self.figure.format(**groups), met


@dataclass
class Bench:
    script: str
    args: list = field(default_factory=list)
    quick: list = field(default_factory=list)
    rows: list = field(default_factory=list)

    @property
    def name(self):
        return Path(self.script).stem


def _f(name):
    return rf"(?P<{name}>\d(?:[\d,]*\d)?(?:\.\d+)?)"


def _runner_row(scenario):
    return Row(f"the suite's batched runner, `{scenario}`: run / compile / trace",
               rf"^{scenario}\s+\S+\s+{_f('tr')}s\s+{_f('c')}s\s+{_f('r')}s\s+{_f('ts')}",
               "{r} s / {c} s / {tr} s ({ts} trial-steps/s)")


BENCHMARKS = [
    Bench("bench_core.py", ["--xla-threads", "1"],
          ["--calls", "200", "--trials", "10", "--steps", "50", "--repeats", "1"],
          [Row("core: one control step as aicon_node calls it (base model, one XLA thread)",
               rf"step as aicon_node calls it .*?median {_f('m')} us, p10 {_f('p10')}",
               "median {m} µs (p10 {p10} µs)", "median ≤ 200 µs (issue 3)",
               lambda g: g["m"] <= 200),
           Row("core: the same call after 10 / 50 ms idle",
               rf"after idle \(median of 100\): {_f('a')} us after 10 ms, {_f('b')} us after 50 ms",
               "{a} / {b} µs"),
           Row("core: the step with dicts in and out",
               rf"step \(jitted, dict in/out\): median {_f('m')} us", "median {m} µs"),
           Row("core: first compile of the step",
               rf"first compile of step: {_f('s')} s", "{s} s", "≤ 5 s (issue 3)",
               lambda g: g["s"] <= 5),
           Row("core: XLA kernels of the step",
               rf"XLA kernels of the step: {_f('n')} fusions", "{n} fusions"),
           Row("core: trials × steps batched (vmap + scan), after compile",
               rf"batched core {_f('t')} trials x {_f('n')} steps \(vmap\+scan\): median "
               rf"{_f('m')} s.*?compile {_f('c')} s", "{t} × {n}: median {m} s (compile {c} s)",
               "≤ 1 s for 100 × 300 (issue 3)", lambda g: g["m"] <= 1),
           Row("core + world closed loop in one scan",
               rf"closed loop core\+world {_f('t')} x {_f('n')}: median {_f('m')} s .*?"
               r"= (?P<e>\S+) m", "{t} × {n}: {m} s; mean |d − d*| over steps 100–300 {e} m"),
           Row("core: peak memory of the process",
               rf"peak memory \(max RSS of this process\): {_f('m')} MiB", "{m} MiB RSS")]),
    Bench("bench_world.py", [], ["--worlds", "10", "--steps", "50", "--repeats", "2"],
          [Row("world: one jitted step from Python / params closed over (as sim_node) / in "
               "lax.scan",
               rf"called from Python: {_f('a')} us/step.*?as sim_node does\): {_f('b')} us/step"
               rf".*?in lax.scan: {_f('c')} us/step", "{a} / {b} / {c} µs"),
           Row("world: worlds batched in lax.scan",
               rf"batched {_f('w')} worlds x {_f('n')} steps in lax.scan: {_f('r')} world-steps/s",
               "{w} worlds: {r} world-steps/s")]),
    Bench("bench_runners.py", [], ["base", "--trials", "5", "--repeats", "1"],
          [_runner_row("base"), _runner_row("e1_accel"), _runner_row("e6_obstacles")]),
    Bench("bench_graph.py", [], ["--seconds", "3"],
          [Row("graph: lock-step 300-step episode through DDS (first step → episode_end)",
               rf"lock-step episode: {_f('n')} ground-truth steps, {_f('s')} s", "{s} s",
               "≤ 1.5 s (issue 5)", lambda g: g["s"] <= 1.5),
           Row("graph: 20 Hz, measurement stamp → command published, in the node (median / p99)",
               rf"trigger=measurements: in the node .*?stamp->publish median {_f('m')} ms, p99 "
               rf"{_f('p')} ms", "{m} / {p} ms", "median ≤ 2 ms, p99 ≤ 10 ms (issue 5)",
               lambda g: g["m"] <= 2 and g["p"] <= 10),
           Row("graph: 20 Hz, receive of the completing message → publish, in the node",
               rf"trigger=measurements: in the node .*?receive->publish median {_f('m')} ms, "
               rf"p99 {_f('p')} ms", "{m} / {p} ms"),
           Row("graph: 20 Hz, stamp → command received by a subscriber (median / p99)",
               rf"trigger=measurements: \d+/\d+ commands; latency stamp->command received median "
               rf"{_f('m')} ms, p99 {_f('p')} ms.*?core step median {_f('st')} ms",
               "{m} / {p} ms (the core step in the node {st} ms)",
               "median ≤ 1.5 ms, p99 ≤ 3 ms (issue 35)",
               lambda g: g["m"] <= 1.5 and g["p"] <= 3),
           Row("graph: odometry 50 Hz + camera 30 Hz unaligned, trigger=visual: camera stamp → "
               "command received (median / p99)",
               rf"unsynchronised sensors .*?camera stamp->command received median {_f('m')} ms, "
               rf"p99 {_f('p')} ms", "{m} / {p} ms", "median ≤ 5 ms, p99 ≤ 10 ms (issue 35)",
               lambda g: g["m"] <= 5 and g["p"] <= 10),
           Row("graph: cold start to first command, empty compilation cache (seeded at install)",
               rf"cold start \(empty[^)]*\): process start -> first command {_f('s')} s", "{s} s",
               "≤ 5 s (issue 11)", lambda g: g["s"] <= 5),
           Row("graph: cold start to first command, warm compilation cache",
               rf"cold start \(warm[^)]*\): process start -> first command {_f('s')} s", "{s} s")]),
    Bench("bench_node_tick.py", [], ["--ticks", "60"],
          [Row("node: one tick in-process every 50 ms: first callback / completing callback → "
               "command (the step) / whole tick",
               rf"first message's callback: median {_f('a')} ms.*?command published: median "
               rf"{_f('b')} ms.*?runtime.control\): median {_f('c')} ms.*?whole tick[^:]*: "
               rf"median {_f('d')} ms", "{a} / {b} ({c}) / {d} ms")]),
    Bench("bench_bag.py", [], ["--rates", "1000", "2000", "--seconds", "1", "--bags", "5"],
          [Row("bags: recorder, lossless throughput on the graph's topic mix",
               rf"highest rate without loss \(and none below\): {_f('s')} steps/s = {_f('m')} "
               rf"msgs/s, {_f('b')} MB/s", "{m} msg/s, {b} MB/s"),
           Row("bags: the lock-step graph's own rate (one real `aicon-run base`)",
               rf"^graph: aicon-run.*?-> {_f('g')} msgs/s", "{g} msg/s"),
           Row("bags: recorder ÷ graph",
               rf"recorder lossless msgs/s / graph msgs/s = .*? = {_f('r')}x", "{r}×",
               "≥ 10× (issue 6)", lambda g: g["r"] >= 10),
           Row("bags: `aicon-analyze` over many 300-step bags",
               rf"analysis: {_f('n')} bags x 300 steps .*?: {_f('t')} s \({_f('p')} ms per bag",
               "{n} bags: {t} s ({p} ms per bag)"),
           Row("bags: rosbags MCAP writer", rf"writer: {_f('u')} us/msg", "{u} µs/msg")]),
    Bench("bench_baselines.py", [], ["--trials", "5", "--steps", "110", "--calls", "50",
                                     "--repeats", "1", "--rollouts", "1"],
          [Row("baselines: `JaxVecEnv`, 32 worlds per jitted call",
               rf"JaxVecEnv, 32 worlds per jitted call: {_f('r')} env steps/s", "{r} env steps/s"),
           Row("baselines: training throughput PPO / RecurrentPPO (short run after warm-up)",
               rf"^ppo: training {_f('a')} env steps/s.*?^recurrent_ppo: training {_f('b')} env",
               "{a} / {b} env steps/s"),
           Row("baselines: wall time of the shipped trainings (their logs, compile included)",
               rf"^ppo: .*?shipped run's log: [\d,]+ steps in {_f('a')} s.*?^recurrent_ppo: .*?"
               rf"shipped run's log: [\d,]+ steps in {_f('b')} s",
               "PPO {a} s / RecurrentPPO {b} s", "≤ 15–20 min",
               lambda g: g["a"] <= 1200 and g["b"] <= 1200),
           Row("baselines: one jitted step Parallax-Only / Fixed-Strategy / PPO / RecurrentPPO "
               "(AICON); torch `predict` PPO / RecurrentPPO",
               rf"^\s+aicon\s+{_f('a')} us.*?^\s+parallax_only\s+{_f('p')} us.*?"
               rf"^\s+fixed_strategy\s+{_f('f')} us.*?^\s+ppo\s+{_f('o')} us\s+\(torch/SB3 "
               rf"predict: {_f('ot')} us\).*?^\s+recurrent_ppo\s+{_f('r')} us\s+\(torch/SB3 "
               rf"predict: {_f('rt')} us\)", "{p} / {f} / {o} / {r} µs ({a} µs); {ot} / {rt} µs"),
           Row("baselines: batched with the world, Parallax-Only / Fixed-Strategy / PPO / "
               "RecurrentPPO (AICON)",
               rf"^(?P<hdr>\d+ trials x \d+ steps) batched.*?^\s+aicon\s+{_f('a')} s.*?"
               rf"^\s+parallax_only\s+{_f('p')} s.*?^\s+fixed_strategy\s+{_f('f')} s.*?"
               rf"^\s+ppo\s+{_f('o')} s.*?^\s+recurrent_ppo\s+{_f('r')} s",
               "{hdr}: {p} / {f} / {o} / {r} s ({a} s)"),
           Row("baselines: task error stationary / moving target (mean |d − d*| over steps "
               "100–300, the files' 20 m start)",
               r"^\s+aicon\s+[\d.]+ s .*?stationary (?P<a1>\S+) m \(\S+\)\s+moving (?P<a2>\S+) m.*?"
               r"^\s+parallax_only\s.*?stationary (?P<p1>\S+) m \(\S+\)\s+moving (?P<p2>\S+) m.*?"
               r"^\s+fixed_strategy\s.*?stationary (?P<f1>\S+) m \(\S+\)\s+moving (?P<f2>\S+) m.*?"
               r"^\s+ppo\s.*?stationary (?P<o1>\S+) m \(\S+\)\s+moving (?P<o2>\S+) m.*?"
               r"^\s+recurrent_ppo\s.*?stationary (?P<r1>\S+) m \(\S+\)\s+moving (?P<r2>\S+) m",
               "AICON {a1} / {a2} m, Parallax-Only {p1} / {p2}, Fixed-Strategy {f1} / {f2}, "
               "PPO {o1} / {o2}, RecurrentPPO {r1} / {r2}")]),
    Bench("bench_suite.py", [], ["base", "e1_accel_no_vel", "--seeds", "2"],
          [Row("scenario suite, every scenario × 20 seeds, every compile (cold)",
               rf"^{_f('k')}/{_f('n')} scenarios meet their criterion \({_f('s')} s\)",
               "{s} s; {k} of {n} scenarios meet their criterion", "≤ 180 s (issue 9)",
               lambda g: g["s"] <= 180)]),
    Bench("bench_mujoco.py", [], ["--sizes", "160x120", "--ticks", "20", "--steps", "40"],
          [Row("MuJoCo world per tick at 320×240: physics (one control period) / render / "
               "colour detection (medians)",
               rf"per tick at 320x240 .*?physics {_f('p')} ms .*?render {_f('r')} ms, "
               rf"detection {_f('d')} ms", "{p} / {r} / {d} ms"),
           Row("MuJoCo lock-step 300-step episode, without ROS / through the graph (start-up "
               "included), 320×240",
               rf"without ROS .*?: {_f('a')} s .*?through the graph .*?: {_f('b')} s wall",
               "{a} s / {b} s")]),
]

PAPER_ROWS = [
    Row("paper: the whole of `make paper`, cold (A, B, C)",
        rf"^- wall time: {_f('s')} s in all.*?A compare {_f('a')} s, B landscape {_f('b')} s, "
        rf"C generalisation {_f('c')} s", "{s} s (A {a}, B {b}, C {c})", "≤ 5 min (issue 14)",
        lambda g: g["s"] <= 300),
    Row("paper: batched runner of part A after compilation, all five methods / AICON alone",
        rf"^- batched runner \(part A.*?: {_f('a')} trial-steps/s after compilation, all five "
        rf"methods; AICON alone {_f('b')}", "{a} / {b} trial-steps/s"),
]


def machine():
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    mem = ""
    try:
        kib = int(re.search(r"MemTotal:\s+(\d+)", Path("/proc/meminfo").read_text())[1])
        mem = f", {kib / 2**20:.0f} GiB memory"
    except (OSError, TypeError):
        pass
    n_aff = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return (f"{cpu}, {os.cpu_count()} CPUs ({n_aff} usable by this process){mem}, "
            f"{platform.system()} {platform.release()}")


def versions():
    out = [f"python {platform.python_version()}"]
    for dist in ("jax", "jaxlib", "numpy", "rosbags", "torch", "stable_baselines3"):
        try:
            out.append(f"{dist} {md.version(dist)}")
        except md.PackageNotFoundError:
            pass
    try:
        rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=REPO, text=True,
                             capture_output=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                               cwd=REPO, text=True, capture_output=True).stdout.strip()
        out.append(f"git {rev}{'-dirty' if dirty else ''}")
    except (OSError, subprocess.CalledProcessError):
        pass
    return ", ".join(out)


def load():
    return ", ".join(f"{x:.2f}" for x in os.getloadavg())


def run_one(bench, quick):
    args = bench.quick if quick else bench.args
    cmd = [sys.executable, str(HERE / bench.script), *args]
    print(f"== {bench.script} {' '.join(args)}", flush=True)
    started = f"{datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC"
    t0 = time.perf_counter()
    try:
        proc = subprocess.run(cmd, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True, timeout=TIMEOUT_S)
        rc, out, err = proc.returncode, proc.stdout, proc.stderr
    except subprocess.TimeoutExpired as exc:
        rc = "timeout"
        out = exc.stdout.decode() if isinstance(exc.stdout, bytes) else (exc.stdout or "")
        err = f"stopped after {TIMEOUT_S} s"
    wall = time.perf_counter() - t0
    sys.stdout.write(out)
    if rc != 0:
        sys.stdout.write(err[-3000:])
    return {"script": bench.script, "args": args, "rc": rc, "wall_s": wall, "stdout": out,
            "stderr_tail": err[-3000:], "load_after": load(), "started": started}


def command_of(rec):
    return "`" + " ".join(["python", f"benchmarks/{rec['script']}", *rec["args"]]) + "`"


def cell(text):
    return text.replace("|", "\\|")


MARKDOWN_MARK = "---- scenarios.md ----\n"  # bench_suite prints the suite's markdown after it
MISSING = []  # (script, row) whose figure the script did not print


def table_rows(bench, rec, quick):
    rows = []
    for i, row in enumerate(bench.rows):
        fig, met = row.read(rec["stdout"])
        if fig is None:
            MISSING.append((rec["script"], row.what))
            fig = ("not printed (see the output below)" if rec["rc"] == 0
                   else f"failed ({rec['rc']})")
        target = row.target
        if row.target != "–":
            target += "" if met is None else (": met" if met else ": **missed**")
            if quick:
                target = row.target + " (quick run: not comparable)"
        command = command_of(rec) if i == 0 else ""  # the script's command on its first row
        rows.append(f"| {command} | {cell(row.what)}: {cell(fig)} | {cell(target)} |")
    return rows


def paper_rows():
    doc = REPO / "docs" / "results.md"
    if not doc.exists():
        return []
    text = doc.read_text()
    date = re.search(r"^- date: (.*?);", text, re.M)
    made = f"`make paper` (docs/results.md of {date[1] if date else 'unknown date'})"
    rows = []
    for row in PAPER_ROWS:
        fig, met = row.read(text)
        if fig is None:
            continue
        target = row.target + ("" if met is None or row.target == "–"
                               else (": met" if met else ": **missed**"))
        rows.append(f"| {'' if rows else made} | {cell(row.what)}: {cell(fig)} | {cell(target)} |")
    return rows


def write_page(records, out, started, wall, quick, load_start, where):
    by_script = {b.script: b for b in BENCHMARKS}
    lines = [
        "# Benchmarks",
        "",
        "Generated by `make bench` (`python benchmarks/report.py`); do not edit by hand, rerun it.",
        "Each script under `benchmarks/` also runs alone and prints more than its headline row;",
        "its whole output is below the table. The machine's speed changes with its load and from",
        "hour to hour: compare figures only within one page.",
        "",
        f"- date: {started:%Y-%m-%d %H:%M} UTC; {wall / 60:.0f} min for the whole page",
        f"- machine: {where['machine']}",
        f"- load average (1, 5, 15 min): {load_start} at the start, {where['load_end']} at the end",
        f"- versions: {where['versions']}",
    ]
    if quick:
        lines.append("- **quick run** (`--quick`): small sizes, to try the generator; the figures "
                     "are not comparable with the targets")
    lines += ["", "| command | figure | target |", "|---|---|---|"]
    for rec in records:
        bench = by_script.get(rec["script"])
        if bench is not None:
            lines += table_rows(bench, rec, quick)
    lines += paper_rows()
    lines += ["", "Not run here: `benchmarks/sweep_hand_baselines.py` (the sweep that chose the",
              "hand baselines' gains, not a benchmark: `python benchmarks/report.py --only",
              "sweep_hand_baselines` runs it).", "", "## Output of each script", ""]
    for rec in records:
        status = "" if rec["rc"] == 0 else f", exit status {rec['rc']}"
        text, sep, markdown = rec["stdout"].partition(MARKDOWN_MARK)
        when = f"{rec['started']}, " if rec.get("started") else ""
        lines += [f"<details><summary>{command_of(rec).strip('`')} ({when}{rec['wall_s']:.0f} s"
                  f"{status}; load average after it {rec['load_after']})</summary>", "", "```text",
                  text.rstrip()]
        if rec["rc"] != 0:
            lines += ["---- stderr (end) ----", rec["stderr_tail"].rstrip()]
        lines += ["```", ""]
        if sep:  # a script's own markdown (bench_suite: the suite's table), as markdown
            lines += [re.sub(r"^#+ ", "#### ", markdown.strip(), flags=re.M), ""]
        lines += ["</details>", ""]
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n".join(lines).rstrip() + "\n")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(REPO / "docs" / "benchmarks.md"))
    ap.add_argument("--only", nargs="+", default=None, metavar="NAME",
                    help="only these scripts (file names under benchmarks/, .py optional)")
    ap.add_argument("--quick", action="store_true", help="small sizes (to try the generator)")
    ap.add_argument("--logs", default=None, help="keep each script's output as DIR/NAME.json")
    ap.add_argument("--from-logs", default=None, help="write the page from DIR/*.json")
    args = ap.parse_args()

    benches = list(BENCHMARKS)
    if args.only:
        known = {b.name: b for b in BENCHMARKS}
        benches = []
        for name in args.only:
            stem = Path(name).stem
            if not (HERE / f"{stem}.py").exists() or stem == "report":
                ap.error(f"no benchmark script benchmarks/{stem}.py")
            benches.append(known.get(stem, Bench(f"{stem}.py")))

    started = datetime.datetime.now(datetime.timezone.utc)
    load_start = load()
    where = {"machine": machine(), "versions": versions()}  # what is measured: now, not at the end
    t0 = time.perf_counter()
    records = []
    if args.from_logs:
        meta = Path(args.from_logs) / "page.json"
        if meta.exists():
            m = json.loads(meta.read_text())
            started = datetime.datetime.fromisoformat(m["started"])
            load_start, args.quick = m["load_start"], m["quick"]
            where.update({k: m[k] for k in ("machine", "versions", "load_end") if k in m})
        for bench in benches:
            f = Path(args.from_logs) / f"{bench.name}.json"
            if f.exists():
                records.append(json.loads(f.read_text()))
        wall = sum(r["wall_s"] for r in records)
    else:
        logs = Path(args.logs) if args.logs else None
        if logs:
            logs.mkdir(parents=True, exist_ok=True)
        for bench in benches:
            rec = run_one(bench, args.quick)
            records.append(rec)
            if logs:
                (logs / f"{bench.name}.json").write_text(json.dumps(rec, indent=1))
        wall = time.perf_counter() - t0
        where["load_end"] = load()
        if logs:
            (logs / "page.json").write_text(json.dumps(
                {"started": started.isoformat(), "load_start": load_start, "quick": args.quick,
                 **where}))
    out = Path(args.out)
    where.setdefault("load_end", load())
    write_page(records, out, started, wall, args.quick, load_start, where)
    print(f"wrote {out} ({len(records)} scripts, {wall / 60:.0f} min)")
    for script, what in MISSING:  # a script's print changed, or it failed: say so
        print(f"report: {script} printed no figure for {what!r}", file=sys.stderr)
    failed = [r["script"] for r in records if r["rc"] != 0]
    if failed:
        print(f"report: failed: {', '.join(failed)}", file=sys.stderr)
    return 1 if failed or (MISSING and not args.quick) else 0


if __name__ == "__main__":
    sys.exit(main())
