"""Velocity from nav_msgs/Odometry (``velocity_input:=odometry``) at the node-logic level: the
message adapter, the assembler and the compiled tick the node runs, fed with real messages.
Odometry carrying the same numbers as TwistStamped gives the same commands; a covariance it
carries is the measurement noise of ``vel``."""

import math

import numpy as np
import pytest
from rosenv import require_rclpy

from aicon_ros import messages as msgs
from aicon_ros.nodes.inputs import MeasurementAssembler, required_topics_for

MS = 1_000_000
STEPS = 40


@pytest.fixture(scope="module")
def runtime():
    require_rclpy()
    from aicon_ros.core import load_model
    from aicon_ros.nodes.params import NODE_PARAM_BY_NAME
    from aicon_ros.jaxsetup import configure_jax, enable_compilation_cache
    from aicon_ros.nodes.runtime import ControllerRuntime, host_defaults

    configure_jax()
    # the node's own cache: warm wherever a node has run (the compile is most of this test)
    enable_compilation_cache(NODE_PARAM_BY_NAME["jax_cache_dir"].default)
    model = load_model("base")
    rt = ControllerRuntime(model, host_defaults(model))
    rt.warm_up(1)
    return rt


def _velocity_msg(kind, stamp, vx, vy, wz, cov_diag=None):
    from geometry_msgs.msg import TwistStamped
    from nav_msgs.msg import Odometry

    msg = TwistStamped() if kind == "twist" else Odometry()
    msgs.set_header(msg.header, stamp, "odom" if kind == "odometry" else "base_link")
    if kind == "odometry":
        msg.child_frame_id = "base_link"
        msg.pose.pose.position.x = 123.0  # the pose is not used
        cov = np.zeros(36)
        if cov_diag is not None:
            cov[[0, 7, 35]] = cov_diag
        msg.twist.covariance = cov.tolist()
    msgs.set_twist(msg.twist if kind == "odometry" else msg, vx, vy, wz)
    return msg


def _visual_msg(stamp, k):
    from aicon_msgs.msg import VisualMeasurement, VisualMeasurementArray

    arr = VisualMeasurementArray()
    msgs.set_header(arr.header, stamp, "base_link")
    m = VisualMeasurement(object_id=0, kind=msgs.KIND_TARGET, visible=True)
    m.bearing, m.visual_angle = 0.3 - 0.004 * k, 0.1 + 0.001 * k
    m.bearing_rate, m.visual_angle_rate = -0.08, 0.02
    arr.measurements = [m]
    return arr


def _commands(rt, kind, cov_diag=None):
    """The node's path per message (messages.measurement_values -> assembler.add), one tick per
    complete set (take -> runtime.control), from the prior."""
    m = rt.model
    asm = MeasurementAssembler(m.channels, required_topics_for(m.channels))
    rt.reset()
    rt.zero_action()
    out, used_var = [], []
    for k in range(STEPS):
        stamp = (1000 + 50 * k) * MS
        v = (0.5 + 0.01 * k, -0.2 * math.sin(0.1 * k), 0.05 * math.cos(0.2 * k))
        for topic, msg in ((msgs.VELOCITY, _velocity_msg(kind, stamp, *v, cov_diag)),
                           (msgs.VISUAL, _visual_msg(stamp, k))):
            asm.add(topic, msgs.header_ns(msg), stamp, msgs.measurement_values(topic, msg))
        assert asm.complete_stamp() == stamp
        z, var, valid, answered = asm.take(stamp)
        assert answered == stamp and valid.all()
        cmd, event, _host, _t = rt.control(z, var, valid)
        assert event in ("ok", "clipped") and np.all(np.isfinite(cmd))
        out.append(np.array(cmd))
        used_var.append(var[:3].copy())
    return np.array(out), np.array(used_var)


def test_odometry_gives_the_same_commands_as_twist_stamped(runtime):
    twist, twist_var = _commands(runtime, "twist")
    odom, odom_var = _commands(runtime, "odometry")  # covariance all 0: not reported
    assert np.isnan(twist_var).all() and np.isnan(odom_var).all()
    assert np.abs(twist).max() > 1e-3  # the commands are not trivially zero
    np.testing.assert_allclose(odom, twist, rtol=0, atol=1e-9)


def test_odometry_covariance_is_the_velocity_measurement_noise(runtime):
    diag = (0.04, 0.09, 0.0025)
    noisy, var = _commands(runtime, "odometry", cov_diag=diag)
    np.testing.assert_allclose(var, np.tile(diag, (STEPS, 1)))
    plain, _ = _commands(runtime, "twist")
    assert np.abs(noisy - plain).max() > 1e-6  # the reported noise changed the filter


def test_covariance_entries_unknown_or_invalid_are_not_reported():
    cov = [0.0] * 36
    cov[0], cov[7], cov[35] = -1.0, float("nan"), 0.01
    vx, vy, wz = msgs.twist_covariance_variances(cov)
    assert math.isnan(vx) and math.isnan(vy) and wz == pytest.approx(0.01)
    assert all(math.isnan(v) for v in msgs.twist_covariance_variances([1.0] * 5))  # wrong size
