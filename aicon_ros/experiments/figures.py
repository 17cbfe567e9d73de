"""Figures of batched experiments (matplotlib, Agg backend: no display needed)."""

from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Circle, Wedge  # noqa: E402


def representative_seed(out, window, d_star):
    """The seed whose task error over the window is the median one."""
    a, b = window
    err = np.abs(out["d"][:, a:b] - d_star).mean(axis=1)
    return int(np.argsort(err)[len(err) // 2])


def trajectory_panel(ax, out, seed, scenario, title=None, d_safety=None):
    """Robot path (colour = time) and what the scenario contains: the target's path and its
    size (start and end), the d* circle at the end, obstacles with their radii and the
    safety margin, the field-of-view cone at the start and the end when restricted."""
    pose = out["pose"][seed]
    tgt = out["target"][seed]
    rad = out["radius"][seed]
    d_star = scenario.desired_distance
    ax.plot(tgt[:, 0], tgt[:, 1], color="0.5", lw=1, ls="--", label="target path")
    for k, alpha in ((0, 0.25), (-1, 0.6)):
        ax.add_patch(Circle(tgt[k], rad[k], color="C3", alpha=alpha, lw=0))
    ax.add_patch(Circle(tgt[-1], d_star, fill=False, color="C3", ls=":", lw=0.8))
    obstacles = out["obstacles"][seed]
    radii = np.asarray(scenario.params.obstacles.radius)
    for i in range(obstacles.shape[1]):
        ax.plot(obstacles[:, i, 0], obstacles[:, i, 1], color="0.3", lw=0.6)
        ax.add_patch(Circle(obstacles[-1, i], radii[i], color="0.3", alpha=0.6, lw=0))
        if d_safety is not None:
            ax.add_patch(Circle(obstacles[-1, i], d_safety, fill=False, color="0.3", ls=":",
                                lw=0.6))
    fov = float(scenario.params.fov)
    if fov < 2 * math.pi - 1e-9:
        for k in (0, -1):
            x, y, yaw = pose[k]
            ax.add_patch(Wedge((x, y), 0.5 * d_star, math.degrees(yaw - fov / 2),
                               math.degrees(yaw + fov / 2), color="C2", alpha=0.15, lw=0))
    t = np.arange(pose.shape[0])
    ax.scatter(pose[:, 0], pose[:, 1], c=t, cmap="viridis", s=2, lw=0)
    ax.plot(pose[0, 0], pose[0, 1], "o", color="C0", ms=3)
    ax.set_aspect("equal", adjustable="datalim")
    ax.tick_params(labelsize=6)
    if title:
        ax.set_title(title, fontsize=7)


def suite_grid(results, path, scenarios):
    """One representative trajectory per scenario (results with "records"), in a grid."""
    n = len(results)
    cols = min(6, n)
    rows = -(-n // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(2.6 * cols, 2.7 * rows), squeeze=False)
    for ax in axes.ravel()[n:]:
        ax.axis("off")
    for ax, res, sc in zip(axes.ravel(), results, scenarios):
        out = res["records"]
        seed = representative_seed(out, res["criterion"]["window"], sc.desired_distance)
        mark = "pass" if res["passed"] else "FAIL"
        if res["passed"] and res["criterion"]["expect"] == "fail":
            mark = "fails as expected"
        title = f"{res['scenario']} [{res['model']}]\n{res['task_error']:.2f} m, {mark}"
        d_safety = res.get("d_safety")
        trajectory_panel(ax, out, seed, sc, title=title, d_safety=d_safety)
        if not res["passed"]:
            ax.set_facecolor("#fbe3e3")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
