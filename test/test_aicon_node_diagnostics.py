"""aicon_node diagnostics without ROS: levels of rate, step time, inputs, filter, command."""

import numpy as np

from aicon_ros.nodes.diagnostics import ERROR, OK, STALE, WARN, NodeDiagnostics, VarianceMonitor


def make(**kw):
    args = dict(expected_rate=20.0, step_warn_s=0.005, step_error_s=0.025)
    args.update(kw)
    return NodeDiagnostics("aicon_node", {"target": ["theta", "d"]}, **args)


def by_name(statuses):
    return {s.name.split(": ")[1]: s for s in statuses}


def test_variance_monitor_flags_only_unbounded_growth():
    m = VarianceMonitor(["a", "b", "c"], window=4, growth=0.2, error_variance=100.0)
    for k in range(5):
        # a: grows linearly (random walk), b: converged, c: shrinking
        m.sample([1.0 + k, 2.0, 5.0 / (k + 1)])
    assert [g[0] for g in m.growing()] == ["a"]
    assert m.growing()[0][2] is False
    for k in range(5):
        m.sample([50.0 * (k + 3), 2.0, 1.0])
    assert m.growing() == [("a", 350.0, True)]
    m.reset()
    assert m.growing() == []


def test_noise_in_a_converged_variance_is_not_growth():
    rng = np.random.default_rng(0)
    m = VarianceMonitor(["d"], window=5)
    flagged = 0
    for _ in range(200):
        m.sample([1.0 + 0.01 * rng.standard_normal()])
        flagged += bool(m.growing())
    assert flagged == 0


def test_levels():
    d = make()
    st = by_name(d.statuses(0.0, {}, "waiting"))
    assert st["rate"].level == STALE and st["step time"].level == STALE
    for k in range(40):
        d.on_tick(k * 0.05, 0.0004)
    st = by_name(d.statuses(2.0, {"velocity": {"age": 0.01, "required": True,
                                               "counts": {"accepted": 40}}}, "active"))
    assert st["rate"].level == OK and st["step time"].level == OK
    assert st["inputs"].level == OK and st["command"].level == OK
    d.step_times.clear()
    for k in range(10):
        d.on_tick(2.0 + k * 0.2, 0.030)  # slow ticks, slow steps
    st = by_name(d.statuses(4.0, {"velocity": {"age": 0.8, "required": True,
                                               "counts": {"non_finite": 3}}}, "stopping"))
    assert st["rate"].level == WARN
    assert st["step time"].level == ERROR
    assert st["inputs"].level == ERROR and "timeout" in st["inputs"].message
    assert "velocity non_finite 3" in st["inputs"].message


def test_unobservable_and_resets_and_guard():
    d = make()
    for k in range(7):
        d.on_beliefs({"target": np.array([0.01, 1.0 + k])})
        st = by_name(d.statuses(float(k), {}, "active"))
    assert st["filter"].level == WARN
    assert "unobservable: target.d" in st["filter"].message
    d.on_estimator_reset("target", "non-finite mean")
    d.on_command("non_finite")
    st = by_name(d.statuses(8.0, {}, "active"))
    assert st["filter"].level == ERROR and "reset to prior" in st["filter"].message
    assert st["command"].level == ERROR
    # reported once; the counts stay in the values
    d.on_beliefs({"target": np.array([0.01, 1.0])})
    st = by_name(d.statuses(9.0, {}, "active"))
    assert st["command"].level == OK and ("non_finite", "1") in st["command"].values
    assert st["filter"].level == OK
