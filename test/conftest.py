"""Test-wide guards. `rosenv` is imported first so that every test, and every process a test
starts, uses localhost-only discovery and this run's own ROS_DOMAIN_ID."""

import pytest
import rosenv  # noqa: F401 - sets the ROS environment at import time, before any rclpy.init


@pytest.fixture
def ros_probe():
    """A node in its own context for the test side of a ROS exchange (see rosenv.RosTestNode)."""
    with rosenv.ros_node("pytest_probe") as probe:
        yield probe


def pytest_sessionfinish(session, exitstatus):
    from aicon_ros.rosutil import clean_stale_shm

    clean_stale_shm(rosenv.SESSION_START)
