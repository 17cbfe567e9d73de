"""The behaviour measures of the paper's Figs. 4 and 6 (aicon_ros.experiments.behaviour) on
records whose answers are known: built by hand, no runner. Plus the batched plan's grouping and
the landscape arrows against a field whose slope is known."""

import math

import numpy as np
import pytest

from aicon_ros.experiments import behaviour as B


def _records(pose, target, action, d=None, sigma=None, obstacles=None):
    pose, target, action = (np.asarray(x, float) for x in (pose, target, action))
    out = {"pose": pose, "target": target, "action": action}
    out["d"] = np.linalg.norm(target - pose[..., :2], axis=-1) if d is None else np.asarray(d)
    if sigma is not None:
        out["sigma_d"] = np.asarray(sigma, float)
    if obstacles is not None:
        out["obstacles"] = np.asarray(obstacles, float)
    return out


def _line(steps=10, yaw=0.3, speed=2.0, lateral=0.0):
    """One trial: the robot at the origin facing `yaw`, the target 10 m along its heading,
    commanding `speed` towards it and `lateral` to its left (body frame)."""
    pose = np.tile([0.0, 0.0, yaw], (1, steps, 1))
    target = np.tile([10 * math.cos(yaw), 10 * math.sin(yaw)], (1, steps, 1))
    action = np.tile([speed, lateral, 0.0], (1, steps, 1))
    return _records(pose, target, action)


def test_lateral_share_of_a_purely_longitudinal_command_is_0_and_of_a_lateral_one_1():
    v_lon, v_lat = B.los_velocity(_line(speed=2.0, lateral=0.0))
    assert np.allclose(v_lon, 2.0) and np.allclose(v_lat, 0.0)
    assert B.lateral_share(v_lon, v_lat)[0] == pytest.approx(0.0, abs=1e-12)
    v_lon, v_lat = B.los_velocity(_line(speed=0.0, lateral=3.0))
    assert B.lateral_share(v_lon, v_lat)[0] == pytest.approx(1.0)
    v_lon, v_lat = B.los_velocity(_line(speed=1.0, lateral=1.0))
    assert B.lateral_share(v_lon, v_lat)[0] == pytest.approx(0.5)
    # no motion in the masked steps: undefined, not 0
    assert np.isnan(B.lateral_share(v_lon, v_lat, np.zeros(10, bool))[0])


def test_differential_drive_moves_along_its_heading_only():
    rec = _line(yaw=0.0)
    rec["action"] = np.tile([1.0, 3.0], (1, 10, 1))  # wheels: forward 2 m/s, turning
    v = B.body_velocity(rec, "diffdrive")
    assert np.allclose(v, [2.0, 0.0])
    assert np.allclose(B.yaw_rate(rec, "diffdrive", 0.5), (3.0 - 1.0) / 0.5)
    # the target 90 deg to the left: all of that forward motion is lateral to the line of sight
    rec["target"] = np.tile([0.0, 10.0], (1, 10, 1))
    v_lon, v_lat = B.los_velocity(rec, "diffdrive")
    assert B.lateral_share(v_lon, v_lat)[0] == pytest.approx(1.0)
    assert B.heading_offset_deg(rec)[0, 0] == pytest.approx(90.0)
    with pytest.raises(ValueError, match="acceleration"):
        B.body_velocity(rec, "acceleration")


def test_heading_offset_is_0_facing_the_target_and_wraps():
    assert np.allclose(B.heading_offset_deg(_line(yaw=2.9)), 0.0, atol=1e-9)
    rec = _line(yaw=0.0)
    rec["pose"][..., 2] = math.pi  # facing away
    assert np.allclose(B.heading_offset_deg(rec), 180.0)


def test_in_view_share_of_a_360_sensor_is_1_and_behind_a_90_deg_one_0():
    rec = _line(yaw=0.0)
    rec["pose"][..., 2] = math.pi  # target behind
    assert B.in_view(rec, math.pi).mean() == 1.0
    assert B.in_view(rec, math.radians(45)).mean() == 0.0
    rec["pose"][0, :5, 2] = 0.0  # facing it for half the steps
    assert B.in_view(rec, math.radians(45)).mean(axis=1)[0] == pytest.approx(0.5)


def test_clearance_is_the_gap_between_the_discs():
    pose = np.zeros((1, 3, 3))
    obstacles = np.array([[[5.0, 0.0], [0.0, -3.0]]] * 3)[None]  # (1, 3, 2, 2)
    rec = _records(pose, np.ones((1, 3, 2)), np.zeros((1, 3, 3)), obstacles=obstacles)
    gap = B.clearance(rec, [1.0, 2.5], 0.3)
    assert np.allclose(gap, min(5 - 1 - 0.3, 3 - 2.5 - 0.3))
    assert np.all(np.isinf(B.clearance(rec, [], 0.3)))


def test_phases_split_at_the_first_arrival_within_a_tenth_of_d_star():
    d = np.array([[20.0, 15.0, 10.5, 12.0, 10.0], [20.0, 19.0, 18.0, 17.0, 16.0]])
    rec = {"d": d}
    assert list(B.arrival(rec, 10.0)) == [2, 5]  # the second never arrives
    approach, hold = B.phases(rec, 10.0)
    assert approach[0].tolist() == [True, True, False, False, False]
    assert not hold[1].any() and np.all(approach | hold)


def test_disturbance_windows_from_a_scenario_mapping():
    cfg = {"robot": {"actuation_noise": {"abs_std": [0, 0, 0], "rel_std": [0, 0, 0]}},
           "sensors": {"visual": {"enabled": True, "bias": 0.0, "noise_windows": [[5, 10, 5]]},
                       "velocity": {"enabled": True, "bias": [0, 0, 0], "rate_hz": 0.0},
                       "camera": {"enabled": False, "bias": 1.0}},
           "disturbances": {"drift": [[4, 12, 1.5, 0]], "kicks": [{"t": 3.0}]}}
    wins = B.disturbance_windows(cfg)
    assert wins == [(3.0, 3.0 + B.KICK_WINDOW_S), (4.0, 12.0), (5.0, 10.0)]
    m = B.window_mask([(4.0, 12.0)], 300, 0.05)
    assert m.sum() == 160 and m[80] and not m[79] and not m[240]
    cfg["robot"]["actuation_noise"]["rel_std"] = 0.1  # acts throughout
    assert (0.0, math.inf) in B.disturbance_windows(cfg)
    assert B.window_mask([(0.0, math.inf)], 300, 0.05).all()


def test_paired_comparison_of_a_doubled_window():
    rng = np.random.default_rng(0)
    base = 1.0 + 0.1 * rng.standard_normal(50)
    p = B.paired(2.0 * base, base)
    assert p["ratio"] == pytest.approx(2.0)
    assert p["diff_ci99"][0] > 0.8 and p["n"] == 50
    same = B.paired(base, base)
    assert same["diff"] == 0.0 and same["diff_ci99"] == [0.0, 0.0]
    x = np.array([[1.0, 3.0, 5.0]])
    assert B.masked_mean(x, np.array([True, False, True]))[0] == pytest.approx(3.0)
    assert np.isnan(B.masked_mean(x, np.zeros(3, bool))[0])


def test_arrows_point_up_a_field_whose_slope_is_known():
    from aicon_ros.experiments import landscape as L

    axis = np.linspace(-6, 6, L.GRID)
    lat, lon = np.meshgrid(axis, axis)
    sigma = np.exp(-(lat**2 + 2 * lon**2) / 20)  # highest at the centre
    m = {"v_lat": axis, "v_lon": axis, "sigma_d": sigma,
         "grad_lat": -lat * sigma / 10, "grad_lon": -2 * lon * sigma / 10}  # its true gradient
    share, n = L.arrows_point_up(m)
    assert share == 1.0 and n > 20
    flipped = dict(m, grad_lat=-m["grad_lat"], grad_lon=-m["grad_lon"])
    assert L.arrows_point_up(flipped)[0] == 0.0


def test_plan_groups_jobs_by_runner_and_names_must_be_unique():
    from aicon_ros.experiments import batch
    from aicon_ros.experiments import scenarios as S

    base, small, fov = S.prepare("base"), S.prepare("small_target"), S.prepare("e4_fov")
    keys = batch.scenario_keys(base, 3, first_seed=100)
    assert np.array_equal(keys, batch.trial_keys(100, 3))  # base.yaml: seed 0
    plan = batch.Plan([batch.Job("a", base, keys), batch.Job("b", small, keys),
                       batch.Job("c", fov, keys), batch.Job("d", base, keys, steps=50)])
    sizes = sorted(len(g) for g in plan.groups)
    assert sizes == [1, 1, 2]  # base + small_target share one runner
    args = plan._args(next(g for g in plan.groups if len(g) == 2))
    assert args[0].shape[0] == 6 and args[1].flat.shape[0] == 6
    with pytest.raises(ValueError, match="unique"):
        batch.Plan([batch.Job("a", base, keys), batch.Job("a", small, keys)])


def test_plan_runs_a_shorter_job_in_a_longer_runner_and_cuts_it_back(monkeypatch):
    """Records of a job run longer than its episode (run_steps) are cut to its own length,
    steps and covariance samples alike; each job gets its own trials back."""
    from aicon_ros.experiments import batch
    from aicon_ros.experiments import scenarios as S

    base = S.prepare("base")
    keys = batch.scenario_keys(base, 2)
    jobs = [batch.Job("long", base, keys, steps=80),
            batch.Job("short", base, batch.scenario_keys(base, 3, 10), steps=40, run_steps=80)]
    plan = batch.Plan(jobs)
    assert len(plan.groups) == 1

    def fake_compile(i):  # trial index and step as the records, 4 samples of 20 ticks
        def exe(keys, params, wp):
            n = len(keys)
            steps = np.broadcast_to(np.arange(80.0), (n, 80))
            trial = np.broadcast_to(np.arange(n)[:, None], (n, 80)).astype(float)
            return {"step": steps, "trial": trial}, np.arange(n * 4.0).reshape(n, 4, 1, 1, 1)
        return exe, plan._args(plan.groups[i])

    monkeypatch.setattr(plan, "_compile", fake_compile)
    rec = plan.run()
    out, covs = rec["short"]
    assert out["step"].shape == (3, 40) and out["step"][0, -1] == 39
    assert out["trial"][:, 0].tolist() == [2.0, 3.0, 4.0]  # after the long job's two
    assert covs.shape[:2] == (3, 2)  # 40 ticks: two 1-s samples
    assert rec["long"][0]["step"].shape == (2, 80) and rec["long"][1].shape[1] == 4
