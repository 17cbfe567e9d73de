"""aicon_node's ROS-free runtime: the keep-warm schedule and run (no ROS)."""

from __future__ import annotations

import numpy as np
import pytest

from aicon_ros.nodes.runtime import ControllerRuntime, WarmSchedule, host_defaults


def test_warm_schedule_aims_lead_before_the_next_set():
    ws = WarmSchedule(0.002)
    t = [0.0, 0.05, 0.1, 0.15]
    assert [ws.on_tick(x) for x in t[:3]] == [None, None, None]  # no estimate yet
    assert ws.on_tick(t[3]) == pytest.approx(0.048)
    # one late set does not move the median period
    assert ws.on_tick(0.30) == pytest.approx(0.048)
    assert WarmSchedule(0.0).on_tick(1.0) is None  # off
    fast = WarmSchedule(0.002)
    assert [fast.on_tick(k * 0.003) for k in range(6)][-1] is None  # back to back: warm anyway


def test_keep_warm_changes_neither_state_nor_compiled_step():
    from aicon_ros.core import load_model

    m = load_model("base")
    rt = ControllerRuntime(m, host_defaults(m))
    rt.warm_up()
    rt.keep_warm()  # before any tick: nothing to repeat, no error
    z = np.concatenate([np.full(n, 0.1) for n in m.channels.values()])
    var = np.full(z.shape, np.nan)
    valid = np.ones(len(m.channels), dtype=bool)
    rt.control(z, var, valid)
    before = (np.asarray(rt.state.mean).copy(), np.asarray(rt.state.cov).copy())
    rt.keep_warm()
    np.testing.assert_array_equal(np.asarray(rt.state.mean), before[0])
    np.testing.assert_array_equal(np.asarray(rt.state.cov), before[1])
    assert not rt.recompiled
