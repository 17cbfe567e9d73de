"""Long-running nodes survive their surroundings (issue 11, item 5), against real processes:
sim_node in real-time mode, aicon_node, aicon-vision, the recorder.

1. the inputs stop (sim_node SIGKILLed) and come back (a new sim_node, its clock restarted),
   for aicon_node and aicon-vision; sim_node's own input (aicon_node) is killed and restarted;
2. the recorder is SIGKILLed and a new one records a new bag;
3. sim_node's ``reset`` is called 100 times while the graph runs in real time.

Every wait is a condition with a generous deadline; every process is stopped on the way out.
"""

from __future__ import annotations

import contextlib
import math
import os
import signal
from collections import Counter
from pathlib import Path

import pytest
from rosenv import TEST_JAX_CACHE, require_rclpy, ros_node, script, spawn, wait_for

rclpy = require_rclpy()

from aicon_msgs.msg import VisualMeasurementArray  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from geometry_msgs.msg import TwistStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402

from aicon_ros.nodes.params import NODE_PARAM_BY_NAME  # noqa: E402

CACHE = TEST_JAX_CACHE
RELIABLE = QoSProfile(depth=200, reliability=ReliabilityPolicy.RELIABLE)
LATCHED = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
SIM_MAX_NS = 10**12  # sim stamps start at 1 s; wall-clock stamps (zero commands) are ~1e18
START_UP = 120.0  # s: compile + discovery, two cores shared with anything else
STOP_TICKS = NODE_PARAM_BY_NAME["stop_ticks"].default  # the nodes run with their defaults
STEP_NS = 50_000_000  # the base scenario's dt
VISUAL = "visual_measurements"


def sim_cmd(ns, *params):
    cmd = [script("aicon-sim"), "--ros-args", "-r", f"__ns:={ns}", "-p", "scenario:=base",
           "-p", "mode:=realtime"]
    for p in params:
        cmd += ["-p", p]
    return cmd


def node_cmd(ns, *params):
    cmd = [script("aicon-node"), "--ros-args", "-r", f"__ns:={ns}",
           "-p", f"jax_cache_dir:={CACHE}", "-p", "diagnostics_period:=0.2"]
    for p in params:
        cmd += ["-p", p]
    return cmd


def stamp_ns(stamp) -> int:
    return stamp.sec * 10**9 + stamp.nanosec


class Probe:
    """The test's side of the graph under namespace `ns` (reliable subscriptions, lossless):
    commands, sim_node's velocity stamps and robot ground truth, aicon-vision's output stamps,
    aicon_node's input diagnostics, episode_stats and the reset client."""

    def __init__(self, probe, ns):
        n = probe.node
        self.probe = probe
        self.cmds = []  # (stamp ns, (vx, vy, wz)), in arrival order
        self.vel_stamps = []  # what sim_node published on velocity, in arrival order
        self.inputs = []  # aicon_node's "inputs" diagnostics: (level, message, values)
        self.stats = []  # episode_stats values dicts
        self.vision = []  # stamps aicon-vision published (on vision/visual_measurements)
        self.truth = []  # (stamp, (vx, vy)) of sim_node's ground_truth/robot
        n.create_subscription(VisualMeasurementArray, f"{ns}/vision/{VISUAL}",
                              lambda m: self.vision.append(stamp_ns(m.header.stamp)), RELIABLE)
        n.create_subscription(Odometry, f"{ns}/ground_truth/robot", self._on_truth, RELIABLE)
        n.create_subscription(TwistStamped, f"{ns}/cmd_vel", self._on_cmd, RELIABLE)
        n.create_subscription(TwistStamped, f"{ns}/velocity",
                              lambda m: self.vel_stamps.append(stamp_ns(m.header.stamp)),
                              RELIABLE)  # lossless: commands are checked against it
        n.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, 50)
        n.create_subscription(DiagnosticStatus, f"{ns}/episode_stats",
                              lambda m: self.stats.append({kv.key: kv.value for kv in m.values}),
                              LATCHED)
        self.reset = n.create_client(Trigger, f"{ns}/reset")

    def _on_cmd(self, m):
        t = m.twist
        self.cmds.append((stamp_ns(m.header.stamp), (t.linear.x, t.linear.y, t.angular.z)))

    def _on_truth(self, m):
        v = m.twist.twist.linear
        self.truth.append((stamp_ns(m.header.stamp), (v.x, v.y)))

    def _on_diag(self, arr):
        for s in arr.status:
            if s.name == "aicon_node: inputs":  # one aicon_node per test
                self.inputs.append((s.level[0], s.message, {kv.key: kv.value for kv in s.values}))

    def until(self, predicate, timeout, what, procs=()):
        """Spin until `predicate()`; fail at once (with its log) if a process of `procs` died."""
        def check():
            for proc in procs:
                assert proc.poll() is None, f"{proc.args[0]} exited:\n{proc.output()}"
            return predicate()
        return self.probe.spin_until(check, timeout, what)

    def sim_commands(self, since=0, until=None):
        """Commands [since:until] that answer a sim stamp (not the watchdog's zeros)."""
        return [c for c in self.cmds[since:until] if c[0] < SIM_MAX_NS]

    def timeout_state(self):
        return self.inputs[-1][2].get("timeout_state") if self.inputs else None

    def call_reset(self, timeout=30.0):
        future = self.reset.call_async(Trigger.Request())
        self.probe.spin_until(future.done, timeout, "reset answer")
        return future.result()


def all_finite(cmds):
    return all(math.isfinite(v) for _, c in cmds for v in c)


def increasing(stamps):
    return all(a < b for a, b in zip(stamps, stamps[1:]))


@pytest.fixture
def graph():
    """(ExitStack for processes, probe node): everything is stopped even when a test fails."""
    with contextlib.ExitStack() as stack, ros_node("survival_probe") as probe:
        yield stack, probe


def test_nodes_survive_their_inputs_stopping_and_restarting(graph):
    """Wall clock (as on a robot). sim_node (with its camera) is killed: aicon_node times out by
    its documented rule (at most stop_ticks zero commands, then silence; diagnostics ERROR "input
    timeout"), aicon-vision waits; a new sim_node (its clock back at 1 s) is answered by both.
    Then aicon_node is killed: sim_node steps on with the robot stopped (command_timeout) and
    follows a new aicon_node."""
    stack, ros_probe = graph
    ns = "/survive_inputs"
    p = Probe(ros_probe, ns)
    sim = ("camera:=true",)
    vision = [script("aicon-vision"), "--ros-args", "-r", f"__ns:={ns}",
              "-r", f"{VISUAL}:=vision/{VISUAL}"]  # beside sim_node's own, watched only
    node = stack.enter_context(spawn(node_cmd(ns)))
    sim1 = stack.enter_context(spawn(sim_cmd(ns, *sim)))
    front = stack.enter_context(spawn(vision))
    p.until(lambda: len(p.sim_commands()) >= 20 and len(p.vision) >= 20, START_UP,
            "commands and vision output from sim_node", (node, sim1, front))
    first = p.sim_commands()
    assert increasing([s for s, _ in first]) and increasing(p.vision)
    assert any(abs(v) > 1e-3 for _, c in first for v in c), "the robot was never commanded"

    os.killpg(sim1.pid, signal.SIGKILL)
    sim1.wait(timeout=10)
    killed_at = len(p.cmds)
    # the timeout as the node documents it: ERROR on inputs, zero commands, then quiet
    p.until(lambda: p.timeout_state() == "quiet", 30, "the input timeout to go quiet",
            (node, front))
    level, message, _ = p.inputs[-1]
    assert level == ord(DiagnosticStatus.ERROR), (level, message)
    assert message.startswith("input timeout (quiet)"), message

    def diagnostics_later(n=3):  # n more diagnostics periods
        seen = len(p.inputs)
        p.until(lambda: len(p.inputs) >= seen + n, 30, "diagnostics while quiet", (node, front))
    diagnostics_later()  # the last zero command is surely in
    quiet_at = len(p.cmds)
    zeros = [c for s, c in p.cmds[killed_at:] if s >= SIM_MAX_NS]
    assert 1 <= len(zeros) <= STOP_TICKS, zeros
    assert all(c == (0.0, 0.0, 0.0) for c in zeros), zeros
    diagnostics_later()  # quiet means silent
    assert len(p.cmds) == quiet_at and p.timeout_state() == "quiet"

    # a new sim_node: same topics, its clock back at 1 s (the nodes' time-reset rules)
    vel_before, vision_before = len(p.vel_stamps), len(p.vision)
    sim2 = stack.enter_context(spawn(sim_cmd(ns, *sim)))
    p.until(lambda: len(p.sim_commands(quiet_at)) >= 20 and len(p.vision) >= vision_before + 20,
            START_UP, "commands and vision output from the new sim_node", (node, sim2, front))
    resumed = p.sim_commands(quiet_at)
    stamps = [s for s, _ in resumed]
    assert increasing(stamps)
    # they answer the new inputs: every stamp is one the new sim_node published (its velocity
    # message may reach the probe after the command that answers it)
    p.until(lambda: set(stamps) <= set(p.vel_stamps[vel_before:]), 30,
            "commands answering sim_node 2's stamps", (node, sim2))
    assert stamps[0] < first[-1][0], "the new sim_node's clock restarted: stamps went back"
    assert any(abs(v) > 1e-3 for _, c in resumed for v in c)
    seen_again = p.vision[vision_before:]
    assert increasing(seen_again) and seen_again[0] < first[-1][0], seen_again[:8]
    p.until(lambda: p.timeout_state() == "active", 30, "diagnostics back to active", (node,))
    log = node.output()
    assert "input stamps jumped back" in log and "inputs back: control resumes" in log, log
    assert "[ERROR]" not in log, log

    # aicon_node dies: sim_node goes on stepping, the robot stopped after command_timeout
    os.killpg(node.pid, signal.SIGKILL)
    node.wait(timeout=10)

    def stopped_steps():  # the last command may still be on its way to the probe: look again
        stopped_from = max(s for s, _ in p.sim_commands()) + int(0.5e9) + 2 * STEP_NS
        return [v for t, v in p.truth if t > stopped_from]  # 0.5 s: default command_timeout
    p.until(lambda: len(stopped_steps()) >= 10, 30, "sim_node stepping without commands",
            (sim2, front))
    assert all(abs(vx) < 1e-9 and abs(vy) < 1e-9 for vx, vy in stopped_steps()), stopped_steps()
    # and a new aicon_node takes over
    node2 = stack.enter_context(spawn(node_cmd(ns)))
    after = len(p.cmds)
    p.until(lambda: len(p.sim_commands(after)) >= 20, START_UP, "commands of a new aicon_node",
            (node2, sim2, front))
    taken_over = [s for s, _ in p.sim_commands(after)]
    assert increasing(taken_over) and taken_over[0] > max(s for s, _ in p.sim_commands(0, after))
    p.until(lambda: set(taken_over) <= set(p.vel_stamps[vel_before:]), 30,
            "the new aicon_node answering sim_node 2's stamps", (node2, sim2))
    p.until(lambda: any(abs(v[0]) + abs(v[1]) > 1e-3 for t, v in p.truth if t > taken_over[0]),
            30, "the robot moving again", (node2, sim2))
    assert all_finite(p.cmds)
    for proc in (sim2, front, node2):
        assert "[ERROR]" not in proc.output(), proc.output()


def test_nodes_survive_the_recorder_dying_and_a_new_one(graph, tmp_path):
    """On sim time, as `aicon-run --realtime` runs: the recorder is SIGKILLed mid-episode; both
    nodes keep publishing; a new recorder records a new, complete bag. The killed one's bag has
    no metadata and no MCAP summary: the documented route is `aicon-bag repair`, which keeps
    every completed chunk."""
    from aicon_ros.bag.reader import read_topics
    from aicon_ros.bag.repair import needs_repair, repair
    from aicon_ros.tools.plan import graph_topics
    from sim_node.scenario import load_scenario, resolve_scenario_path

    stack, ros_probe = graph
    ns = "/survive_rec"
    p = Probe(ros_probe, ns)
    topics = graph_topics(load_scenario(resolve_scenario_path("base")), ns)

    def recorder(name):
        bag = tmp_path / name
        cmd = [script("aicon-bag"), "record", *(f"{t}:{typ}" for t, typ in topics),
               "-o", str(bag), "--flush-interval", "0.2", "--ros-args", "-p", "use_sim_time:=true"]
        return bag, stack.enter_context(spawn(cmd))

    names = [f"{ns}/cmd_vel", f"{ns}/velocity", f"{ns}/ground_truth/robot"]
    bag1, rec1 = recorder("bag1")
    node = stack.enter_context(spawn(node_cmd(ns, "use_sim_time:=true")))
    sim = stack.enter_context(spawn(sim_cmd(ns, "episode_steps:=100000")))
    nodes = (node, sim)
    p.until(lambda: len(p.cmds) >= 20, START_UP, "commands", (*nodes, rec1))
    # kill it only once a chunk with commands in it is on disk
    p.until(lambda: flushed_counts(bag1)[names[0]], 60,
            "a flushed chunk with commands in bag 1", (*nodes, rec1))
    on_disk = flushed_counts(bag1)  # at least this much must survive the kill
    os.killpg(rec1.pid, signal.SIGKILL)
    rec1.wait(timeout=10)
    killed_at = len(p.cmds)
    p.until(lambda: len(p.cmds) >= killed_at + 20, 60, "commands after the kill", nodes)

    bag2, rec2 = recorder("bag2")
    # "ready" means subscribed; matching the publishers can take seconds more under load
    p.until(lambda: min(flushed_counts(bag2)[t] for t in names) >= 10, START_UP,
            "10 messages of each topic flushed into bag 2", (*nodes, rec2))
    os.killpg(rec2.pid, signal.SIGINT)  # a clean stop: the bag is closed
    wait_for(lambda: rec2.poll() is not None, 30, what="recorder 2 to exit")
    assert rec2.returncode == 0, rec2.output()
    for proc in nodes:
        assert proc.poll() is None, proc.output()
        assert "[ERROR]" not in proc.output(), proc.output()
    assert all_finite(p.cmds)

    def probe_has(stamps):  # the bag may have a command that the probe still has to take
        p.until(lambda: set(stamps) <= {s for s, _ in p.cmds}, 30, "the bag's commands", nodes)

    # bag 2: finalised, readable, the graph's traffic of its time and nothing older
    assert (bag2 / "metadata.yaml").exists() and not needs_repair(bag2)
    got2 = read_topics(bag2, names)
    assert all(len(got2[t]) >= 10 for t in names), {t: len(v) for t, v in got2.items()}
    cmd2 = [stamp_ns(m.header.stamp) for _, m in got2[f"{ns}/cmd_vel"]]
    probe_has(cmd2)

    # bag 1: what a SIGKILLed recorder leaves (docstring of aicon_ros.bag.recorder)
    assert not (bag1 / "metadata.yaml").exists() and needs_repair(bag1)
    report = repair(bag1, tmp_path / "bag1_repaired")
    assert report.total > 0, report.text()
    assert all(report.messages.get(t, 0) >= n for t, n in on_disk.items()), (on_disk, report)
    got1 = read_topics(tmp_path / "bag1_repaired", names)
    cmd1 = [stamp_ns(m.header.stamp) for _, m in got1[f"{ns}/cmd_vel"]]
    assert cmd1
    probe_has(cmd1)
    assert max(cmd1) < min(cmd2), "bag 1 ends before bag 2 begins (sim time goes on)"


def flushed_counts(bag: Path) -> Counter:
    """Messages per topic in the completed chunks of the (still written) MCAP under `bag`."""
    from mcap.records import Channel, Message
    from mcap.stream_reader import StreamReader

    found, channels = Counter(), {}
    for path in bag.glob("*.mcap"):
        with open(path, "rb") as fh, contextlib.suppress(Exception):  # stops at the cut
            for record in StreamReader(fh, skip_magic=False).records:
                if isinstance(record, Channel):
                    channels[record.id] = record.topic
                elif isinstance(record, Message) and record.channel_id in channels:
                    found[channels[record.channel_id]] += 1
    return found


def test_reset_called_100_times_in_real_time(graph):
    """sim_node's reset (std_srvs/Trigger) 100 times in a row while the graph runs in real time
    on sim time: every call answers with the next episode and aicon_node answers that episode,
    both nodes live on and never send a non-finite command, and the last episode runs its
    episode_steps steps to episode_end."""
    stack, ros_probe = graph
    ns = "/survive_reset"
    steps = 40
    p = Probe(ros_probe, ns)
    node = stack.enter_context(spawn(node_cmd(ns, "use_sim_time:=true")))
    sim = stack.enter_context(spawn(sim_cmd(ns, f"episode_steps:={steps}")))
    nodes = (node, sim)
    p.until(lambda: len(p.cmds) >= 10, START_UP, "commands", nodes)
    assert p.reset.wait_for_service(timeout_sec=30)

    for i in range(1, 101):
        resp = p.call_reset()
        assert resp.success and resp.message.startswith(f"episode {i},"), (i, resp.message)
        t_last = int(resp.message.rsplit("t ", 1)[1].split()[0])  # "..., t <ns> ns"
        # the reset published the new episode's first step: aicon_node answers it (or a later
        # one) before the next call, so every reset lands in a running control loop
        p.until(lambda t=t_last: p.cmds and p.cmds[-1][0] >= t, 30,
                f"a command in episode {i}", nodes)
    before = len(p.cmds)
    # the last episode proceeds: step count from 0 to episode_steps, then episode_end
    p.until(lambda: any(s.get("episode") == "100" for s in p.stats), 60,
            "episode_stats of episode 100", nodes)
    last = next(s for s in p.stats if s.get("episode") == "100")
    assert int(last["steps"]) == steps and int(last["first_stamp_ns"]) == t_last, last
    # and aicon_node answered it
    answered = [s for s, _ in p.cmds[before:] if t_last <= s <= t_last + steps * STEP_NS]
    assert len(answered) >= steps // 2, (len(answered), steps)
    assert increasing(answered)
    assert all_finite(p.cmds)
    for proc in nodes:
        assert proc.poll() is None, proc.output()
        assert "[ERROR]" not in proc.output(), proc.output()
