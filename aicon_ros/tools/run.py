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

The processes it starts (``aicon-bag record``, aicon_node, sim_node, each in its own process
group) get ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and a ROS_DOMAIN_ID of their own unless
the caller set those variables. Order: the recorder first, subscribed to the graph's full
topic list before any publisher exists (its ready file), then aicon_node (it compiles before it
creates its publishers, so a discovered command publisher means ready), then sim_node. It
waits for ``episode_end`` (progress bar on ground-truth steps), stops everything with
:func:`aicon_ros.rosutil.stop_process_group` (sim_node first, the recorder last so that it
flushes everything), and writes into DIR (default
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
import math
import os
import shutil
import sys
import time
from dataclasses import dataclass, field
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
from aicon_ros.config import find_config
from aicon_ros.messages import COMMANDS, header_ns
from aicon_ros.nodes.params import CONTROLLERS
from aicon_ros.rosutil import (
    allocate_domain_id,
    clean_stale_shm,
    start_process,
    stop_process_group,
)

# ---- what to run ----------------------------------------------------------------------------


def split_ros_args(argv):
    if "--ros-args" in argv:
        i = argv.index("--ros-args")
        return argv[:i], argv[i:]
    return argv, []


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
    p.add_argument("--camera-fov", type=float, default=120.0,
                   help="deg, horizontal opening of the virtual camera with --vision "
                        "(default 120)")
    return p


def run_env(base=None):
    """Environment for the children: localhost discovery and an own domain id unless set."""
    env = dict(os.environ if base is None else base)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if "ROS_DOMAIN_ID" not in env:
        env["ROS_DOMAIN_ID"] = str(allocate_domain_id())
    env.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    env.setdefault("PYTHONUNBUFFERED", "1")
    return env


def resolve_model(sc, model=None, allow_mismatch=False):
    """(model name or path, extra aicon_node params) for scenario `sc`: `model`, which must
    cover the scenario unless `allow_mismatch` (aicon_ros.coverage.ModelMismatch, a
    ValueError naming what is missing), or else the model that covers it. A model with a
    visibility estimate gets the scenario's field of view (half_fov has this one source)."""
    from aicon_ros import coverage
    from aicon_ros.core import load_model, model_names

    if model is None:
        model = coverage.model_for(sc, load_model, model_names())
    m = load_model(model)
    if not allow_mismatch:
        coverage.check_covers(m, sc)
    extra = []
    if "half_fov" in m.spec.params:
        extra = ["-p", f"model_params.half_fov:={coverage.half_fov(sc)!r}"]
    return model, extra


def graph_topics(sc, namespace="", stamped=True):
    """(absolute topic, type) of everything the graph publishes for this scenario."""
    ns = "/" + namespace.strip("/") if namespace.strip("/") else ""
    prm = sc.params
    twist = "geometry_msgs/msg/TwistStamped"
    rel = [(GT_ROBOT, "nav_msgs/msg/Odometry"), (GT_TARGET, "nav_msgs/msg/Odometry"),
           (EPISODE_END, "std_msgs/msg/UInt64"),
           (EPISODE_STATS, "diagnostic_msgs/msg/DiagnosticStatus"),
           (BELIEFS, "aicon_msgs/msg/EstimatorBeliefArray"),
           (STATUS, "aicon_msgs/msg/AiconStatus"),
           # live markers (RViz / Foxglove): aicon_node's estimate, sim_node's ground truth
           ("aicon/markers", "visualization_msgs/msg/MarkerArray"),
           ("ground_truth/markers", "visualization_msgs/msg/MarkerArray")]
    sensors = (("velocity", prm.vel_sensor, twist),
               ("visual_measurements", prm.visual_sensor,
                "aicon_msgs/msg/VisualMeasurementArray"),
               ("camera_measurements", prm.camera_sensor,
                "aicon_msgs/msg/CameraMeasurementArray"),
               ("target/velocity", prm.target_vel_sensor, twist))
    rel += [(topic, typ) for topic, sensor, typ in sensors if bool(sensor.enabled)]
    topic, typ = COMMANDS[prm.static.actuation]
    rel.append((topic, typ if stamped or topic != "cmd_vel" else "geometry_msgs/msg/Twist"))
    topics = [(f"{ns}/{t}", typ) for t, typ in rel]
    topics += [("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray"),
               ("/clock", "rosgraph_msgs/msg/Clock")]
    try:
        import tf2_msgs.msg  # noqa: F401 - sim_node publishes /tf only when it is installed

        topics.append(("/tf", "tf2_msgs/msg/TFMessage"))
    except ImportError:
        pass
    return topics


def executable(name):
    path = Path(sys.executable).parent / name
    return str(path) if path.exists() else shutil.which(name)


@dataclass
class Plan:
    """One run, resolved from the command line."""

    scenario: object  # sim_node.scenario.Scenario
    scenario_path: Path
    model: str  # the AICON model, or the baseline's own (controller != "aicon")
    controller: str
    steps: int
    mode: str
    namespace: str  # "" or "/name"
    out: Path
    record: bool
    timeout: float
    # what the trajectory panel draws beyond the scenario file: E6's margin (None: the model
    # has none), the cone's half angle [rad] (None: unrestricted; the camera's with --vision)
    d_safety: float | None = None
    half_fov: float | None = None
    commands: dict = field(default_factory=dict)  # process name -> command line, start order

    @property
    def d_star(self) -> float:
        return float(self.scenario.desired_distance)

    @property
    def bag_dir(self) -> Path:
        return self.out / "bag"

    @property
    def ready_file(self) -> Path:
        return self.out / ".recorder_ready"

    @property
    def title(self) -> str:
        what = self.model if self.controller == "aicon" else self.controller
        return f"{self.scenario_path.stem} / {what} ({self.mode})"


def make_plan(args, ros_args) -> Plan:
    """Resolve scenario, model and outputs; the command lines of the processes to start.
    Raises FileNotFoundError / ValueError with a message for the user."""
    from sim_node.scenario import load_scenario

    scenario_path = find_config("scenarios", args.scenario).resolve()
    sc = load_scenario(str(scenario_path))
    controller = args.controller
    actuation = sc.params.static.actuation
    vision = bool(getattr(args, "vision", False))
    if controller == "aicon" and vision:
        # the camera restricts the field of view, whatever the scenario's sensor: the model
        # with a visibility estimate, its half_fov the camera's (set below)
        model, model_args = args.model or "e4_fov", []
    elif controller == "aicon":
        model, model_args = resolve_model(sc, args.model, args.allow_mismatch)
    else:
        from aicon_ros.nodes.controllers import controller_model_name

        if args.model:
            raise ValueError(f"--model: the {controller} baseline fixes its own model")
        if actuation != "velocity":
            raise ValueError(f"the {controller} baseline commands velocities; scenario "
                             f"{sc.name!r} has {actuation} actuation")
        model, model_args = controller_model_name(controller), []
    steps = args.steps or sc.episode_steps
    mode = "realtime" if args.realtime else "lockstep"
    name = args.namespace.strip("/")
    stamp = time.strftime("%Y%m%d-%H%M%S")
    tag = Path(model).stem if controller == "aicon" else controller
    out = Path(args.out or f"results/{scenario_path.stem}-{tag}-{stamp}").resolve()
    dt = float(sc.params.dt)
    timeout = args.timeout or (120.0 + steps * (dt * 3 if args.realtime else 0.2))
    plan = Plan(sc, scenario_path, model, controller, steps, mode, f"/{name}" if name else "", out,
                not args.no_record and executable("aicon-bag") is not None, timeout)
    plan.d_safety, plan.half_fov = panel_extras(sc, model, controller, ros_args, args)
    # Under a namespace several graphs may share one domain, and /clock is global: the
    # controller then runs on the wall clock (it is triggered by measurements either way).
    use_sim = "false" if name else "true"
    ns_args = ["-r", f"__ns:={plan.namespace}"] if name else []
    d_star = plan.d_star
    if plan.record:
        # Typed topics: subscribed before any publisher exists, so nothing of the episode is
        # missed. On sim time like the nodes: header-less messages get simulated log times.
        stamped = not any(a.replace(" ", "") in ("stamped:=false", "stamped:=False")
                          for a in ros_args)
        topics = graph_topics(sc, plan.namespace, stamped=stamped)
        if vision:
            topics += [(f"{plan.namespace}/{t}", typ) for t, typ in VISION_TOPICS]
        custom = {"d_star": f"{d_star:g}", "scenario": scenario_path.stem,
                  "scenario_file": str(scenario_path), "model": model,
                  "controller": controller, "steps": steps, "mode": mode,
                  # read back by aicon-analyze's trajectory panel (none: no margin / cone)
                  "d_safety": "none" if plan.d_safety is None else repr(plan.d_safety),
                  "half_fov": "none" if plan.half_fov is None else repr(plan.half_fov)}
        plan.commands["recorder"] = [
            executable("aicon-bag"), "record", *(f"{t}:{typ}" for t, typ in topics),
            "-o", str(plan.bag_dir), "--ready-file", str(plan.ready_file),
            *(a for k, v in custom.items() for a in ("--custom", f"{k}={v}")),
            "--ros-args", "-p", f"use_sim_time:={use_sim}"]
    # A baseline declares no other model (the node rejects one): name only the controller.
    choice = ["-p", f"model:={model}"] if controller == "aicon" else [
        "-p", f"controller:={controller}"]
    plan.commands["aicon_node"] = [
        executable("aicon-node"), "--ros-args", *ns_args, *choice,
        "-p", f"use_sim_time:={use_sim}", "-p", f"model_params.d_desired:={d_star}",
        *model_args, *ros_args[1:]]
    plan.commands["sim_node"] = [
        executable("aicon-sim"), "--ros-args", *ns_args, "-p", f"scenario:={scenario_path}",
        "-p", f"mode:={mode}", "-p", f"episode_steps:={steps}",
        # Step 0 waits for our watcher (and the recorder) to be matched on ground truth: a
        # subscriber discovered late under load would silently miss the first steps.
        "-p", f"start_subscribers:={2 if plan.record else 1}"]
    if vision:
        # sim_node's own visual measurements move aside (recorded for comparison); the
        # controller's come from the camera through aicon-vision
        plan.commands["sim_node"] += [
            "-p", "camera:=true", "-p", f"camera_hfov_deg:={float(args.camera_fov)!r}",
            "-r", f"visual_measurements:={SIM_VISUAL}"]
        # aicon-vision keeps its default pixel_noise (1 px, twice the virtual camera's 0.5 px:
        # with the true 0.5 px the filter is overconfident, |d - d*| 0.9 m instead of 0.14 m).
        # In lock-step nothing hurries: a late box is waited for, not counted as lost.
        plan.commands["vision"] = [
            executable("aicon-vision"), "--ros-args", *ns_args, "-p", "qos_reliability:=reliable",
            "-p", f"use_sim_time:={use_sim}",
            *(["-p", "detection_timeout:=5.0"] if mode == "lockstep" else [])]
        if "half_fov" in load_model_params(model):
            i = plan.commands["aicon_node"].index("--ros-args") + 1
            plan.commands["aicon_node"][i:i] = [
                "-p", f"model_params.half_fov:={math.radians(0.5 * args.camera_fov)!r}"]
    return plan


def panel_extras(sc, model, controller, ros_args, args):
    """(d_safety, half_fov) for the trajectory panel: the AICON model's safety margin (its file,
    or a ``model_params.d_safety:=`` after --ros-args), the field of view the run sees (the
    camera's with --vision, else the scenario's; None when unrestricted)."""
    from aicon_ros.analysis.trajectory import half_fov_of

    d_safety = None
    if controller == "aicon":
        d_safety = load_model_params(model).get("d_safety")
        for a in ros_args:
            key, sep, value = a.replace(" ", "").partition(":=")
            if sep and key == "model_params.d_safety":
                with contextlib.suppress(ValueError):
                    d_safety = float(value)
    if getattr(args, "vision", False):
        half = math.radians(0.5 * float(args.camera_fov))
    else:
        half = half_fov_of(sc)
    return (None if d_safety is None else float(d_safety)), half


SIM_VISUAL = "sim/visual_measurements"
VISION_TOPICS = (("camera/camera_info", "sensor_msgs/msg/CameraInfo"),
                 ("camera/detection", "sensor_msgs/msg/RegionOfInterest"),
                 (SIM_VISUAL, "aicon_msgs/msg/VisualMeasurementArray"))


def load_model_params(model: str) -> dict:
    from aicon_ros.core import load_model

    return dict(load_model(model).spec.params)


# ---- running it -----------------------------------------------------------------------------


class Supervisor:
    """The run's child processes, each in its own process group, with its log in ``log_dir``."""

    def __init__(self, env: dict, log_dir: Path):
        self.env, self.log_dir = env, log_dir
        self.procs: dict[str, object] = {}

    def start(self, name: str, cmd: list[str]) -> None:
        self.procs[name] = start_process(cmd, self.env, self.log_dir / f"{name}.log")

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

    def stop_all(self, order) -> None:
        """Stop the children in ``order`` (names), then any others."""
        names = [n for n in order if n in self.procs]
        for name in names + [n for n in self.procs if n not in names]:
            stop_process_group(self.procs[name])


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
    procs = Supervisor(env, plan.out)
    t_begin = time.monotonic()
    context = rclpy.Context()
    rclpy.init(context=context)
    watcher = EpisodeWatcher(plan.namespace, context, keep=not plan.record)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(watcher)
    bar, rc = None, 0

    def wait(pred, limit, what):
        end = time.monotonic() + limit
        while not pred():
            procs.check()
            if time.monotonic() > end:
                raise TimeoutError(f"timed out after {limit:g} s waiting for {what}")
            executor.spin_once(timeout_sec=0.05)

    try:
        if plan.record:
            procs.start("recorder", plan.commands["recorder"])
            wait(plan.ready_file.exists, 60.0, "the recorder")
        # Controller before sim_node: sim_node publishes step 0 as soon as its publishers
        # exist, and a first command lost to discovery would stall lock-step for good (the
        # controller drops re-sent stamps). Long-lived subscribers are matched in time.
        procs.start("aicon_node", plan.commands["aicon_node"])
        wait(lambda: sum(watcher.count_publishers(f"{plan.namespace}/{topic}")
                         for topic, _ in COMMANDS.values()) > 0, 120.0,
             "aicon_node to compile and come up")
        if "vision" in plan.commands:
            procs.start("vision", plan.commands["vision"])
            wait(lambda: watcher.count_publishers(f"{plan.namespace}/visual_measurements") > 0,
                 60.0, "aicon-vision to come up")
        procs.start("sim_node", plan.commands["sim_node"])
        if not quiet:
            from tqdm import tqdm

            bar = tqdm(total=plan.steps, unit="step", desc="episode", dynamic_ncols=True)

        def progress():
            if bar is not None:
                bar.update(min(watcher.steps, plan.steps) - bar.n)
            return watcher.episode_end

        wait(progress, plan.timeout - (time.monotonic() - t_begin), "episode_end")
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
        # recorder last: it flushes
        procs.stop_all(("sim_node", "vision", "aicon_node", "recorder"))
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
    ours, ros_args = split_ros_args(argv)
    args = build_parser().parse_args(ours)
    try:
        plan = make_plan(args, ros_args)
    except (FileNotFoundError, ValueError) as exc:
        print(f"aicon-run: {exc}", file=sys.stderr)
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
