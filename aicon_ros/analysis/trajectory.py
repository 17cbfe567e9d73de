"""The trajectory panel: one drawing function for every figure that shows a run's path
(aicon-run's and aicon-analyze's ``run.png`` via :mod:`aicon_ros.analysis.plots`, the scenario
suite's and the paper's grids via :mod:`aicon_ros.experiments.figures`).

A panel draws a :class:`Scene` (world frame, equal aspect):

- the robot's path, a circle at the start and a square at the end;
- the target's path (dashed) and the target as a circle of its true radius at the end, a
  fainter one at the start when its size changed;
- the d* ring around the final target (where the robot should be);
- every obstacle as a filled circle of its radius at the end (a moving one also its path and a
  fainter circle at the start) and a dashed ring at radius + d_safety: E6's safety goal is on
  the clearance of the robot's centre from the obstacle's *surface*
  (config/models/e6_obstacles.yaml), so that ring is what the robot's centre should stay
  outside of;
- with a restricted field of view (E4), the cone heading ± half_fov at :data:`FOV_INSTANTS`
  (fractions of the episode), as wedges of radius ``FOV_REACH`` · d*.

A scene comes either from recorded arrays (:func:`scene_from_records`: the batched runner
records the true obstacle positions and target radius) or from a robot/target path and the
scenario file the run used (:func:`scene_from_scenario`: obstacles placed as sim_node places
them, the target radius from the scenario's size profile). No ROS.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

FOV_INSTANTS = (0.0, 0.5, 1.0)  # where along the episode the field-of-view cone is drawn
FOV_REACH = 0.5  # wedge radius as a fraction of d*

# colours and labels, one per kind of thing (tests find the artists by their labels)
ROBOT, TARGET, OBSTACLE, FOV = "C0", "C3", "0.35", "C2"
L_ROBOT, L_TARGET_PATH, L_TARGET = "robot", "target path", "target (true radius)"
L_D_STAR, L_OBSTACLE, L_SAFETY, L_FOV = "d* ring", "obstacle", "safety margin", "field of view"


@dataclass
class Scene:
    """What a trajectory panel draws; arrays over the same T instants."""

    pose: np.ndarray  # (T, 3) robot x, y, yaw (world; yaw may be NaN: no cone then)
    target: np.ndarray  # (T, 2) target centre
    d_star: float
    target_radius: np.ndarray | None = None  # (T,) true radius; None: unknown (a marker)
    obstacles: np.ndarray | None = None  # (T, N, 2) obstacle centres
    obstacle_radius: np.ndarray | None = None  # (N,)
    d_safety: float | None = None  # E6 margin from the obstacle surface
    half_fov: float | None = None  # rad; None (or >= pi): unrestricted, no cone

    @property
    def n_obstacles(self) -> int:
        return 0 if self.obstacle_radius is None else int(np.size(self.obstacle_radius))


def half_fov_of(scenario) -> float | None:
    """The cone's half angle for a scenario (:func:`aicon_ros.coverage.half_fov`), None when
    its field of view is unrestricted."""
    from aicon_ros import coverage

    return coverage.half_fov(scenario) if coverage.fov_restricted(scenario) else None


def obstacle_tracks(scenario, robot_xy0, target_xy0, t) -> tuple[np.ndarray, np.ndarray]:
    """((T, N, 2) obstacle centres at times ``t`` [s from the episode start], (N,) radii) as
    sim_node's world places and moves them (sim_node.world.init_world / world_step): an
    obstacle in the ``start`` frame sits at target + R(bearing) · position, bearing = the
    world direction target → robot at the start, its velocity turned the same way; then it
    moves at constant velocity."""
    op = scenario.params.obstacles
    pos = np.asarray(op.position, dtype=float).reshape(-1, 2)
    vel = np.asarray(op.velocity, dtype=float).reshape(-1, 2)
    radius = np.asarray(op.radius, dtype=float).reshape(-1)
    start = np.asarray(op.start_frame, dtype=bool).reshape(-1, 1)
    tgt0 = np.asarray(scenario.params.target.position, dtype=float)
    dx, dy = np.asarray(robot_xy0, dtype=float) - np.asarray(target_xy0, dtype=float)
    b = math.atan2(dy, dx)
    rot = np.array([[math.cos(b), -math.sin(b)], [math.sin(b), math.cos(b)]])
    pos0 = np.where(start, tgt0 + pos @ rot.T, pos)
    vel0 = np.where(start, vel @ rot.T, vel)
    t = np.asarray(t, dtype=float).reshape(-1, 1, 1)
    return pos0[None] + vel0[None] * t, radius


def target_radius_at(scenario, t) -> np.ndarray:
    """The target's true radius at times ``t`` (the scenario's piecewise-linear size profile,
    held beyond its ends, as sim_node.world.target_radius)."""
    tp = scenario.params.target
    return np.interp(np.asarray(t, dtype=float), np.asarray(tp.size_times, dtype=float),
                     np.asarray(tp.size_values, dtype=float))


def scene_from_scenario(scenario, t, pose, target, d_star=None, d_safety=None,
                        half_fov="scenario") -> Scene:
    """A run's path (``t`` [s from the start], ``pose`` (T, 3) or (T, 2), ``target`` (T, 2))
    with what its scenario file contains. ``half_fov``: the cone's half angle [rad]; the
    default takes the scenario's sensor, None draws none (e.g. a camera's own FOV is given
    explicitly by the caller)."""
    pose = _pose3(pose)
    target = np.asarray(target, dtype=float).reshape(-1, 2)
    obstacles = radii = None
    if scenario.params.obstacles.radius.shape[0] and len(pose):
        obstacles, radii = obstacle_tracks(scenario, pose[0, :2], target[0], t)
    return Scene(pose=pose, target=target,
                 d_star=float(scenario.desired_distance if d_star is None else d_star),
                 target_radius=target_radius_at(scenario, t), obstacles=obstacles,
                 obstacle_radius=radii, d_safety=d_safety,
                 half_fov=half_fov_of(scenario) if half_fov == "scenario" else half_fov)


def scene_from_records(out, seed, scenario, d_safety=None) -> Scene:
    """One seed of the batched runner's records (aicon_ros.experiments.scenarios: ``pose``,
    ``target``, ``radius``, ``obstacles`` per step, all true values)."""
    obstacles = np.asarray(out["obstacles"][seed], dtype=float)
    radii = np.asarray(scenario.params.obstacles.radius, dtype=float).reshape(-1)
    return Scene(pose=_pose3(out["pose"][seed]), target=np.asarray(out["target"][seed], float),
                 d_star=float(scenario.desired_distance),
                 target_radius=np.asarray(out["radius"][seed], dtype=float),
                 obstacles=obstacles if radii.size else None,
                 obstacle_radius=radii if radii.size else None, d_safety=d_safety,
                 half_fov=half_fov_of(scenario))


def _pose3(pose) -> np.ndarray:
    pose = np.asarray(pose, dtype=float)
    if pose.ndim == 2 and pose.shape[1] == 2:
        pose = np.concatenate([pose, np.full((len(pose), 1), np.nan)], axis=1)
    return pose.reshape(-1, 3)


def draw_trajectory(ax, scene: Scene, title=None, legend=True, fontsize=6, axis_labels=True):
    """Draw ``scene`` into the matplotlib axes ``ax`` (module docstring); returns ``ax``."""
    from matplotlib.patches import Circle, Wedge

    pose, tgt = scene.pose, scene.target
    if len(pose) == 0:
        ax.text(0.5, 0.5, "no trajectory", transform=ax.transAxes, ha="center")
        return ax
    # obstacles first (underneath the paths)
    for i in range(scene.n_obstacles):
        track, r = scene.obstacles[:, i], float(scene.obstacle_radius[i])
        if np.ptp(track, axis=0).max() > 1e-9:  # a moving one: its path and where it began
            ax.plot(track[:, 0], track[:, 1], color=OBSTACLE, lw=0.6, ls="-")
            ax.add_patch(Circle(tuple(track[0]), r, facecolor=OBSTACLE, edgecolor="none",
                                alpha=0.2))
        first = i == 0
        ax.add_patch(Circle(tuple(track[-1]), r, facecolor=OBSTACLE, edgecolor="none",
                            alpha=0.6, label=L_OBSTACLE if first else None))
        if scene.d_safety is not None:
            ax.add_patch(Circle(tuple(track[-1]), r + float(scene.d_safety), fill=False,
                                edgecolor=OBSTACLE, ls="--", lw=0.7,
                                label=L_SAFETY if first else None))
    half = scene.half_fov
    if half is not None and half < math.pi and np.any(np.isfinite(pose[:, 2])):
        n = len(pose)
        idx = sorted({min(n - 1, round(f * (n - 1))) for f in FOV_INSTANTS})
        for j, k in enumerate(idx):
            x, y, yaw = pose[k]
            if not np.isfinite(yaw):
                continue
            ax.add_patch(Wedge((x, y), FOV_REACH * scene.d_star, math.degrees(yaw - half),
                               math.degrees(yaw + half), facecolor=FOV, edgecolor=FOV,
                               alpha=0.18, lw=0.5, label=L_FOV if j == 0 else None))
    ax.plot(tgt[:, 0], tgt[:, 1], color=TARGET, lw=0.9, ls="--", label=L_TARGET_PATH)
    rad = scene.target_radius
    if rad is not None and np.size(rad):
        rad = np.asarray(rad, dtype=float)
        if abs(rad[0] - rad[-1]) > 1e-3 * max(abs(rad[-1]), 1e-9):
            ax.add_patch(Circle(tuple(tgt[0]), float(rad[0]), facecolor=TARGET,
                                edgecolor="none", alpha=0.2))
        ax.add_patch(Circle(tuple(tgt[-1]), float(rad[-1]), facecolor=TARGET,
                            edgecolor=TARGET, alpha=0.55, label=L_TARGET))
    else:
        ax.plot(tgt[-1, 0], tgt[-1, 1], "*", color=TARGET, ms=8, label=L_TARGET)
    ax.add_patch(Circle(tuple(tgt[-1]), scene.d_star, fill=False, edgecolor=TARGET, ls=":",
                        lw=0.8, label=L_D_STAR))
    ax.plot(pose[:, 0], pose[:, 1], color=ROBOT, lw=1.0, label=L_ROBOT)
    ax.plot(pose[0, 0], pose[0, 1], "o", color=ROBOT, ms=4, label="start")
    ax.plot(pose[-1, 0], pose[-1, 1], "s", color=ROBOT, ms=4, mfc="white", label="end")
    ax.set_aspect("equal", adjustable="datalim")
    ax.autoscale_view()
    ax.tick_params(labelsize=fontsize)
    if axis_labels:
        ax.set_xlabel("x [m]", fontsize=fontsize + 1)
        ax.set_ylabel("y [m]", fontsize=fontsize + 1)
    if title:
        ax.set_title(title, fontsize=fontsize + 1)
    if legend:
        ax.legend(loc="best", fontsize=fontsize, framealpha=0.6)
    return ax
