"""PNG figures (matplotlib, Agg backend: no display needed)."""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .runs import Run  # noqa: E402
from .trajectory import Scene, draw_trajectory, scene_from_scenario  # noqa: E402


def plot_run(run: Run, path: Path, title: str | None = None, scene: Scene | None = None) -> Path:
    """One run: trajectory panel (world frame; ``scene``, default :func:`run_scene`); over time
    distance true vs d̂ ± 2σ, errors, σ_d, action, and the per-regularity gradient
    contributions when the run recorded them (else that panel is left out)."""
    rows = 5 if run.contribution_names else 4
    fig = plt.figure(figsize=(13, 12 if rows == 5 else 10))
    grid = fig.add_gridspec(rows, 2, width_ratios=(1.6, 1.0))
    axes = [fig.add_subplot(grid[0, 0])]
    axes += [fig.add_subplot(grid[i, 0], sharex=axes[0]) for i in range(1, rows)]
    draw_trajectory(fig.add_subplot(grid[0:3, 1]), run_scene(run) if scene is None else scene,
                    title='trajectory (world frame)', fontsize=7)
    ax = axes[0]
    if run.t_gt.size:
        ax.plot(run.t_gt, run.d_true, 'k', label='d true')
    if run.t_est.size:
        ax.plot(run.t_est, run.d_hat, 'C0', label='d̂')
        ax.fill_between(run.t_est, run.d_hat - 2 * run.sigma_d, run.d_hat + 2 * run.sigma_d,
                        color='C0', alpha=0.2, label='d̂ ± 2σ')
    ax.axhline(run.d_star, color='C3', ls='--', label='d*')
    ax.set_ylabel('distance [m]')
    ax.legend(loc='upper right', fontsize=8)
    ax.set_title(title or run.name)

    ax = axes[1]
    if run.t_gt.size:
        ax.plot(run.t_gt, run.task_error, 'C3', label='|d_true − d*|')
    if run.t_est.size:
        ax.plot(run.t_est, run.estimation_error, 'C0', label='|d̂ − d_true|')
    ax.set_ylabel('error [m]')
    _log_if_positive(ax)
    ax.legend(loc='upper right', fontsize=8)

    ax = axes[2]
    if run.t_est.size:
        ax.plot(run.t_est, run.sigma_d, 'C2')
    ax.set_ylabel('σ_d [m]')
    _log_if_positive(ax)

    ax = axes[3]
    for i in range(run.action.shape[1] if run.action.ndim == 2 else 0):
        label = run.action_labels[i] if i < len(run.action_labels) else f'a{i}'
        ax.plot(run.t_act, run.action[:, i], label=label)
    ax.set_ylabel('action')
    if run.action.size:
        ax.legend(loc='upper right', fontsize=8)

    if run.contribution_names:
        ax = axes[4]
        norms = run.contribution_norms
        for r, name in enumerate(run.contribution_names):
            ax.plot(run.t_act, norms[:, r], label=name)
        ax.set_ylabel('|gradient contribution|')
        _log_if_positive(ax)
        ax.legend(loc='upper right', fontsize=8)
    axes[-1].set_xlabel('time [s]')
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def run_scene(run: Run, scenario=None, d_safety: float | None = None,
              half_fov: float | None | str = 'scenario') -> Scene:
    """The trajectory panel's scene of a run: its ground-truth path with what its scenario
    contains. The scenario: ``scenario`` (loaded), else the one the run's bag names
    (:attr:`Run.meta`: ``scenario_file``, else the name ``scenario``), else none (path, target
    marker and d* ring only). ``d_safety`` and ``half_fov`` [rad]: given, else the bag's
    values, else the safety margin of the bag's model file and the scenario's field of view."""
    meta = run.meta or {}
    if scenario is None:
        scenario = _meta_scenario(meta)
    if d_safety is None:
        d_safety = _meta_float(meta.get('d_safety'))
        if 'd_safety' not in meta and meta.get('model'):  # bags of older aicon-runs
            d_safety = _model_d_safety(str(meta['model']))
    if half_fov == 'scenario' and 'half_fov' in meta:
        half_fov = _meta_float(meta['half_fov'])
    n = len(run.robot_xy)
    yaw = run.robot_yaw if len(run.robot_yaw) == n else np.full(n, np.nan)
    pose = np.column_stack([run.robot_xy, yaw]) if n else np.zeros((0, 3))
    if scenario is None:
        return Scene(pose=pose, target=run.target_xy, d_star=run.d_star, d_safety=d_safety,
                     half_fov=None if half_fov == 'scenario' else half_fov)
    t = run.t_gt - run.t_gt[0] if run.t_gt.size else run.t_gt  # s since step 0
    return scene_from_scenario(scenario, t, pose, run.target_xy, run.d_star, d_safety, half_fov)


def _meta_scenario(meta: dict):
    from aicon_ros.config import find_config

    for key in ('scenario_file', 'scenario'):
        name = meta.get(key)
        if not name:
            continue
        try:
            from sim_node.scenario import load_scenario

            return load_scenario(str(find_config('scenarios', str(name))))
        except (FileNotFoundError, ValueError) as exc:
            # the file moved or changed since the recording: the panel loses the scenario,
            # the rest of the figure stays
            warnings.warn(f'trajectory panel without the scenario {name!r}: {exc}',
                          stacklevel=3)
    return None


def _meta_float(value) -> float | None:
    try:
        x = float(value)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def _model_d_safety(model: str) -> float | None:
    try:
        from aicon_ros.core import load_spec

        params = load_spec(model).params
    except (FileNotFoundError, ValueError, KeyError):
        return None
    return _meta_float(params['d_safety']) if 'd_safety' in params else None


def plot_bands(grid: np.ndarray, bands: dict[str, tuple], n_runs: int, path: Path,
               confidence: float = 0.99) -> Path:
    """Across runs: mean with its confidence band per quantity (as in the paper's figures)."""
    fig, axes = plt.subplots(len(bands), 1, figsize=(8, 2.6 * len(bands)), sharex=True,
                             squeeze=False)
    for ax, (label, (mean, half, _)) in zip(axes[:, 0], bands.items(), strict=True):
        draw_band(ax, grid, mean, half)
        ax.set_ylabel(label)
    axes[0, 0].set_title(f'mean over {n_runs} runs, {confidence:.0%} confidence band')
    axes[-1, 0].set_xlabel('time [s]')
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def draw_band(ax, grid, mean, half) -> None:
    """The mean and its band; on a log axis (every finite mean > 0) the band's lower edge is
    kept above zero: where mean - half <= 0 it is drawn at a tenth of the smallest mean, the
    axis' bottom (a band reaching down to zero, which a log axis cannot show)."""
    mean, half = np.asarray(mean, dtype=float), np.asarray(half, dtype=float)
    ax.plot(grid, mean, 'C0')
    _log_if_positive(ax)
    ok = np.isfinite(half)
    lo, hi = np.where(ok, mean - half, np.nan), np.where(ok, mean + half, np.nan)
    if ax.get_yscale() == 'log':
        floor = 0.1 * float(np.nanmin(mean))
        lo = np.where(np.isfinite(lo) & (lo <= floor), floor, lo)
        ax.set_ylim(bottom=floor)
    ax.fill_between(grid, lo, hi, color='C0', alpha=0.25)


def plot_refilter(result, path: Path) -> Path:
    """Recorded vs re-filtered distance estimate and their errors."""
    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    t = result.t
    axes[0].plot(t, result.d_true, 'k', label='d true')
    axes[0].plot(t, result.d_recorded, 'C0', label=f'recorded ({result.recorded_model})')
    axes[0].plot(t, result.d_refiltered, 'C1--', label=f're-filtered ({result.model})')
    axes[0].set_ylabel('distance [m]')
    axes[0].legend(fontsize=8)
    axes[1].plot(t, np.abs(result.d_recorded - result.d_true), 'C0', label='recorded')
    axes[1].plot(t, np.abs(result.d_refiltered - result.d_true), 'C1--', label='re-filtered')
    axes[1].set_ylabel('|d̂ − d_true| [m]')
    _log_if_positive(axes[1])
    axes[1].legend(fontsize=8)
    axes[1].set_xlabel('time [s]')
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def _log_if_positive(ax) -> None:
    values = [np.asarray(line.get_ydata(), dtype=float) for line in ax.get_lines()]
    values = [v[np.isfinite(v)] for v in values]
    if values and all(v.size and np.all(v > 0) for v in values):
        ax.set_yscale('log')
