"""The paper's one failure, diagnosed online by the running aicon_node (lock-step graph,
recorded): acceleration control without velocity measurements makes aicon_node's
/diagnostics name the unobservable common velocity of robot and target within 5 s of
simulated time; the base scenario gives no such report."""

import pytest

from aicon_ros.bag.reader import iter_messages
from rosenv import aicon_run, require_rclpy

START_S = 1.0  # sim_node's start_time: simulated time at step 0


def unobservable_reports(bag):
    out = []
    for _, _, t_ns, msg in iter_messages(bag, ["/diagnostics"]):
        for status in msg.status:
            if status.message.startswith("unobservable") or "unobservable:" in status.message:
                # the measurement time of the finding (the report's own time is the next
                # diagnostics tick: one period later when the timer loses a race under load)
                since = {kv.key: kv.value for kv in status.values}.get("unobservable_since")
                t = float(since) if since is not None else t_ns * 1e-9
                out.append((t - START_S, int(status.level), status.message))
    return out


@pytest.mark.parametrize("scenario", ["e1_accel_no_vel", "base"])
def test_unobservable_direction_is_reported_only_in_the_failure_case(tmp_path, scenario):
    require_rclpy()
    aicon_run(tmp_path / scenario, scenario, "--steps", "140")
    reports = unobservable_reports(tmp_path / scenario / "bag")
    if scenario == "base":
        assert reports == []
        return
    assert reports, "no unobservability report in /diagnostics"
    t, level, message = reports[0]
    assert t <= 5.0 + 1e-6, reports[0]
    assert level >= 1  # WARN or ERROR
    assert "robot.v" in message and "target.v" in message, message
