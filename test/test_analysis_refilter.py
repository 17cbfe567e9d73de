"""Offline re-filtering: a bag recorded from the core's own step loop, re-run in one lax.scan."""

from __future__ import annotations

import math

import numpy as np
import pytest
from bagutil import beliefs, header, odometry, status, twist_stamped

from aicon_ros import core
from aicon_ros.bag.typestore import build_typestore
from aicon_ros.bag.writer import write_messages


DT = 0.05
N = 40
TARGET = np.array([15.0, 3.0])
RADIUS = 1.0


def _measure(pose, vel):
    x, y, yaw = pose
    c, s = math.cos(yaw), math.sin(yaw)
    rel = TARGET - [x, y]
    p = np.array([c * rel[0] + s * rel[1], -s * rel[0] + c * rel[1]])
    d = float(np.hypot(*p))
    theta = math.atan2(p[1], p[0])
    e_r = np.array([math.cos(theta), math.sin(theta)])
    e_t = np.array([-math.sin(theta), math.cos(theta)])
    v_lon, v_lat = float(vel[:2] @ e_r), float(vel[:2] @ e_t)
    eta = RADIUS / d
    return d, theta, 2 * math.asin(eta), -v_lat / d - vel[2], 2 * eta / math.sqrt(
        1 - eta**2) * v_lon / d


@pytest.fixture(scope='module')
def recorded_bag(tmp_path_factory):
    """Closed loop: the core's step drives a kinematic robot; everything goes into a bag."""
    ts = build_typestore()
    model = core.load_model('base')
    params = model.default_params()
    state = model.init_state(params)
    pose = np.zeros(3)
    a_prev = np.zeros(3)
    msgs = []
    VM = ts.types['aicon_msgs/msg/VisualMeasurement']
    VMA = ts.types['aicon_msgs/msg/VisualMeasurementArray']
    for k in range(N):
        t = 10**9 + k * int(DT * 1e9)
        if k:
            c, s = math.cos(pose[2]), math.sin(pose[2])
            pose = pose + DT * np.array([c * a_prev[0] - s * a_prev[1],
                                         s * a_prev[0] + c * a_prev[1], a_prev[2]])
        vel = a_prev.copy()
        d, theta, phi, theta_dot, phi_dot = _measure(pose, vel)
        meas, mask = model.empty_measurements()
        meas = dict(meas)
        mask = dict(mask)
        for ch, v in (('vel', vel), ('target/theta', theta), ('target/phi', phi),
                      ('target/theta_dot', theta_dot), ('target/phi_dot', phi_dot)):
            meas[ch] = np.asarray(v, dtype=float)
            mask[ch] = True
        state, action, _ = model.step(state, meas, mask, params)
        a_prev = np.asarray(action)
        b = state.beliefs['target']
        i = model.labels['target'].index('d')
        vm = VM(header=header(ts, t), object_id=0, kind=0, visible=True, bearing=theta,
                visual_angle=phi, bearing_rate=theta_dot, visual_angle_rate=phi_dot,
                bearing_variance=0.0, visual_angle_variance=0.0, bearing_rate_variance=0.0,
                visual_angle_rate_variance=0.0)
        bel = beliefs(ts, t, float(b.mean[i]), float(b.cov[i, i]))
        st = status(ts, t, a_prev, {}, 0.0)
        msgs += [
            ('/velocity', 'geometry_msgs/msg/TwistStamped', t, twist_stamped(ts, t, *vel)),
            ('/visual_measurements', 'aicon_msgs/msg/VisualMeasurementArray', t,
             VMA(header=header(ts, t), measurements=[vm])),
            ('/aicon/beliefs', 'aicon_msgs/msg/EstimatorBeliefArray', t, bel),
            ('/aicon/status', 'aicon_msgs/msg/AiconStatus', t, st),
            ('/ground_truth/robot', 'nav_msgs/msg/Odometry', t,
             odometry(ts, t, pose[0], pose[1], pose[2])),
            ('/ground_truth/target', 'nav_msgs/msg/Odometry', t,
             odometry(ts, t, TARGET[0], TARGET[1])),
        ]
    return write_messages(tmp_path_factory.mktemp('refilter') / 'closed_loop', msgs)


def test_same_model_reproduces_recorded_estimates(recorded_bag):
    from aicon_ros.analysis.refilter import refilter

    res = refilter(recorded_bag, 'base')
    assert res.t.size == N
    assert np.all(np.isfinite(res.d_recorded)) and np.all(np.isfinite(res.d_true))
    np.testing.assert_allclose(res.d_refiltered, res.d_recorded, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(res.sigma_refiltered, res.sigma_recorded, rtol=1e-7)
    s = res.summary()
    assert s['rms_refiltered_minus_recorded'] < 1e-9
    assert s['rms_error_recorded'] == pytest.approx(s['rms_error_refiltered'])
    assert res.applied.shape == (N, 5) and res.applied.all()


def test_ablation_gives_different_estimates(recorded_bag):
    from aicon_ros.analysis.refilter import refilter

    res = refilter(recorded_bag, 'no_r4')
    assert res.t.size == N
    diff = np.abs(res.d_refiltered - res.d_recorded)
    assert np.all(np.isfinite(res.d_refiltered))
    assert diff.max() > 1e-3  # R4 (visual divergence) carries distance information


def test_refilter_cli_writes_csv(recorded_bag, tmp_path, capsys):
    from aicon_ros.analysis import cli

    out = tmp_path / 'out'
    assert cli.main([str(recorded_bag), '-o', str(out), '--refilter', 'base',
                     '--no-run-plots']) == 0
    assert 'Re-filtering with model base' in capsys.readouterr().out
    rows = (out / 'refilter_closed_loop.csv').read_text().splitlines()
    assert len(rows) == N + 1 and rows[0].startswith('t_s,d_true')
    assert (out / 'refilter_closed_loop.png').stat().st_size > 0
