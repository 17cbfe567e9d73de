"""Frames without ROS (aicon_ros/frames.py): planar poses, odometry, the transform buffer."""

import math
from types import SimpleNamespace as NS

import numpy as np
import pytest

from aicon_ros import frames
from aicon_ros.frames import PlanarOdometry, TfBuffer, yaw_quaternion


def test_compose_inverse_and_apply_agree():
    a, b = (1.0, -2.0, 0.7), (0.5, 3.0, -2.0)
    ab = frames.compose(a, b)
    np.testing.assert_allclose(frames.compose(frames.inverse(a), ab), b, atol=1e-12)
    np.testing.assert_allclose(frames.compose(a, frames.inverse(a)), (0, 0, 0), atol=1e-12)
    np.testing.assert_allclose(frames.apply(a, (b[0], b[1])), ab[:2], atol=1e-12)
    assert frames.apply((0, 0, math.pi / 2), (1.0, 0.0)) == pytest.approx((0.0, 1.0))


def test_odometry_drives_a_circle_and_ignores_non_finite_readings():
    odo = PlanarOdometry()
    v, w, n = 2.0, 0.5, 1000
    dt = 2 * math.pi / w / n
    for _ in range(n):  # one full turn at radius v / w
        odo.advance((v, 0.0, w), dt)
    np.testing.assert_allclose(odo.pose, (0.0, 0.0, 0.0), atol=1e-9)
    for _ in range(n // 2):  # half a turn: the far side of the circle
        odo.advance((v, 0.0, w), dt)
    np.testing.assert_allclose(odo.pose[:2], (0.0, 2 * v / w), atol=1e-4)  # chord vs arc
    before = odo.pose
    assert odo.advance((float("nan"), 0.0, 0.0), dt) == before
    odo.reset()
    assert odo.pose == (0.0, 0.0, 0.0)


def _tf(parent, child, stamp, xyz, yaw):
    return NS(header=NS(frame_id=parent, stamp=NS(sec=stamp // 10**9, nanosec=stamp % 10**9)),
              child_frame_id=child,
              transform=NS(translation=NS(x=xyz[0], y=xyz[1], z=xyz[2]),
                           rotation=NS(**dict(zip("xyzw", yaw_quaternion(yaw))))))


def test_buffer_chains_static_and_stamped_edges_through_the_common_root():
    buf = TfBuffer()
    s = 10**9
    buf.add_message(NS(transforms=[_tf("world", "odom", s, (10.0, 0.0, 0.0), math.pi / 2),
                                   _tf("odom", "base_link", s, (1.0, 0.0, 0.0), 0.0)]))
    buf.add_message(NS(transforms=[_tf("world", "odom", 2 * s, (10.0, 0.0, 0.0), math.pi / 2),
                                   _tf("odom", "base_link", 2 * s, (3.0, 0.0, 0.0),
                                       math.pi / 2)]))
    buf.add_message(NS(transforms=[_tf("base_link", "camera", 0, (0.0, 0.0, 0.5), 0.0)]),
                    static=True)
    # base_link at 1 s: 1 m along odom x, odom turned 90 degrees in the world -> (10, 1)
    np.testing.assert_allclose(buf.transform_point("world", "base_link", s, (0, 0, 0)),
                               (10.0, 1.0, 0.0), atol=1e-12)
    # halfway: base_link at odom (2, 0) turned 45 degrees; a point 1 m ahead of it
    ahead = buf.transform_point("odom", "base_link", int(1.5 * s), (1, 0, 0))
    np.testing.assert_allclose(ahead, (2 + math.sqrt(0.5), math.sqrt(0.5), 0.0), atol=1e-9)
    # static edges hold at any stamp; lookups invert along the chain
    np.testing.assert_allclose(buf.transform_point("world", "camera", 2 * s, (0, 0, 0)),
                               (10.0, 3.0, 0.5), atol=1e-12)
    np.testing.assert_allclose(buf.transform_point("camera", "world", 2 * s, (10.0, 3.0, 0.5)),
                               (0.0, 0.0, 0.0), atol=1e-12)


def test_buffer_refuses_extrapolation_second_parents_and_unconnected_frames():
    buf = TfBuffer()
    buf.add("world", "odom", 10, (0, 0, 0), (0, 0, 0, 1))
    buf.add("world", "odom", 20, (1, 0, 0), (0, 0, 0, 1))
    with pytest.raises(LookupError, match="extrapolate"):
        buf.lookup("world", "odom", 25)
    with pytest.raises(ValueError, match="two parents"):
        buf.add("map", "odom", 10, (0, 0, 0), (0, 0, 0, 1))
    buf.add("elsewhere", "thing", 10, (0, 0, 0), (0, 0, 0, 1))
    with pytest.raises(LookupError, match="not connected"):
        buf.lookup("world", "thing", 10)
