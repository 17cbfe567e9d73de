"""MuJoCo world cost per tick: physics (one control period), offscreen render and colour
detection at several image sizes; then the lock-step episode wall time, ROS-free
(aicon-mujoco-batch's runner) and through the graph (one `aicon-run base --world mujoco`).
Prints the figures and the machine's load; no assertions.

    python benchmarks/bench_mujoco.py [--sizes 160x120 320x240 640x480] [--ticks 100]
                                      [--steps 300] [--no-graph]
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

import numpy as np  # noqa: E402


def load() -> str:
    one, five, _ = os.getloadavg()
    return f"load average {one:.2f} (1 min) {five:.2f} (5 min) on {os.cpu_count()} CPUs"


def per_tick(size, ticks):
    from aicon_ros.detect import detect
    from aicon_ros.mujoco.scene import scene_config
    from aicon_ros.mujoco.world import MujocoWorld
    from sim_node.scenario import load_scenario, resolve_scenario_path

    w, h = size
    world = MujocoWorld(scene_config(load_scenario(resolve_scenario_path("base")), w, h))
    world.reset(0)
    rng = np.random.default_rng(0)
    phys, rend, det = [], [], []
    for k in range(ticks + 5):
        cmd = rng.uniform([-3, -3, -1], [3, 3, 1])
        t0 = time.perf_counter()
        world.step(cmd)
        t1 = time.perf_counter()
        img = world.render()
        t2 = time.perf_counter()
        detect(img)
        t3 = time.perf_counter()
        if k >= 5:  # the first calls warm caches (scipy import, GL buffers)
            phys.append(t1 - t0)
            rend.append(t2 - t1)
            det.append(t3 - t2)
    world.close()
    return [1e3 * float(np.median(x)) for x in (phys, rend, det)], world.substeps


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", nargs="+", default=["160x120", "320x240", "640x480"])
    ap.add_argument("--ticks", type=int, default=100)
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--no-graph", action="store_true")
    args = ap.parse_args()
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

    from aicon_ros.mujoco import import_mujoco

    mujoco = import_mujoco()  # MUJOCO_GL=egl unless set
    print(f"mujoco {mujoco.__version__}, MUJOCO_GL={os.environ.get('MUJOCO_GL')}; {load()}")
    for text in args.sizes:
        size = tuple(int(v) for v in text.split("x"))
        (p, r, d), sub = per_tick(size, args.ticks)
        print(f"per tick at {text} (median of {args.ticks}): physics {p:.2f} ms ({sub} MuJoCo "
              f"steps), render {r:.2f} ms, detection {d:.2f} ms")

    from aicon_ros.jaxsetup import configure_jax, enable_compilation_cache
    from aicon_ros.mujoco.episodes import Episode

    configure_jax(1)
    enable_compilation_cache("~/.cache/aicon_ros/jax")
    ep = Episode("base", None, 320, 240)
    t0 = time.perf_counter()
    run = ep.run(0, args.steps)
    wall = time.perf_counter() - t0
    ep.close()
    tick = ", ".join(f"{k} {v:.2f} ms" for k, v in run["tick_ms"].items())
    print(f"lock-step episode without ROS (aicon-mujoco-batch, base, 320x240, {args.steps} "
          f"steps): {wall:.1f} s ({tick} per tick); {load()}")
    if args.no_graph:
        return
    out = tempfile.mkdtemp(prefix="bench_mujoco_")
    aicon_run = os.path.join(os.path.dirname(sys.executable), "aicon-run")
    t0 = time.perf_counter()
    proc = subprocess.run([aicon_run, "base", "--world", "mujoco", "--steps", str(args.steps),
                           "--no-plot", "--quiet", "--out", f"{out}/run"],
                          capture_output=True, text=True, timeout=1800)
    total = time.perf_counter() - t0
    if proc.returncode != 0:
        print(f"graph episode failed:\n{proc.stdout}{proc.stderr}")
        return
    summary = json.loads(open(f"{out}/run/summary.json").read())
    bag = sum(f.stat().st_size for f in os.scandir(f"{out}/run/bag")) / 2**20
    if "window_nees_d" in summary:
        print(f"graph episode: mean |d - d*| over steps {summary['window'][0]}-"
              f"{summary['window'][1]} {summary['window_task_error']:.3f} m, NEES of d "
              f"{summary['window_nees_d']:.2f}")
    print(f"lock-step episode through the graph (aicon-run base --world mujoco, 320x240, "
          f"{args.steps} steps): {total:.1f} s wall with start-up, {summary['steps']} "
          f"ground-truth sets, complete {summary.get('complete')}; bag {bag:.1f} MiB with "
          f"images; {load()}")


if __name__ == "__main__":
    main()
