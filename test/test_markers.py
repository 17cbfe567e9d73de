"""Live markers: the geometry rules of aicon_ros.markers, and a recorded run's markers read back
with rosbags alone (its Jazzy type store; nothing of ours decodes them)."""

import math

import numpy as np
import pytest

from aicon_ros import markers


class _Obj:
    """A message stand-in: attributes made on first access (like a message's nested fields)."""

    def __getattr__(self, name):
        if name.startswith("__"):
            raise AttributeError(name)
        value = _Obj()
        setattr(self, name, value)
        return value


def test_position_covariance_is_the_linearised_map_of_bearing_and_distance():
    theta, d = 0.4, 8.0
    cov_td = np.array([[0.01, 0.002], [0.002, 0.25]])
    rng = np.random.default_rng(0)
    s = rng.multivariate_normal([theta, d], cov_td * 1e-4, size=200_000)  # small: linear regime
    xy = np.stack([s[:, 1] * np.cos(s[:, 0]), s[:, 1] * np.sin(s[:, 0])], axis=1)
    np.testing.assert_allclose(markers.position_covariance(theta, d, cov_td) * 1e-4,
                               np.cov(xy.T), rtol=0.03, atol=1e-9)


def test_ellipse_axes_are_the_two_sigma_contour():
    cov = np.diag([4.0, 1.0])  # std 2 along x, 1 along y
    major, minor, yaw = markers.ellipse_axes(cov)
    assert (major, minor) == pytest.approx((8.0, 4.0))
    assert math.cos(yaw) == pytest.approx(1.0, abs=1e-12) or \
        math.cos(yaw) == pytest.approx(-1.0, abs=1e-12)
    rot = np.array([[0.0, -1.0], [1.0, 0.0]])  # the same turned by 90 degrees
    assert abs(math.sin(markers.ellipse_axes(rot @ cov @ rot.T)[2])) == pytest.approx(1.0)


def test_belief_markers_place_target_ellipse_circle_and_arrow():
    arr = _Obj()
    labels = ["theta", "d", "vx", "vy", "r", "r_dot"]
    mean = np.array([0.5, 6.0, 0.0, 0.0, 1.2, 0.0])
    cov = np.diag([0.01, 0.04, 1, 1, 0.1, 0.1])
    markers.belief_markers(arr, _Obj, _Obj, 1_500_000_000, "base_link", (mean, cov, labels),
                           10.0, [0.3, -0.1, 0.0])
    target, ellipse, circle, arrow = arr.markers
    x, y = 6.0 * math.cos(0.5), 6.0 * math.sin(0.5)
    for m in (target, ellipse):
        assert (m.pose.position.x, m.pose.position.y) == pytest.approx((x, y))
        assert m.header.frame_id == "base_link" and m.header.stamp.sec == 1
    assert target.scale.x == pytest.approx(2.4)
    # (theta, d) std (0.1 rad, 0.2 m) at 6 m: 2 sigma = 1.2 m across, 0.4 m along the ray
    assert (ellipse.scale.x, ellipse.scale.y) == pytest.approx((4 * 0.6, 4 * 0.2))
    # a line strip's points are in the marker's frame: moved by its pose (no turn here)
    assert (circle.pose.position.x, circle.pose.position.y) == pytest.approx((x, y))
    assert (circle.pose.orientation.z, circle.pose.orientation.w) == (0.0, 1.0)
    pts = np.array([(p.x, p.y) for p in circle.points])
    np.testing.assert_allclose(np.hypot(pts[:, 0], pts[:, 1]), 10.0)
    assert [(p.x, p.y) for p in arrow.points] == [(0.0, 0.0), (0.3, -0.1)]
    # a non-finite belief draws no estimate (never a NaN marker), the arrow stays
    arr2 = _Obj()
    markers.belief_markers(arr2, _Obj, _Obj, 0, "base_link",
                           (mean * np.nan, cov, labels), 10.0, [0.3, -0.1, 0.0])
    assert [m.type for m in arr2.markers] == [markers.ARROW]


def _fields(m):
    return (m.header.stamp.sec, m.header.stamp.nanosec, m.id, m.type, m.pose.position.x,
            m.pose.position.y, m.pose.orientation.z, m.pose.orientation.w, m.scale.x, m.scale.y,
            m.color.a, [(p.x, p.y) for p in m.points])


def test_reused_markers_equal_fresh_ones_tick_after_tick():
    """aicon_node refills its marker messages (reuse); what it publishes must not differ from
    newly built markers, also when d* changes, the target moves or its estimate goes bad."""
    labels = ["theta", "d", "vx", "vy", "r", "r_dot"]
    cov = np.diag([0.01, 0.04, 1, 1, 0.1, 0.1])
    reuse = {}
    for k, (theta, d_star, bad) in enumerate([(0.5, 10.0, False), (0.7, 10.0, False),
                                              (0.7, 6.0, False), (0.2, 6.0, True),
                                              (-0.3, 6.0, False)]):
        mean = np.array([theta, 6.0 + k, 0.0, 0.0, 1.2, 0.0]) * (np.nan if bad else 1.0)
        args = (_Obj, _Obj, 10**9 * k, "base_link", (mean, cov, labels), d_star,
                [0.3 * k, -0.1, 0.0])
        fresh, again = _Obj(), _Obj()
        markers.belief_markers(fresh, *args)
        markers.belief_markers(again, *args, reuse=reuse)
        assert [_fields(m) for m in again.markers] == [_fields(m) for m in fresh.markers], k


def _read(bag_dir):
    """Every message per topic, decoded by rosbags (its Jazzy store, the bag's schemas)."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    out = {}
    with AnyReader([bag_dir], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        for conn, _t, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            out.setdefault(conn.topic, []).append(msg)
    return out


def _ns(stamp):
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def test_recorded_markers_decode_and_lie_where_the_ground_truth_says(activated_run):
    topics = _read(activated_run / "bag")
    robot = {_ns(m.header.stamp): m for m in topics["/ground_truth/robot"]}
    target = {_ns(m.header.stamp): m for m in topics["/ground_truth/target"]}
    beliefs = {_ns(m.header.stamp): m for m in topics["/aicon/beliefs"]}
    truth_markers = topics["/ground_truth/markers"]
    assert len(truth_markers) >= 300
    for arr in truth_markers:
        by_id = {m.id: m for m in arr.markers}
        stamp = _ns(arr.markers[0].header.stamp)
        assert {m.header.frame_id for m in arr.markers} == {"world"}
        r, t = robot[stamp].pose.pose.position, target[stamp].pose.pose.position
        assert (by_id[0].pose.position.x, by_id[0].pose.position.y) == pytest.approx((r.x, r.y))
        assert (by_id[2].pose.position.x, by_id[2].pose.position.y) == pytest.approx((t.x, t.y))
        assert by_id[2].scale.x == pytest.approx(2.0)  # base scenario: target radius 1 m

    estimates = topics["/aicon/markers"]
    assert len(estimates) >= 300
    errors = []
    for arr in estimates:
        est = {m.id: m for m in arr.markers}
        stamp = _ns(est[0].header.stamp)
        assert est[0].header.frame_id == "base_link"
        # the marker is the belief: (d cos theta, d sin theta) of aicon/beliefs' target entry
        tb = next(e for e in beliefs[stamp].beliefs if e.name == "target")
        th, d = tb.mean[list(tb.labels).index("theta")], tb.mean[list(tb.labels).index("d")]
        assert (est[0].pose.position.x, est[0].pose.position.y) == pytest.approx(
            (d * math.cos(th), d * math.sin(th)), abs=1e-9)
        # ... and, moved into the world with the true robot pose, lies at the true target
        p, q = robot[stamp].pose.pose.position, robot[stamp].pose.pose.orientation
        yaw = 2 * math.atan2(q.z, q.w)
        ex, ey = est[0].pose.position.x, est[0].pose.position.y
        wx = p.x + math.cos(yaw) * ex - math.sin(yaw) * ey
        wy = p.y + math.sin(yaw) * ex + math.cos(yaw) * ey
        t = target[stamp].pose.pose.position
        errors.append(math.hypot(wx - t.x, wy - t.y))
    assert max(errors[-10:]) < 1.0, errors[-10:]
