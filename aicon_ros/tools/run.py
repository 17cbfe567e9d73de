"""`aicon-run`: run one episode of the graph sim_node <-> aicon_node (+ recorder), then plot it.

    aicon-run [SCENARIO] [--controller NAME] [--model M] [--steps N] [--realtime] [--out DIR]
              [--no-record] [--timeout S] [--ros-args ...]

SCENARIO is a name from config/scenarios/ or a YAML path (default ``base``). Lock-step by
default (the simulator advances when the command for the current step arrives: deterministic,
as fast as the graph allows); ``--realtime`` runs at the scenario's rate. Arguments after
``--ros-args`` go to aicon_node (e.g. ``-p model_params.d_desired:=8.0``). ``--controller``
swaps what computes the command (aicon_node's ``controller`` parameter: ``aicon``, or a baseline
``parallax_only``, ``fixed_strategy``, ``ppo``, ``recurrent_ppo``, which fixes its own model and
needs a velocity-actuated scenario); everything else, the recording included, is the same.

What it starts, in which order, with which arguments and when each counts as up, is the
plan (:mod:`aicon_ros.tools.plan`, free of ROS). The :class:`Supervisor` starts those
processes (``aicon-bag record``, aicon_node, aicon-vision with ``--vision``, sim_node), each in
its own process group, with ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and a ROS_DOMAIN_ID of
their own unless the caller set those variables; it waits for ``episode_end`` (progress bar
on ground-truth steps), stops everything with :func:`aicon_ros.rosutil.stop_process_group`
in the reverse order (the recorder last, so that it flushes everything), and writes into DIR
(default
``results/<scenario>-<model or controller>-<time>/``): ``bag/`` (rosbag2 MCAP), ``run.png`` and
``summary.json`` (both from :mod:`aicon_ros.analysis`, read from the bag, or from what the
runner itself received with ``--no-record``) and the processes' logs. The run.png trajectory
panel draws the scenario file's obstacles, the model's safety margin and the field of view
(:mod:`aicon_ros.analysis.trajectory`); the bag's custom_data names them for aicon-analyze.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import json
import os
import shutil
import sys
import time
from pathlib import Path

from aicon_msgs.msg import AiconStatus, EstimatorBeliefArray
from diagnostic_msgs.msg import DiagnosticStatus
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import UInt64

from aicon_ros.analysis.runs import (
    BELIEFS,
    EPISODE_END,
    EPISODE_STATS,
    GT_ROBOT,
    GT_TARGET,
    STATUS,
    parse_episode_stats,
)
from aicon_ros.errors import summary as error_summary
from aicon_ros.messages import header_ns
from aicon_ros.nodes.params import CONTROLLERS
from aicon_ros.rosargs import parse_ros_args, split_ros_args
from aicon_ros.rosutil import (
    allocate_domain_id,
    clean_stale_shm,
    start_process,
    stop_process_group,
)
from aicon_ros.tools.plan import Plan, Process, make_plan

# ---- what to run: the plan (aicon_ros.tools.plan) --------------------------------------------


def build_parser():
    p = argparse.ArgumentParser(prog="aicon-run", description=__doc__.splitlines()[0])
    p.add_argument("scenario", nargs="?", default="base",
                   help="scenario name (config/scenarios/NAME.yaml) or YAML path")
    p.add_argument("--controller", default="aicon", choices=CONTROLLERS,
                   help="what computes the command in aicon_node: the AICON model (default) or "
                        "one of the paper's baselines")
    p.add_argument("--model", default=None,
                   help="aicon_node model (default: the one covering the scenario's features: "
                        "actuation, field of view, camera, target-velocity sensor, obstacles); "
                        "baselines fix their own")
    p.add_argument("--allow-mismatch", action="store_true",
                   help="run --model even if it does not cover the scenario")
    p.add_argument("--steps", type=int, default=None, help="episode length (default: scenario)")
    p.add_argument("--realtime", action="store_true", help="wall-clock rate instead of lock-step")
    p.add_argument("--out", default=None, help="output directory")
    p.add_argument("--no-record", action="store_true", help="do not record a bag")
    p.add_argument("--no-plot", action="store_true", help="do not write the PNG")
    p.add_argument("--timeout", type=float, default=None,
                   help="give up after this many seconds of wall time (default: generous)")
    p.add_argument("--namespace", default="", help="run the graph under this namespace")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--vision", action="store_true",
                   help="visual measurements through a camera: sim_node's virtual pinhole "
                        "camera -> aicon-vision -> aicon_node (model default: e4_fov, its "
                        "half_fov set to the camera's)")
    p.add_argument("--contributions", action="store_true",
                   help="aicon_node computes each regularity's contribution to the action "
                        "(aicon/status; the plot's last panel); a slower step")
    p.add_argument("--camera-fov", type=float, default=120.0,
                   help="deg, horizontal opening of the virtual camera with --vision, or of "
                        "the MuJoCo camera when the scenario's view is unrestricted "
                        "(default 120)")
    p.add_argument("--world", default="testbed", choices=("testbed", "mujoco"),
                   help="testbed: sim_node (default); mujoco: aicon-mujoco's physics and "
                        "rendered camera -> aicon-detect -> aicon-vision -> aicon_node")
    p.add_argument("--image-size", default="320x240",
                   help="WIDTHxHEIGHT px of the MuJoCo camera (default 320x240)")
    return p


def image_size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ValueError(f"--image-size: WIDTHxHEIGHT, got {text!r}") from None
    return w, h


def plan_from_argv(argv: list[str]) -> tuple[Plan, argparse.Namespace]:
    """The plan of an aicon-run command line (and its parsed options). Raises
    FileNotFoundError / ValueError with a message for the user; exits on bad options."""
    ours, ros = split_ros_args(list(argv))
    args = build_parser().parse_args(ours)
    plan = make_plan(args.scenario, controller=args.controller, model=args.model,
                     allow_mismatch=args.allow_mismatch, steps=args.steps,
                     realtime=args.realtime, out=args.out, record=not args.no_record,
                     timeout=args.timeout, namespace=args.namespace, vision=args.vision,
                     camera_fov=args.camera_fov, contributions=args.contributions,
                     ros=parse_ros_args(ros), world=args.world,
                     image_size=image_size(args.image_size))
    return plan, args


def run_env(base=None):
    """Environment for the children: localhost discovery and an own domain id unless set."""
    env = dict(os.environ if base is None else base)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if "ROS_DOMAIN_ID" not in env:
        env["ROS_DOMAIN_ID"] = str(allocate_domain_id())
    env.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    env.setdefault("PYTHONUNBUFFERED", "1")
    return env


# ---- running it -----------------------------------------------------------------------------


class Supervisor:
    """Starts the plan's processes in order, each in its own process group with its log in
    ``log_dir``, and waits for each to be up; stops them all in the reverse order (sim_node
    first, the recorder last, so that it flushes everything). ``spin`` lets the graph's
    callbacks run while it waits; ``publishers(topic)`` counts a topic's publishers."""

    def __init__(self, env: dict, log_dir: Path, spin, publishers):
        self.env, self.log_dir = env, log_dir
        self.spin, self.publishers = spin, publishers
        self.procs: dict[str, object] = {}  # start order

    def start(self, process: Process) -> None:
        self.procs[process.name] = start_process(process.argv(), self.env,
                                                 self.log_dir / f"{process.name}.log")
        ready = process.ready
        if ready is None:
            return
        if ready.file is not None:
            self.wait(ready.file.exists, ready.timeout, ready.what)
        else:
            self.wait(lambda: sum(self.publishers(t) for t in ready.topics) > 0,
                      ready.timeout, ready.what)

    def wait(self, pred, limit: float, what: str) -> None:
        """Spin until ``pred()``; RuntimeError if a child exits, TimeoutError after ``limit`` s."""
        end = time.monotonic() + limit
        while not pred():
            self.check()
            if time.monotonic() > end:
                raise TimeoutError(f"timed out after {limit:g} s waiting for {what}")
            self.spin()

    def check(self) -> None:
        """RuntimeError (with the end of its log) if a child has exited."""
        for name, proc in self.procs.items():
            if proc.poll() is not None:
                raise RuntimeError(f"{name} exited early (code {proc.returncode}):\n"
                                   f"{self.tail(name)}")

    def tail(self, name: str, n: int = 15) -> str:
        try:
            text = (self.log_dir / f"{name}.log").read_text(errors="replace")
        except OSError:
            return ""
        return "\n".join(text.splitlines()[-n:])

    def stop_all(self) -> None:
        for proc in reversed(list(self.procs.values())):
            stop_process_group(proc)


class EpisodeWatcher(Node):
    """Counts ground-truth steps, sees ``episode_end`` and keeps sim_node's ``episode_stats``;
    with ``keep`` it also keeps the messages :func:`aicon_ros.analysis.runs.build_run` needs
    (runs without a bag)."""

    TYPES = {GT_ROBOT: Odometry, GT_TARGET: Odometry, BELIEFS: EstimatorBeliefArray,
             STATUS: AiconStatus, EPISODE_END: UInt64, EPISODE_STATS: DiagnosticStatus}
    LATCHED = (EPISODE_END, EPISODE_STATS)

    def __init__(self, namespace: str, context, keep: bool):
        super().__init__("aicon_run_watcher", namespace=namespace or "/", context=context)
        self.steps, self.received, self.episode_end, self.keep = 0, 0, False, keep
        self.series = {key: [] for key in (GT_ROBOT, GT_TARGET, BELIEFS, STATUS, EPISODE_STATS)}
        # Reliable, as the graph publishes these: without a bag the summary is computed from
        # what arrives here, and best effort dropped messages on a loaded machine. Whatever
        # is still lost shows as missing sets against episode_stats, never as a shorter run.
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        latched = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        for key, typ in self.TYPES.items():
            self.create_subscription(typ, key, functools.partial(self._on_message, key),
                                     latched if key in self.LATCHED else qos)

    def _on_message(self, key, msg):
        self.received += 1
        if key == EPISODE_END:
            self.episode_end = True
            return
        if key == EPISODE_STATS:  # no header: kept for the summary, with or without a bag
            self.series[key].append((0, msg))
            return
        if key == GT_ROBOT:
            self.steps += 1
        if self.keep:
            self.series[key].append((header_ns(msg), msg))


def supervise(plan: Plan, env: dict, quiet: bool):
    """Start the processes, wait for episode_end, stop them. Returns (exit code, wall time,
    the watcher's series)."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    for key in ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_DOMAIN_ID"):
        os.environ[key] = env[key]  # the watcher joins the same graph
    t_begin = time.monotonic()
    context = rclpy.Context()
    rclpy.init(context=context)
    watcher = EpisodeWatcher(plan.namespace, context, keep=not plan.record)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(watcher)
    procs = Supervisor(env, plan.out, lambda: executor.spin_once(timeout_sec=0.05),
                       watcher.count_publishers)
    bar, rc = None, 0
    try:
        for process in plan.processes:
            procs.start(process)
        if not quiet:
            from tqdm import tqdm

            bar = tqdm(total=plan.steps, unit="step", desc="episode", dynamic_ncols=True)

        def progress():
            if bar is not None:
                bar.update(min(watcher.steps, plan.steps) - bar.n)
            return watcher.episode_end

        procs.wait(progress, plan.timeout - (time.monotonic() - t_begin), "episode_end")
        # episode_end may overtake the last steps' messages: take what is still in flight
        # until 0.2 s pass without any (at most 5 s).
        end = time.monotonic() + 5.0
        while time.monotonic() < end:
            before = watcher.received
            executor.spin_once(timeout_sec=0.2)
            if watcher.received == before:
                break
    except (RuntimeError, TimeoutError) as exc:
        print(f"aicon-run: {exc}", file=sys.stderr)
        rc = 1
    except KeyboardInterrupt:
        print("aicon-run: interrupted", file=sys.stderr)
        rc = 130
    finally:
        if bar is not None:
            bar.close()
        procs.stop_all()
        with contextlib.suppress(Exception):
            executor.shutdown()
            watcher.destroy_node()
        context.try_shutdown()
        with contextlib.suppress(OSError):
            plan.ready_file.unlink()
        clean_stale_shm(time.time() - (time.monotonic() - t_begin) - 5.0)
    return rc, time.monotonic() - t_begin, watcher.series


def episode_run(plan: Plan, series: dict):
    """The episode as an analysis Run: from the bag, else from the watcher's messages.
    sim_node's own count comes from the bag too; the watcher's copy if the bag lacks it."""
    from aicon_ros.analysis.runs import build_run, load_runs

    live_stats = next((st for st in (parse_episode_stats(m) for _, m in
                                     reversed(series.get(EPISODE_STATS, []))) if st), {})
    if plan.record and plan.bag_dir.exists():
        try:
            runs = load_runs(plan.bag_dir, d_star=plan.d_star, namespace=plan.namespace,
                             split_episodes=False)
        except Exception as exc:  # noqa: BLE001 - a damaged bag must not lose the logs
            print(f"aicon-run: reading the bag failed ({exc}); try aicon-bag repair",
                  file=sys.stderr)
            return None
        run = runs[0] if runs else None
        if run is not None and not run.sim_stats:
            run.sim_stats = live_stats
        return run
    return build_run(plan.out.name, plan.d_star, series)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        plan, args = plan_from_argv(argv)
    except Exception as exc:  # noqa: BLE001 - bad scenario, model or arguments: one line
        print(f"aicon-run: error: {error_summary(exc)}", file=sys.stderr)
        return 2
    plan.out.mkdir(parents=True, exist_ok=True)
    if plan.record and plan.bag_dir.exists():
        shutil.rmtree(plan.bag_dir)
    with contextlib.suppress(OSError):
        plan.ready_file.unlink()
    env = run_env()
    what = (f"model {plan.model}" if plan.controller == "aicon"
            else f"controller {plan.controller} (model {plan.model})")
    print(f"aicon-run: scenario {plan.scenario_path.stem} ({plan.scenario.params.static.actuation}"
          f"), {what}, {plan.steps} steps, {plan.mode}; "
          f"ROS_DOMAIN_ID={env['ROS_DOMAIN_ID']}; output {plan.out}")
    rc, wall, series = supervise(plan, env, args.quiet)

    run = episode_run(plan, series)
    summary = run.episode_summary() if run is not None else {"steps": 0, "d_star": plan.d_star}
    if run is not None:
        summary.update(run.window_summary(plan.scenario.criterion["window"]))
    summary.update({"scenario": str(plan.scenario_path), "model": plan.model,
                    "controller": plan.controller, "mode": plan.mode,
                    "wall_s": wall, "ok": rc == 0})
    png = plan.out / "run.png"
    if not args.no_plot and run is not None and run.t_gt.size:
        from aicon_ros.analysis.plots import plot_run, run_scene

        plot_run(run, png, plan.title,
                 run_scene(run, plan.scenario, plan.d_safety, plan.half_fov))
    (plan.out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    err = summary.get("mean_abs_error_last")
    if err is not None:
        print(f"aicon-run: {summary['steps']} ground-truth sets in {wall:.1f} s; mean |d - d*| "
              f"over the last {summary['last_steps']} = {err:.3f} m (d* = {plan.d_star:g} m)")
    if "window_nees_d" in summary:
        a, b = summary["window"]
        print(f"aicon-run: steps {a}-{b}: mean |d - d*| = {summary['window_task_error']:.3f} m, "
              f"NEES of d = {summary['window_nees_d']:.2f}")
    if "sim_steps" not in summary:
        print("aicon-run: no episode_stats from sim_node: completeness unknown", file=sys.stderr)
    elif not summary["complete"]:
        print(f"aicon-run: GAPS: {summary['missing_sets']} of {summary['expected_sets']} "
              f"ground-truth sets sim_node published are missing, {summary['unexpected_sets']} "
              f"unexpected; the figures above cover received sets only", file=sys.stderr)
    if plan.record and plan.bag_dir.exists():
        print(f"aicon-run: bag  {plan.bag_dir}")
    if png.exists():
        print(f"aicon-run: plot {png}")
    print(f"aicon-run: logs and summary in {plan.out}")
    return rc


if __name__ == "__main__":
    sys.exit(main())
