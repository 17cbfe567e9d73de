"""aicon-topic (aicon_ros.tools.topic) driven as a user would: separate processes, --ros-args."""

import re

import pytest
from rosenv import require_rclpy, script, spawn


def _string_msg(text):
    require_rclpy()
    from std_msgs.msg import String

    return String(data=text)


def _publish_until(probe, publisher, msg, proc, done, timeout=20.0, what="subprocess"):
    """Publish `msg` at 20 Hz from the probe while waiting for `done()` or the process to end."""
    probe.node.create_timer(0.05, lambda: publisher.publish(msg))
    probe.spin_until(lambda: done() or proc.poll() is not None, timeout=timeout, what=what)


def test_echo_applies_remap_and_accepts_parameters(ros_probe):
    """`-r /chatter:=/other`: echo of /chatter must print what is published on /other."""
    from std_msgs.msg import String

    pub = ros_probe.node.create_publisher(String, "/other", 10)
    cmd = [script("aicon-topic"), "echo", "/chatter", "--once", "--timeout", "15",
           "--ros-args", "-p", "depth_hint:=5", "-r", "/chatter:=/other"]
    with spawn(cmd) as proc:
        _publish_until(ros_probe, pub, _string_msg("via remap"), proc, lambda: False)
        assert proc.wait(timeout=10) == 0, proc.output()
        out = proc.output()
    assert "data: via remap" in out
    assert out.rstrip().endswith("---")


def test_list_shows_names_and_types(ros_probe):
    from std_msgs.msg import String

    ros_probe.node.create_publisher(String, "/listed_topic", 10)
    # `list` reports what discovery found within --wait: 2 s missed the topic once with both
    # cores busy (make stress-test), so the window is generous
    with spawn([script("aicon-topic"), "list", "-t", "--wait", "10"]) as proc:
        ros_probe.spin_until(lambda: proc.poll() is not None, timeout=60, what="list")
        assert proc.returncode == 0, proc.output()
        assert "/listed_topic [std_msgs/msg/String]" in proc.output()


def test_pub_reaches_a_subscriber_with_yaml_fields(ros_probe):
    require_rclpy()
    from aicon_msgs.msg import VisualMeasurementArray

    got = []
    ros_probe.node.create_subscription(VisualMeasurementArray, "/pub_test", got.append, 10)
    values = "{header: {frame_id: base_link}, measurements: [{object_id: 4, bearing: 0.5}]}"
    cmd = [script("aicon-topic"), "pub", "/pub_test", "aicon_msgs/msg/VisualMeasurementArray",
           values, "--rate", "20", "--times", "40"]
    with spawn(cmd) as proc:
        ros_probe.spin_until(lambda: got or proc.poll() is not None, timeout=20, what="pub")
    assert got, proc.output()
    msg = got[0]
    assert msg.header.frame_id == "base_link"
    assert [(m.object_id, m.bearing) for m in msg.measurements] == [(4, 0.5)]


def test_bounded_pub_waits_for_a_late_subscriber(ros_probe):
    """--times N sends nothing before a subscription matches, so a late subscriber gets all N."""
    from std_msgs.msg import String

    cmd = [script("aicon-topic"), "pub", "/late_sub", "std_msgs/msg/String", "{data: hi}",
           "--rate", "50", "--times", "3"]
    with spawn(cmd) as proc:
        # the publisher is on the graph (its process is up) before anyone listens
        ros_probe.spin_until(lambda: ros_probe.node.count_publishers("/late_sub") > 0
                             or proc.poll() is not None, timeout=30, what="pub on the graph")
        assert proc.poll() is None, proc.output()
        got = []
        ros_probe.node.create_subscription(String, "/late_sub", got.append, 10)
        ros_probe.spin_until(lambda: len(got) >= 3 or proc.poll() is not None, timeout=30,
                             what="three messages")
        ros_probe.spin_until(lambda: len(got) >= 3, timeout=5, what="the last samples")
        assert proc.wait(timeout=10) == 0, proc.output()
    assert [m.data for m in got] == ["hi"] * 3


def test_hz_measures_the_publish_rate(ros_probe):
    from std_msgs.msg import String

    pub = ros_probe.node.create_publisher(String, "/hz_test", 10)
    cmd = [script("aicon-topic"), "hz", "/hz_test", "--count", "30", "--timeout", "20"]
    with spawn(cmd) as proc:
        _publish_until(ros_probe, pub, _string_msg("tick"), proc, lambda: False, timeout=30)
        assert proc.wait(timeout=5) == 0, proc.output()
        rates = [float(r) for r in re.findall(r"average rate: ([0-9.]+)", proc.output())]
    assert rates and 10.0 < rates[-1] < 40.0  # published at 20 Hz; loose for a busy machine


@pytest.mark.parametrize("args, message", [
    (["echo", "/x", "--type", "no_such_pkg/msg/Foo", "--timeout", "1"], "not installed"),
    (["echo", "/x", "--type", "std_msgs/Nope"], "no message 'Nope'"),
    (["pub", "/x", "std_msgs/msg/String", "{nope: 1}", "--once"], "has no field 'nope'"),
    (["pub", "/x", "std_msgs/msg/String", "{data: hi}", "--rate", "0"], "--rate"),
])
def test_bad_input_gives_a_clear_error(args, message):
    with spawn([script("aicon-topic"), *args]) as proc:
        assert proc.wait(timeout=20) == 2, proc.output()
        assert message in proc.output()


def test_echo_without_publisher_times_out_with_error():
    with spawn([script("aicon-topic"), "echo", "/nobody_here", "--timeout", "1"]) as proc:
        assert proc.wait(timeout=20) == 1
        assert "no publisher of /nobody_here" in proc.output()


def test_message_dict_helpers_round_trip():
    require_rclpy()
    from nav_msgs.msg import Odometry

    from aicon_ros.tools.topic import message_to_dict, message_to_yaml, set_message_fields

    odom = Odometry()
    set_message_fields(odom, {"header": {"frame_id": "world"}, "child_frame_id": "base_link",
                              "pose": {"pose": {"position": {"x": 1.5}}}})
    odom.pose.covariance[0] = 0.25
    d = message_to_dict(odom)
    assert d["header"]["frame_id"] == "world"
    assert d["pose"]["pose"]["position"]["x"] == 1.5
    assert d["pose"]["covariance"][0] == 0.25 and len(d["pose"]["covariance"]) == 36
    assert "child_frame_id: base_link" in message_to_yaml(odom)
    with pytest.raises(ValueError, match="bad value"):
        set_message_fields(odom, {"child_frame_id": 3})
    with pytest.raises(ValueError, match="bad value"):
        set_message_fields(odom, {"pose": {"covariance": [0.0, "x"]}})
    require_rclpy()
    from aicon_msgs.msg import VisualMeasurement

    with pytest.raises(ValueError, match="kind"):
        set_message_fields(VisualMeasurement(), {"kind": 256})


def test_pub_rejects_non_yaml_values():
    with spawn([script("aicon-topic"), "pub", "/x", "std_msgs/msg/String", "{data: [}"]) as proc:
        assert proc.wait(timeout=20) == 2, proc.output()
        assert "field values: not valid YAML" in proc.output()
        assert "Traceback" not in proc.output()
