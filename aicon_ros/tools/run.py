"""`aicon-run`: run one episode of the graph sim_node <-> aicon_node (+ recorder), then plot it.

    aicon-run [SCENARIO] [--model M] [--steps N] [--realtime] [--out DIR] [--no-record]
              [--timeout S] [--ros-args ...]

SCENARIO is a name from config/scenarios/ or a YAML path (default ``base``). Lock-step by
default (the simulator advances when the command for the current step arrives: deterministic,
as fast as the graph allows); ``--realtime`` runs at the scenario's rate. Arguments after
``--ros-args`` go to aicon_node (e.g. ``-p model_params.d_desired:=8.0``).

The processes it starts (``aicon-bag record``, aicon_node, sim_node, each in its own process
group) get ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and a ROS_DOMAIN_ID of their own unless
the caller set those variables. Order: the recorder first, subscribed to the graph's full
topic list before any publisher exists (its ready file), then aicon_node (it compiles before it
creates its publishers, so a discovered ``cmd_vel`` publisher means ready), then sim_node. It
waits for ``episode_end`` (progress bar on
ground-truth steps), stops everything with SIGINT (then SIGTERM, SIGKILL), and writes into DIR
(default ``results/<scenario>-<model>-<time>/``): ``bag/`` (rosbag2 MCAP), ``run.png``
(trajectory, distance true vs estimated +- sigma, sigma_d, actions), ``summary.json`` and the
processes' logs.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


# ---- arguments and environment --------------------------------------------------------------

def split_ros_args(argv):
    if "--ros-args" in argv:
        i = argv.index("--ros-args")
        return argv[:i], argv[i:]
    return argv, []


def build_parser():
    p = argparse.ArgumentParser(prog="aicon-run", description=__doc__.splitlines()[0])
    p.add_argument("scenario", nargs="?", default="base",
                   help="scenario name (config/scenarios/NAME.yaml) or YAML path")
    p.add_argument("--model", default=None,
                   help="aicon_node model (default: from the scenario's actuation: base)")
    p.add_argument("--steps", type=int, default=None, help="episode length (default: scenario)")
    p.add_argument("--realtime", action="store_true", help="wall-clock rate instead of lock-step")
    p.add_argument("--out", default=None, help="output directory")
    p.add_argument("--no-record", action="store_true", help="do not record a bag")
    p.add_argument("--no-plot", action="store_true", help="do not write the PNG")
    p.add_argument("--timeout", type=float, default=None,
                   help="give up after this many seconds of wall time (default: generous)")
    p.add_argument("--namespace", default="", help="run the graph under this namespace")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    return p


def run_env(base=None):
    """Environment for the children: localhost discovery and an own domain id unless set."""
    from aicon_ros.rosutil import allocate_domain_id

    env = dict(os.environ if base is None else base)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if "ROS_DOMAIN_ID" not in env:
        env["ROS_DOMAIN_ID"] = str(allocate_domain_id())
    env.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    env.setdefault("PYTHONUNBUFFERED", "1")
    return env


def find_scenario(name):
    from aicon_ros.config import find_config

    return find_config("scenarios", name).resolve()


def model_for_scenario(scenario: str, actuation: str) -> str:
    """The model named like the scenario (e4_fov, e1_accel_no_vel, ...) if config/models has
    one, else the default model of the scenario's actuation."""
    from aicon_ros.config import config_names

    return scenario if scenario in config_names("models") else model_for_actuation(actuation)


def model_for_actuation(actuation: str) -> str:
    """Default model of a scenario's actuation: base, or the first E1/E2 model in config."""
    if actuation == "velocity":
        return "base"
    from aicon_ros.config import config_names

    keys = {"acceleration": ("e1", "accel"), "diffdrive": ("e2", "diff")}[actuation]
    for name in config_names("models"):
        if any(k in name for k in keys):
            return name
    raise FileNotFoundError(f"no model for {actuation} actuation in config/models; pass --model")


def graph_topics(sc, namespace="", stamped=True):
    """(absolute topic, type) of everything the graph publishes for this scenario."""
    ns = "/" + namespace.strip("/") if namespace.strip("/") else ""
    prm = sc.params
    actuation = prm.static.actuation
    twist = "geometry_msgs/msg/TwistStamped"
    rel = [("ground_truth/robot", "nav_msgs/msg/Odometry"),
           ("ground_truth/target", "nav_msgs/msg/Odometry"),
           ("episode_end", "std_msgs/msg/UInt64"),
           ("aicon/beliefs", "aicon_msgs/msg/EstimatorBeliefArray"),
           ("aicon/status", "aicon_msgs/msg/AiconStatus")]
    if bool(prm.vel_sensor.enabled):
        rel.append(("velocity", twist))
    if bool(prm.visual_sensor.enabled):
        rel.append(("visual_measurements", "aicon_msgs/msg/VisualMeasurementArray"))
    if bool(prm.camera_sensor.enabled):
        rel.append(("camera_measurements", "aicon_msgs/msg/CameraMeasurementArray"))
    if bool(prm.target_vel_sensor.enabled):
        rel.append(("target/velocity", twist))
    rel.append({"velocity": ("cmd_vel", twist if stamped else "geometry_msgs/msg/Twist"),
                "diffdrive": ("wheel_cmd", "aicon_msgs/msg/WheelCommandStamped"),
                "acceleration": ("cmd_accel", "geometry_msgs/msg/AccelStamped")}[actuation])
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


# ---- processes ------------------------------------------------------------------------------

@dataclass
class Child:
    name: str
    proc: subprocess.Popen
    log_path: Path

    def alive(self):
        return self.proc.poll() is None

    def tail(self, n=15):
        try:
            return "\n".join(self.log_path.read_text(errors="replace").splitlines()[-n:])
        except OSError:
            return ""


def start(name, cmd, env, log_dir):
    log_path = log_dir / f"{name}.log"
    log = open(log_path, "w")
    proc = subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT,
                            stdin=subprocess.DEVNULL, start_new_session=True)
    log.close()
    return Child(name, proc, log_path)


def stop(child, grace=5.0):
    """SIGINT (clean ROS shutdown), SIGTERM, SIGKILL to the child's process group."""
    for sig, wait in ((signal.SIGINT, grace), (signal.SIGTERM, 3.0), (signal.SIGKILL, 3.0)):
        if child.proc.poll() is not None:
            break
        with contextlib.suppress(ProcessLookupError):
            os.killpg(child.proc.pid, sig)
        with contextlib.suppress(subprocess.TimeoutExpired):
            child.proc.wait(timeout=wait)
    with contextlib.suppress(ProcessLookupError):
        os.killpg(child.proc.pid, signal.SIGKILL)
    return child.proc.returncode


# ---- what the runner watches ------------------------------------------------------------------

@dataclass
class Collected:
    """Time series the runner records itself (plot without a bag, progress)."""

    gt_t: list = field(default_factory=list)
    robot_xy: list = field(default_factory=list)
    target_xy: list = field(default_factory=list)
    target_t: list = field(default_factory=list)
    est_t: list = field(default_factory=list)
    d_hat: list = field(default_factory=list)
    sigma_d: list = field(default_factory=list)
    act_t: list = field(default_factory=list)
    action: list = field(default_factory=list)
    action_labels: list = field(default_factory=list)
    episode_end: bool = False


def stamp_s(stamp):
    from aicon_ros.messages import stamp_ns

    return stamp_ns(stamp) * 1e-9


def _add_belief(data: Collected, msg):
    from aicon_ros.messages import belief_entry

    entry = belief_entry(msg, "target", "d")
    if entry is not None:
        data.est_t.append(stamp_s(msg.header.stamp))
        data.d_hat.append(entry[0])
        data.sigma_d.append(entry[1])


def make_watcher(data: Collected, namespace: str, context=None):
    """A small rclpy node subscribing to ground truth, beliefs, status and episode_end."""
    from aicon_msgs.msg import AiconStatus, EstimatorBeliefArray
    from nav_msgs.msg import Odometry
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import UInt64

    # Best effort matches any publisher; over loopback nothing of interest gets lost.
    qos = QoSProfile(depth=500, reliability=ReliabilityPolicy.BEST_EFFORT)
    ns = namespace.rstrip("/")
    node = Node("aicon_run_watcher", namespace=ns or "/", context=context)

    def on_robot(msg):
        data.gt_t.append(stamp_s(msg.header.stamp))
        p = msg.pose.pose.position
        data.robot_xy.append((p.x, p.y))

    def on_target(msg):
        data.target_t.append(stamp_s(msg.header.stamp))
        p = msg.pose.pose.position
        data.target_xy.append((p.x, p.y))

    def on_beliefs(msg):
        _add_belief(data, msg)

    def on_status(msg):
        data.act_t.append(stamp_s(msg.header.stamp))
        data.action.append(list(msg.action))
        data.action_labels = list(msg.action_labels)

    def on_end(_msg):
        data.episode_end = True

    node.create_subscription(Odometry, "ground_truth/robot", on_robot, qos)
    node.create_subscription(Odometry, "ground_truth/target", on_target, qos)
    node.create_subscription(EstimatorBeliefArray, "aicon/beliefs", on_beliefs, qos)
    node.create_subscription(AiconStatus, "aicon/status", on_status, qos)
    node.create_subscription(UInt64, "episode_end", on_end, qos)
    return node


# ---- plotting and summary -------------------------------------------------------------------

def summarize(data: Collected, d_star: float, last: int = 100):
    import numpy as np

    out = {"steps": len(data.gt_t), "d_star": d_star}
    n = min(len(data.robot_xy), len(data.target_xy))
    if n:
        r = np.asarray(data.robot_xy[:n])
        t = np.asarray(data.target_xy[:n])
        d = np.linalg.norm(t - r, axis=1)
        out["mean_abs_error_last"] = float(np.mean(np.abs(d[-last:] - d_star)))
        out["last_steps"] = int(min(last, n))
        out["final_distance"] = float(d[-1])
    return out


def plot(data: Collected, d_star: float, path: Path, title: str):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, ax = plt.subplots(2, 2, figsize=(11, 8))
    n = min(len(data.robot_xy), len(data.target_xy))
    r = np.asarray(data.robot_xy[:n]).reshape(-1, 2)
    tg = np.asarray(data.target_xy[:n]).reshape(-1, 2)
    t0 = data.gt_t[0] if data.gt_t else 0.0
    a = ax[0, 0]
    if n:
        a.plot(r[:, 0], r[:, 1], label="robot")
        a.plot(tg[:, 0], tg[:, 1], "r", label="target")
        a.plot(r[0, 0], r[0, 1], "ko", ms=4, label="start")
        a.plot(tg[-1, 0], tg[-1, 1], "r*", ms=10)
        a.add_patch(plt.Circle(tuple(tg[-1]), d_star, fill=False, ls=":", color="gray"))
    a.set_aspect("equal", adjustable="datalim")
    a.set_title("trajectory (world frame)")
    a.set_xlabel("x [m]")
    a.set_ylabel("y [m]")
    a.legend(loc="best", fontsize=8)

    a = ax[0, 1]
    if n:
        d = np.linalg.norm(tg - r, axis=1)
        a.plot(np.asarray(data.gt_t[:n]) - t0, d, "k", label="true d")
    if data.est_t:
        te = np.asarray(data.est_t) - t0
        dh = np.asarray(data.d_hat)
        sd = np.asarray(data.sigma_d)
        a.plot(te, dh, "C0", label="estimated d")
        a.fill_between(te, dh - sd, dh + sd, color="C0", alpha=0.25, label="± σ_d")
    a.axhline(d_star, color="gray", ls="--", label="d*")
    a.set_title("distance to target")
    a.set_xlabel("t [s]")
    a.set_ylabel("d [m]")
    a.legend(loc="best", fontsize=8)

    a = ax[1, 0]
    if data.est_t:
        a.semilogy(np.asarray(data.est_t) - t0, np.maximum(np.asarray(data.sigma_d), 1e-12))
    a.set_title("distance uncertainty σ_d")
    a.set_xlabel("t [s]")
    a.set_ylabel("σ_d [m]")

    a = ax[1, 1]
    if data.act_t:
        acts = np.asarray(data.action)
        for j in range(acts.shape[1]):
            label = data.action_labels[j] if j < len(data.action_labels) else f"a{j}"
            a.plot(np.asarray(data.act_t) - t0, acts[:, j], label=label)
        a.legend(loc="best", fontsize=8)
    a.set_title("actions (commands issued)")
    a.set_xlabel("t [s]")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def collected_from_bag(bag: Path, namespace: str = "") -> Collected:
    """The runner's time series read back from the bag (complete; the live watcher is best
    effort and can miss messages on a loaded machine)."""
    from aicon_ros.bag.reader import read_topics

    ns = "/" + namespace.strip("/") if namespace.strip("/") else ""
    names = [f"{ns}/{t}" for t in ("ground_truth/robot", "ground_truth/target", "aicon/beliefs",
                                   "aicon/status", "episode_end")]
    got = read_topics(bag, names)
    data = Collected()
    for _, m in got[names[0]]:
        data.gt_t.append(stamp_s(m.header.stamp))
        data.robot_xy.append((m.pose.pose.position.x, m.pose.pose.position.y))
    for _, m in got[names[1]]:
        data.target_t.append(stamp_s(m.header.stamp))
        data.target_xy.append((m.pose.pose.position.x, m.pose.pose.position.y))
    for _, m in got[names[2]]:
        _add_belief(data, m)
    for _, m in got[names[3]]:
        data.act_t.append(stamp_s(m.header.stamp))
        data.action.append(list(m.action))
        data.action_labels = list(m.action_labels)
    data.episode_end = bool(got[names[4]])
    return data


def plot_from_bag(bag: Path, png: Path) -> bool:
    """Use the bags helper's analysis when it offers a one-run plot; False if not available."""
    try:
        from aicon_ros.analysis import runs
    except Exception:
        return False
    fn = getattr(runs, "plot_run", None)
    if fn is None:
        return False
    try:
        fn(bag, png)
        return png.exists()
    except Exception as exc:
        print(f"aicon-run: bag analysis failed ({exc}); plotting collected data", file=sys.stderr)
        return False


# ---- main -----------------------------------------------------------------------------------

def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    ours, ros_args = split_ros_args(argv)
    args = build_parser().parse_args(ours)
    try:
        scenario_path = find_scenario(args.scenario)
    except FileNotFoundError as exc:
        print(f"aicon-run: {exc}", file=sys.stderr)
        return 2
    from sim_node.scenario import load_scenario

    try:
        sc = load_scenario(str(scenario_path))
    except ValueError as exc:
        print(f"aicon-run: {exc}", file=sys.stderr)
        return 2
    actuation = sc.params.static.actuation
    try:
        model = args.model or model_for_scenario(sc.name, actuation)
    except FileNotFoundError as exc:
        print(f"aicon-run: {exc}", file=sys.stderr)
        return 2
    steps = args.steps or sc.episode_steps
    d_star = float(sc.desired_distance)
    stamp = time.strftime("%Y%m%d-%H%M%S")
    out = Path(args.out or f"results/{scenario_path.stem}-{Path(model).stem}-{stamp}").resolve()
    out.mkdir(parents=True, exist_ok=True)
    env = run_env()
    mode = "realtime" if args.realtime else "lockstep"
    # Under a namespace several graphs may share one domain, and /clock is global: the
    # controller then runs on the wall clock (it is triggered by measurements either way).
    use_sim = "false" if args.namespace.strip("/") else "true"

    ns_args = ["-r", f"__ns:=/{args.namespace.strip('/')}"] if args.namespace.strip("/") else []
    node_cmd = [executable("aicon-node"), "--ros-args", *ns_args, "-p", f"model:={model}",
                "-p", f"use_sim_time:={use_sim}",
                "-p", f"model_params.d_desired:={d_star}"] + ros_args[1:]
    sim_cmd = [executable("aicon-sim"), "--ros-args", *ns_args,
               "-p", f"scenario:={scenario_path}", "-p", f"mode:={mode}",
               "-p", f"episode_steps:={steps}"]
    bag_exe = executable("aicon-bag")
    record = not args.no_record and bag_exe is not None
    bag_dir = out / "bag"
    ready = out / ".recorder_ready"
    if record and bag_dir.exists():
        shutil.rmtree(bag_dir)
    with contextlib.suppress(OSError):
        ready.unlink()
    # The recorder starts first and subscribes to the graph's full topic list (typed, so
    # before any publisher exists): nothing of the episode can be published before it listens.
    # On sim time like the nodes (its own timers use the steady clock), so header-less
    # messages (episode_end) get simulated log times.
    stamped = not any(a.replace(" ", "") in ("stamped:=false", "stamped:=False")
                      for a in ros_args)
    topics = graph_topics(sc, args.namespace, stamped=stamped)
    bag_cmd = [bag_exe, "record", *(f"{t}:{typ}" for t, typ in topics), "-o", str(bag_dir),
               "--ready-file", str(ready), "--custom", f"d_star={d_star:g}",
               "--custom", f"scenario={scenario_path.stem}", "--custom", f"model={model}",
               "--custom", f"steps={steps}", "--custom", f"mode={mode}",
               "--ros-args", "-p", f"use_sim_time:={use_sim}"] if record else None

    import rclpy

    print(f"aicon-run: scenario {scenario_path.stem} ({actuation}), model {model}, {steps} steps,"
          f" {mode}; ROS_DOMAIN_ID={env['ROS_DOMAIN_ID']}; output {out}")
    children: list[Child] = []
    data = Collected()
    timeout = args.timeout or (120.0 + steps * (sc_dt(sc) * 3 if args.realtime else 0.2))
    t_begin = time.monotonic()
    rc = 0
    context = None
    bar = None
    for key in ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_DOMAIN_ID"):
        os.environ[key] = env[key]  # the watcher joins the same graph
    try:
        context = rclpy.Context()
        rclpy.init(context=context)
        from rclpy.executors import SingleThreadedExecutor

        ns = "/" + args.namespace.strip("/") if args.namespace.strip("/") else ""
        watcher = make_watcher(data, ns, context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(watcher)

        def spin_until(pred, limit, what):
            end = time.monotonic() + limit
            while not pred():
                for c in children:
                    if not c.alive():
                        raise RuntimeError(f"{c.name} exited early (code {c.proc.returncode}):\n"
                                           f"{c.tail()}")
                if time.monotonic() > end:
                    raise TimeoutError(f"timed out after {limit:g} s waiting for {what}")
                executor.spin_once(timeout_sec=0.05)

        if record:
            children.append(start("recorder", bag_cmd, env, out))
            spin_until(ready.exists, 60.0, "the recorder")
        # Controller before sim_node: sim_node publishes step 0 as soon as its publishers
        # exist, and a first command lost to discovery would stall lock-step for good (the
        # controller drops re-sent stamps). Long-lived subscribers are matched in time.
        children.append(start("aicon_node", node_cmd, env, out))
        spin_until(lambda: sum(watcher.count_publishers(f"{ns}/{t}") for t in (
            "cmd_vel", "wheel_cmd", "cmd_accel")) > 0, 120.0,
            "aicon_node to compile and come up")
        children.append(start("sim_node", sim_cmd, env, out))
        if not args.quiet:
            from tqdm import tqdm

            bar = tqdm(total=steps, unit="step", desc="episode", dynamic_ncols=True)
        shown = 0

        def progress():
            nonlocal shown
            n = min(len(data.gt_t), steps)
            if bar is not None and n > shown:
                bar.update(n - shown)
            shown = n
            return data.episode_end

        spin_until(progress, timeout - (time.monotonic() - t_begin), "episode_end")
        executor.spin_once(timeout_sec=0.2)  # the last beliefs/status in flight
        if bar is not None:
            bar.close()
            bar = None
    except (RuntimeError, TimeoutError) as exc:
        print(f"aicon-run: {exc}", file=sys.stderr)
        rc = 1
    except KeyboardInterrupt:
        print("aicon-run: interrupted", file=sys.stderr)
        rc = 130
    finally:
        if bar is not None:
            bar.close()
        # sim first (no new data), controller, recorder last so it flushes everything
        for c in sorted(children, key=lambda c: {"sim_node": 0, "aicon_node": 1}.get(c.name, 2)):
            stop(c)
        if context is not None:
            with contextlib.suppress(Exception):
                executor.shutdown()
                watcher.destroy_node()
            context.try_shutdown()
        with contextlib.suppress(OSError):
            ready.unlink()
        from aicon_ros.rosutil import clean_stale_shm

        clean_stale_shm(time.time() - (time.monotonic() - t_begin) - 5.0)

    wall = time.monotonic() - t_begin
    if record and bag_dir.exists():
        try:
            data = collected_from_bag(bag_dir, args.namespace)
        except Exception as exc:  # noqa: BLE001 - fall back to what the watcher saw
            print(f"aicon-run: reading the bag failed ({exc}); using live data", file=sys.stderr)
    summary = summarize(data, d_star)
    summary.update({"scenario": str(scenario_path), "model": model, "mode": mode,
                    "wall_s": wall, "ok": rc == 0})
    png = out / "run.png"
    if not args.no_plot and data.gt_t:
        if not (record and bag_dir.exists() and plot_from_bag(bag_dir, png)):
            plot(data, d_star, png, f"{scenario_path.stem} / {model} ({mode})")
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    err = summary.get("mean_abs_error_last")
    if err is not None:
        print(f"aicon-run: {summary['steps']} steps in {wall:.1f} s; mean |d - d*| over the last "
              f"{summary['last_steps']} steps = {err:.3f} m (d* = {d_star:g} m)")
    if record and bag_dir.exists():
        print(f"aicon-run: bag  {bag_dir}")
    if png.exists():
        print(f"aicon-run: plot {png}")
    print(f"aicon-run: logs and summary in {out}")
    return rc


def sc_dt(sc) -> float:
    try:
        return float(sc.params.dt)
    except Exception:
        return 0.05


if __name__ == "__main__":
    sys.exit(main())
