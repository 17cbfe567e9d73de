"""aicon_node diagnostics without ROS: levels of rate, step time, inputs, filter, command; the
unobservability diagnosis (aicon_ros.diagnosis)."""

import numpy as np

from aicon_ros.diagnosis import UnobservableMonitor, unseen_subspace
from aicon_ros.nodes.diagnostics import ERROR, OK, STALE, WARN, NodeDiagnostics

LABELS = ["robot.vx", "target.d", "target.vx"]


def make(**kw):
    args = dict(expected_rate=20.0, step_warn_s=0.005, step_error_s=0.025)
    args.update(kw)
    return NodeDiagnostics("aicon_node", {"robot": ["vx"], "target": ["d", "vx"]}, **args)


def by_name(statuses):
    return {s.name.split(": ")[1]: s for s in statuses}


def common_mode_period(k):
    """Covariance after period k and the information of its measurements: the measurements
    see target.d and the difference robot.vx - target.vx, never their sum, whose variance
    grows by 20 % per period."""
    s = np.array([1.0, -1.0]) / np.sqrt(2)  # difference: seen
    c = np.array([1.0, 1.0]) / np.sqrt(2)  # common velocity: unseen
    cov = np.zeros((3, 3))
    cov[1, 1] = 0.04
    v = np.zeros((3, 2))
    v[[0, 2], 0], v[[0, 2], 1] = s, c
    cov += v @ np.diag([0.01, 0.5 * 1.2**k]) @ v.T
    info = np.zeros((3, 3))
    info[1, 1] = 400.0
    info += 300.0 * np.outer(v[:, 0], v[:, 0])
    return cov, info


def test_unseen_growing_combination_is_named_and_nothing_else():
    mon = UnobservableMonitor(LABELS, window=2, growth=0.1)
    found = [mon.sample(*common_mode_period(k)) for k in range(4)]
    assert found[:2] == [None, None]  # needs window + 1 periods
    d = found[2]
    assert d is not None and {lab for lab, _ in d.components} == {"robot.vx", "target.vx"}
    assert all(w > 0 for _, w in d.components)  # robot.vx + target.vx: the common velocity
    # The same period while the robot stands still, or with the sum informed, is no finding.
    mon.reset()
    assert all(mon.sample(*common_mode_period(k), moving=False) is None for k in range(4))
    mon.reset()
    for k in range(4):
        cov, info = common_mode_period(k)
        assert mon.sample(cov, info + 1e-3 * np.eye(3)) is None


def test_unseen_but_not_growing_or_without_data_is_no_finding():
    mon = UnobservableMonitor(LABELS, window=2, growth=0.1)
    cov, info = common_mode_period(0)
    assert all(mon.sample(cov, info) is None for _ in range(5))  # constant variance
    # No measurement at all (a target out of view): not the regularities' fault.
    mon.reset()
    assert all(mon.sample(common_mode_period(k)[0], np.zeros((3, 3))) is None for k in range(5))
    assert unseen_subspace(cov, info + np.eye(3), LABELS, 1e-9) is None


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
    d = make(unobservable_error_variance=1.0)
    levels = []
    for k in range(8):
        cov, info = common_mode_period(k)
        for _ in range(20):  # one diagnostics period of ticks
            d.on_filter(cov, info / 20, robot_speed=2.0)
        st = by_name(d.statuses(float(k), {}, "active"))
        levels.append(st["filter"].level)
    assert levels[0] == OK and WARN in levels[1:]  # window 1: two periods of growth
    assert levels[-1] == ERROR  # the variance passed unobservable_error_variance
    assert "unobservable: " in st["filter"].message and "target.vx" in st["filter"].message
    assert ("target.d.std", "0.2") in st["filter"].values
    d.on_estimator_reset("target", "non-finite mean")
    d.on_command("non_finite")
    st = by_name(d.statuses(8.0, {}, "active"))
    assert st["filter"].level == ERROR and "reset to prior" in st["filter"].message
    assert st["command"].level == ERROR
    # reported once; the counts stay in the values
    cov, info = common_mode_period(0)
    d.on_filter(cov, info + np.eye(3), robot_speed=2.0)
    st = by_name(d.statuses(9.0, {}, "active"))
    assert st["command"].level == OK and ("non_finite", "1") in st["command"].values
    assert st["filter"].level == OK


def test_a_one_period_finding_is_reported_once_whatever_the_timer_phase():
    """Stamp-driven sampling: the finding is held until a report carried it (under load two
    samples could pass between reports and a one-period finding went unreported), and it
    carries its measurement time."""
    d = make(unobservable_sample_period=1.0)
    t = 0.0
    for k in range(3):  # periods 0..2 grow: the sample at t = 2 finds it (window 1)
        cov, info = common_mode_period(k)
        for _ in range(20):
            d.on_filter(cov, info / 20, robot_speed=2.0, stamp_s=t)
            t = round(t + 0.05, 9)
    cov, info = common_mode_period(0)  # then seen: the next sample finds nothing
    for _ in range(21):
        d.on_filter(cov, info + np.eye(3), robot_speed=2.0, stamp_s=t)
        t = round(t + 0.05, 9)
    first = by_name(d.statuses(t, {}, "active"))["filter"]  # the timer fired late
    assert "unobservable: " in first.message, first.message
    since = float(dict(first.values)["unobservable_since"])
    assert since == 2.0
    for _ in range(20):  # once reported, the next sample without a finding clears it
        d.on_filter(cov, info + np.eye(3), robot_speed=2.0, stamp_s=t)
        t = round(t + 0.05, 9)
    assert "unobservable" not in by_name(d.statuses(t, {}, "active"))["filter"].message
