"""aicon_node input rules without ROS: value rejection, sets, timeout (the stamp rule:
test_stamps.py; the command guard: test_command.py)."""

import math

import numpy as np
import pytest

from aicon_ros.messages import (
    CAMERA,
    TARGET_VELOCITY,
    VELOCITY,
    VISUAL,
    CameraObject,
    VisualObject,
)
from aicon_ros.nodes.inputs import InputWatchdog, MeasurementAssembler
from aicon_ros.nodes.runtime import channel_dicts

BASE = {  # the channel table: name -> size
    "vel": 3,
    "target/theta": 1,
    "target/phi": 1,
    "target/theta_dot": 1,
    "target/phi_dot": 1,
}
MS = 1_000_000


def take(a, stamp=None):
    """(measurements, mask, answered stamp): the set as the core's dicts, read by the tick's
    own reading of the flat set."""
    taken = a.take(stamp)
    return (*channel_dicts(a.channels, taken.z, taken.var, taken.valid), taken.stamp)


def target(bearing=0.3, phi=0.1, bdot=0.01, pdot=0.002, visible=True, oid=0, kind=0):
    return VisualObject(oid, kind, visible, bearing, phi, bdot, pdot)


def test_complete_set_and_channels():
    a = MeasurementAssembler(BASE)
    a.add_velocity(50 * MS, 1, 1.0, -0.5, 0.2)
    assert a.complete_stamp() is None  # visual missing
    a.add_visual(50 * MS, 2, [target()])
    assert a.complete_stamp() == 50 * MS
    meas, mask, stamp = take(a, a.complete_stamp())
    assert stamp == 50 * MS
    assert all(mask.values())
    np.testing.assert_allclose(meas["vel"], [1.0, -0.5, 0.2])
    assert meas["target/theta"].shape == () and float(meas["target/theta"]) == pytest.approx(0.3)
    # consumed: nothing left, next take answers nothing
    assert a.complete_stamp() is None
    meas, mask, stamp = take(a)
    assert stamp is None and not any(mask.values())
    assert set(meas) == set(BASE) | {k + ":var" for k in BASE} and meas["vel"].shape == (3,)


def test_reported_variances_reach_the_core_unknown_ones_stay_nan():
    a = MeasurementAssembler(BASE)
    a.add_velocity(50 * MS, 1, 1.0, -0.5, 0.2)  # TwistStamped: no covariance
    a.add_visual(50 * MS, 2, [VisualObject(0, 0, True, 0.3, 0.1, 0.01, 0.002,
                                           4e-4, 1e-6, float("nan"), 0.0)])
    meas, mask, _ = take(a, 50 * MS)
    assert float(meas["target/theta:var"]) == pytest.approx(4e-4)
    assert float(meas["target/phi:var"]) == pytest.approx(1e-6)
    assert np.isnan(meas["vel:var"]).all() and meas["vel:var"].shape == (3,)
    # NaN and 0 are handed on as the message said; the core treats both as "not reported"
    assert np.isnan(meas["target/theta_dot:var"]) and float(meas["target/phi_dot:var"]) == 0.0
    a.add_velocity(100 * MS, 3, 1.0, -0.5, 0.2)
    a.add_visual(100 * MS, 4, [VisualObject(0, 0, True, 0.3, 0.1, 0.01, 0.002, 4e-4)])
    z, var, valid, _ = a.take(100 * MS)
    assert z.shape == var.shape == (7,) and valid.all()
    assert var[3] == pytest.approx(4e-4) and np.isnan(var[:3]).all() and np.isnan(var[4:]).all()


def test_bad_values_are_masked_per_channel_and_counted():
    a = MeasurementAssembler(BASE)
    a.add_velocity(MS, 1, float("nan"), 0.0, 0.0)
    a.add_visual(MS, 1, [target(bearing=float("inf"), phi=0.1, bdot=1e9, pdot=0.0)])
    meas, mask, _ = take(a, MS)
    assert not mask["vel"] and not mask["target/theta"] and not mask["target/theta_dot"]
    assert mask["target/phi"] and mask["target/phi_dot"]  # the good channels survive
    assert all(np.all(np.isfinite(v)) for k, v in meas.items() if not k.endswith(":var"))
    counts = a.reject_counts()
    assert counts[VELOCITY]["non_finite"] == 1
    assert counts[VISUAL]["non_finite"] == 1
    assert counts[VISUAL]["out_of_range"] == 1
    # huge velocity, non-positive visual angle
    a.add_velocity(2 * MS, 1, 1e6, 0.0, 0.0)
    a.add_visual(2 * MS, 1, [target(phi=-0.1)])
    _, mask, _ = take(a, 2 * MS)
    assert not mask["vel"] and not mask["target/phi"] and mask["target/theta"]
    assert a.reject_counts()[VELOCITY]["out_of_range"] == 1


def test_bearing_wrap_and_garbage():
    a = MeasurementAssembler(BASE)
    a.add_velocity(MS, 1, 0, 0, 0)
    a.add_visual(MS, 1, [target(bearing=math.pi + 0.1)])
    meas, mask, _ = take(a, MS)
    assert mask["target/theta"]
    assert float(meas["target/theta"]) == pytest.approx(-math.pi + 0.1)
    a.add_velocity(2 * MS, 1, 0, 0, 0)
    a.add_visual(2 * MS, 1, [target(bearing=-math.pi - 0.1)])
    meas, mask, _ = take(a, 2 * MS)
    assert mask["target/theta"] and float(meas["target/theta"]) == pytest.approx(math.pi - 0.1)
    a.add_velocity(3 * MS, 1, 0, 0, 0)
    a.add_visual(3 * MS, 1, [target(bearing=50.0)])
    _, mask, _ = take(a, 3 * MS)
    assert not mask["target/theta"]


def test_invisible_and_foreign_objects():
    a = MeasurementAssembler(dict(BASE, **{"obstacle0/theta": 1, "obstacle0/phi": 1}))
    a.add_velocity(MS, 1, 0, 0, 0)
    a.add_visual(MS, 1, [
        target(visible=False),
        target(oid=7),  # a second "target" id: not in the model
        target(kind=1, oid=0, bearing=-0.5),
        target(kind=1, oid=3),  # obstacle the model does not have
    ])
    meas, mask, _ = take(a, MS)
    assert not mask["target/theta"] and not mask["target/phi"]
    assert mask["obstacle0/theta"] and float(meas["obstacle0/theta"]) == pytest.approx(-0.5)


def test_oversize_message_dropped():
    a = MeasurementAssembler(BASE)
    assert a.add_visual(MS, 1, [target(oid=i, kind=1) for i in range(1000)]) is None
    assert a.reject_counts()[VISUAL]["oversize"] == 1
    assert a.topics[VISUAL].last_receive_ns is None  # does not count as fresh data


def test_out_of_order_dropped_and_time_reset():
    a = MeasurementAssembler(BASE, reset_after=2)
    a.add_velocity(100 * MS, 1, 1, 0, 0)
    a.add_visual(100 * MS, 1, [target()])
    take(a, a.complete_stamp())
    assert a.add_velocity(60 * MS, 2, 1, 0, 0) is None
    assert a.reject_counts()[VELOCITY]["out_of_order"] == 1
    assert a.time_resets == 0
    # the sim reset its clock: the second old stamp in a row is accepted as a new time base
    assert a.add_velocity(5 * MS, 3, 1, 0, 0) == 5 * MS
    assert a.time_resets == 1
    # the other topics follow the new time base without being dropped
    assert a.add_visual(5 * MS, 3, [target()]) == 5 * MS
    assert a.complete_stamp() == 5 * MS


def test_a_discarded_set_is_consumed_like_a_taken_one():
    a = MeasurementAssembler(dict(BASE, **{"target/vel": 2}))
    a.add_target_velocity(40 * MS, 1, 0.5, 0.0)
    for stamp in (50 * MS, 100 * MS):
        a.add_velocity(stamp, 1, 1, 0, 0)
        a.add_visual(stamp, 1, [target()])
    assert a.discard(50 * MS) == 50 * MS  # too old to act on: gone, with what it would use
    assert a.complete_stamp() == 100 * MS
    _, mask, stamp = take(a, a.complete_stamp())
    assert stamp == 100 * MS and mask["vel"] and not mask["target/vel"]
    assert a.discard() is None  # nothing left


def test_optional_topics_and_partial_sets():
    a = MeasurementAssembler(dict(BASE, **{"target/vel": 2}))
    a.add_target_velocity(40 * MS, 1, 0.5, 0.0)
    a.add_velocity(50 * MS, 1, 1, 0, 0)
    assert a.pending_stamp() == 50 * MS
    a.add_visual(50 * MS, 1, [target()])
    a.add_target_velocity(60 * MS, 1, 9.0, 0.0)  # newer than the tick: kept for later
    meas, mask, stamp = take(a, a.complete_stamp())
    assert stamp == 50 * MS and mask["target/vel"]
    np.testing.assert_allclose(meas["target/vel"], [0.5, 0.0])
    # partial set (visual never came): taking it uses what is there
    a.add_velocity(100 * MS, 2, 2, 0, 0)
    meas, mask, stamp = take(a, a.pending_stamp())
    assert stamp == 100 * MS and mask["vel"] and not mask["target/theta"]
    assert mask["target/vel"] and meas["target/vel"][0] == 9.0


def visual_trigger(max_age_ms=30):
    """An assembler as aicon_node builds it with trigger visual (velocity held)."""
    return MeasurementAssembler(dict(BASE, **{"target/vel": 2}), held=(VELOCITY, TARGET_VELOCITY),
                                max_age_ns=max_age_ms * MS)


def test_visual_trigger_interpolates_the_velocity_to_the_visual_stamp():
    a = visual_trigger()
    # odometry at 50 Hz (20 ms), camera at 30 Hz, stamps unaligned
    a.add_velocity(100 * MS, 1, 1.0, 0.0, 0.2, (0.01, 0.01, 0.001))
    a.add_velocity(120 * MS, 2, 2.0, -1.0, 0.4, (0.03, 0.01, float("nan")))
    assert a.complete_stamp() is None  # velocity alone never completes a set
    a.add_visual(105 * MS, 3, [target()])
    assert a.complete_stamp() == 105 * MS and a.pending_stamp() == 105 * MS
    meas, mask, stamp = take(a, 105 * MS)
    assert stamp == 105 * MS and mask["vel"] and mask["target/theta"]
    np.testing.assert_allclose(meas["vel"], [1.25, -0.25, 0.25])  # a quarter of the way
    np.testing.assert_allclose(meas["vel:var"][:2], [0.015, 0.01])
    assert np.isnan(meas["vel:var"][2])  # not reported on one side: not reported
    assert not mask["target/vel"]  # never received: invalid, not invented


def test_visual_trigger_takes_the_nearer_velocity_within_the_age_else_none():
    a = visual_trigger(max_age_ms=30)
    a.add_velocity(100 * MS, 1, 1.0, 0.0, 0.0)
    a.add_visual(125 * MS, 2, [target()])  # only an older odometry, 25 ms old: used as is
    meas, mask, _ = take(a, a.complete_stamp())
    assert mask["vel"] and meas["vel"][0] == 1.0
    a.add_velocity(200 * MS, 3, 3.0, 0.0, 0.0)
    a.add_visual(160 * MS, 4, [target()])  # 60 ms after one and 40 ms before the other
    meas, mask, stamp = take(a, a.complete_stamp())
    assert stamp == 160 * MS and not mask["vel"] and mask["target/theta"]
    assert a.reject_counts()[VELOCITY]["no_sample"] == 1
    a.add_visual(180 * MS, 5, [target()])  # 20 ms before the newest: within the age, no pair
    meas, mask, _ = take(a, a.complete_stamp())
    assert mask["vel"] and meas["vel"][0] == 3.0
    # held messages are not consumed: the same odometry serves the next visual set too
    a.add_visual(190 * MS, 6, [target()])
    meas, mask, _ = take(a, a.complete_stamp())
    assert mask["vel"] and meas["vel"][0] == 3.0


def test_visual_trigger_interpolates_each_channel_from_its_own_valid_samples():
    a = visual_trigger(max_age_ms=50)
    a.add_velocity(100 * MS, 1, 1.0, 0.0, 0.0)
    a.add_velocity(110 * MS, 2, float("nan"), 0.0, 0.0)  # a dropped reading
    a.add_velocity(140 * MS, 3, 5.0, 0.0, 0.0)
    a.add_visual(120 * MS, 4, [target()])
    meas, mask, _ = take(a, a.complete_stamp())
    assert mask["vel"]
    np.testing.assert_allclose(meas["vel"], [3.0, 0.0, 0.0])  # between 100 and 140 ms


def test_visual_trigger_needs_a_topic_that_completes_sets():
    with pytest.raises(ValueError, match="complete a set"):
        MeasurementAssembler({"vel": 3}, required_topics=(VELOCITY,), held=(VELOCITY,))


def test_camera_channels():
    a = MeasurementAssembler({"vel": 3, "target/edges": 2, "target/edges_dot": 2},
                             required_topics=(VELOCITY, CAMERA))
    a.add_velocity(MS, 1, 0, 0, 0)
    a.add_camera(MS, 1, [CameraObject(0, 0, True, -0.05, 0.05, 0.0, float("nan"))])
    meas, mask, _ = take(a, a.complete_stamp())
    assert mask["target/edges"] and not mask["target/edges_dot"]
    np.testing.assert_allclose(meas["target/edges"], [-0.05, 0.05])


def test_watchdog_stops_goes_quiet_and_resumes():
    w = InputWatchdog(timeout_s=0.2, stop_speed=0.01, stop_ticks=3)
    s = 1_000_000_000
    assert w.tick(0, None) == "silent"  # nothing ever received
    assert w.tick(1 * s, 1 * s) == "control"
    # stale, velocity unknown: zero for stop_ticks ticks, then silence
    acts = [w.tick(2 * s + i, 1 * s) for i in range(6)]
    assert acts == ["zero", "zero", "zero", "silent", "silent", "silent"]
    assert w.state == "quiet" and w.timeouts == 1
    assert w.tick(3 * s, 3 * s) == "control"  # data is back
    # stale again, but velocity still arrives and shows the robot stopped
    assert w.tick(4 * s, 3 * s, np.array([1.0, 0, 0]), 4 * s - 1) == "zero"  # old velocity
    assert w.tick(4 * s + 1, 3 * s, np.array([1.0, 0, 0]), 4 * s + 1) == "zero"  # moving
    assert w.tick(4 * s + 2, 3 * s, np.zeros(3), 4 * s + 2) == "silent"  # stopped
    assert w.timeouts == 2
