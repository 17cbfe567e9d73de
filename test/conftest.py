"""Test-wide guards. `rosenv` is imported first so that every test, and every process a test
starts, uses localhost-only discovery and this run's own ROS_DOMAIN_ID."""

import os
import subprocess
import sys
import tempfile

import pytest
import rosenv  # noqa: F401 - sets the ROS environment at import time, before any rclpy.init


@pytest.fixture
def ros_probe():
    """A node in its own context for the test side of a ROS exchange (see rosenv.RosTestNode)."""
    with rosenv.ros_node("pytest_probe") as probe:
        yield probe


@pytest.fixture(scope="session")
def activated_run(tmp_path_factory):
    """One recorded `aicon-run base --vision` (recorder, aicon_node on e4_fov, aicon-vision,
    aicon-sim with its 120 degree virtual camera; one 300-step lock-step episode) started from
    a shell that has only sourced the venv's activate script, outside the source tree (plus the
    run isolation: ROS_DOMAIN_ID, localhost discovery). Returns its output directory. Shared by
    the set-up, marker and vision tests: one graph start-up instead of three."""
    rosenv.require_rclpy()
    out = tmp_path_factory.mktemp("activated_run")
    env = {"HOME": os.environ.get("HOME", "/root"), "PATH": "/usr/bin:/bin", "LANG": "C.UTF-8",
           "ROS_DOMAIN_ID": os.environ["ROS_DOMAIN_ID"],
           "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    cmd = (f"source {sys.prefix}/bin/activate && "
           f"aicon-run base --vision --no-plot --quiet --out {out}/run")
    proc = subprocess.run(["bash", "-c", cmd], env=env, cwd=tempfile.gettempdir(),
                          capture_output=True, text=True, timeout=240, start_new_session=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return out / "run"


def pytest_sessionfinish(session, exitstatus):
    # Under pytest-xdist only the controller cleans, after every worker has finished: a worker
    # that cleaned while the other one's participants start could take a file not yet mapped.
    if os.environ.get("PYTEST_XDIST_WORKER"):
        return
    from aicon_ros.rosutil import clean_stale_shm

    clean_stale_shm(rosenv.SESSION_START)
