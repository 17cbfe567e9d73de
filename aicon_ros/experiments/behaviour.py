"""Behaviour measured from the batched runner's records (numpy, trials first): what the paper's
behaviour figures show, as numbers (its Fig. 4, `fig:base-scenario`, and Fig. 6,
`fig:extensions`; `experiments.reproduce` turns them into the claims).

All geometry is the world's truth: the bearing of the target's centre in the robot's body
frame, the line of sight from the robot to the target's centre. Motion is the commanded body
velocity (for differential drive the wheels' mean along the heading), split along the true line
of sight into longitudinal (towards the target) and lateral parts.

- lateral share of a set of steps: sum v_lat^2 / sum (v_lat^2 + v_lon^2), per trial;
- approaching / holding: the steps before / from the first step with |d - d*| <= ARRIVED d*;
- heading offset: |bearing| in degrees (0: the target dead ahead);
- in view: the target's centre inside the field of view (the world's own test, `_in_fov`);
- clearance: the smallest gap between the robot's disc and an obstacle's (< 0: touching);
- disturbance window: the steps during which a scenario's disturbance acts (KICK_WINDOW_S
  after a kick, the whole episode for one that always acts);
- report time: when the online unobservability monitor (aicon_ros.diagnosis, sampled as
  aicon_node samples it) first names a direction, per trial.
"""

from __future__ import annotations

import math

import numpy as np

ARRIVED = 0.1  # fraction of d*: within it the robot has arrived (approach ends)
KICK_WINDOW_S = 2.0  # s after a kick that count as its disturbance window


def _wrap(a):
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


def bearing(out):
    """The target centre's bearing in the body frame [rad], (trials, steps)."""
    pose, tgt = out["pose"], out["target"]
    rel = tgt - pose[..., :2]
    return _wrap(np.arctan2(rel[..., 1], rel[..., 0]) - pose[..., 2])


def body_velocity(out, actuation="velocity"):
    """Commanded body-frame velocity (vx, vy), (trials, steps, 2). Differential drive: the
    wheels' mean speed along the heading. Acceleration control commands no velocity."""
    a = np.asarray(out["action"])
    if actuation == "velocity":
        return a[..., :2]
    if actuation == "diffdrive":
        return np.stack([0.5 * (a[..., 0] + a[..., 1]), np.zeros(a.shape[:-1])], axis=-1)
    raise ValueError(f"no commanded velocity for actuation {actuation!r} "
                     "(velocity or diffdrive)")


def yaw_rate(out, actuation="velocity", wheel_separation=0.5):
    """Commanded yaw rate [rad/s], (trials, steps): the command's own for velocity control,
    (v_right - v_left) / separation for differential drive."""
    a = np.asarray(out["action"])
    if actuation == "velocity":
        return a[..., 2]
    if actuation == "diffdrive":
        return (a[..., 1] - a[..., 0]) / float(wheel_separation)
    raise ValueError(f"no commanded yaw rate for actuation {actuation!r} "
                     "(velocity or diffdrive)")


def los_velocity(out, actuation="velocity"):
    """(v_lon, v_lat): the commanded motion along and across the true line of sight (v_lon > 0
    closes in, v_lat > 0 to the left of it), each (trials, steps)."""
    v = body_velocity(out, actuation)
    th = bearing(out)
    c, s = np.cos(th), np.sin(th)
    return v[..., 0] * c + v[..., 1] * s, -v[..., 0] * s + v[..., 1] * c


def lateral_share(v_lon, v_lat, mask=None):
    """Per trial: sum v_lat^2 / sum (v_lat^2 + v_lon^2) over the steps in `mask` (trials,
    steps) or (steps,); NaN for a trial with no motion there."""
    lat2, lon2 = np.asarray(v_lat) ** 2, np.asarray(v_lon) ** 2
    m = np.ones(lat2.shape, bool) if mask is None else np.broadcast_to(mask, lat2.shape)
    num = np.where(m, lat2, 0.0).sum(axis=-1)
    den = num + np.where(m, lon2, 0.0).sum(axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 1e-12, num / den, np.nan)


def arrival(out, d_star, tol=ARRIVED):
    """Per trial the first step with |d - d*| <= tol d* (the episode's length if never)."""
    near = np.abs(np.asarray(out["d"]) - d_star) <= tol * d_star
    first = np.argmax(near, axis=1)
    return np.where(near.any(axis=1), first, near.shape[1])


def phases(out, d_star, tol=ARRIVED):
    """(approaching, holding) step masks (trials, steps)."""
    steps = np.asarray(out["d"]).shape[1]
    arrived = arrival(out, d_star, tol)[:, None]
    k = np.arange(steps)[None, :]
    return k < arrived, k >= arrived


def heading_offset_deg(out):
    """|bearing| of the target's centre [deg], (trials, steps)."""
    return np.degrees(np.abs(bearing(out)))


def in_view(out, half_fov):
    """Whether the target's centre is inside the field of view (trials, steps); a full circle
    (half_fov >= pi) sees everything."""
    th = bearing(out)
    return (np.abs(th) <= half_fov + 1e-12) | (half_fov >= math.pi - 1e-12)


def clearance(out, obstacle_radius, robot_radius):
    """Smallest gap between the robot's disc and any obstacle's disc [m], (trials, steps); inf
    without obstacles."""
    r = np.asarray(obstacle_radius, float)
    pose = np.asarray(out["pose"])
    if r.size == 0:
        return np.full(pose.shape[:2], np.inf)
    gap = np.linalg.norm(np.asarray(out["obstacles"]) - pose[..., None, :2], axis=-1)
    return (gap - r - float(robot_radius)).min(axis=-1)


def masked_mean(x, mask):
    """Per trial mean of x over the steps in mask ((trials, steps) or (steps,)); NaN where
    none."""
    x = np.asarray(x, float)
    m = np.broadcast_to(mask, x.shape)
    n = m.sum(axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n > 0, np.where(m, x, 0.0).sum(axis=-1) / np.maximum(n, 1), np.nan)


def _rows(x):
    return [list(map(float, r)) for r in (x or [])]


def _nonzero(v):
    return bool(np.any(np.asarray(v if v is not None else 0.0, float) != 0.0))


def disturbance_windows(config):
    """The time windows [t0, t1) in which a scenario's disturbances act, from its merged
    mapping (`Scenario.config`); (0, inf) for one that acts throughout (actuation noise,
    a constant sensor bias, random drop-outs, a slow sensor)."""
    out = []
    act = config.get("robot", {}).get("actuation_noise", {})
    if _nonzero(act.get("abs_std")) or _nonzero(act.get("rel_std")):
        out.append((0.0, math.inf))
    for sensor in config.get("sensors", {}).values():
        if not isinstance(sensor, dict) or not sensor.get("enabled", True):
            continue
        if (_nonzero(sensor.get("bias")) or float(sensor.get("dropout_rate", 0.0)) > 0.0
                or float(sensor.get("rate_hz", 0.0)) > 0.0):
            out.append((0.0, math.inf))
        for key in ("noise_windows", "dropout_windows", "bias_windows"):
            out += [(r[0], r[1]) for r in _rows(sensor.get(key))]
    dist = config.get("disturbances", {})
    out += [(r[0], r[1]) for r in _rows(dist.get("drift"))]
    out += [(float(k["t"]), float(k["t"]) + KICK_WINDOW_S) for k in dist.get("kicks") or []]
    return sorted(set(out))


def window_mask(windows, steps, dt):
    """Steps k (time k dt) inside any of the windows [t0, t1), (steps,) bool."""
    t = np.arange(steps) * float(dt)
    m = np.zeros(steps, bool)
    for t0, t1 in windows:
        m |= (t >= t0 - 1e-9) & (t < t1 - 1e-9)
    return m


def band(x, confidence=0.99):
    """(mean, [lo, hi], n) of per-trial values (NaNs dropped): Student t."""
    from aicon_ros.analysis.stats import scalar_band

    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return float("nan"), [float("nan"), float("nan")], 0
    mean, half, n = scalar_band(x, confidence)
    half = 0.0 if not np.isfinite(half) else half
    return float(mean), [float(mean - half), float(mean + half)], int(n)


def paired(a, b, confidence=0.99):
    """Per-trial pairs (same seeds): {mean_a, mean_b, ratio (of the means), diff: mean of a -
    b with its CI}."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    ok = np.isfinite(a) & np.isfinite(b)
    d, ci, n = band(a[ok] - b[ok], confidence)
    ma, mb = float(a[ok].mean()) if ok.any() else float("nan"), \
        float(b[ok].mean()) if ok.any() else float("nan")
    return {"a": ma, "b": mb, "ratio": ma / mb if mb else float("inf"), "diff": d,
            "diff_ci99": ci, "n": n}


def report_times(model, out, covs, every, dt):
    """Per trial the time [s] at which the online monitor first names an unobservable
    direction (NaN: never), sampled every `every` ticks as `scenarios.first_unobservable`."""
    from aicon_ros.diagnosis import MIN_SPEED, UnobservableMonitor

    speed = np.asarray(out["speed"])
    times = np.full(len(covs), np.nan)
    for seed, seed_covs in enumerate(covs):
        mon = UnobservableMonitor(model.state_labels)
        for k, cov in enumerate(seed_covs):
            period = slice(k * every, (k + 1) * every)
            if mon.sample(cov[0], cov[1], float(speed[seed, period].mean()) > MIN_SPEED):
                times[seed] = (k + 1) * every * dt
                break
    return times
