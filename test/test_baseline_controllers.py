"""The paper's baselines as aicon_node's controller (parameter ``controller``).

Three levels, cheapest first: the runtime on poisoned inputs, state and params (no ROS); the
node in this process on a fake clock (stale, NaN, timeout through its own callbacks; no DDS);
one short recorded lock-step graph episode per baseline (``aicon-run --controller``).
"""

from __future__ import annotations

import gc
import json
import math

import numpy as np
import pytest
from rosenv import TEST_JAX_CACHE, require_rclpy, ros_env, script, wait_for

from aicon_ros.nodes.controllers import (
    HAND,
    LEARNED,
    BaselineRuntime,
    baseline_runtime,
    controller_model,
)
from aicon_ros.nodes.inputs import InputLimits, MeasurementAssembler, required_topics_for
from aicon_ros.nodes.runtime import host_defaults

BASELINES = (*HAND, *LEARNED)
CACHE = TEST_JAX_CACHE
V_MAX, OMEGA_MAX = 8.0, 3.0  # the base model's limits (the baselines' model or testbed)
PHI = 2 * math.asin(1 / 15)  # the 1 m target at 15 m


def within_limits(cmd) -> bool:
    vx, vy, wz = (float(c) for c in cmd)
    return (all(math.isfinite(c) for c in (vx, vy, wz))
            and math.hypot(vx, vy) <= V_MAX + 1e-9 and abs(wz) <= OMEGA_MAX + 1e-9)


@pytest.fixture(scope="module")
def runtimes():
    from aicon_ros.jaxsetup import enable_compilation_cache

    enable_compilation_cache(CACHE)  # what the node does; this process's later compiles too
    out = {}
    for name in BASELINES:
        m = controller_model(name)
        rt = baseline_runtime(name, m, host_defaults(m))
        rt.warm_up()
        out[name] = rt
    return out


def flat(rt, z_value=0.1, valid=True):
    m = rt.model
    z = np.concatenate([np.full(n, z_value) for n in m.channels.values()])
    return z, np.full(z.shape, np.nan), np.full(len(m.channels), valid)


@pytest.mark.parametrize("name", BASELINES)
def test_runtime_never_commands_non_finite_or_beyond_limits(runtimes, name):
    rt = runtimes[name]
    rt.reset()
    assembler = MeasurementAssembler(rt.model.channels, required_topics_for(rt.model.channels),
                                     InputLimits(100.0, 100.0, 100.0, 64))
    ok = dict(object_id=0, kind=0, visible=True, bearing=0.3, visual_angle=PHI,
              bearing_rate=0.01, visual_angle_rate=-0.01)
    from aicon_ros.messages import VisualObject

    def tick(k, vel=(0.5, 0.0, 0.0), **visual):
        stamp = 1_000_000_000 + k * 50_000_000
        assembler.add_velocity(stamp, stamp, *vel)
        assembler.add_visual(stamp, stamp, [VisualObject(**dict(ok, **visual))])
        assert assembler.complete_stamp() == stamp
        z, var, valid, _ = assembler.take(stamp)
        cmd, event, _, _ = rt.control(z, var, valid)
        return cmd, event, valid

    nan, inf = math.nan, math.inf
    bad = [dict(vel=(nan, 0.0, 0.0)), dict(vel=(1e3, 0.0, -inf)), dict(vel=(0.0, 1e3, 0.0)),
           dict(bearing=nan), dict(visual_angle=-inf),
           dict(bearing_rate=1e308, visual_angle_rate=nan)]
    for k in range(30):  # every other set has one of the bad values
        cmd, event, valid = tick(k, **(bad[k // 2 % len(bad)] if k % 2 else {}))
        assert within_limits(cmd), (k, cmd)
        if k % 2:
            assert not valid.all(), "a rejected value masks its channel"
    assert any(abs(c) > 1e-6 for c in cmd), "the controller acts on valid measurements"
    counts = assembler.reject_counts()
    assert counts["velocity"]["non_finite"] > 0 and counts["velocity"]["out_of_range"] > 0
    assert counts["visual_measurements"]["non_finite"] > 0

    # Worse than the assembler lets through: non-finite values marked valid, a non-finite
    # state, non-finite limits. Never a non-finite command; the last one is the guard's zero.
    rt.reset()
    cmd, _, _, _ = rt.control(*flat(rt, nan))
    assert within_limits(cmd)
    ctrl, held = rt.state
    rt.state = (ctrl._replace(mean=np.full(ctrl.mean.shape, nan)) if name in HAND
                else _poison(ctrl), held)
    cmd, _, _, _ = rt.control(*flat(rt))
    assert within_limits(cmd)
    v_max = rt.values["v_max"]
    try:
        rt.set_values({"v_max": nan})
        cmd, event, _, _ = rt.control(*flat(rt))
        assert event == "non_finite" and not np.any(cmd), (event, cmd)
        if name in HAND:  # the filter is told the zero command it got
            assert not np.any(np.asarray(rt.state[0].action))
    finally:
        rt.set_values({"v_max": v_max})
    cmd, _, _, _ = rt.control(*flat(rt))
    assert within_limits(cmd)
    assert not rt.recompiled, "new values reuse the compiled step"


def _poison(ctrl):
    """A learned policy's state with NaN where it has any (the LSTM's h, c)."""
    import jax

    return jax.tree_util.tree_map(lambda x: np.full(np.shape(x), np.nan), ctrl)


@pytest.mark.parametrize("name", BASELINES)
def test_broken_policy_params_give_a_zero_command(runtimes, name):
    rt = runtimes[name]
    rt.reset()
    saved = rt.params
    try:
        if name in HAND:
            rt.params = saved._replace(policy=saved.policy._replace(k_lon=np.float64(np.nan)))
        else:
            rt.params = saved._replace(weights={k: np.full(np.shape(v), np.nan)
                                                for k, v in saved.weights.items()})
        cmd, _, _, _ = rt.control(*flat(rt))
        assert not np.any(cmd), cmd
    finally:
        rt.params = saved


@pytest.mark.parametrize("algo", LEARNED)
def test_shipped_actor_npz_is_the_zip_policy(algo):
    """The node loads the learned actors without torch from <algo>_actor.npz: exactly the
    weights of the shipped SB3 model."""
    from aicon_ros.baselines.learned import actor_weights, load_actor, load_sb3

    npz, zipped = load_actor(algo), actor_weights(load_sb3(algo).policy)
    assert sorted(npz) == sorted(zipped)
    for k in npz:
        assert np.array_equal(npz[k], zipped[k]), k


# ---- the node, in this process, on a fake clock ---------------------------------------------

class FakePublisher:
    def __init__(self):
        self.sent = []  # (stamp ns, [vx, vy, wz])

    def publish(self, msg):
        if isinstance(msg, bytes):  # raw_messages (the default): the CDR the node wrote
            from geometry_msgs.msg import TwistStamped
            from rclpy.serialization import deserialize_message

            msg = deserialize_message(msg, TwistStamped)
        s = msg.header.stamp
        t = msg.twist
        self.sent.append((s.sec * 1_000_000_000 + s.nanosec,
                          [t.linear.x, t.linear.y, t.angular.z]))


@pytest.fixture(scope="module")
def rclpy_context():
    rclpy = require_rclpy()
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    yield ctx
    ctx.try_shutdown()
    gc.unfreeze()  # the node froze this process's objects out of the collector


@pytest.mark.parametrize("name", BASELINES)
def test_node_treats_bad_input_to_a_baseline_like_aicon(rclpy_context, name):
    from aicon_msgs.msg import VisualMeasurement, VisualMeasurementArray
    from geometry_msgs.msg import TwistStamped
    from rclpy.parameter import Parameter

    from aicon_ros.nodes.aicon_node import AiconNode

    def make(**params):
        return AiconNode(context=rclpy_context, node_name=f"baseline_{name}",
                         parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])

    with pytest.raises(ValueError, match="fixed by the baseline"):
        make(controller=name, model="no_r3")
    params = {"controller": name, "input_timeout": 0.3, "stop_ticks": 3, "stop_speed": 0.0,
              "jax_cache_dir": CACHE}
    if name in HAND:
        params["policy_params.k_yaw"] = 1.5
    node = make(**params)
    try:
        assert node.controller == name and isinstance(node.runtime, BaselineRuntime)
        if name in HAND:
            assert node.runtime.policy["k_yaw"] == 1.5
        clock = [10_000_000_000]
        node._now_ns = lambda: clock[0]  # receive times and the watchdog on our clock
        pub = node.cmd_pub = FakePublisher()

        def send(stamp_ns, vel=(0.5, 0.0, 0.0), bearing=0.3):
            sec, nsec = divmod(stamp_ns, 1_000_000_000)
            v = TwistStamped()
            v.header.stamp.sec, v.header.stamp.nanosec = sec, nsec
            v.twist.linear.x, v.twist.linear.y, v.twist.angular.z = vel
            a = VisualMeasurementArray()
            a.header = v.header
            m = VisualMeasurement()
            m.header = v.header
            m.object_id, m.kind, m.visible = 0, VisualMeasurement.KIND_TARGET, True
            m.bearing, m.visual_angle, m.bearing_rate, m.visual_angle_rate = bearing, PHI, 0., 0.
            a.measurements = [m]
            node._on_input("visual_measurements", a)
            node._on_input("velocity", v)

        def run(n, **kw):
            stamps = []
            for _ in range(n):
                clock[0] += 50_000_000
                send(clock[0], **kw)
                stamps.append(clock[0])
            return stamps

        stamps = run(10)
        assert [s for s, _ in pub.sent] == stamps, "each set answered with its stamp"
        assert all(within_limits(c) for _, c in pub.sent)
        assert any(abs(x) > 1e-6 for _, c in pub.sent for x in c)

        # NaN: the channel is rejected, the command stays finite; stale: no answer
        pub.sent.clear()
        stamps = run(4, vel=(math.nan, 0.0, 0.0)) + run(4, bearing=math.inf)
        send(clock[0] - 2_000_000_000)  # out of order
        assert [s for s, _ in pub.sent] == stamps
        assert all(within_limits(c) for _, c in pub.sent)
        counts = node.assembler.reject_counts()
        assert counts["velocity"]["non_finite"] == 4
        assert counts["visual_measurements"]["non_finite"] == 4
        assert counts["velocity"]["out_of_order"] >= 1

        # timeout: zero commands (stop_ticks of them), then silence
        pub.sent.clear()
        for _ in range(10):
            clock[0] += 100_000_000
            node._on_timer()
        assert len(pub.sent) == 3 and all(c == [0.0, 0.0, 0.0] for _, c in pub.sent), pub.sent
        assert node.watchdog.state == "quiet"

        # inputs back: control resumes
        pub.sent.clear()
        stamps = run(5)
        assert [s for s, _ in pub.sent] == stamps
        assert any(abs(x) > 1e-6 for _, c in pub.sent for x in c)
        assert not node.runtime.recompiled
    finally:
        node.destroy_node()


# ---- aicon-run --controller: the plan -----------------------------------------------------------

def test_aicon_run_swaps_only_the_controller(tmp_path, capsys):
    from aicon_ros.tools import run

    def plan(*argv):
        return run.plan_from_argv([*argv, "--out", str(tmp_path)])[0]

    aicon, hand = plan("base"), plan("base", "--controller", "parallax_only")
    assert (aicon.controller, hand.controller, hand.model) == ("aicon", "parallax_only", "no_r4")
    node = hand.commands["aicon_node"]
    assert "controller:=parallax_only" in node and not any(a.startswith("model:=") for a in node)
    # everything but the controller choice is the same graph, recorded the same way
    assert [a for a in node if a != "controller:=parallax_only"] == [
        a for a in aicon.commands["aicon_node"] if a != "model:=base"]
    assert hand.commands["sim_node"] == aicon.commands["sim_node"]
    assert "controller=parallax_only" in hand.commands["recorder"]
    assert plan("base", "--controller", "ppo").title == "base / ppo (lockstep)"
    for argv, why in ((["base", "--controller", "ppo", "--model", "no_r4"], "fixes its own"),
                      (["e2_diffdrive", "--controller", "ppo"], "diffdrive actuation")):
        assert run.main([*argv, "--out", str(tmp_path / "x")]) == 2
        assert why in capsys.readouterr().err


# ---- one recorded lock-step graph episode per baseline -----------------------------------------

# sim_node has no compilation-cache parameter: JAX's own variables give its world a persistent
# cache here, so the episodes compile it once (per machine, not per test run). aicon_node uses
# its own (jax_cache_dir, default ~/.cache/aicon_ros/jax).
JAX_CACHE_ENV = {"JAX_COMPILATION_CACHE_DIR": CACHE,
                 "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS": "0",
                 "JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES": "0"}
STEPS = 60


@pytest.fixture(scope="module")
def episodes(tmp_path_factory):
    """All four episodes at once (start-up dominates; together they take about half the time),
    each aicon-run in a ROS domain of its own (it allocates one when none is set)."""
    require_rclpy()
    from aicon_ros.rosutil import start_process, stop_process_group

    root = tmp_path_factory.mktemp("baseline_episodes")
    env = ros_env(JAX_CACHE_ENV)
    env.pop("ROS_DOMAIN_ID")
    env.pop("AICON_TEST_DOMAIN_ID", None)
    procs = {name: start_process(
        [script("aicon-run"), "base", "--controller", name, "--steps", str(STEPS),
         "--no-plot", "--quiet", "--out", str(root / name)], env, root / f"{name}.txt")
        for name in BASELINES}
    try:
        wait_for(lambda: all(p.poll() is not None for p in procs.values()), 480.0,
                 what="the baseline episodes")
    finally:
        for proc in procs.values():
            stop_process_group(proc)
    yield {name: (proc.returncode, root / name, (root / f"{name}.txt").read_text())
           for name, proc in procs.items()}


@pytest.mark.parametrize("name", BASELINES)
def test_baseline_runs_a_recorded_lockstep_episode(episodes, name):
    from aicon_ros.bag.reader import read_topics

    rc, out, text = episodes[name]
    assert rc == 0, text
    assert f"controller {name}" in text
    summary = json.loads((out / "summary.json").read_text())
    assert summary["ok"] and summary["controller"] == name and summary["steps"] >= STEPS

    got = read_topics(out / "bag", ["/cmd_vel", "/velocity", "/aicon/status"])
    sets = {t for t, _ in got["/velocity"]}
    cmds = got["/cmd_vel"]
    assert len(sets) == STEPS + 1 and {t for t, _ in cmds} == sets, "every step answered"
    for _, m in cmds:
        assert within_limits([m.twist.linear.x, m.twist.linear.y, m.twist.angular.z]), m
    assert any(abs(m.twist.linear.x) + abs(m.twist.linear.y) > 1e-3 for _, m in cmds)
    status = [m for _, m in got["/aicon/status"]]
    assert status and {m.model for m in status} == {name}
