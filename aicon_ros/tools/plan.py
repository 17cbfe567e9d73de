"""What one ``aicon-run`` starts, free of ROS: a scenario and the runner's options -> the
processes of the graph, in start order, with their arguments, their ROS parameters and what
says each is up (:func:`make_plan`). :mod:`aicon_ros.tools.run` supervises them.

* **Scenario**: a name from config/scenarios/ or a YAML path.
* **Controller and model**: ``aicon`` runs ``model``, which must cover the scenario
  (:mod:`aicon_ros.coverage`; unless ``allow_mismatch``), or else the model that covers it;
  with ``vision`` it is ``e4_fov`` unless named. A baseline fixes its own model and needs a
  velocity-actuated scenario; aicon_node is then told only the controller. A model with a
  ``half_fov`` gets the field of view the run sees: the scenario's, or the camera's with
  ``vision``. The model is loaded once.
* **Contributions** (``contributions``): aicon_node computes each regularity's contribution to
  the action (the plot's last panel); AICON only.
* **ROS arguments** (:mod:`aicon_ros.rosargs`) go to aicon_node after the runner's own, so they
  win. The plan reads two of them: ``stamped`` (false: the recorder expects a plain Twist on
  ``cmd_vel``) and ``model_params.d_safety`` (the margin the trajectory panel draws); a
  ``-r __ns:=NS`` among them is the graph's namespace.
* **Processes**, started in this order and stopped in the reverse one: the recorder (typed
  topics, subscribed before any publisher exists; up when its ready file exists), aicon_node
  (it compiles before it creates its publishers: up when a command publisher exists),
  aicon-vision with ``vision`` (up when it publishes visual measurements), sim_node (it
  starts the episode once our watcher and the recorder are matched on ground truth).
* **Clock**: sim time (``use_sim_time``), except under a namespace: several graphs may share
  one domain and ``/clock`` is global, so the nodes run on the wall clock (the controller is
  triggered by measurements either way).
"""

from __future__ import annotations

import math
import shutil
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from aicon_ros.analysis.runs import BELIEFS, EPISODE_END, EPISODE_STATS, GT_ROBOT, GT_TARGET, STATUS
from aicon_ros.config import find_config, load_config
from aicon_ros.errors import reading
from aicon_ros.messages import COMMANDS
from aicon_ros.rosargs import RosArgs

NODE = "aicon_node"  # the node the user's ROS arguments go to
SIM_VISUAL = "sim/visual_measurements"  # sim_node's own visual measurements with vision
VISION_TOPICS = (("camera/camera_info", "sensor_msgs/msg/CameraInfo"),
                 ("camera/detection", "sensor_msgs/msg/RegionOfInterest"),
                 (SIM_VISUAL, "aicon_msgs/msg/VisualMeasurementArray"))


def executable(name: str) -> str | None:
    """A console script: next to this interpreter, else on PATH (None: not installed)."""
    path = Path(sys.executable).parent / name
    return str(path) if path.exists() else shutil.which(name)


def ros_value(value) -> str:
    """A parameter value as ``-p NAME:=VALUE`` writes it (YAML; a float in full precision)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    return str(value)


@dataclass(frozen=True)
class Ready:
    """What says a started process is up: ``file`` exists, or a publisher on one of ``topics``
    is on the graph; waited for at most ``timeout`` s."""

    what: str
    timeout: float
    file: Path | None = None
    topics: tuple[str, ...] = ()


@dataclass
class Process:
    """One process of the run: its console script, its own arguments, then ``--ros-args``:
    the namespace, ``params`` (``-p``, in order), ``remaps`` (``-r``) and ``extra`` (further ROS
    arguments, as written)."""

    name: str
    script: str
    args: list[str] = field(default_factory=list)
    namespace: str = ""
    params: dict[str, object] = field(default_factory=dict)
    remaps: dict[str, str] = field(default_factory=dict)
    extra: list[str] = field(default_factory=list)
    ready: Ready | None = None

    def argv(self) -> list[str]:
        ros = ["-r", f"__ns:={self.namespace}"] if self.namespace else []
        ros += [a for k, v in self.params.items() for a in ("-p", f"{k}:={ros_value(v)}")]
        ros += [a for k, v in self.remaps.items() for a in ("-r", f"{k}:={v}")]
        return [executable(self.script) or self.script, *self.args, "--ros-args", *ros,
                *self.extra]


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
    processes: list[Process] = field(default_factory=list)  # start order

    @property
    def commands(self) -> dict[str, list[str]]:
        """Process name -> command line, in start order."""
        return {p.name: p.argv() for p in self.processes}

    def process(self, name: str) -> Process | None:
        return next((p for p in self.processes if p.name == name), None)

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


def resolve_model(sc, model=None, allow_mismatch=False):
    """(model name or path, the loaded model) for scenario `sc`: `model`, which must cover the
    scenario unless `allow_mismatch` (aicon_ros.coverage.ModelMismatch, a ValueError naming
    what is missing), or else the model that covers it."""
    from aicon_ros import coverage
    from aicon_ros.core import load_model, model_names

    if model is None:
        model = coverage.model_for(sc, load_model, model_names())
    m = load_config("models", model, load_model)
    if not allow_mismatch:
        coverage.check_covers(m, sc)
    return model, m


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

        topics += [("/tf", "tf2_msgs/msg/TFMessage"), ("/tf_static", "tf2_msgs/msg/TFMessage")]
    except ImportError:
        pass
    return topics


def _choose_model(sc, controller, model, allow_mismatch, vision):
    """(model name, the loaded AICON model or None for a baseline). ValueError for the user."""
    if controller == "aicon" and vision:
        from aicon_ros.core import load_model

        # the camera restricts the field of view, whatever the scenario's sensor
        name = model or "e4_fov"
        return name, load_config("models", name, load_model)
    if controller == "aicon":
        return resolve_model(sc, model, allow_mismatch)
    from aicon_ros.nodes.controllers import controller_model_name

    if model:
        raise ValueError(f"--model: the {controller} baseline fixes its own model")
    actuation = sc.params.static.actuation
    if actuation != "velocity":
        raise ValueError(f"the {controller} baseline commands velocities; scenario "
                         f"{sc.name!r} has {actuation} actuation")
    return controller_model_name(controller), None


def _recorder(plan, topics, custom, use_sim) -> Process:
    """aicon-bag record of `topics` ((name, type) pairs) into the plan's bag, `custom` metadata."""
    return Process(
        "recorder", "aicon-bag",
        ["record", *(f"{t}:{typ}" for t, typ in topics), "-o", str(plan.bag_dir),
         "--ready-file", str(plan.ready_file),
         *(a for k, v in custom.items() for a in ("--custom", f"{k}={v}"))],
        params={"use_sim_time": use_sim},
        ready=Ready("the recorder", 60.0, file=plan.ready_file))


def make_plan(scenario: str = "base", *, controller: str = "aicon", model: str | None = None,
              allow_mismatch: bool = False, steps: int | None = None, realtime: bool = False,
              out: str | None = None, record: bool = True, timeout: float | None = None,
              namespace: str = "", vision: bool = False, camera_fov: float = 120.0,
              contributions: bool = False, ros: RosArgs | None = None, world: str = "testbed",
              image_size: tuple[int, int] = (320, 240)) -> Plan:
    """The plan of one run by the rules above (the options are aicon-run's). Raises
    FileNotFoundError / ValueError with a message for the user."""
    if world == "mujoco":
        if contributions:
            raise ValueError("--contributions: not available with --world mujoco (its chain "
                             "runs the shipped model without the contributions' extra step)")
        return mujoco_plan(scenario, controller=controller, model=model, steps=steps,
                           realtime=realtime, out=out, record=record, timeout=timeout,
                           namespace=namespace, camera_fov=camera_fov, ros=ros,
                           image_size=image_size)
    if world != "testbed":
        raise ValueError(f"--world: 'testbed' or 'mujoco', got {world!r}")
    from aicon_ros import coverage
    from aicon_ros.analysis.trajectory import half_fov_of
    from sim_node.scenario import load_scenario

    ros = ros or RosArgs()
    if ros.rest:
        raise ValueError(f"--ros-args: arguments after '--' are not ROS arguments: {ros.rest}")
    ros_ns = (ros.namespace or "").strip("/")
    if ros_ns and namespace.strip("/") and ros_ns != namespace.strip("/"):
        raise ValueError(f"--namespace {namespace!r} and --ros-args -r __ns:={ros.namespace} "
                         "disagree")
    name = namespace.strip("/") or ros_ns
    ns = f"/{name}" if name else ""
    with reading(scenario):
        scenario_path = find_config("scenarios", scenario).resolve()
    with reading(scenario_path):
        sc = load_scenario(str(scenario_path))
    model, m = _choose_model(sc, controller, model, allow_mismatch, vision)
    steps = steps or sc.episode_steps
    mode = "realtime" if realtime else "lockstep"
    tag = Path(model).stem if controller == "aicon" else controller
    stamp = time.strftime("%Y%m%d-%H%M%S")
    out = Path(out or f"results/{scenario_path.stem}-{tag}-{stamp}").resolve()
    dt = float(sc.params.dt)
    timeout = timeout or (120.0 + steps * (dt * 3 if realtime else 0.2))
    camera_half = math.radians(0.5 * float(camera_fov))
    node = ros.remap("__node", NODE) or NODE

    d_safety = None
    if m is not None:
        d_safety = m.spec.params.get("d_safety")
        override = ros.param("model_params.d_safety", node, ns)
        if isinstance(override, (int, float)) and not isinstance(override, bool):
            d_safety = override
    plan = Plan(sc, scenario_path, model, controller, steps, mode, ns, out,
                record and executable("aicon-bag") is not None, timeout,
                d_safety=None if d_safety is None else float(d_safety),
                half_fov=camera_half if vision else half_fov_of(sc))
    use_sim = not name
    if plan.record:
        stamped = ros.param("stamped", node, ns, default=True) is not False
        topics = graph_topics(sc, ns, stamped=stamped)
        if vision:
            topics += [(f"{ns}/{t}", typ) for t, typ in VISION_TOPICS]
        custom = {"d_star": f"{plan.d_star:g}", "scenario": scenario_path.stem,
                  "scenario_file": str(scenario_path), "model": model,
                  "controller": controller, "steps": steps, "mode": mode,
                  # read back by aicon-analyze's trajectory panel (none: no margin / cone)
                  "d_safety": "none" if plan.d_safety is None else repr(plan.d_safety),
                  "half_fov": "none" if plan.half_fov is None else repr(plan.half_fov)}
        plan.processes.append(_recorder(plan, topics, custom, use_sim))

    # A baseline declares no other model (the node rejects one): name only the controller.
    params = {"model": model} if controller == "aicon" else {"controller": controller}
    params.update({"use_sim_time": use_sim, "model_params.d_desired": plan.d_star})
    if contributions:
        if controller != "aicon":
            raise ValueError(f"--contributions: the {controller} baseline has no regularities")
        params["contributions"] = True
    if m is not None and "half_fov" in m.spec.params:
        params["model_params.half_fov"] = camera_half if vision else coverage.half_fov(sc)
    plan.processes.append(Process(
        "aicon_node", "aicon-node", namespace=ns, params=params, extra=ros.tokens[1:],
        ready=Ready("aicon_node to compile and come up", 120.0,
                    topics=tuple(f"{ns}/{topic}" for topic, _ in COMMANDS.values()))))

    sim = Process("sim_node", "aicon-sim", namespace=ns, params={
        "scenario": scenario_path, "mode": mode, "episode_steps": steps,
        # Step 0 waits for our watcher (and the recorder) to be matched on ground truth: a
        # subscriber discovered late under load would silently miss the first steps.
        "start_subscribers": 2 if plan.record else 1})
    if vision:
        # sim_node's own visual measurements move aside (recorded for comparison); the
        # controller's come from the camera through aicon-vision
        sim.params.update({"camera": True, "camera_hfov_deg": float(camera_fov)})
        sim.remaps["visual_measurements"] = SIM_VISUAL
        # aicon-vision keeps its default pixel_noise (1 px, twice the virtual camera's 0.5 px:
        # with the true 0.5 px the filter is overconfident, |d - d*| 0.9 m instead of 0.14 m).
        # In lock-step nothing hurries: a late box is waited for, not counted as lost.
        vis = {"qos_reliability": "reliable", "use_sim_time": use_sim}
        if mode == "lockstep":
            vis["detection_timeout"] = 5.0
        plan.processes.append(Process(
            "vision", "aicon-vision", namespace=ns, params=vis,
            ready=Ready("aicon-vision to come up", 60.0,
                        topics=(f"{ns}/visual_measurements",))))
    plan.processes.append(sim)
    return plan


MUJOCO_TOPICS = (("odom", "nav_msgs/msg/Odometry"), ("camera/image_raw", "sensor_msgs/msg/Image"),
                 ("camera/camera_info", "sensor_msgs/msg/CameraInfo"),
                 ("camera/detection", "sensor_msgs/msg/RegionOfInterest"),
                 ("visual_measurements", "aicon_msgs/msg/VisualMeasurementArray"))


def mujoco_plan(scenario, *, controller="aicon", model=None, steps=None, realtime=False,
                out=None, record=True, timeout=None, namespace="", camera_fov=120.0, ros=None,
                image_size=(320, 240)) -> Plan:
    """``--world mujoco``: the camera chain a robot would run, against the MuJoCo world.

    recorder, aicon_node (``model``, else e4_fov_lagged on the holonomic base,
    e2_diffdrive_lagged on the differential drive; ``velocity_input: odometry`` on ``odom``;
    half_fov = the camera's),
    aicon-vision (camera/camera_info + camera/detection), aicon-detect (camera/image_raw ->
    camera/detection), aicon-mujoco (the scene of the scenario: aicon_ros/mujoco/scene.py,
    which refuses what does not map). Lock-step unless ``realtime``; inputs reliable, since a
    lost frame would be waited for. Only the AICON controller (a baseline has no FOV model)."""
    from aicon_ros.core import load_model
    from aicon_ros.mujoco.episodes import default_model
    from aicon_ros.mujoco.scene import scene_config
    from aicon_ros.vision import Pinhole
    from sim_node.scenario import load_scenario

    ros = ros or RosArgs()
    if ros.rest:
        raise ValueError(f"--ros-args: arguments after '--' are not ROS arguments: {ros.rest}")
    if controller != "aicon":
        raise ValueError("--world mujoco runs the AICON controller only (the baselines "
                         "have no field-of-view model for the camera)")
    name = namespace.strip("/") or (ros.namespace or "").strip("/")
    ns = f"/{name}" if name else ""
    scenario_path = find_config("scenarios", scenario).resolve()
    sc = load_scenario(str(scenario_path))
    width, height = (int(v) for v in image_size)
    cfg = scene_config(sc, width, height, camera_fov)  # SceneError (ValueError) names the keys
    from aicon_ros.mujoco import rendering_problem

    problem = rendering_problem()  # before anything starts: one clear error naming what is missing
    if problem:
        raise ValueError(problem)
    model = model or default_model(cfg.robot)
    m = load_model(model)
    steps = steps or sc.episode_steps
    mode = "realtime" if realtime else "lockstep"
    stamp = time.strftime("%Y%m%d-%H%M%S")
    out = Path(out or f"results/{scenario_path.stem}-mujoco-{Path(model).stem}-{stamp}").resolve()
    dt = float(sc.params.dt)
    timeout = timeout or (120.0 + steps * (dt * 3 if realtime else 0.5))
    half = Pinhole.from_fov(width, height, cfg.hfov).half_fov()
    plan = Plan(sc, scenario_path, model, "aicon", steps, mode, ns, out,
                record and executable("aicon-bag") is not None, timeout,
                d_safety=None, half_fov=half)
    use_sim = not name
    node = ros.remap("__node", NODE) or NODE
    if plan.record:
        stamped = ros.param("stamped", node, ns, default=True) is not False
        topics = [(t, typ) for t, typ in graph_topics(sc, ns, stamped=stamped)
                  if t != f"{ns}/velocity"]
        topics += [(f"{ns}/{t}", typ) for t, typ in MUJOCO_TOPICS]
        custom = {"d_star": f"{plan.d_star:g}", "scenario": scenario_path.stem,
                  "scenario_file": str(scenario_path), "model": model, "controller": "aicon",
                  "steps": steps, "mode": mode, "world": "mujoco", "robot": cfg.robot,
                  "camera": f"{width}x{height}", "d_safety": "none", "half_fov": repr(half)}
        plan.processes.append(_recorder(plan, topics, custom, use_sim))
    params = {"model": model, "use_sim_time": use_sim, "model_params.d_desired": plan.d_star,
              "velocity_input": "odometry", "qos_reliability": "reliable"}
    if "half_fov" in m.spec.params:
        params["model_params.half_fov"] = half
    if mode == "lockstep":
        # odometry arrives a frame's render + detection before the visual measurement: the
        # set waits for it instead of ticking on odometry alone (a stale command)
        params["partial_set_timeout"] = 10.0
    plan.processes.append(Process(
        "aicon_node", "aicon-node", namespace=ns, params=params,
        remaps={"velocity": "odom"}, extra=ros.tokens[1:],
        ready=Ready("aicon_node to compile and come up", 120.0,
                    topics=tuple(f"{ns}/{topic}" for topic, _ in COMMANDS.values()))))
    vis = {"qos_reliability": "reliable", "use_sim_time": use_sim}
    if mode == "lockstep":
        vis["detection_timeout"] = 5.0  # a late box is waited for, not counted as lost
    plan.processes.append(Process(
        "vision", "aicon-vision", namespace=ns, params=vis,
        ready=Ready("aicon-vision to come up", 60.0, topics=(f"{ns}/visual_measurements",))))
    plan.processes.append(Process(
        "detector", "aicon-detect", namespace=ns,
        params={"qos_reliability": "reliable", "use_sim_time": use_sim},
        remaps={"image": "camera/image_raw", "detection": "camera/detection"},
        ready=Ready("aicon-detect to come up", 60.0, topics=(f"{ns}/camera/detection",))))
    plan.processes.append(Process("world", "aicon-mujoco", namespace=ns, params={
        "scenario": scenario_path, "mode": mode, "episode_steps": steps,
        "start_subscribers": 2 if plan.record else 1, "camera_width": width,
        "camera_height": height, "camera_hfov_deg": float(camera_fov)}))
    return plan
