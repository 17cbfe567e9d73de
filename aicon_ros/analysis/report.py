"""Analysis of many bags: per-run metrics, across-run bands, CSV + markdown + PNG output."""

from __future__ import annotations

import csv
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from aicon_ros.errors import summary

from .runs import Run, load_runs, unique_names
from .stats import common_grid, mean_band, resample, scalar_band

METRICS = ('duration_s', 'steps', 'task_error_settled', 'task_error_final',
           'estimation_error_settled', 'estimation_error_mean', 'sigma_d_settled',
           'sigma_d_final', 'action_norm_mean')
BAND_QUANTITIES = {
    'task error |d_true − d*| [m]': lambda r: (r.t_gt, r.task_error),
    'estimation error |d̂ − d_true| [m]': lambda r: (r.t_est, r.estimation_error),
    'σ_d [m]': lambda r: (r.t_est, r.sigma_d),
    '|action|': lambda r: (r.t_act, r.action_norm),
}
BAND_KEYS = ('task_error', 'estimation_error', 'sigma_d', 'action_norm')


@dataclass
class Analysis:
    runs: list[Run]
    metrics: list[dict]
    across: dict[str, tuple[float, float, int]]
    grid: np.ndarray
    bands: dict[str, tuple]
    files: list[Path] = field(default_factory=list)
    failed: dict[str, str] = field(default_factory=dict)
    confidence: float = 0.99


def analyze(bags: list[str | os.PathLike[str]], out_dir: str | os.PathLike[str] | None = None,
            *, d_star: float | None = None, settle_s: float = 5.0, namespace: str = '',
            confidence: float = 0.99, run_plots: bool | None = None,
            progress: bool = False) -> Analysis:
    """Load every bag, compute metrics and bands; write outputs to `out_dir` when given.

    run_plots None: one figure per run only for up to 10 runs (100 figures take long).
    A bag that cannot be read is reported in `failed` and skipped, not fatal.
    """
    if not 0 < confidence < 1:
        raise ValueError(f'confidence must be in (0, 1), got {confidence}')
    iterator = bags
    if progress:
        from tqdm import tqdm

        iterator = tqdm(bags, desc='bags', unit='bag')
    runs: list[Run] = []
    failed: dict[str, str] = {}
    for bag in iterator:
        try:
            runs += load_runs(bag, d_star=d_star, namespace=namespace)
        except Exception as exc:  # noqa: BLE001 - one broken bag must not stop 99 others
            failed[str(bag)] = summary(exc)
    for run, name in zip(runs, unique_names([r.name for r in runs]), strict=True):
        run.name = name  # two runs of one name would share a table row and a figure file
    metrics = [{'run': r.name, **r.metrics(settle_s)} for r in runs]
    across = {k: scalar_band([m[k] for m in metrics], confidence) for k in METRICS}
    grid = common_grid([r.t_est if r.t_est.size else r.t_gt for r in runs])
    bands = {}
    for label, get in BAND_QUANTITIES.items():
        rows = [resample(grid, *get(r)) for r in runs]
        if rows and grid.size:
            bands[label] = mean_band(np.vstack(rows), confidence)
    result = Analysis(runs, metrics, across, grid, bands, failed=failed, confidence=confidence)
    if out_dir is not None:
        write_outputs(result, Path(out_dir), settle_s,
                      run_plots if run_plots is not None else len(runs) <= 10)
    return result


def write_outputs(result: Analysis, out: Path, settle_s: float, run_plots: bool) -> None:
    from .plots import plot_bands, plot_run

    out.mkdir(parents=True, exist_ok=True)
    files = result.files
    with open(out / 'runs.csv', 'w', newline='', encoding='utf8') as fh:
        w = csv.DictWriter(fh, fieldnames=['run', *METRICS])
        w.writeheader()
        w.writerows(result.metrics)
    files.append(out / 'runs.csv')
    if result.grid.size and result.bands:
        with open(out / 'bands.csv', 'w', newline='', encoding='utf8') as fh:
            w = csv.writer(fh)
            w.writerow(['t_s'] + [f'{k}_{s}' for k in BAND_KEYS[:len(result.bands)]
                                  for s in ('mean', 'half_width', 'n')])
            cols = [c for band in result.bands.values() for c in band]
            for i, t in enumerate(result.grid):
                w.writerow([f'{t:.6g}'] + [_fmt(c[i]) for c in cols])
        files.append(out / 'bands.csv')
        files.append(plot_bands(result.grid, result.bands, len(result.runs),
                                out / 'across_runs.png', result.confidence))
    if run_plots:
        for run in result.runs:
            safe = run.name.replace('/', '_').replace('#', '_ep')
            files.append(plot_run(run, out / f'run_{safe}.png'))
    (out / 'summary.md').write_text(summary_markdown(result, settle_s), encoding='utf8')
    files.append(out / 'summary.md')


def _fmt(x) -> str:
    x = float(x)
    return '' if not math.isfinite(x) else f'{x:.6g}'


def summary_markdown(result: Analysis, settle_s: float) -> str:
    pct = f'{result.confidence:.0%}'
    lines = [f'# AICON run analysis: {len(result.runs)} run(s)', '',
             f'Settled values: mean over t ≥ {settle_s:g} s. Across runs: mean ± {pct} '
             'confidence half-width (Student t).', '',
             '| metric | mean | ± | n |', '|---|---|---|---|']
    for k in METRICS:
        mean, half, n = result.across[k]
        lines.append(f'| {k} | {_fmt(mean) or "–"} | {_fmt(half) or "–"} | {n} |')
    lines += ['', '## Runs', '', '| run | steps | task error (settled) | estimation error '
              '(settled) | σ_d (final) | mean |a| |', '|---|---|---|---|---|---|']
    for m in result.metrics:
        lines.append(f"| {m['run']} | {m['steps']} | {_fmt(m['task_error_settled'])} | "
                     f"{_fmt(m['estimation_error_settled'])} | {_fmt(m['sigma_d_final'])} | "
                     f"{_fmt(m['action_norm_mean'])} |")
    if result.failed:
        lines += ['', '## Bags not read', '']
        lines += [f'- {bag}: {why}' for bag, why in result.failed.items()]
    figures = [f.name for f in result.files if f.suffix == '.png']
    if figures:
        lines += ['', '## Figures', ''] + [f'![{f}]({f})' for f in figures]
    return '\n'.join(lines) + '\n'
