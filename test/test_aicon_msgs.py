"""aicon_msgs: every type in msg_defs/msg imports, serializes, and crosses a process boundary."""

import math
import os

import pytest
from rosenv import TEST_DIR, fill_message, python_cmd, require_rclpy, spawn

MSG_DIR = os.path.join(os.path.dirname(TEST_DIR), "msg_defs", "msg")
MSG_NAMES = sorted(f[:-4] for f in os.listdir(MSG_DIR) if f.endswith(".msg"))


def _message_class(name):
    require_rclpy()
    import aicon_msgs.msg

    return getattr(aicon_msgs.msg, name)


def _declared_fields(name):
    """Field names of a .msg file, in order (constants and comments left out)."""
    fields = []
    with open(os.path.join(MSG_DIR, name + ".msg")) as f:
        for line in f:
            line = line.split("#", 1)[0].strip()
            if not line:
                continue
            ftype, rest = line.split(None, 1)
            if "=" in rest:  # constant
                continue
            fields.append(rest.split()[0])
    return fields


def test_message_set_is_the_expected_one():
    expected = {"AiconStatus", "CameraMeasurement", "CameraMeasurementArray", "EstimatorBelief",
                "EstimatorBeliefArray", "VisualMeasurement", "VisualMeasurementArray",
                "WheelCommandStamped"}
    assert expected <= set(MSG_NAMES)


@pytest.mark.parametrize("name", MSG_NAMES)
def test_generated_class_matches_msg_file(name):
    cls = _message_class(name)
    assert list(cls.get_fields_and_field_types()) == _declared_fields(name)


@pytest.mark.parametrize("name", MSG_NAMES)
def test_serialize_round_trip_keeps_every_field(name):
    from rclpy.serialization import deserialize_message, serialize_message

    from aicon_ros.tools.topic import message_to_dict

    cls = _message_class(name)
    msg = fill_message(cls, seed=3)
    assert msg != cls(), "filled message must differ from the default one"
    back = deserialize_message(serialize_message(msg), cls)
    assert back == msg
    assert message_to_dict(back) == message_to_dict(msg)


def test_visual_measurement_constants_and_values():
    cls = _message_class("VisualMeasurement")
    assert (cls.KIND_TARGET, cls.KIND_OBSTACLE) == (0, 1)
    m = cls(kind=cls.KIND_OBSTACLE, object_id=2, visible=True, bearing=-math.pi / 3,
            visual_angle=0.2, bearing_variance=float("nan"))
    assert m.kind == 1 and m.object_id == 2 and m.visible
    assert m.bearing == pytest.approx(-math.pi / 3)
    assert math.isnan(m.bearing_variance)  # NaN is a legal "use your configured value"


def test_array_and_matrix_fields_take_numpy_and_lists():
    import numpy as np

    belief_cls = _message_class("EstimatorBelief")
    cov = np.diag([1.0, 2.0, 3.0])
    b = belief_cls(name="target", labels=["theta", "d", "r"], mean=np.array([0.1, 2.0, 0.3]),
                   covariance=cov.ravel().tolist())
    assert np.array(b.covariance).reshape(3, 3) == pytest.approx(cov)
    assert list(b.labels) == ["theta", "d", "r"]


PUBLISHER = """
import sys, rclpy
from rosenv import fill_message
import aicon_msgs.msg as m
rclpy.init()
node = rclpy.create_node("roundtrip_publisher")
names = sys.argv[1:]
pubs = [(node.create_publisher(getattr(m, n), "roundtrip/" + n, 10),
         fill_message(getattr(m, n), seed=7)) for n in names]
def tick():
    for pub, msg in pubs:
        pub.publish(msg)
node.create_timer(0.05, tick)
try:
    rclpy.spin(node)
except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
    pass
"""


def test_every_type_round_trips_between_two_processes(ros_probe):
    """A subprocess publishes each type; this process decodes and compares every field."""
    from aicon_ros.tools.topic import message_to_dict

    classes = {n: _message_class(n) for n in MSG_NAMES}
    received = {}
    for name, cls in classes.items():
        ros_probe.node.create_subscription(
            cls, "roundtrip/" + name, lambda msg, name=name: received.setdefault(name, msg), 10)
    with spawn(python_cmd(PUBLISHER) + MSG_NAMES) as proc:
        ros_probe.spin_until(lambda: len(received) == len(classes) or proc.poll() is not None,
                             timeout=30, what="one message of every type")
        assert proc.poll() is None, proc.output()
    for name, cls in classes.items():
        expected = fill_message(cls, seed=7)
        assert received[name] == expected, name
        assert message_to_dict(received[name]) == message_to_dict(expected), name


def test_tf2_msgs_has_the_standard_type_hash():
    # Where the install lacked tf2_msgs, make built msg_defs/tf2_msgs: its TFMessage must hash
    # as the real one (rosbags' Jazzy store carries the standard definitions), or /tf would
    # not match real tf2 nodes.
    import json

    from rosbags.typesys import Stores, get_typestore

    require_rclpy()
    from ament_index_python.packages import get_package_share_directory

    share = get_package_share_directory("tf2_msgs")
    with open(os.path.join(share, "msg", "TFMessage.json")) as f:
        hashes = {h["type_name"]: h["hash_string"] for h in json.load(f)["type_hashes"]}
    standard = get_typestore(Stores.ROS2_JAZZY).hash_rihs01("tf2_msgs/msg/TFMessage")
    assert hashes["tf2_msgs/msg/TFMessage"] == standard
