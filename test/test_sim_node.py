"""sim_node over real DDS (loopback), driven by a scripted command publisher in this process.

One lock-step process serves the stepping, bad-command, episode, reset and parameter checks
(start-up compiles the world); realtime mode and start-up errors need their own processes.
"""

from __future__ import annotations

import os
import sys

import pytest
from rosenv import require_rclpy, spawn, wait_for

rclpy = require_rclpy()

from aicon_msgs.msg import VisualMeasurementArray  # noqa: E402
from diagnostic_msgs.msg import DiagnosticStatus  # noqa: E402
from geometry_msgs.msg import TwistStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue  # noqa: E402
from rcl_interfaces.srv import SetParameters  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from std_msgs.msg import UInt64  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
DT_NS = 50_000_000


def sim_cmd(ns, *params):
    cmd = [sys.executable, "-m", "sim_node.node", "--ros-args", "-r", f"__ns:={ns}"]
    for p in params:
        cmd += ["-p", p]
    return cmd


def ns_of(stamp):
    return stamp.sec * 1_000_000_000 + stamp.nanosec


class Harness:
    """Records what sim_node publishes; sends commands."""

    def __init__(self, probe, ns):
        n = probe.node
        self.probe, self.ns = probe, ns
        self.vel, self.vis, self.gt, self.clock, self.ends = {}, {}, {}, [], []
        self.stats = []
        n.create_subscription(TwistStamped, f"{ns}/velocity",
                              lambda m: self.vel.setdefault(ns_of(m.header.stamp), m), QOS)
        n.create_subscription(VisualMeasurementArray, f"{ns}/visual_measurements",
                              lambda m: self.vis.setdefault(ns_of(m.header.stamp), m), QOS)
        n.create_subscription(Odometry, f"{ns}/ground_truth/robot",
                              lambda m: self.gt.setdefault(ns_of(m.header.stamp), m), QOS)
        n.create_subscription(Clock, "/clock", lambda m: self.clock.append(ns_of(m.clock)), QOS)
        latched = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        n.create_subscription(UInt64, f"{ns}/episode_end", lambda m: self.ends.append(m.data),
                              latched)
        n.create_subscription(DiagnosticStatus, f"{ns}/episode_stats",
                              lambda m: self.stats.append({kv.key: kv.value for kv in m.values}),
                              latched)
        self.cmd_pub = n.create_publisher(TwistStamped, f"{ns}/cmd_vel", QOS)

    def newest(self):
        common = set(self.vel) & set(self.vis)
        return max(common) if common else None

    def wait_step(self, stamp, timeout=20.0, proc=None, truth=True):
        def seen():
            if proc is not None and proc.poll() is not None:
                raise RuntimeError(f"sim_node exited:\n{proc.output()}")
            return (stamp in self.vel and stamp in self.vis and stamp in self.clock
                    and (stamp in self.gt or not truth))
        self.probe.spin_until(seen, timeout, f"measurements at {stamp} ns")

    def send(self, stamp_ns, vx=0.0, vy=0.0, wz=0.0):
        m = TwistStamped()
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
        m.header.frame_id = "base_link"
        m.twist.linear.x, m.twist.linear.y, m.twist.angular.z = vx, vy, wz
        self.cmd_pub.publish(m)

    def call(self, srv_type, name, request, timeout=10.0):
        client = self.probe.node.create_client(srv_type, f"{self.ns}/{name}")
        self.probe.spin_until(lambda: client.service_is_ready(), timeout, f"service {name}")
        future = client.call_async(request)
        self.probe.spin_until(future.done, timeout, f"reply of {name}")
        return future.result()

    def set_param(self, name, value):
        p = Parameter(name=name, value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE,
                                                     double_value=float(value)))
        res = self.call(SetParameters, "sim_node/set_parameters",
                        SetParameters.Request(parameters=[p]))
        return res.results[0]


def pure_world_measurements(command):
    """θ, φ, vel of the base scenario (seed 0) at t0 and after one step with ``command``."""
    import jax

    from sim_node import scenario as S
    from sim_node import world as W

    params = S.load_scenario(S.resolve_scenario_path("base")).params
    state = jax.jit(W.init_world)(jax.random.PRNGKey(0), params)
    m0, _ = jax.jit(W.observe)(state, params)
    _, m1, _ = jax.jit(W.world_step)(state, jax.numpy.asarray(command), params)
    return [(float(m["target/theta"]), float(m["target/phi"]),
             [float(x) for x in m["vel"]]) for m in (m0, m1)]


def body_twist(odo):
    t = odo.twist.twist
    return (t.linear.x, t.linear.y, t.angular.z)


def test_lockstep_one_step_per_command_bad_commands_episode_and_reset(ros_probe):
    ns = "/sim_lockstep"
    h = Harness(ros_probe, ns)
    with spawn(sim_cmd(ns, "episode_steps:=6", "resend_period:=0.0"), cwd=REPO) as proc:
        t0 = 1_000_000_000  # start_time 1.0 s
        # Initial measurements and clock exist before any command (sent again when we
        # subscribe; ground truth is not repeated, so it may have gone before we joined).
        h.wait_step(t0, timeout=120.0, proc=proc, truth=False)
        m0 = h.vis[t0].measurements[0]
        assert m0.visible and 0.0 < m0.visual_angle < 0.2  # 1 m target 20 m away
        assert abs(m0.bearing) < 0.1  # facing the target (plus noise)

        h.send(t0, 2.0, 1.0, 0.5)
        h.wait_step(t0 + DT_NS)
        assert max(h.clock) == t0 + DT_NS  # /clock advanced by exactly dt
        vx, vy, wz = body_twist(h.gt[t0 + DT_NS])
        assert (vx, vy, wz) == pytest.approx((2.0, 1.0, 0.5), abs=1e-9)

        # The node runs exactly the pure world with the scenario's seed (same numbers as a
        # batched experiment with that seed).
        expected = pure_world_measurements([2.0, 1.0, 0.5])
        for k, (theta, phi, vel) in enumerate(expected):
            got = h.vis[t0 + k * DT_NS].measurements[0]
            assert (got.bearing, got.visual_angle) == (theta, phi)
            v = h.vel[t0 + k * DT_NS].twist
            assert (v.linear.x, v.linear.y, v.angular.z) == tuple(vel)

        # No command, a stale one, one from the future: no step.
        h.send(t0)  # stale: answers the previous step
        h.send(t0 + 5 * DT_NS)
        ros_probe.spin_for(0.7)
        assert h.newest() == t0 + DT_NS and max(h.clock) == t0 + DT_NS

        # NaN: the step happens, the robot stops where it is.
        h.send(t0 + DT_NS, float("nan"), 1.0, 0.0)
        h.wait_step(t0 + 2 * DT_NS)
        assert body_twist(h.gt[t0 + 2 * DT_NS]) == (0.0, 0.0, 0.0)
        p1, p2 = (h.gt[t0 + k * DT_NS].pose.pose.position for k in (1, 2))
        assert (p2.x, p2.y) == (p1.x, p1.y)

        # One step per command up to the episode end.
        for k in range(2, 6):
            h.send(t0 + k * DT_NS, 1.0, 0.0, 0.0)
            h.wait_step(t0 + (k + 1) * DT_NS)
        stamps = sorted(s for s in h.gt if s >= t0)
        assert stamps == [t0 + k * DT_NS for k in range(7)]
        ros_probe.spin_until(lambda: h.ends, 10.0, "episode_end")
        assert h.ends == [0]
        # sim_node's own count (published before episode_end, latched)
        ros_probe.spin_until(lambda: h.stats, 10.0, "episode_stats")
        st = h.stats[0]
        assert (st["episode"], st["steps"], st["first_stamp_ns"], st["dt_ns"]) == (
            "0", "6", str(t0), str(DT_NS))
        assert int(st["ignored_stale"]) >= 1 and int(st["ignored_future"]) >= 1
        h.send(t0 + 6 * DT_NS, 1.0)  # after the end: ignored
        ros_probe.spin_for(0.5)
        assert h.newest() == t0 + 6 * DT_NS

        # Reset: next episode; simulated time goes on.
        res = h.call(Trigger, "reset", Trigger.Request())
        assert res.success and "episode 1" in res.message
        t1 = t0 + 7 * DT_NS
        h.wait_step(t1)
        assert max(h.clock) == t1

        # Parameters: range-checked, read-only ones refused, with a reason.
        bad = h.set_param("lockstep_timeout", -1.0)
        assert not bad.successful and "out of range" in bad.reason
        ro = h.set_param("start_time", 5.0)
        assert not ro.successful
        # A stale command does not answer the step; the timeout then steps with the robot
        # stopped. The good command goes first, while there is no timeout: under load a
        # 0.3 s timeout could beat it.
        h.send(t1, 1.0, 2.0, 0.0)  # good one first: the robot moves
        h.wait_step(t1 + DT_NS)
        assert body_twist(h.gt[t1 + DT_NS])[0] == pytest.approx(1.0)
        ok = h.set_param("lockstep_timeout", 0.3)
        assert ok.successful, ok.reason
        h.send(t1, 1.0, 2.0, 0.0)  # stale (whether it arrives before the timeout or after)
        h.wait_step(t1 + 2 * DT_NS, timeout=10.0)
        assert body_twist(h.gt[t1 + 2 * DT_NS]) == (0.0, 0.0, 0.0)
        assert proc.poll() is None


def test_realtime_mode_stale_commands_stop_the_robot(ros_probe):
    ns = "/sim_realtime"
    h = Harness(ros_probe, ns)
    with spawn(sim_cmd(ns, "mode:=realtime", "command_timeout:=0.2", "episode_steps:=100000"),
               cwd=REPO) as proc:
        ros_probe.spin_until(lambda: proc.poll() is not None or len(h.gt) > 3, 120.0,
                             "realtime steps")
        assert proc.poll() is None, proc.output()
        # Answer each new step with a fresh command: the robot moves at 1 m/s.
        answered = set()

        def drive():
            s = h.newest()
            if s is not None and s not in answered:
                answered.add(s)
                h.send(s, 1.0, 0.0, 0.0)
            return len(answered) > 20

        ros_probe.spin_until(drive, 20.0, "20 answered steps")
        moving = [body_twist(h.gt[s])[0] for s in sorted(h.gt)[-5:]]
        assert max(moving) == pytest.approx(1.0)
        # Silence: after command_timeout (0.2 s simulated) the robot stops by itself.
        last = max(h.gt)
        ros_probe.spin_until(lambda: max(h.gt) > last + 10 * DT_NS, 10.0, "10 more steps")
        assert body_twist(h.gt[max(h.gt)]) == (0.0, 0.0, 0.0)
        stamps = sorted(h.clock)
        steps = [b - a for a, b in zip(stamps, stamps[1:], strict=False) if b != a]
        assert set(steps) == {DT_NS}  # one dt per tick, never a jump


@pytest.mark.parametrize("param, message", [
    ("mode:=fast", "not one of"),
    ("scenario:=no_such_scenario", "no scenario"),
])
def test_bad_start_parameters_exit_with_a_reason(param, message):
    with spawn(sim_cmd("/sim_bad", param), cwd=REPO) as proc:
        wait_for(lambda: proc.poll() is not None, 60.0, what="sim_node to exit")
        assert proc.returncode == 1
        assert message in proc.output()
