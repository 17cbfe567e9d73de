"""aicon_node: the AICON core as a ROS 2 controller node (console script ``aicon-node``).

Topics (relative names, docs/design.md): subscribes ``velocity`` (TwistStamped, or
nav_msgs/Odometry with ``velocity_input:=odometry``), ``visual_measurements`` and, when the model
uses them, ``camera_measurements`` (E5) and ``target/velocity`` (E3), with sensor QoS by
default; publishes the command on ``cmd_vel`` (TwistStamped, or Twist with ``stamped:=false``),
``wheel_cmd`` (differential-drive models) or ``cmd_accel`` (acceleration models), plus
``aicon/beliefs``, ``aicon/status``, ``aicon/markers`` and ``/diagnostics``.

``controller:=NAME`` runs one of the paper's baselines instead of the AICON model
(:mod:`aicon_ros.nodes.controllers`) behind the same inputs, watchdog and guard.

A control tick runs when the measurement set of one stamp is complete
(``trigger:=measurements``, the default; this is what lock-step simulation needs and gives the
lowest latency; a set missing a topic runs after ``partial_set_timeout``), on each visual
measurement set with the velocity sampled at its stamp (``trigger:=visual``: sensors not stamped
together, a robot), or on a timer on the node clock (``trigger:=timer``, follows
``use_sim_time``). Every command carries the stamp of the
measurement set it answers (sim_node's lock-step relies on it); a tick with no new measurement is
stamped with the node clock.

Start-up compiles the core step and runs it on dummy data in the constructor, before any
subscription or timer exists, so the first command never waits for a compile (optionally from
JAX's persistent compilation cache, ``jax_cache_dir``).

Safety: inputs follow the rules of :mod:`aicon_ros.nodes.inputs`; an estimator whose state
became non-finite is reset to its prior by the core and reported as ERROR; the command is
checked once more before publishing (:func:`aicon_ros.nodes.command.safe_command`): a non-finite
command is never published (zero instead, counted, ERROR), and limits are enforced again.
"""

from __future__ import annotations

import functools
import gc
import sys
import time

import numpy as np
from aicon_msgs.msg import (
    AiconStatus,
    CameraMeasurementArray,
    EstimatorBelief,
    EstimatorBeliefArray,
    VisualMeasurementArray,
    WheelCommandStamped,
)
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import AccelStamped, Point, Twist, TwistStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from visualization_msgs.msg import Marker, MarkerArray

from aicon_ros import cdr, markers
from aicon_ros import messages as msgs
from aicon_ros.core import load_model
from aicon_ros.config import load_config
from aicon_ros.errors import summary
from aicon_ros.jaxsetup import configure_jax, enable_compilation_cache
from aicon_ros.nodes import inputs as inp
from aicon_ros.nodes.controllers import baseline_runtime, controller_model
from aicon_ros.nodes.diagnostics import NodeDiagnostics, to_msg
from aicon_ros.nodes.params import (
    MODEL_PREFIX,
    NODE_PARAM_BY_NAME,
    NODE_PARAMS,
    POLICY_PREFIX,
    check_changes,
    model_descriptor,
    model_param_default,
    node_help,
    policy_specs,
    safe_model_keys,
    validate_model_param,
    validate_node_set,
)
from aicon_ros.nodes.runtime import ControllerRuntime, host_defaults, process_age_s
from aicon_ros.params import check_specs, declare_params, descriptor

# Message type per measurement topic and per command (actuation).
INPUT_TYPES = {msgs.VELOCITY: TwistStamped, msgs.VISUAL: VisualMeasurementArray,
               msgs.CAMERA: CameraMeasurementArray, msgs.TARGET_VELOCITY: TwistStamped}
COMMAND_TYPES = {"velocity": TwistStamped, "acceleration": AccelStamped,
                 "diffdrive": WheelCommandStamped}


class AiconController:
    """What the plain and the managed node share: parameters, the compiled tick, intake,
    ticks and outputs. :meth:`_declare_node_params` in the constructor; :meth:`_configure`
    builds the rest (compile, publishers, subscriptions, timers), :meth:`_teardown` destroys
    it; commands go out only while :attr:`_commanding`."""

    _commanding = False
    _declaring = False  # rclpy runs the set-parameter callbacks for declarations too
    model = None  # None: not configured (the managed node before configure / after cleanup)

    def _declare_node_params(self):
        self.p = declare_params(self, NODE_PARAMS)  # before the callbacks: nothing to log
        reason = validate_node_set(self.p)
        if reason:
            raise ValueError(reason)
        self._staged = ({}, {})  # validated by the on-set callback, applied by the post-set one
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._post_set_parameters)

    def _declare_once(self, name, default, descriptor):
        """A parameter's value, declared on the first configure (kept over a cleanup)."""
        if self.has_parameter(name):
            return self.get_parameter(name).value
        self._declaring = True
        try:
            return self.declare_parameter(name, default, descriptor).value
        finally:
            self._declaring = False

    def _configure(self):
        """Model, compiled tick, intake, publishers, subscriptions, timers; ValueError on
        invalid parameters."""
        t_start = time.perf_counter()
        # ---- model, its params and the compiled tick (before any subscription or timer) -
        threads, late = configure_jax(self.p["xla_threads"])
        self.cache_dir = enable_compilation_cache(self.p["jax_cache_dir"])
        self.controller = self.p["controller"]
        baseline = self.controller != "aicon"
        if baseline:
            m = controller_model(self.controller)
        else:
            m = load_config("models", self.p["model"], load_model)  # errors: one line
        # after the model (a bad model file is the one error a user then sees)
        (self.get_logger().warning if late else self.get_logger().info)(threads)
        self.kind = msgs.actuation_for(m.action_labels)
        self.n_action = len(m.action_labels)
        # One way: the model file's host values, each declared and validated once, packed
        # once by the runtime.
        safe = safe_model_keys(m)
        values = host_defaults(m)
        for key in sorted(values):
            value = self._declare_once(MODEL_PREFIX + key, model_param_default(values[key]),
                                       model_descriptor(key, key in safe))
            values[key], reason = validate_model_param(m, values, key, value)
            if reason:
                raise ValueError(reason)
        if baseline:
            declared = {spec.name: self._declare_once(spec.name, spec.default, descriptor(spec))
                        for spec in policy_specs(self.controller)}
            policy = {k.removeprefix(POLICY_PREFIX): v for k, v in declared.items()}
            self.runtime = baseline_runtime(self.controller, m, values, policy)
        else:
            self.runtime = ControllerRuntime(m, values, self.p["contributions"],
                                             model_ref=self.p["model"])
        self.runtime.warm_up()
        self.model = m
        self.warmup_s = time.perf_counter() - t_start

        # ---- input handling ------------------------------------------------------------
        req = [t for t in self.p["required_inputs"] if t]
        self.required = tuple(req) if req else inp.required_topics_for(m.channels)
        for t in self.required:
            if t not in msgs.TOPICS:
                raise ValueError(f"required_inputs: unknown topic {t!r}, known {msgs.TOPICS}")
        limits = inp.InputLimits(self.p["max_input_speed"], self.p["max_input_yaw_rate"],
                                 self.p["max_input_angle_rate"], self.p["max_objects"])
        # trigger visual: the sensors with their own rate and clock are sampled at each visual
        # set's stamp instead of completing sets (inputs.py, "Held topics")
        held = ((msgs.VELOCITY, msgs.TARGET_VELOCITY) if self.p["trigger"] == "visual"
                else ())
        self.assembler = inp.MeasurementAssembler(
            m.channels, self.required, limits, self.p["reset_after_out_of_order"],
            held=held, max_age_ns=int(self.p["velocity_max_age"] * 1e9))
        self._time_resets = 0
        self.watchdog = inp.InputWatchdog(
            self.p["input_timeout"], self.p["stop_speed"], self.p["stop_ticks"])
        self.diag = NodeDiagnostics(
            self.get_name(), {e: list(lbl) for e, lbl in m.labels.items()},
            expected_rate=self.p["rate"] if self.p["trigger"] == "timer" else None,
            step_warn_s=self.p["step_time_warn"], step_error_s=self.p["step_time_error"],
            unobservable_window=self.p["unobservable_window"],
            unobservable_growth=self.p["unobservable_growth"],
            unobservable_error_variance=self.p["unobservable_error_variance"],
            unobservable_sample_period=self.p["diagnostics_period"])
        self.ticks = 0
        self.reanswered = 0  # commands repeated for re-sent measurements (lost command)
        self._last_answer = None  # (stamp answered, command) of the newest tick
        self._reanswered_at = 0.0

        # ---- publishers ------------------------------------------------------------------
        cmd_qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        cmd_type = COMMAND_TYPES[self.kind]
        if self.kind == "velocity" and not self.p["stamped"]:
            cmd_type = Twist
        self.cmd_pub = self.create_publisher(cmd_type, msgs.COMMANDS[self.kind][0], cmd_qos)
        # One preallocated command message: publish() serialises at once, so reuse is safe and
        # saves constructing ~6 nested message objects per tick. With raw_messages the bytes
        # are written directly (aicon_ros/cdr.py): no rclpy conversion on the hot path.
        self._cmd_msg = cmd_type()
        self._cmd_writer = (cdr.CommandWriter(self.kind, cmd_type is not Twist,
                                              self.p["frame_id"])
                            if self.p["raw_messages"] else None)
        self._cb_t0 = time.perf_counter()
        self.beliefs_pub = self.create_publisher(EstimatorBeliefArray, "aicon/beliefs", 10)
        self.status_pub = self.create_publisher(AiconStatus, "aicon/status", 10)
        self.markers_pub = self.create_publisher(MarkerArray, "aicon/markers", 10)
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)

        # ---- subscriptions -----------------------------------------------------------------
        rel = (ReliabilityPolicy.BEST_EFFORT if self.p["qos_reliability"] == "best_effort"
               else ReliabilityPolicy.RELIABLE)
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=self.p["qos_depth"],
                         reliability=rel)
        wanted = {msgs.VELOCITY, *self.required, *inp.required_topics_for(m.channels)}
        types = dict(INPUT_TYPES)
        callbacks = {t: functools.partial(self._on_input, t) for t in msgs.TOPICS}
        if self.p["velocity_input"] == "odometry":
            types[msgs.VELOCITY] = Odometry
            callbacks[msgs.VELOCITY] = self._on_odometry
        raw = self.p["raw_messages"]
        if raw:  # bytes in, read by aicon_ros/cdr.py (rclpy's conversion only as a fallback)
            callbacks = {t: functools.partial(self._on_raw, t, types[t]) for t in msgs.TOPICS}
        self._odom_frame_checked = False
        self._markers = {}  # marker messages refilled every tick (markers.belief_markers)
        self.subs = [self.create_subscription(types[t], t, callbacks[t], qos, raw=raw)
                     for t in msgs.TOPICS if t in wanted]

        # ---- timers ----------------------------------------------------------------------
        self.tick_timer = self.create_timer(1.0 / self.p["rate"], self._on_timer)
        self.diag_timer = self.create_timer(self.p["diagnostics_period"], self._on_diag)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.partial_timer = self.create_timer(
            max(self.p["partial_set_timeout"], 1e-3), self._on_partial, clock=self._steady)
        self.partial_timer.cancel()
        self._partial_stamp = None

        # Start-up made ~10^6 long-lived objects (JAX, rclpy, traced code); a full GC pass
        # over them takes tens of ms and would land inside some tick. Freeze them out of
        # the collector; later garbage is still collected.
        gc.collect()
        gc.freeze()
        cache = f", compilation cache {self.cache_dir}" if self.cache_dir else ""
        age = process_age_s()
        ready = f"; ready {age:.2f} s after process start" if age is not None else ""
        what = f"controller {self.controller!r} on " if baseline else ""
        step = "" if baseline else f", step {self.runtime.tick.source}"
        self.get_logger().info(
            f"{what}model {m.name!r} ({self.kind} commands), trigger {self.p['trigger']}, "
            f"inputs {list(self.required)}; compiled and warmed up in "
            f"{self.warmup_s:.2f} s{step}{cache}{ready}")

    def _teardown(self):
        """Destroy what :meth:`_configure` made (the declared parameters stay)."""
        self._commanding = False
        for sub in getattr(self, "subs", []):
            self.destroy_subscription(sub)
        for timer in (getattr(self, name, None) for name in
                      ("tick_timer", "diag_timer", "partial_timer")):
            if timer is not None:
                self.destroy_timer(timer)
        for pub in (getattr(self, name, None) for name in
                    ("cmd_pub", "beliefs_pub", "status_pub", "markers_pub", "diag_pub")):
            if pub is not None:
                self.destroy_publisher(pub)
        self.subs = []
        self.tick_timer = self.diag_timer = self.partial_timer = None
        self.cmd_pub = self.beliefs_pub = self.status_pub = None
        self.markers_pub = self.diag_pub = None
        self.model = self.runtime = None

    def _start_commanding(self):
        """From inactive to active: a fresh filter (the robot was not ours while inactive) and
        watchdog, buffered sets dropped; the next complete set is answered."""
        self.runtime.reset()
        self.runtime.zero_action()
        self.watchdog.reset()
        self.assembler.discard()
        self._last_answer = None
        self._commanding = True

    # ---- helpers -------------------------------------------------------------------------
    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    # ---- inputs --------------------------------------------------------------------------
    def _on_input(self, topic, msg):
        self._cb_t0 = time.perf_counter()
        self._intake(topic, msgs.header_ns(msg), msgs.measurement_values(topic, msg))

    def _on_raw(self, topic, cls, data):
        self._cb_t0 = time.perf_counter()
        odometry = cls is Odometry
        try:
            stamp, values, child = cdr.read_measurement(topic, data, odometry)
        except cdr.CdrError:  # not plain CDR: rclpy's own conversion reads what it can
            try:
                msg = deserialize_message(data, cls)
            except Exception:  # noqa: BLE001 - undecodable: counted, never a crash
                self.assembler.topics[topic].counts["malformed"] += 1
                return
            if odometry:
                self._check_odom_frame(msg.child_frame_id)
            self._intake(topic, msgs.header_ns(msg), msgs.measurement_values(topic, msg))
            return
        if odometry:
            self._check_odom_frame(child)
        self._intake(topic, stamp, values)

    def _intake(self, topic, stamp, values):
        self._reanswer(stamp)
        now = self._now_ns()  # one clock read per message (a cold one costs ~10 µs)
        self.assembler.add(topic, stamp, now, values)
        self._after_input(now)

    def _on_odometry(self, msg):
        self._cb_t0 = time.perf_counter()
        self._check_odom_frame(msg.child_frame_id)
        self._intake(msgs.VELOCITY, msgs.header_ns(msg),
                     msgs.measurement_values(msgs.VELOCITY, msg))

    def _check_odom_frame(self, child):
        # The twist of an Odometry is in its child frame; the core wants the body frame. Say so
        # once when the two names differ (a driver may name its body frame otherwise).
        if self._odom_frame_checked:
            return
        self._odom_frame_checked = True
        if child and child != self.p["frame_id"]:
            self.get_logger().warning(
                f"velocity: Odometry child_frame_id {child!r} is not frame_id "
                f"{self.p['frame_id']!r}; its twist is used as the robot body velocity")

    def _reanswer(self, stamp):
        """A re-sent measurement of the step we already answered means our command was lost
        (lock-step would stall for ever): publish the same command again, without
        re-filtering. At most once per 0.2 s, as the sender re-sends every topic."""
        last = self._last_answer
        if last is None or stamp != last[0] or not self._commanding:
            return
        now = time.monotonic()
        if now - self._reanswered_at < 0.2:
            return
        self._reanswered_at = now
        self.reanswered += 1
        self._publish_command(last[1], last[0], "repeat")

    def _after_input(self, now=None):
        if self.assembler.time_resets != self._time_resets:
            self._time_resets = self.assembler.time_resets
            self.get_logger().warning("input stamps jumped back: source restarted its clock;"
                                      " filter reset to the prior")
            self.runtime.reset()
        if self.p["trigger"] == "timer" or not self._commanding:
            return  # (inactive: the buffers stay bounded, activation drops them)
        stamp = self.assembler.complete_stamp()
        if stamp is not None:
            if self._partial_stamp is not None:  # armed (an rcl call: skip it otherwise)
                self.partial_timer.cancel()
                self._partial_stamp = None
            self._control_tick(stamp, now)
        pending = self.assembler.pending_stamp()
        if pending is not None and pending != self._partial_stamp:
            self._partial_stamp = pending
            self.partial_timer.reset()

    def _on_partial(self):
        self.partial_timer.cancel()
        if not self._commanding:
            return
        pending = self.assembler.pending_stamp()
        if pending is None:
            self._partial_stamp = None
            return
        if pending != self._partial_stamp:  # a newer partial set: give it its full wait
            self._partial_stamp = pending
            self.partial_timer.reset()
            return
        self._partial_stamp = None
        self._control_tick(pending)

    # ---- ticks -----------------------------------------------------------------------
    def _watchdog(self, now=None) -> str:
        a = self.assembler
        now = self._now_ns() if now is None else now
        return self.watchdog.tick(now, a.oldest_required_receive_ns(),
                                  a.last_velocity, a.last_velocity_receive_ns)

    def _on_timer(self):
        if not self._commanding:
            return
        decision = self._watchdog()
        if decision == "zero":
            self._publish_zero()
        elif decision == "control" and self.p["trigger"] == "timer":
            self._control_tick(None)

    def _publish_zero(self):
        self.runtime.zero_action()
        self._publish_command(np.zeros(self.n_action), self._now_ns(), "zero")

    def _control_tick(self, stamp, now=None):
        """One tick on the set of ``stamp`` (None: the newest entries); ``now``: the node
        clock when the completing message arrived (None: read it)."""
        was = self.watchdog.state
        decision = self._watchdog(now)
        if decision != "control":
            # the set is older than input_timeout: drop it, the timer handles stopping
            self.assembler.discard(stamp)
            return
        if was in ("stopping", "quiet"):
            self.get_logger().info("inputs back: control resumes")
            self.runtime.zero_action()
        z, var, valid, answered = self.assembler.take(stamp)
        cmd, event, host, step_time = self.runtime.control(z, var, valid)
        out_stamp = answered if answered is not None else self._now_ns()
        self._publish_command(cmd, out_stamp, event)
        self._last_answer = (answered, cmd) if answered is not None else None
        # Latency of this command inside the node; everything below is off that path.
        t_pub = time.perf_counter()
        if event == "non_finite":
            self.get_logger().error("core produced a non-finite command: published zero",
                                    throttle_duration_sec=1.0)
        _, info, beliefs, cov = self.runtime.tick.unpack(host)
        stamp_to_pub = None
        if answered is not None and not self._clock_is_sim():
            stamp_to_pub = (self._now_ns() - answered) * 1e-9
        self.ticks += 1
        self.diag.on_tick(self._now_ns() * 1e-9, step_time)
        self.diag.on_latency(t_pub - self._cb_t0 if stamp is not None else None,
                             stamp_to_pub)
        reset = info["reset"]
        for name, r in zip(self.model.estimator_names, reset):
            if r:
                self.diag.on_estimator_reset(name, "non-finite state")
                self.get_logger().error(f"estimator {name!r} state non-finite: reset to prior",
                                        throttle_duration_sec=1.0)
        robot = beliefs.get("robot")
        speed = float(np.hypot(robot[0][0], robot[0][1])) if robot is not None else 0.0
        if cov is not None:
            self.diag.on_filter(cov, np.asarray(info["information"]), speed, out_stamp * 1e-9)
        if self.p["publish_beliefs"] and beliefs:
            self._publish_beliefs(beliefs, out_stamp)
        if self.p["publish_status"]:
            self._publish_status(cmd, info, step_time, out_stamp)
        if self.p["publish_markers"]:
            self._publish_markers(beliefs, cmd, out_stamp)

    def _clock_is_sim(self) -> bool:
        return self.get_clock().ros_time_is_active

    # ---- outputs ---------------------------------------------------------------------
    def _publish_command(self, cmd, ns, event):
        if self._cmd_writer is not None:
            self.cmd_pub.publish(self._cmd_writer.pack(cmd.tolist(), ns))
        else:
            msgs.fill_command(self._cmd_msg, self.kind, cmd.tolist(), ns, self.p["frame_id"])
            self.cmd_pub.publish(self._cmd_msg)
        self.diag.on_command(event)

    def _publish_beliefs(self, beliefs, ns):
        arr = EstimatorBeliefArray()
        msgs.fill_beliefs(arr, EstimatorBelief, ns, self.p["frame_id"], self.model.labels,
                          beliefs)
        self.beliefs_pub.publish(arr)

    def _publish_status(self, cmd, info, step_time, ns):
        msg = AiconStatus()
        if self.controller == "aicon":
            msgs.fill_status(msg, ns, self.model, cmd, info, step_time)
        else:  # a baseline has no goal: its name, the action and the step time
            msgs.fill_status(msg, ns, self.model, cmd, {}, step_time, name=self.controller)
        self.status_pub.publish(msg)

    def _publish_markers(self, beliefs, cmd, ns):
        target = beliefs.get("target")
        if target is not None:
            target = (*target, list(self.model.labels["target"]))
        arr = MarkerArray()
        markers.belief_markers(arr, Marker, Point, ns, self.p["frame_id"], target,
                               float(self.runtime.values.get("d_desired", np.nan)),
                               cmd if self.kind == "velocity" else None, reuse=self._markers)
        self.markers_pub.publish(arr)

    def _on_diag(self):
        now = self._now_ns()
        inputs = {}
        for topic, ts in self.assembler.topics.items():
            if topic not in self.required and not ts.counts:
                continue
            age = None if ts.last_receive_ns is None else (now - ts.last_receive_ns) * 1e-9
            inputs[topic] = {"age": age, "required": topic in self.required,
                             "counts": dict(ts.counts)}
        statuses = self.diag.statuses(now * 1e-9, inputs, self.watchdog.state)
        if self.runtime.recompiled:
            statuses[1].level = max(statuses[1].level, 1)
            statuses[1].message += "; the step was recompiled after warm-up"
        self.diag_pub.publish(to_msg(statuses, now, self.get_name()))

    # ---- parameters ------------------------------------------------------------------
    def _apply_node_params(self):
        """Hand the runtime-changeable node parameters to the watchdog and diagnostics."""
        self.watchdog.configure(self.p["input_timeout"], self.p["stop_speed"],
                                self.p["stop_ticks"])
        self.assembler.max_age_ns = int(self.p["velocity_max_age"] * 1e9)
        if self._cmd_writer is not None:  # frame_id may have changed: the layout with it
            self._cmd_writer = cdr.CommandWriter(
                self.kind, not isinstance(self._cmd_msg, Twist), self.p["frame_id"])
        self.diag.set_step_bands(self.p["step_time_warn"], self.p["step_time_error"])

    def _on_set_parameters(self, params):
        changes = [(prm.name, prm.value) for prm in params]
        if self.model is None:  # not configured: node parameters only (model ones come later)
            reason, node_up = check_specs(NODE_PARAM_BY_NAME, changes)
            reason = reason or validate_node_set({**self.p, **node_up})
            self._staged = (node_up, {}) if reason is None else ({}, {})
        else:
            reason, *self._staged = check_changes(self.p, self.model, self.runtime.values,
                                                  changes)
        return SetParametersResult(successful=reason is None, reason=reason or "")

    def _post_set_parameters(self, params):
        (node_up, model_up), self._staged = self._staged, ({}, {})
        self.p.update(node_up)
        if model_up:  # same layout, new values: the compiled step is reused
            self.runtime.set_values(model_up)
        if self.model is not None:
            self._apply_node_params()
        if not self._declaring:
            self.get_logger().info("parameters changed: " + ", ".join(
                f"{prm.name}={list(v) if hasattr(v, 'typecode') else v}"
                for prm in params for v in [prm.value]))


class AiconNode(AiconController, Node):
    """The controller node. ``AiconNode(**node_kwargs)`` (rclpy Node keyword arguments);
    raises ValueError on invalid start-up parameters. Configured and commanding from the
    constructor on."""

    def __init__(self, **node_kwargs):
        node_kwargs.setdefault("node_name", "aicon_node")
        Node.__init__(self, **node_kwargs)
        self._declare_node_params()
        self._configure()
        self._commanding = True


class ManagedAiconNode(AiconController, LifecycleNode):
    """aicon_node as a managed (lifecycle) node (``managed:=true``), driven through the standard
    lifecycle services (``<node>/change_state``, ``get_state``, ...; ``aicon-lifecycle``):

    * unconfigured: parameters declared (node parameters only), nothing else;
    * configure -> inactive: model loaded, tick compiled, subscribed and publishing
      diagnostics, no ticks and no commands;
    * activate -> active: a fresh filter, the next complete set is answered;
    * deactivate -> inactive: one zero command (the robot must not keep our last command),
      then none;
    * cleanup -> unconfigured: everything but the parameters destroyed;
    * shutdown (from any state) -> finalized: the process exits 0.

    A transition that raises (e.g. a bad model file) is logged and fails, leaving the state."""

    def __init__(self, **node_kwargs):
        name = node_kwargs.pop("node_name", "aicon_node")
        LifecycleNode.__init__(self, name, **node_kwargs)
        self._declare_node_params()
        from rclpy.task import Future

        self.finished = Future()  # done on shutdown: run_node then exits

    def _transition(self, what, action):
        try:
            action()
        except Exception as exc:  # reported here: rclpy swallows the exception
            self.get_logger().error(f"{what} failed: {type(exc).__name__}: {exc}")
            return TransitionCallbackReturn.FAILURE
        self.get_logger().info(f"{what}: done")
        return TransitionCallbackReturn.SUCCESS

    def on_configure(self, state):
        def configure():
            try:
                self._configure()
            except Exception:
                self._teardown()
                raise
        return self._transition("configure", configure)

    def on_activate(self, state):
        return self._transition("activate", self._start_commanding)

    def on_deactivate(self, state):
        def deactivate():
            self._publish_zero()
            self._commanding = False
        return self._transition("deactivate", deactivate)

    def on_cleanup(self, state):
        return self._transition("cleanup", self._teardown)

    def on_shutdown(self, state):
        def shutdown():
            if self.model is not None:
                self._teardown()
            if not self.finished.done():
                self.finished.set_result(0)
        return self._transition("shutdown", shutdown)

    def on_error(self, state):
        self._teardown()
        return TransitionCallbackReturn.SUCCESS  # back to unconfigured


def node_class(argv: list[str]):
    """AiconNode, or ManagedAiconNode when the ROS arguments set ``managed`` true (``-p`` or a
    params file, as rcl reads them)."""
    from aicon_ros.rosargs import parse_ros_args, split_ros_args

    ros = parse_ros_args(split_ros_args(list(argv[1:]))[1])
    ns = ros.remap("__ns") or ""
    node = ros.remap("__node") or "aicon_node"
    managed = ros.param("managed", node, "/" + ns.strip("/") if ns.strip("/") else "")
    return ManagedAiconNode if managed is True else AiconNode


def main(args: list[str] | None = None) -> int:
    from aicon_ros.params import help_requested
    from aicon_ros.rosutil import run_node

    argv = sys.argv if args is None else args
    if help_requested(argv):
        print(node_help("aicon-node", "\n\n".join(__doc__.split("\n\n")[:3])))
        return 0
    try:
        cls = node_class(argv)
    except Exception as exc:  # a params file that cannot be read: rcl would refuse it too
        print(f"aicon-node: error: {summary(exc)}", file=sys.stderr)
        return 1
    return run_node(cls, argv)


if __name__ == "__main__":
    sys.exit(main())
