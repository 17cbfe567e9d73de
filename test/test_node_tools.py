"""aicon_node as a managed (lifecycle) node on a robot's inputs, and the tools that drive a
running node: aicon-lifecycle (states) and aicon-param (parameters; its tests against the plain
node are in test_aicon_node_ros.py).

The managed nodes run as launch/robot.launch.py runs aicon_node: trigger visual on
nav_msgs/Odometry at 50 Hz and visual measurements at 30 Hz, stamps unaligned. One node walks
the whole state machine; a second one loads the first one's `aicon-param dump`; a third is
stopped unconfigured: together a clean exit from every state.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import time

import pytest
from rosenv import TEST_JAX_CACHE, require_rclpy, ros_env, ros_node, script, spawn, wait_for

rclpy = require_rclpy()

from aicon_msgs.msg import VisualMeasurement, VisualMeasurementArray  # noqa: E402
from geometry_msgs.msg import TwistStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402

from aicon_ros.tools import lifecycle as lifecycle_tool  # noqa: E402
from aicon_ros.tools import param as param_tool  # noqa: E402

CACHE = TEST_JAX_CACHE
SENSOR_QOS = QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT)
NS = "/t_life"
NODE = f"{NS}/aicon_node"


def managed_cmd(*extra):
    return [script("aicon-node"), "--ros-args", "-r", f"__ns:={NS}", "-p", "managed:=true",
            "-p", f"jax_cache_dir:={CACHE}", "-p", "trigger:=visual",
            "-p", "velocity_input:=odometry", "-p", "input_timeout:=0.5", *extra]


class Robot:
    """Odometry at 50 Hz and camera measurements at 30 Hz, each stamped when sent; records the
    commands and the camera stamps sent."""

    def __init__(self, probe):
        n = probe.node
        self.probe = probe
        self.odom = n.create_publisher(Odometry, f"{NS}/velocity", SENSOR_QOS)
        self.visual = n.create_publisher(VisualMeasurementArray, f"{NS}/visual_measurements",
                                         SENSOR_QOS)
        self.cmds = []  # (receive time, message)
        self.frames = []  # (send time, stamp key) of camera frames
        n.create_subscription(TwistStamped, f"{NS}/cmd_vel",
                              lambda m: self.cmds.append((time.monotonic(), m)), 50)
        self._next = (time.monotonic(), time.monotonic() + 0.007)

    def subscribed(self):
        n = self.probe.node
        return n.count_subscribers(f"{NS}/velocity") and n.count_subscribers(
            f"{NS}/visual_measurements")

    def drive(self, seconds):
        """Publish for `seconds`, spinning in between."""
        end = time.monotonic() + seconds
        next_odom, next_cam = self._next
        while time.monotonic() < end:
            now = time.monotonic()
            clock = self.probe.node.get_clock()
            if now >= next_odom:
                o = Odometry()
                o.child_frame_id = "base_link"
                o.twist.twist.linear.x = 0.2
                o.header.stamp = clock.now().to_msg()
                self.odom.publish(o)
                next_odom = max(next_odom + 0.02, now)
            if now >= next_cam:
                a = VisualMeasurementArray()
                m = VisualMeasurement(object_id=0, kind=0, visible=True, bearing=0.3,
                                      visual_angle=2 * math.asin(1 / 15))
                a.measurements = [m]
                a.header.stamp = m.header.stamp = clock.now().to_msg()
                self.visual.publish(a)
                self.frames.append((now, (a.header.stamp.sec, a.header.stamp.nanosec)))
                next_cam = max(next_cam + 1 / 30, now)
            self.probe.executor.spin_once(
                timeout_sec=max(0.0, min(0.005, min(next_odom, next_cam) - time.monotonic())))
        self._next = (next_odom, next_cam)

    def commands_since(self, t):
        return [m for when, m in self.cmds if when >= t]


def key(msg):
    return (msg.header.stamp.sec, msg.header.stamp.nanosec)


def tool(module, *args, capsys):
    """A tool's main() in this process (same code as the console script); (code, out, err)."""
    capsys.readouterr()
    code = module.main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


def run_script(*args):
    proc = subprocess.run([script(args[0]), *args[1:]], env=ros_env(), capture_output=True,
                          text=True, timeout=120)
    return proc.returncode, proc.stdout, proc.stderr


def state(capsys):
    code, out, err = tool(lifecycle_tool, "get", NODE, capsys=capsys)
    assert code == 0, err
    return out.split()[0]


def set_state(transition, capsys):
    code, out, err = tool(lifecycle_tool, "set", NODE, transition, "--timeout", "120",
                          capsys=capsys)
    assert code == 0, err
    return out


def interrupt_cleanly(proc):
    os.killpg(proc.pid, signal.SIGINT)
    wait_for(lambda: proc.poll() is not None, 30.0, what="exit after SIGINT")
    out = proc.output()
    assert proc.returncode == 0 and "Traceback" not in out, out


@pytest.fixture(scope="module")
def dump_file(tmp_path_factory):
    return tmp_path_factory.mktemp("dump") / "aicon_node.yaml"


def test_lifecycle_commands_only_when_active_and_shuts_down_from_inactive(capsys, dump_file):
    with spawn(managed_cmd()) as proc, ros_node("robot") as probe:
        robot = Robot(probe)
        # unconfigured: the lifecycle services answer (the installed console script), nothing
        # else exists yet
        wait_for(lambda: run_script("aicon-lifecycle", "get", NODE)[1].startswith(
            "unconfigured"), 60.0, what="the managed node's lifecycle services")
        assert not robot.subscribed()
        # discovery is asynchronous: the tool lists what its new node has seen so far
        listed = []

        def lists_node():
            listed[:] = [tool(lifecycle_tool, "nodes", capsys=capsys)]
            return listed[0][0] == 0 and NODE in listed[0][1].split()

        wait_for(lists_node, 60.0, what=f"aicon-lifecycle nodes listing {NODE}")

        # configure -> inactive: compiled and subscribed, but no command for any input
        set_state("configure", capsys)
        assert state(capsys) == "inactive"
        probe.spin_until(robot.subscribed, 30.0, "subscriptions of the inactive node")
        t_inactive = time.monotonic()
        robot.drive(1.5)
        assert robot.commands_since(t_inactive) == []

        # runtime parameters on the configured node (the console script once, for real)
        code, out, err = run_script("aicon-param", "set", NODE, "model_params.d_desired", "7")
        assert code == 0, err  # an integer for a double parameter: given as a double
        code, _, err = tool(param_tool, "set", NODE, "model_params.d_desired", "-5",
                            capsys=capsys)
        assert code == 1 and "must be > 0" in err and len(err.strip().splitlines()) == 1, err
        code, out, _ = tool(param_tool, "get", NODE, "model_params.d_desired", capsys=capsys)
        assert code == 0 and float(out) == 7.0
        code, out, err = tool(param_tool, "dump", NODE, "-o", str(dump_file), capsys=capsys)
        assert code == 0 and dump_file.exists(), err

        # activate -> commands, the first within one camera frame of the activation
        set_state("activate", capsys)
        t_active = time.monotonic()
        first_frames = len(robot.frames)
        probe.spin_until(lambda: (robot.drive(0.1), robot.commands_since(t_active))[1], 30.0,
                         "a command after activation")
        sent_after = [k for _, k in robot.frames[first_frames:first_frames + 2]]
        assert key(robot.commands_since(t_active)[0]) in sent_after
        robot.drive(1.0)
        answered = {key(m) for m in robot.commands_since(t_active)}
        assert len(answered & {k for _, k in robot.frames[first_frames:]}) >= 10

        # deactivate -> a zero command (stop the robot), then silence while inputs go on.
        # (Zero commands stamped before the transition returned are the watchdog's and the
        # deactivation's: no inputs went out while this thread waited for the tool.)
        set_state("deactivate", capsys)
        t_off, t_off_ns = time.monotonic(), probe.node.get_clock().now().nanoseconds
        sent_before = {k for _, k in robot.frames}  # answers to these may still be on the way
        robot.drive(1.5)
        late = [m for m in robot.commands_since(t_off) if key(m) not in sent_before]
        assert all(m.twist.linear.x == m.twist.linear.y == m.twist.angular.z == 0.0
                   and m.header.stamp.sec * 10**9 + m.header.stamp.nanosec <= t_off_ns
                   for m in late), late

        # cleanup -> unconfigured; not activatable from there (one line, exit 1)
        set_state("cleanup", capsys)
        assert state(capsys) == "unconfigured"
        code, _, err = tool(lifecycle_tool, "set", NODE, "activate", capsys=capsys)
        assert code == 1 and "no transition 'activate' from state unconfigured" in err, err
        # configure again (the parameters declared the first time are kept) -> shutdown
        set_state("configure", capsys)
        code, out, _ = tool(param_tool, "get", NODE, "model_params.d_desired", capsys=capsys)
        assert float(out) == 7.0
        # shutdown through the console script: it returns once the node has left the graph.
        # (In a process of its own, so a DDS hang in tearing down the tool's participant
        # while the node's goes away would be a timeout here, not a stuck test run.)
        code, out, err = run_script("aicon-lifecycle", "set", NODE, "shutdown", "--timeout", "60")
        assert code == 0 and "Transitioning successful" in out, err
        assert "still on the graph" not in err, err
        wait_for(lambda: proc.poll() is not None, 30.0, what="exit after shutdown")
        assert proc.returncode == 0 and "Traceback" not in proc.output(), proc.output()


def test_dumped_parameters_load_back_and_sigint_from_active_is_clean(capsys, dump_file):
    assert dump_file.exists(), "needs the dump of the test before"
    with spawn(managed_cmd("--params-file", str(dump_file))) as proc, ros_node("robot2") as probe:
        robot = Robot(probe)
        wait_for(lambda: run_script("aicon-lifecycle", "get", NODE)[1].startswith(
            "unconfigured"), 60.0, what="the managed node's lifecycle services")
        set_state("configure", capsys)
        code, out, _ = tool(param_tool, "dump", NODE, capsys=capsys)
        assert code == 0
        import yaml

        again = yaml.safe_load(out)[NODE]["ros__parameters"]
        before = yaml.safe_load(dump_file.read_text())[NODE]["ros__parameters"]
        assert again == before and again["model_params"]["d_desired"] == 7.0
        set_state("activate", capsys)
        t_active = time.monotonic()
        probe.spin_until(lambda: (robot.drive(0.1), robot.commands_since(t_active))[1], 30.0,
                         "a command after activation")
        interrupt_cleanly(proc)


def test_sigint_while_unconfigured_is_clean():
    with spawn(managed_cmd()) as proc:
        wait_for(lambda: run_script("aicon-lifecycle", "get", NODE)[1].startswith(
            "unconfigured"), 60.0, what="the managed node's lifecycle services")
        interrupt_cleanly(proc)
