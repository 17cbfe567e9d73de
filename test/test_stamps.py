"""The stamp rule (aicon_ros.stamps) without ROS: the events of one stream's stamps."""

from aicon_ros.stamps import StampGate


def test_stamp_gate_rules():
    g = StampGate(reset_after=3)
    assert g.check(100, 1) == (100, "ok")
    assert g.check(100, 2) == (None, "duplicate")
    assert g.check(50, 3) == (None, "out_of_order")
    assert g.check(0, 200) == (200, "zero_stamp")  # re-stamped with receive time
    assert g.check(150, 4) == (None, "out_of_order")
    assert g.check(160, 5) == (None, "out_of_order")
    # third consecutive older stamp: the source restarted its clock
    assert g.check(10, 6) == (10, "time_reset")
    assert g.check(20, 7) == (20, "ok")


def test_an_accepted_stamp_ends_a_run_of_older_ones_and_reset_forgets_the_past():
    g = StampGate(reset_after=2)
    assert g.check(100, 1) == (100, "ok")
    assert g.check(50, 2) == (None, "out_of_order")
    assert g.check(101, 3) == (101, "ok")  # the run of older stamps is over
    assert g.check(60, 4) == (None, "out_of_order")  # one older in a row, not two
    g.reset()
    assert g.last_accepted is None
    assert g.check(5, 5) == (5, "ok")
