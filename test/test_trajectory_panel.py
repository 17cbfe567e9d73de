"""The shared trajectory panel (aicon_ros.analysis.trajectory) draws what the scenario contains:
obstacles with their radii and the safety margin (E6), the field-of-view cone (E4), the target's
true size, the d* ring; inspected as matplotlib artists on synthetic paths. No ROS."""

import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.patches import Circle, Wedge  # noqa: E402

from aicon_ros.analysis import trajectory as T  # noqa: E402
from aicon_ros.analysis.plots import plot_run, run_scene  # noqa: E402
from aicon_ros.analysis.runs import Run  # noqa: E402
from aicon_ros.core import load_spec  # noqa: E402
from sim_node.scenario import load_scenario, resolve_scenario_path  # noqa: E402


def scenario(name):
    return load_scenario(resolve_scenario_path(name))


def straight_path(sc, steps=60, bearing=0.7):
    """A robot driving from a start at ``bearing`` (15 m out) halfway to the target, facing it
    and turning a little; the target at the scenario's position."""
    dt = float(sc.params.dt)
    t = np.arange(steps) * dt
    tgt0 = np.asarray(sc.params.target.position, dtype=float)
    s = np.linspace(15.0, 9.0, steps)
    xy = tgt0 + s[:, None] * np.array([math.cos(bearing), math.sin(bearing)])
    yaw = bearing + math.pi + np.linspace(0.0, 0.4, steps)
    return t, np.column_stack([xy, yaw]), np.tile(tgt0, (steps, 1))


def circles(ax, filled):
    return [p for p in ax.patches if isinstance(p, Circle) and p.get_fill() == filled]


def by_label(ax, label):
    return [p for p in ax.patches if p.get_label() == label]


def test_obstacles_are_placed_as_the_world_places_and_moves_them():
    import jax
    import jax.numpy as jnp

    from sim_node import world as W

    sc = scenario("e6_obstacles")
    state = W.init_world(jax.random.PRNGKey(3), sc.params)
    pos0 = np.asarray(state.obstacle_pos)
    robot0, tgt0 = np.asarray(state.pose[:2]), np.asarray(state.target_pos)
    state, _, _ = W.world_step(state, jnp.zeros(3), sc.params)
    t = [0.0, float(sc.params.dt)]
    tracks, radii = T.obstacle_tracks(sc, robot0, tgt0, t)
    np.testing.assert_allclose(tracks[0], pos0, atol=1e-9)
    np.testing.assert_allclose(tracks[1], np.asarray(state.obstacle_pos), atol=1e-9)
    np.testing.assert_allclose(radii, [1.0, 1.5, 0.8])
    assert np.ptp(tracks[:, 2], axis=0).max() > 0 and np.ptp(tracks[:, 0], axis=0).max() == 0


def test_e6_panel_has_obstacles_with_radii_and_safety_rings():
    sc = scenario("e6_obstacles")
    d_safety = float(load_spec("e6_obstacles").params["d_safety"])
    t, pose, tgt = straight_path(sc)
    scene = T.scene_from_scenario(sc, t, pose, tgt, d_safety=d_safety)
    fig, ax = plt.subplots()
    T.draw_trajectory(ax, scene)
    radii = np.asarray(sc.params.obstacles.radius)
    grey = matplotlib.colors.to_rgba(T.OBSTACLE)[:3]
    grey_discs = [p for p in circles(ax, True) if p.get_facecolor()[:3] == grey]
    obstacles = [p for p in grey_discs if p.get_alpha() > 0.5]  # at the end
    assert sorted(p.radius for p in obstacles) == pytest.approx(sorted(radii))
    (moving_start,) = [p for p in grey_discs if p.get_alpha() < 0.5]  # obstacle 2 moves
    assert moving_start.center == pytest.approx(tuple(scene.obstacles[0, 2]))
    assert moving_start.radius == pytest.approx(radii[2])
    assert len(by_label(ax, T.L_OBSTACLE)) == 1
    ends = scene.obstacles[-1]
    for p in obstacles:
        assert np.min(np.linalg.norm(ends - np.asarray(p.center), axis=1)) < 1e-9
    rings = [p for p in circles(ax, False) if p.get_linestyle() == "--"]
    assert sorted(p.radius for p in rings) == pytest.approx(sorted(radii + d_safety))
    for p in rings:  # each ring around an obstacle's final centre
        assert np.min(np.linalg.norm(ends - np.asarray(p.center), axis=1)) < 1e-9
    assert len(by_label(ax, T.L_SAFETY)) == 1  # one legend entry, not three
    # target with its true radius (1 m, constant: no start circle) and the d* ring
    (target,) = by_label(ax, T.L_TARGET)
    assert target.radius == pytest.approx(1.0) and target.center == tuple(tgt[-1])
    assert by_label(ax, T.L_D_STAR)[0].radius == pytest.approx(sc.desired_distance)
    assert not [p for p in ax.patches if isinstance(p, Wedge)]  # 360 deg: no cone
    assert ax.get_aspect() == 1.0
    plt.close(fig)


def test_e4_panel_has_the_fov_cone_at_heading_plus_minus_half_fov():
    sc = scenario("e4_fov")
    t, pose, tgt = straight_path(sc)
    scene = T.scene_from_scenario(sc, t, pose, tgt)
    assert scene.half_fov == pytest.approx(math.radians(45.0)) and scene.n_obstacles == 0
    fig, ax = plt.subplots()
    T.draw_trajectory(ax, scene)
    wedges = [p for p in ax.patches if isinstance(p, Wedge)]
    assert len(wedges) == len(T.FOV_INSTANTS)
    idx = [round(f * (len(pose) - 1)) for f in T.FOV_INSTANTS]
    for w, k in zip(wedges, idx):
        assert w.center == pytest.approx(tuple(pose[k, :2]))
        assert w.theta1 == pytest.approx(math.degrees(pose[k, 2]) - 45.0)
        assert w.theta2 == pytest.approx(math.degrees(pose[k, 2]) + 45.0)
        assert w.r == pytest.approx(T.FOV_REACH * sc.desired_distance)
    assert not circles(ax, False)[1:]  # only the d* ring: no obstacles, no safety rings
    plt.close(fig)


def test_growing_target_is_drawn_at_its_start_and_end_size():
    sc = scenario("size_grow")  # radius 1 -> 3 m over [4, 10] s
    t, pose, tgt = straight_path(sc, steps=int(12.0 / float(sc.params.dt)))
    fig, ax = plt.subplots()
    T.draw_trajectory(ax, T.scene_from_scenario(sc, t, pose, tgt))
    sizes = sorted(p.radius for p in circles(ax, True))
    assert sizes == pytest.approx([1.0, 3.0])
    assert by_label(ax, T.L_TARGET)[0].radius == pytest.approx(3.0)
    plt.close(fig)


def test_run_png_scene_comes_from_the_bags_scenario_and_model(tmp_path):
    sc = scenario("e6_obstacles")
    t, pose, tgt = straight_path(sc)
    run = Run(name="r", d_star=10.0, t_gt=t + 0.25, robot_xy=pose[:, :2], robot_yaw=pose[:, 2],
              target_xy=tgt, d_true=np.linalg.norm(tgt - pose[:, :2], axis=1),
              meta={"scenario": "e6_obstacles", "model": "e6_obstacles"})
    scene = run_scene(run)  # older bags: d_safety from the model file
    assert scene.n_obstacles == 3 and scene.d_safety == pytest.approx(
        float(load_spec("e6_obstacles").params["d_safety"]))
    np.testing.assert_allclose(scene.obstacles, T.obstacle_tracks(sc, pose[0, :2], tgt[0], t)[0])
    run.meta = {"scenario_file": str(resolve_scenario_path("e4_fov")), "d_safety": "none",
                "half_fov": "0.5"}  # aicon-run's: the bag's values win
    scene = run_scene(run)
    assert scene.d_safety is None and scene.half_fov == 0.5 and scene.n_obstacles == 0
    assert run_scene(Run(name="bare", d_star=10.0, t_gt=t, robot_xy=pose[:, :2],
                         target_xy=tgt)).half_fov is None
    png = plot_run(run, tmp_path / "run.png", "e4")
    assert png.read_bytes()[:4] == b"\x89PNG"


def test_suite_grid_panels_share_the_drawing(tmp_path):
    from aicon_ros.experiments import figures

    sc = scenario("e6_obstacles")
    t, pose, tgt = straight_path(sc, steps=40)
    tracks, _ = T.obstacle_tracks(sc, pose[0, :2], tgt[0], t)
    rec = {"pose": pose[None], "target": tgt[None], "radius": np.ones((1, 40)),
           "obstacles": tracks[None], "d": np.linalg.norm(tgt - pose[:, :2], axis=1)[None]}
    fig, ax = plt.subplots()
    figures.trajectory_panel(ax, rec, 0, sc, d_safety=0.6)
    assert len([p for p in circles(ax, False) if p.get_linestyle() == "--"]) == 3
    plt.close(fig)
    res = {"records": rec, "criterion": {"window": [10, 40], "expect": "pass"}, "passed": True,
           "scenario": "e6_obstacles", "model": "e6_obstacles", "task_error": 0.1,
           "d_safety": 0.6}
    png = figures.suite_grid([res, dict(res, passed=False)], tmp_path / "g.png", [sc, sc])
    assert png.read_bytes()[:4] == b"\x89PNG"
