"""The scenario suite, cold: every scenario x 20 seeds with every compile (no compilation cache).

Target (issue 9): the whole suite, 20 seeds, <= 3 min including compiles. Runs
`aicon-experiment scenarios --seeds N --cache-dir ""` in a child process (a fresh JAX, so
nothing is compiled before it starts), prints its table and its last line ("K/N scenarios meet
their criterion (S s)"), the child's wall time from process start, and then the suite's
scenarios.md (the markdown table that `aicon-experiment scenarios` writes).

    python benchmarks/bench_suite.py [--seeds 20] [NAME ...] [--out DIR]

--out keeps the suite's scenarios.json / .md / .png in DIR (default: a temporary directory,
removed). The exit status is the child's failure to run, not a scenario missing its criterion.
"""

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("names", nargs="*", help="scenario names (default: all)")
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--out", default=None, help="keep the suite's outputs here")
    args = ap.parse_args()
    out = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="bench_suite_"))
    cmd = [sys.executable, "-m", "aicon_ros.experiments.cli", "scenarios", *args.names,
           "--seeds", str(args.seeds), "--cache-dir", "", "--out", str(out)]
    env = dict(os.environ, JAX_PLATFORMS=os.environ.get("JAX_PLATFORMS", "cpu"))
    print(f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f}; "
          f"aicon-experiment scenarios --seeds {args.seeds} --cache-dir '' (cold)", flush=True)
    try:
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, cwd=REPO, env=env, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True)
        wall = time.perf_counter() - t0
        sys.stdout.write(proc.stdout)
        md = out / "scenarios.md"
        if proc.returncode not in (0, 1) or not md.exists():  # 1: a scenario missed
            sys.stderr.write(proc.stderr[-4000:])
            print(f"suite: the command failed (exit status {proc.returncode})")
            return 1
        print(f"suite process, start to end: {wall:.0f} s (with imports)   target <= 180 s")
        print("---- scenarios.md ----")
        sys.stdout.write(md.read_text())
        return 0
    finally:
        if not args.out:
            shutil.rmtree(out, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
