"""aicon-topic and rosutil.run_node, driven as a user would: separate processes, --ros-args."""

import re

import pytest
from rosenv import python_cmd, require_rclpy, script, spawn, wait_for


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


def test_run_node_passes_parameters_remaps_and_exit_code(ros_probe):
    """A node under rosutil.run_node sees `-p` values and `-r` remaps; its Future sets rc."""
    from std_msgs.msg import String

    node_code = """
import sys
from rclpy.node import Node
from rclpy.task import Future
from std_msgs.msg import String
from aicon_ros.rosutil import run_node

class Greeter(Node):
    def __init__(self):
        super().__init__("greeter")
        self.declare_parameter("greeting", "default")
        self.pub = self.create_publisher(String, "out", 10)
        self.finished = Future()
        self.sent = 0
        self.create_timer(0.05, self.tick)

    def tick(self):
        if self.pub.get_subscription_count() == 0:
            return
        self.pub.publish(String(data=self.get_parameter("greeting").value))
        self.sent += 1
        if self.sent == 5:
            self.finished.set_result(3)

sys.exit(run_node(Greeter, sys.argv))
"""
    got = []
    ros_probe.node.create_subscription(String, "/remapped", lambda m: got.append(m.data), 10)
    cmd = python_cmd(node_code) + ["--ros-args", "-p", "greeting:=hello", "-r", "out:=/remapped"]
    with spawn(cmd) as proc:
        ros_probe.spin_until(lambda: proc.poll() is not None, timeout=20, what="greeter exit")
        assert proc.returncode == 3, proc.output()
    assert got and set(got) == {"hello"}


def test_run_node_reports_factory_errors_with_exit_code_1():
    code = """
import sys
from aicon_ros.rosutil import run_node
def broken():
    raise ValueError("bad parameter 'rate': -1")
sys.exit(run_node(broken, sys.argv))
"""
    with spawn(python_cmd(code)) as proc:
        assert proc.wait(timeout=20) == 1
        assert "bad parameter 'rate': -1" in proc.output()


def test_run_node_exits_cleanly_on_sigint():
    code = """
import sys
from rclpy.node import Node
from aicon_ros.rosutil import run_node
class Idle(Node):
    def __init__(self):
        super().__init__("idle")
        self.create_timer(0.1, lambda: print("spinning", flush=True))
sys.exit(run_node(Idle, sys.argv))
"""
    import os
    import signal

    with spawn(python_cmd(code)) as proc:
        wait_for(lambda: "spinning" in proc.output(), timeout=20, what="node to spin")
        os.killpg(proc.pid, signal.SIGINT)
        assert proc.wait(timeout=10) == 0, proc.output()
        assert "Traceback" not in proc.output()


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


def test_allocate_domain_id_gives_other_processes_other_ids():
    import os
    import subprocess
    import sys

    from aicon_ros.rosutil import DOMAIN_ID_MAX, DOMAIN_ID_MIN, allocate_domain_id

    mine = allocate_domain_id()
    assert DOMAIN_ID_MIN <= mine <= DOMAIN_ID_MAX
    assert allocate_domain_id() == mine  # stable within a process
    # Another process that prefers our id must get a different one while we hold it.
    code = ("import sys; from aicon_ros.rosutil import allocate_domain_id; "
            f"print(allocate_domain_id(preferred={mine}))")
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=root, timeout=30, check=True).stdout
    other = int(out.strip())
    assert other != mine and DOMAIN_ID_MIN <= other <= DOMAIN_ID_MAX


def test_test_processes_share_the_runs_domain_id_and_each_xdist_worker_has_its_own():
    """What a test starts talks to that test's graph (same id); a second pytest-xdist worker
    (another PYTEST_XDIST_WORKER) takes an id of its own, so two workers' graphs never meet."""
    import os
    import subprocess
    import sys

    test_dir = os.path.dirname(os.path.abspath(__file__))
    code = "import os, rosenv; print(os.environ['ROS_DOMAIN_ID'])"

    def domain_in_child(worker):
        env = dict(os.environ)
        env["PYTEST_XDIST_WORKER"] = worker
        return subprocess.run([sys.executable, "-c", code], env=env, cwd=test_dir,
                              capture_output=True, text=True, timeout=30,
                              check=True).stdout.strip()

    mine = os.environ["ROS_DOMAIN_ID"]
    assert domain_in_child(os.environ.get("PYTEST_XDIST_WORKER", "")) == mine
    assert domain_in_child("gw_other") != mine


def test_clean_stale_shm_removes_only_unused_new_files(tmp_path):
    import os
    import time

    from aicon_ros.rosutil import clean_stale_shm

    old = tmp_path / "fastrtps_old"
    old.write_bytes(b"x")
    os.utime(old, (time.time() - 3600, time.time() - 3600))
    since = time.time()
    stale = tmp_path / "fastrtps_port7011"
    stale_sem = tmp_path / "sem.fastrtps_port7011_mutex"
    busy = tmp_path / "fastrtps_busy"
    other = tmp_path / "not_dds"
    for f in (stale, stale_sem, busy, other):
        f.write_bytes(b"x")
    with open(busy) as held:  # a live process (this one) holds it open
        removed = clean_stale_shm(since, shm_dir=str(tmp_path))
        assert held.readable()
    assert sorted(os.path.basename(p) for p in removed) == [stale.name, stale_sem.name]
    assert old.exists() and busy.exists() and other.exists()
    assert not stale.exists() and not stale_sem.exists()


def test_pub_rejects_non_yaml_values():
    with spawn([script("aicon-topic"), "pub", "/x", "std_msgs/msg/String", "{data: [}"]) as proc:
        assert proc.wait(timeout=20) == 2, proc.output()
        assert "not YAML" in proc.output() and "Traceback" not in proc.output()
