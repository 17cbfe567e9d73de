"""aicon_ros.rosutil driven as a user would: rosutil.run_node in separate processes with
--ros-args, the domain-id allocation, the Fast DDS shm clean-up (its process-group stop:
test_process_group.py)."""

from rosenv import python_cmd, spawn, wait_for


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
