"""Figures of batched experiments (matplotlib, Agg backend: no display needed)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from aicon_ros.analysis.trajectory import draw_trajectory, scene_from_records  # noqa: E402


def representative_seed(out, window, d_star):
    """The seed whose task error over the window is the median one."""
    a, b = window
    err = np.abs(out["d"][:, a:b] - d_star).mean(axis=1)
    return int(np.argsort(err)[len(err) // 2])


def trajectory_panel(ax, out, seed, scenario, title=None, d_safety=None, legend=False):
    """One seed's trajectory panel (aicon_ros.analysis.trajectory: the robot's and target's
    paths, the target's true size, the d* ring, obstacles with the safety margin, the
    field-of-view cone)."""
    return draw_trajectory(ax, scene_from_records(out, seed, scenario, d_safety), title=title,
                           legend=legend, axis_labels=False)


def suite_grid(results, path, scenarios):
    """One representative trajectory per scenario (results with "records"), in a grid, with
    one legend for all panels."""
    n = len(results)
    cols = min(6, n)
    rows = -(-n // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(2.6 * cols, 2.7 * rows), squeeze=False)
    for ax in axes.ravel()[n:]:
        ax.axis("off")
    legend = {}
    for ax, res, sc in zip(axes.ravel(), results, scenarios):
        out = res["records"]
        seed = representative_seed(out, res["criterion"]["window"], sc.desired_distance)
        mark = "pass" if res["passed"] else "FAIL"
        if res["passed"] and res["criterion"]["expect"] == "fail":
            mark = "fails as expected"
        title = f"{res['scenario']} [{res['model']}]\n{res['task_error']:.2f} m, {mark}"
        trajectory_panel(ax, out, seed, sc, title=title, d_safety=res.get("d_safety"))
        if not res["passed"]:
            ax.set_facecolor("#fbe3e3")
        for handle, label in zip(*ax.get_legend_handles_labels()):
            legend.setdefault(label, handle)
    # one legend row holds about two entries per panel column
    ncol = max(1, min(len(legend), 2 * cols))
    legend_rows = -(-len(legend) // ncol)
    fig.set_figheight(2.7 * rows + 0.25 * legend_rows + 0.1)
    fig.legend(list(legend.values()), list(legend), loc="lower center", ncol=ncol, fontsize=7,
               frameon=False)
    fig.tight_layout(rect=(0, (0.25 * legend_rows + 0.1) / fig.get_figheight(), 1, 1))
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
