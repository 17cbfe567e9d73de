"""aicon_node over real DDS (loopback), driven by a scripted publisher in this process.

One node process serves the timeout, fuzz and parameter tests (start-up compiles); the output
type switches need their own processes (read-only parameters).
"""

from __future__ import annotations

import math
import time

import pytest
from rosenv import TEST_JAX_CACHE, require_rclpy, ros_env, ros_node, script, spawn, wait_for

rclpy = require_rclpy()

from aicon_msgs.msg import (  # noqa: E402
    VisualMeasurement,
    VisualMeasurementArray,
)
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import Twist, TwistStamped  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402

CACHE = TEST_JAX_CACHE
SENSOR_QOS = QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT)


def node_cmd(ns, *params):
    cmd = [script("aicon-node"), "--ros-args", "-r", f"__ns:={ns}",
           "-p", f"jax_cache_dir:={CACHE}"]
    for p in params:
        cmd += ["-p", p]
    return cmd


class Driver:
    """Publishes measurement sets and records what the node answers."""

    def __init__(self, probe, ns, cmd_type=TwistStamped, cmd_topic="cmd_vel"):
        n = probe.node
        self.probe = probe
        self.vel_pub = n.create_publisher(TwistStamped, f"{ns}/velocity", SENSOR_QOS)
        self.vis_pub = n.create_publisher(VisualMeasurementArray, f"{ns}/visual_measurements",
                                          SENSOR_QOS)
        self.cmds = []  # (receive time, message)
        self.diags = []
        n.create_subscription(cmd_type, f"{ns}/{cmd_topic}",
                              lambda m: self.cmds.append((time.monotonic(), m)), 50)
        n.create_subscription(DiagnosticArray, "/diagnostics", self.diags.append, 50)

    def wait_ready(self, proc, timeout=90.0):
        def up():
            if proc.poll() is not None:
                raise RuntimeError(f"aicon-node exited:\n{proc.output()}")
            return (self.probe.node.count_subscribers(self.vel_pub.topic_name) > 0
                    and self.probe.node.count_subscribers(self.vis_pub.topic_name) > 0)
        self.probe.spin_until(up, timeout, "aicon_node subscriptions")

    def now_stamp(self):
        return self.probe.node.get_clock().now().to_msg()

    def publish(self, stamp=None, vel=(0.0, 0.0, 0.0), bearing=0.3, phi=2 * math.asin(1 / 15),
                bearing_rate=0.0, phi_rate=0.0):
        stamp = stamp or self.now_stamp()
        v = TwistStamped()
        v.header.stamp, v.header.frame_id = stamp, "base_link"
        v.twist.linear.x, v.twist.linear.y, v.twist.angular.z = vel
        a = VisualMeasurementArray()
        a.header.stamp, a.header.frame_id = stamp, "base_link"
        m = VisualMeasurement()
        m.header = a.header
        m.object_id, m.kind, m.visible = 0, VisualMeasurement.KIND_TARGET, True
        m.bearing, m.visual_angle = bearing, phi
        m.bearing_rate, m.visual_angle_rate = bearing_rate, phi_rate
        a.measurements = [m]
        self.vis_pub.publish(a)
        self.vel_pub.publish(v)
        return stamp

    def warm_up(self, proc, timeout=90.0):
        """Publish sets until the node answers one, then stop and wait until it has gone quiet
        (its watchdog's zero commands, then silence), and forget what it sent: a test starts
        on a node whose first step has run, not on its start-up (sets that arrive while the
        first step loads its executable on a loaded machine are dropped as stale)."""
        end = time.monotonic() + timeout
        while not self.cmds:
            if proc.poll() is not None or time.monotonic() > end:
                raise TimeoutError(f"no command from aicon_node:\n{proc.output()[-3000:]}")
            self.publish()
            self.probe.spin_for(0.05)
        self.probe.spin_until(lambda: self.cmds[-1][0] < time.monotonic() - 1.0, 20.0,
                              "aicon_node quiet after the warm-up")
        self.cmds.clear()

    def run(self, seconds, rate=20.0, **kw):
        """Publish sets at `rate` for `seconds`, spinning in between; returns the stamps."""
        stamps = []
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            stamps.append(self.publish(**kw))
            self.probe.spin_for(1.0 / rate)
        return stamps


def stamp_key(stamp):
    return (stamp.sec, stamp.nanosec)


def answered(cmds, stamps):
    """How many of `stamps` (sent) have a command carrying them."""
    return len({stamp_key(m.header.stamp) for _, m in cmds} & {stamp_key(s) for s in stamps})


def command_values(msg):
    t = msg.twist if hasattr(msg, "twist") else msg
    return (t.linear.x, t.linear.y, t.linear.z, t.angular.x, t.angular.y, t.angular.z)


@pytest.fixture(scope="module")
def base_node():
    ns = "/t_node"
    params = ["input_timeout:=0.3", "stop_ticks:=5", "stop_speed:=0.01",
              "diagnostics_period:=0.2"]
    with spawn(node_cmd(ns, *params)) as proc, ros_node("driver") as probe:
        drv = Driver(probe, ns)
        drv.wait_ready(proc)
        drv.warm_up(proc)
        yield proc, probe, drv, ns


def test_commands_answer_stamps_then_timeout_stops_and_resumes(base_node):
    proc, probe, drv, _ = base_node
    # Conditions with generous deadlines, not windows: under load answers arrive late (a set
    # lost on the best-effort sensor topics is not answered at all, hence 80 %, not all).
    stamps = drv.run(1.5)
    try:
        probe.spin_until(lambda: answered(drv.cmds, stamps) >= 0.8 * len(stamps), 20.0,
                         "commands carrying the answered stamps")
    except TimeoutError as exc:  # what the node logged says why (dropped sets are logged)
        raise AssertionError(f"{answered(drv.cmds, stamps)} of {len(stamps)} sets answered; "
                             f"aicon_node:\n{proc.output()[-3000:]}") from exc
    assert all(m.header.frame_id == "base_link" for _, m in drv.cmds)
    assert any(abs(v) > 1e-6 for _, m in drv.cmds for v in command_values(m))

    # stop publishing: zero commands (once per watchdog tick, at most stop_ticks), then silence.
    # The watchdog's commands answer no sent stamp; late answers to sent sets are not them.
    sent = {stamp_key(s) for s in stamps}

    def quiet_for(seconds):
        return bool(drv.cmds) and drv.cmds[-1][0] < time.monotonic() - seconds
    probe.spin_until(lambda: quiet_for(1.0), 20.0, "the node to go quiet after the stop")
    zeros = [m for _, m in drv.cmds if stamp_key(m.header.stamp) not in sent]
    assert 1 <= len(zeros) <= 6, len(zeros)
    assert all(all(v == 0.0 for v in command_values(m)) for m in zeros)

    # resume: control is back, answering the new stamps
    drv.cmds.clear()
    stamps = drv.run(1.0)
    probe.spin_until(lambda: answered(drv.cmds, stamps) >= 0.6 * len(stamps), 20.0,
                     "answers after resuming")
    assert proc.poll() is None


def test_resent_measurements_of_an_answered_step_repeat_its_command(base_node):
    # Lock-step senders re-send a step's measurements when its command was lost; the node must
    # answer again with the same command (not re-filter: that would count the data twice).
    _, probe, drv, _ = base_node
    drv.run(0.5)
    stamp = drv.publish(vel=(1.0, 0.5, 0.0), bearing_rate=0.05)
    key = (stamp.sec, stamp.nanosec)

    def answers():
        return [command_values(m) for _, m in drv.cmds
                if (m.header.stamp.sec, m.header.stamp.nanosec) == key]
    probe.spin_until(lambda: len(answers()) >= 1, 10.0, "first answer")
    probe.spin_for(0.3)
    drv.publish(stamp=stamp, vel=(1.0, 0.5, 0.0), bearing_rate=0.05)  # the re-send
    probe.spin_until(lambda: len(answers()) >= 2, 10.0, "repeated answer")
    first, again = answers()[:2]
    assert first == again


def test_fuzz_never_publishes_non_finite(base_node):
    proc, probe, drv, _ = base_node
    nan, inf = float("nan"), float("inf")
    drv.cmds.clear()
    drv.diags.clear()
    bad = [
        dict(vel=(nan, 0.0, 0.0)), dict(vel=(0.0, inf, 0.0)), dict(vel=(1e300, 0.0, -1e300)),
        dict(bearing=nan), dict(bearing=inf), dict(phi=-inf), dict(phi=1e12),
        dict(bearing_rate=1e308, phi_rate=nan), dict(bearing=-1e9, phi=0.0),
    ]
    t_end = time.monotonic() + 3.0
    k = 0
    from builtin_interfaces.msg import Time

    while time.monotonic() < t_end or k < 120:  # every case ten times, however slow
        case = k % 12
        if case < len(bad):
            drv.publish(**bad[case])
        elif case == 9:
            drv.publish(stamp=Time(sec=0, nanosec=0))  # zero stamp: re-stamped
        elif case == 10:
            old = drv.now_stamp()
            old.sec -= 100
            drv.publish(stamp=old)  # out of order: dropped
        else:
            drv.publish()
        k += 1
        probe.spin_for(0.02)

    def inputs():
        return [s for d in drv.diags for s in d.status if s.name.endswith(": inputs")]

    def rejected():  # counts are cumulative: the newest report has them all
        keys = {kv.key: kv.value for kv in inputs()[-1].values} if inputs() else {}
        return all(int(keys.get(k, 0)) > 0 for k in (
            "velocity.non_finite", "velocity.out_of_range", "visual_measurements.non_finite",
            "velocity.out_of_order", "velocity.zero_stamp"))
    probe.spin_until(lambda: len(drv.cmds) > 20 and rejected(), 20.0,
                     "commands and the rejections in the diagnostics")
    assert proc.poll() is None, proc.output()
    for _, m in drv.cmds:
        assert all(math.isfinite(v) for v in command_values(m))
        t = m.twist
        assert math.hypot(t.linear.x, t.linear.y) <= 8.0 + 1e-9 and abs(t.angular.z) <= 3.0 + 1e-9


def _set_params(probe, ns, **values):
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import GetParameters, SetParameters

    node = probe.node
    set_cli = node.create_client(SetParameters, f"{ns}/aicon_node/set_parameters")
    get_cli = node.create_client(GetParameters, f"{ns}/aicon_node/get_parameters")
    assert set_cli.wait_for_service(timeout_sec=10.0)
    req = SetParameters.Request()
    for name, v in values.items():
        pv = ParameterValue()
        if isinstance(v, float):
            pv.type, pv.double_value = ParameterType.PARAMETER_DOUBLE, v
        elif isinstance(v, str):
            pv.type, pv.string_value = ParameterType.PARAMETER_STRING, v
        req.parameters.append(Parameter(name=name, value=pv))
    fut = set_cli.call_async(req)
    probe.spin_until(fut.done, 10.0, "set_parameters")
    results = fut.result().results
    greq = GetParameters.Request(names=list(values))
    fut = get_cli.call_async(greq)
    probe.spin_until(fut.done, 10.0, "get_parameters")
    return results, fut.result().values


def test_parameter_validation_rejects_with_reason(base_node):
    _, probe, drv, ns = base_node
    results, now = _set_params(probe, ns, input_timeout=-1.0)
    assert not results[0].successful and results[0].reason
    assert now[0].double_value == pytest.approx(0.3)  # old value stays

    results, now = _set_params(probe, ns, **{"model_params.d_desired": -5.0})
    assert not results[0].successful and "> 0" in results[0].reason
    assert now[0].double_value == pytest.approx(10.0)

    results, now = _set_params(probe, ns, **{"model_params.dt": 0.1})
    assert not results[0].successful and "read-only" in results[0].reason
    assert now[0].double_value == pytest.approx(0.05)

    results, now = _set_params(probe, ns, trigger="timer")
    assert not results[0].successful

    results, now = _set_params(probe, ns, **{"model_params.d_desired": 7.5})
    assert results[0].successful, results[0].reason
    assert now[0].double_value == pytest.approx(7.5)

    # the node keeps controlling with the new value, without recompiling the step
    drv.cmds.clear()
    drv.diags.clear()
    drv.run(1.0)

    def steps():
        return [s for d in drv.diags for s in d.status if s.name.endswith(": step time")]
    probe.spin_until(lambda: len(drv.cmds) >= 10 and steps(), 20.0, "commands and step times")
    assert all("recompiled" not in s.message for s in steps())


def test_unstamped_twist():
    ns = "/t_twist"
    with spawn(node_cmd(ns, "stamped:=false")) as proc, ros_node("driver_twist") as probe:
        drv = Driver(probe, ns, cmd_type=Twist)
        drv.wait_ready(proc)
        drv.run(0.8)
        probe.spin_until(lambda: len(drv.cmds) >= 5, 20.0, "commands")
        assert all(isinstance(m, Twist) for _, m in drv.cmds)


DIFFDRIVE_TEST_MODEL = """
# Test model: the base model with a differential-drive robot (E2); the core's own E2 model is
# preferred when config/models has one.
name: test_diffdrive
extends: base
action:
  labels: [v_left, v_right]
  limits:
    - {indices: [0], param: wheel_v_max}
    - {indices: [1], param: wheel_v_max}
estimators:
  - name: robot
    labels: [vx, vy, wz]
    forward: r1_robot_velocity.differential_drive
    inputs: [action]
    process_noise: q_robot
    prior: {mean: prior_mean_robot, std: prior_std_robot}
  - target
params:
  gain: [0.1, 0.1]
  wheel_separation: 0.5
  wheel_v_max: 8.0
"""


def test_wheel_commands_with_diffdrive_model(tmp_path):
    from aicon_ros.core import model_names

    diff = [n for n in model_names() if "diff" in n or n.startswith("e2")]
    if diff:
        model = diff[0]
    else:
        model = str(tmp_path / "test_diffdrive.yaml")
        (tmp_path / "test_diffdrive.yaml").write_text(DIFFDRIVE_TEST_MODEL)
    from aicon_msgs.msg import WheelCommandStamped

    ns = "/t_wheels"
    with spawn(node_cmd(ns, f"model:={model}")) as proc, ros_node("driver_wheels") as probe:
        drv = Driver(probe, ns, cmd_type=WheelCommandStamped, cmd_topic="wheel_cmd")
        drv.wait_ready(proc)
        stamps = drv.run(1.0, bearing=0.5)
        probe.spin_until(lambda: len(drv.cmds) >= 5 and answered(drv.cmds, stamps), 20.0,
                         "wheel commands answering the sent stamps")
        assert all(math.isfinite(m.left_velocity) and math.isfinite(m.right_velocity)
                   for _, m in drv.cmds)
        assert all(abs(m.left_velocity) <= 8.0 + 1e-9 and abs(m.right_velocity) <= 8.0 + 1e-9
                   for _, m in drv.cmds)
        assert any(m.right_velocity != m.left_velocity for _, m in drv.cmds)
        # no velocity-command publisher for a wheel model
        assert probe.node.count_publishers(f"{ns}/cmd_vel") == 0
        wait_for(lambda: proc.poll() is None, 1.0)


def test_param_tool_lists_gets_sets_and_dumps_a_running_node(base_node, capsys, tmp_path):
    # aicon-param (what `ros2 param` does) against the plain node; its main() in this
    # process, the console script itself once
    import subprocess

    import yaml

    from aicon_ros.tools import param

    _, _, _, ns = base_node
    node = f"{ns}/aicon_node"

    def run(*args):
        capsys.readouterr()
        code = param.main(list(args))
        out, err = capsys.readouterr()
        return code, out, err

    code, out, _ = run("list", node)
    assert code == 0 and {"input_timeout", "model_params.d_desired", "use_sim_time"} <= set(
        out.split())
    proc = subprocess.run([script("aicon-param"), "get", node, "stop_ticks"], env=ros_env(),
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and proc.stdout.strip() == "5", proc.stderr
    code, out, err = run("set", node, "model_params.gain", "[6, 6, 1.5]")
    assert code == 0, err
    code, out, _ = run("get", node, "model_params.gain")
    assert yaml.safe_load(out) == [6.0, 6.0, 1.5]
    for name, value, reason in (("model_params.dt", "0.1", "read-only"),
                                ("input_timeout", "-1", "out of range"),
                                ("model_params.gain", "[1, 2]", "2 values, expected 3")):
        code, _, err = run("set", node, name, value)
        assert code == 1 and reason in err and len(err.strip().splitlines()) == 1, err
    code, _, err = run("get", node, "no_such_parameter")
    assert code == 1 and "no parameter 'no_such_parameter'" in err
    code, _, err = run("get", "/nobody/here", "x", "--timeout", "0.5")
    assert code == 1 and "not available" in err, err
    out_file = tmp_path / "dump.yaml"
    code, _, err = run("dump", node, "-o", str(out_file))
    assert code == 0, err
    dumped = yaml.safe_load(out_file.read_text())[node]["ros__parameters"]
    assert dumped["model_params"]["gain"] == [6.0, 6.0, 1.5] and dumped["stop_ticks"] == 5
    assert dumped["input_timeout"] == 0.3 and dumped["model"] == "base"
