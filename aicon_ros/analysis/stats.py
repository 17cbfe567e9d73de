"""Across-run statistics: runs resampled on one time grid, mean with a confidence band."""

from __future__ import annotations

import math

import numpy as np


def t_quantile(p: float, df: np.ndarray | int) -> np.ndarray:
    """Student-t quantile; scipy when installed, else a Cornish-Fisher expansion (df ≥ 3:
    relative error < 1 %, exact in the normal limit)."""
    df = np.asarray(df, dtype=float)
    try:
        from scipy.stats import t

        return t.ppf(p, df)
    except ImportError:
        pass
    from statistics import NormalDist

    z = NormalDist().inv_cdf(p)
    g1 = (z**3 + z) / 4
    g2 = (5 * z**5 + 16 * z**3 + 3 * z) / 96
    g3 = (3 * z**7 + 19 * z**5 + 17 * z**3 - 15 * z) / 384
    with np.errstate(divide='ignore', invalid='ignore'):
        return z + g1 / df + g2 / df**2 + g3 / df**3


def common_grid(time_arrays: list[np.ndarray]) -> np.ndarray:
    """Grid from 0 to the longest run at the median step of all runs."""
    steps = [np.median(np.diff(t)) for t in time_arrays if t.size > 1]
    if not steps:
        return np.zeros(0)
    dt = float(np.median(steps))
    end = max(float(t[-1]) for t in time_arrays if t.size)
    if not (dt > 0 and math.isfinite(end)):
        return np.zeros(0)
    return np.arange(0.0, end + 0.5 * dt, dt)


def resample(grid: np.ndarray, t: np.ndarray, x: np.ndarray) -> np.ndarray:
    """x(t) at the grid, NaN outside the run and where x is NaN."""
    out = np.full(grid.shape, np.nan)
    ok = np.isfinite(x)
    if np.count_nonzero(ok) < 2:
        return out
    t, x = t[ok], x[ok]
    inside = (grid >= t[0]) & (grid <= t[-1])
    out[inside] = np.interp(grid[inside], t, x)
    return out


def mean_band(samples: np.ndarray, confidence: float = 0.99):
    """samples (runs, T) with NaN gaps -> (mean, half_width, n) per time; half_width NaN if n<2."""
    n = np.sum(np.isfinite(samples), axis=0)
    with np.errstate(invalid='ignore', divide='ignore'):
        mean = np.where(n > 0, np.nanmean(np.where(n > 0, samples, 0.0), axis=0), np.nan) \
            if samples.size else np.zeros(0)
        sd = np.full(n.shape, np.nan)
        many = n >= 2
        if np.any(many):
            sd[many] = np.nanstd(samples[:, many], axis=0, ddof=1)
        q = t_quantile(0.5 + confidence / 2, np.maximum(n - 1, 1))
        half = np.where(many, q * sd / np.sqrt(np.maximum(n, 1)), np.nan)
    return mean, half, n


def scalar_band(values, confidence: float = 0.99) -> tuple[float, float, int]:
    """Mean and confidence half-width of per-run scalars (NaNs ignored)."""
    v = np.asarray([x for x in values if x is not None and math.isfinite(x)], dtype=float)
    if v.size == 0:
        return math.nan, math.nan, 0
    if v.size == 1:
        return float(v[0]), math.nan, 1
    q = float(t_quantile(0.5 + confidence / 2, v.size - 1))
    return float(v.mean()), q * float(v.std(ddof=1)) / math.sqrt(v.size), int(v.size)
