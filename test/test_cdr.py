"""aicon_ros/cdr.py without ROS: measurement bytes read as messages.measurement_values reads
the decoded message, command bytes decoded as the values written, bad bytes refused. The
bytes come from rosbags' serializer (both byte orders); test_aicon_node_ros.py checks the
node's raw intake against rclpy's on the wire."""

from __future__ import annotations

import math

import numpy as np
import pytest
from bagutil import header

from aicon_ros import cdr
from aicon_ros import messages as msgs
from aicon_ros.bag.typestore import build_typestore


@pytest.fixture(scope="module")
def ts():
    return build_typestore()


def _vec(ts, x, y, z):
    return ts.types["geometry_msgs/msg/Vector3"](x=x, y=y, z=z)


def _objects_msg(ts, topic, rng, n, stamp):
    kind = "Visual" if topic == msgs.VISUAL else "Camera"
    item_cls = ts.types[f"aicon_msgs/msg/{kind}Measurement"]
    fields = msgs.OBJECT_FLOAT_FIELDS[topic]
    items = []
    for i in range(n):
        values = {f: float(v) for f, v in zip(fields, rng.normal(size=len(fields)))}
        if i == 1:
            values[fields[0]] = math.nan  # NaN travels as it is
        items.append(item_cls(header=header(ts, stamp + i, f"frame{i}"), object_id=i,
                              kind=i % 2, visible=i != 2, **values))
    arr = ts.types[f"aicon_msgs/msg/{kind}MeasurementArray"]
    return arr(header=header(ts, stamp, "base_link"), measurements=items)


def _odometry(ts, rng, stamp):
    g = ts.types
    cov = rng.uniform(0.0, 1.0, 36)
    cov[7] = -1.0  # not provided: NaN, as twist_covariance_variances says
    pose = g["geometry_msgs/msg/PoseWithCovariance"](
        pose=g["geometry_msgs/msg/Pose"](
            position=g["geometry_msgs/msg/Point"](x=1.0, y=2.0, z=3.0),
            orientation=g["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.6, w=0.8)),
        covariance=rng.normal(size=36))
    twist = g["geometry_msgs/msg/TwistWithCovariance"](
        twist=g["geometry_msgs/msg/Twist"](linear=_vec(ts, 0.5, -0.25, 9.0),
                                          angular=_vec(ts, 7.0, 8.0, 0.125)),
        covariance=cov)
    return g["nav_msgs/msg/Odometry"](header=header(ts, stamp, "odom"),
                                      child_frame_id="base_link", pose=pose, twist=twist)


def _same(a, b):
    """Plain values equal, NaN equal to NaN."""
    if isinstance(a, (list, tuple)):
        assert len(a) == len(b)
        for x, y in zip(a, b):
            _same(x, y)
    elif hasattr(a, "__dataclass_fields__"):
        assert type(a) is type(b)
        _same(list(a.__dict__.values()), list(b.__dict__.values()))
    elif isinstance(a, float) and math.isnan(a):
        assert isinstance(b, float) and math.isnan(b)
    else:
        assert a == b


@pytest.mark.parametrize("little_endian", [True, False])
def test_measurements_read_as_the_decoded_message(ts, little_endian):
    rng = np.random.default_rng(3)
    stamp = 1_700_000_000_123_456_789
    twist = ts.types["geometry_msgs/msg/TwistStamped"](
        header=header(ts, stamp, "a_longer_frame_name"),
        twist=ts.types["geometry_msgs/msg/Twist"](linear=_vec(ts, 1.5, -2.0, 3.0),
                                                 angular=_vec(ts, 4.0, 5.0, -0.75)))
    cases = [(msgs.VELOCITY, twist, "geometry_msgs/msg/TwistStamped", False),
             (msgs.TARGET_VELOCITY, twist, "geometry_msgs/msg/TwistStamped", False),
             (msgs.VELOCITY, _odometry(ts, rng, stamp), "nav_msgs/msg/Odometry", True)]
    for topic in (msgs.VISUAL, msgs.CAMERA):
        for n in (0, 1, 4):
            kind = "Visual" if topic == msgs.VISUAL else "Camera"
            cases.append((topic, _objects_msg(ts, topic, rng, n, stamp),
                          f"aicon_msgs/msg/{kind}MeasurementArray", False))
    for topic, msg, msgtype, odometry in cases:
        data = ts.serialize_cdr(msg, msgtype, little_endian=little_endian)
        got_stamp, values, child = cdr.read_measurement(topic, data, odometry)
        decoded = ts.deserialize_cdr(data, msgtype)
        assert got_stamp == msgs.header_ns(decoded) == stamp
        _same(values, msgs.measurement_values(topic, decoded))
        assert child == ("base_link" if odometry else None)


def test_bad_bytes_are_refused(ts):
    twist = ts.types["geometry_msgs/msg/TwistStamped"](
        header=header(ts, 5, "base_link"),
        twist=ts.types["geometry_msgs/msg/Twist"](linear=_vec(ts, 1, 2, 3),
                                                 angular=_vec(ts, 4, 5, 6)))
    data = bytes(ts.serialize_cdr(twist, "geometry_msgs/msg/TwistStamped"))
    for bad in (data[:-8], data[:10], b"", b"\x00\x07\x00\x00" + data[4:],  # XCDR2
                data[:12] + b"\xff\xff\xff\x7f" + data[16:]):  # a string longer than the data
        with pytest.raises(cdr.CdrError):
            cdr.read_measurement(msgs.VELOCITY, bad)
    arr = _objects_msg(ts, msgs.VISUAL, np.random.default_rng(0), 1, 5)
    data = bytearray(ts.serialize_cdr(arr, "aicon_msgs/msg/VisualMeasurementArray"))
    data[28:32] = (10**6).to_bytes(4, "little")  # a count no message of this size can hold
    with pytest.raises(cdr.CdrError):
        cdr.read_measurement(msgs.VISUAL, bytes(data))


@pytest.mark.parametrize("actuation, stamped, msgtype", [
    ("velocity", True, "geometry_msgs/msg/TwistStamped"),
    ("velocity", False, "geometry_msgs/msg/Twist"),
    ("acceleration", True, "geometry_msgs/msg/AccelStamped"),
    ("diffdrive", True, "aicon_msgs/msg/WheelCommandStamped")])
def test_commands_decode_as_written(ts, actuation, stamped, msgtype):
    for frame in ("base_link", "b", "robot1/base_footprint"):  # every padding length
        w = cdr.CommandWriter(actuation, stamped, frame)
        values = [0.5, -1.25] if actuation == "diffdrive" else [0.5, -1.25, 2.0]
        for stamp in (1_700_000_000_999_999_999, 3):
            msg = ts.deserialize_cdr(w.pack(values, stamp), msgtype)
            got_stamp, got = msgs.command_values(msg)
            assert got == values
            if stamped:
                assert got_stamp == stamp and msg.header.frame_id == frame
        if actuation != "diffdrive":
            body = msg.twist if hasattr(msg, "twist") else msg.accel if stamped else msg
            assert body.linear.z == body.angular.x == body.angular.y == 0.0


def test_rclpys_bytes_read_alike_and_ours_decode_in_rclpy():
    # rclpy's CDR differs from rosbags' only in padding bytes; what the node gets on the wire
    from rosenv import fill_message, require_rclpy

    require_rclpy()
    from aicon_msgs.msg import (CameraMeasurementArray, VisualMeasurementArray,
                                WheelCommandStamped)
    from geometry_msgs.msg import AccelStamped, Twist, TwistStamped
    from nav_msgs.msg import Odometry
    from rclpy.serialization import deserialize_message, serialize_message

    for topic, cls, odometry in ((msgs.VELOCITY, TwistStamped, False),
                                 (msgs.VELOCITY, Odometry, True),
                                 (msgs.TARGET_VELOCITY, TwistStamped, False),
                                 (msgs.VISUAL, VisualMeasurementArray, False),
                                 (msgs.CAMERA, CameraMeasurementArray, False)):
        for seed in (1, 2):
            msg = fill_message(cls, seed=seed)
            stamp, values, child = cdr.read_measurement(topic, serialize_message(msg), odometry)
            assert stamp == msgs.header_ns(msg)
            _same(values, msgs.measurement_values(topic, msg))
            if odometry:
                assert child == msg.child_frame_id
    for actuation, stamped, cls in (("velocity", True, TwistStamped),
                                    ("velocity", False, Twist),
                                    ("acceleration", True, AccelStamped),
                                    ("diffdrive", True, WheelCommandStamped)):
        values = [0.25, -2.0] if actuation == "diffdrive" else [0.25, -2.0, 1.5]
        data = cdr.CommandWriter(actuation, stamped, "base_link").pack(values, 12 * 10**9 + 7)
        msg = deserialize_message(data, cls)
        assert msgs.command_values(msg) == ((12 * 10**9 + 7) if stamped else 0, values)
