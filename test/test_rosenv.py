"""The test helpers of rosenv: waiting on conditions, process groups, one ROS domain per test
worker."""

import re

import pytest
from rosenv import python_cmd, spawn, wait_for


def test_wait_for_reports_timeouts():
    assert wait_for(lambda: 5, timeout=0.1) == 5
    with pytest.raises(TimeoutError, match="never"):
        wait_for(lambda: False, timeout=0.1, what="never")


def test_spawn_stops_the_whole_process_group():
    code = ("import subprocess, sys, time\n"
            "child = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(60)'])\n"
            "print(child.pid, flush=True)\n"
            "time.sleep(60)\n")
    with spawn(python_cmd(code)) as proc:
        child_pid = int(wait_for(lambda: proc.output().strip(), timeout=10, what="child pid"))
    assert proc.poll() is not None
    wait_for(lambda: not _alive(child_pid), timeout=5, what="grandchild to exit")


def _alive(pid):
    try:
        with open(f"/proc/{pid}/stat") as f:
            state = re.sub(r"^.*\) ", "", f.read()).split()[0]
        return state != "Z"
    except FileNotFoundError:
        return False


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
