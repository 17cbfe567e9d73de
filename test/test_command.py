"""The command guard (aicon_ros.nodes.command) without ROS: what may be published."""

import numpy as np

from aicon_ros.nodes.command import safe_command


def test_safe_command():
    vel = [((0, 1), 8.0), ((2,), 3.0)]
    cmd, ev = safe_command([1.0, 2.0, 0.5], 3, vel)
    assert ev == "ok" and np.allclose(cmd, [1.0, 2.0, 0.5])
    cmd, ev = safe_command([30.0, 40.0, -9.0], 3, vel)
    assert ev == "clipped" and np.allclose(cmd, [4.8, 6.4, -3.0])
    cmd, ev = safe_command([8.0 * (1 + 1e-12), 0.0, 0.0], 3, vel)  # the core's round-off
    assert ev == "ok" and cmd[0] == 8.0
    for bad in ([np.nan, 0, 0], [0, np.inf, 0], [1.0, 2.0]):
        cmd, ev = safe_command(bad, 3, vel)
        assert ev == "non_finite" and np.array_equal(cmd, np.zeros(3))
    wheels = [((0,), 2.0), ((1,), 2.0)]
    cmd, ev = safe_command([5.0, -1.0], 2, wheels)
    assert ev == "clipped" and np.allclose(cmd, [2.0, -1.0])
    cmd, ev = safe_command([1.0, 1.0], 2, [((0,), float("nan"))])
    assert ev == "non_finite" and np.array_equal(cmd, np.zeros(2))
