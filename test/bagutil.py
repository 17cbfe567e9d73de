"""Synthetic bag content for the bag and analysis tests (rosbags serializer, no ROS)."""

from __future__ import annotations

import math

import numpy as np

from aicon_ros.bag.typestore import build_typestore

STEP_NS = 50_000_000  # 20 Hz, the graph's control rate


def stamp(ts, t_ns: int):
    Time = ts.types['builtin_interfaces/msg/Time']
    return Time(sec=t_ns // 1_000_000_000, nanosec=t_ns % 1_000_000_000)


def header(ts, t_ns: int, frame: str = 'base_link'):
    return ts.types['std_msgs/msg/Header'](stamp=stamp(ts, t_ns), frame_id=frame)


def visual_array(ts, t_ns: int, bearing: float, phi: float):
    VM = ts.types['aicon_msgs/msg/VisualMeasurement']
    m = VM(header=header(ts, t_ns), object_id=0, kind=0, visible=True, bearing=bearing,
           visual_angle=phi, bearing_rate=0.01, visual_angle_rate=-0.02, bearing_variance=0.0,
           visual_angle_variance=float('nan'), bearing_rate_variance=0.0,
           visual_angle_rate_variance=0.0)
    return ts.types['aicon_msgs/msg/VisualMeasurementArray'](header=header(ts, t_ns),
                                                             measurements=[m])


def twist_stamped(ts, t_ns: int, vx: float, vy: float, wz: float):
    V3 = ts.types['geometry_msgs/msg/Vector3']
    tw = ts.types['geometry_msgs/msg/Twist'](linear=V3(x=vx, y=vy, z=0.0),
                                             angular=V3(x=0.0, y=0.0, z=wz))
    return ts.types['geometry_msgs/msg/TwistStamped'](header=header(ts, t_ns), twist=tw)


def odometry(ts, t_ns: int, x: float, y: float, yaw: float = 0.0):
    T = ts.types
    pose = T['geometry_msgs/msg/Pose'](
        position=T['geometry_msgs/msg/Point'](x=x, y=y, z=0.0),
        orientation=T['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=math.sin(yaw / 2),
                                                       w=math.cos(yaw / 2)))
    pwc = T['geometry_msgs/msg/PoseWithCovariance'](pose=pose, covariance=np.zeros(36))
    V3 = T['geometry_msgs/msg/Vector3']
    tw = T['geometry_msgs/msg/Twist'](linear=V3(x=0.0, y=0.0, z=0.0),
                                      angular=V3(x=0.0, y=0.0, z=0.0))
    twc = T['geometry_msgs/msg/TwistWithCovariance'](twist=tw, covariance=np.zeros(36))
    return T['nav_msgs/msg/Odometry'](header=header(ts, t_ns, 'world'), child_frame_id='base_link',
                                      pose=pwc, twist=twc)


def beliefs(ts, t_ns: int, d_hat: float, var_d: float, theta: float = 0.0):
    EB = ts.types['aicon_msgs/msg/EstimatorBelief']
    robot = EB(header=header(ts, t_ns), name='robot', labels=['vx', 'vy', 'wz'],
               mean=np.zeros(3), covariance=np.eye(3).reshape(-1) * 0.01)
    cov = np.diag([0.01, var_d, 0.1]).reshape(-1)
    target = EB(header=header(ts, t_ns), name='target', labels=['theta', 'd', 'r'],
                mean=np.array([theta, d_hat, 1.0]), covariance=cov)
    return ts.types['aicon_msgs/msg/EstimatorBeliefArray'](header=header(ts, t_ns),
                                                           beliefs=[robot, target])


def status(ts, t_ns: int, action, contributions: dict[str, list[float]], goal: float):
    names = list(contributions)
    flat = np.array([v for n in names for v in contributions[n]], dtype=float)
    return ts.types['aicon_msgs/msg/AiconStatus'](
        header=header(ts, t_ns), model='base', goal=goal, goal_term_names=['distance'],
        goal_terms=np.array([goal]), action_labels=['vx', 'vy', 'wz'],
        action=np.asarray(action, dtype=float), action_gradient=np.zeros(3),
        contribution_names=names, contributions=flat, step_time=1e-3)


def synthetic_run(n_steps: int = 60, *, d0: float = 20.0, d_star: float = 10.0, seed: int = 0,
                  t0_ns: int = 1_000_000_000, estimate_bias: float = 0.3):
    """(topic, msgtype, t_ns, msg) of a run whose distance decays from d0 towards d_star.

    The robot drives along +x at the target (at x = d0); the estimate is d_true + bias·decay.
    Returns (messages, truth) with truth = dict of arrays used by the analysis tests.
    """
    ts = build_typestore()
    rng = np.random.default_rng(seed)
    msgs, d_true, d_hat, sigma = [], [], [], []
    for k in range(n_steps):
        t = t0_ns + k * STEP_NS
        d = d_star + (d0 - d_star) * math.exp(-0.1 * k)
        x_robot = d0 - d
        est = d + estimate_bias * math.exp(-0.05 * k) + 0.01 * rng.standard_normal()
        var = 4.0 * math.exp(-0.1 * k) + 0.01
        act = [0.5 * (d - d_star), 0.2, -0.1]
        msgs += [
            ('/ground_truth/robot', 'nav_msgs/msg/Odometry', t, odometry(ts, t, x_robot, 0.0)),
            ('/ground_truth/target', 'nav_msgs/msg/Odometry', t, odometry(ts, t, d0, 0.0)),
            ('/visual_measurements', 'aicon_msgs/msg/VisualMeasurementArray', t,
             visual_array(ts, t, 0.0, 2 * math.asin(1.0 / d))),
            ('/velocity', 'geometry_msgs/msg/TwistStamped', t, twist_stamped(ts, t, *act)),
            ('/aicon/beliefs', 'aicon_msgs/msg/EstimatorBeliefArray', t,
             beliefs(ts, t, est, var)),
            ('/aicon/status', 'aicon_msgs/msg/AiconStatus', t,
             status(ts, t, act, {'R3': [0.1 * k, 0.0, 0.0], 'R4': [0.0, 0.2, 0.0]}, d - d_star)),
            ('/cmd_vel', 'geometry_msgs/msg/TwistStamped', t, twist_stamped(ts, t, *act)),
        ]
        d_true.append(d)
        d_hat.append(est)
        sigma.append(math.sqrt(var))
    truth = {'d_true': np.array(d_true), 'd_hat': np.array(d_hat), 'sigma_d': np.array(sigma),
             'd_star': d_star}
    return msgs, truth
