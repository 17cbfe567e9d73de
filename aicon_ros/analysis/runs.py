"""One run's time series from a bag (or from live messages: :func:`build_run`), its per-run
metrics and aicon-run's episode summary.

Sources (topic names relative, optionally under a namespace; docs/design.md):
- `ground_truth/robot`, `ground_truth/target` (nav_msgs/Odometry, frame world):
  d_true = |p_target − p_robot| (planar, centre to centre); the robot's heading from its
  orientation (the field-of-view cone of the trajectory panel);
- `aicon/beliefs`: d̂ and σ_d from the entry labelled "d" of the target estimator;
- `aicon/status`: the issued action, its labels and the per-regularity contributions
  (rows of len(action) per regularity; their norm over time is plotted);
- `episode_end` (std_msgs/UInt64): a bag with several episodes is split at these times;
- `episode_stats` (diagnostic_msgs/DiagnosticStatus): sim_node's own count of the episode (steps,
  first stamp, dt), against which the received ground truth is checked for gaps.
The bag's custom_data (aicon-run writes d_star, scenario and scenario_file, model, d_safety,
half_fov) is kept as :attr:`Run.meta`: the trajectory panel draws the scenario from it.
Times are log times (= header stamps: simulated time under use_sim_time), in seconds from the
start of the run. Pure numpy, no ROS.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from aicon_ros.bag.reader import iter_messages
from aicon_ros.messages import belief_entry, odometry_xy, odometry_yaw

GT_ROBOT = 'ground_truth/robot'
GT_TARGET = 'ground_truth/target'
BELIEFS = 'aicon/beliefs'
STATUS = 'aicon/status'
EPISODE_END = 'episode_end'
EPISODE_STATS = 'episode_stats'
DEFAULT_D_STAR = 10.0  # paper testbed; the bag's custom_data 'd_star' overrides it


@dataclass
class Run:
    name: str
    d_star: float
    t_gt: np.ndarray = field(default_factory=lambda: np.zeros(0))  # s
    d_true: np.ndarray = field(default_factory=lambda: np.zeros(0))
    robot_xy: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))  # world, at t_gt
    target_xy: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    robot_yaw: np.ndarray = field(default_factory=lambda: np.zeros(0))  # rad, at t_gt
    t_est: np.ndarray = field(default_factory=lambda: np.zeros(0))
    d_hat: np.ndarray = field(default_factory=lambda: np.zeros(0))
    sigma_d: np.ndarray = field(default_factory=lambda: np.zeros(0))
    t_act: np.ndarray = field(default_factory=lambda: np.zeros(0))
    action: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    action_labels: tuple = ()
    contribution_names: tuple = ()
    contributions: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 0)))  # (T, R, A)
    goal: np.ndarray = field(default_factory=lambda: np.zeros(0))
    t0_ns: int = 0
    gt_stamps: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))  # ns
    sim_stats: dict = field(default_factory=dict)  # sim_node's episode_stats ({} if none)
    meta: dict = field(default_factory=dict)  # the bag's custom_data (aicon-run: scenario, ...)

    # -- derived series ---------------------------------------------------------------------
    @property
    def task_error(self) -> np.ndarray:
        """|d_true − d*| at the ground-truth times."""
        return np.abs(self.d_true - self.d_star)

    @property
    def d_true_at_est(self) -> np.ndarray:
        if self.t_gt.size < 2 or self.t_est.size == 0:
            return np.full(self.t_est.shape, np.nan)
        return np.interp(self.t_est, self.t_gt, self.d_true, left=np.nan, right=np.nan)

    @property
    def estimation_error(self) -> np.ndarray:
        """|d̂ − d_true| at the belief times."""
        return np.abs(self.d_hat - self.d_true_at_est)

    @property
    def action_norm(self) -> np.ndarray:
        return np.linalg.norm(self.action, axis=1) if self.action.size else np.zeros(0)

    @property
    def contribution_norms(self) -> np.ndarray:
        """(T, R): |∂g/∂a contribution| of each regularity per step."""
        if self.contributions.size == 0:
            return np.zeros((self.t_act.size, 0))
        return np.linalg.norm(self.contributions, axis=2)

    def metrics(self, settle_s: float) -> dict[str, float]:
        """Per-run scalars; 'settled' means the mean over t ≥ settle_s."""

        def mean_after(t, x):
            sel = (t >= settle_s) & np.isfinite(x)
            return float(np.mean(x[sel])) if np.any(sel) else math.nan

        def last(x):
            x = x[np.isfinite(x)] if x.size else x
            return float(x[-1]) if x.size else math.nan

        est_err = self.estimation_error
        return {
            'duration_s': float(max(self.t_gt[-1] if self.t_gt.size else 0.0,
                                    self.t_est[-1] if self.t_est.size else 0.0)),
            'steps': int(self.t_est.size),
            'task_error_settled': mean_after(self.t_gt, self.task_error),
            'task_error_final': last(self.task_error),
            'estimation_error_settled': mean_after(self.t_est, est_err),
            'estimation_error_mean': float(np.nanmean(est_err)) if est_err.size and np.any(
                np.isfinite(est_err)) else math.nan,
            'sigma_d_settled': mean_after(self.t_est, self.sigma_d),
            'sigma_d_final': last(self.sigma_d),
            'action_norm_mean': float(np.mean(self.action_norm)) if self.t_act.size else math.nan,
        }


    def window_summary(self, window=(100, 300)) -> dict:
        """Over ground-truth steps ``window`` [a, b) (step 0 first): mean |d_true - d*|
        (``window_task_error``), and over the beliefs at those steps' stamps the NEES of d,
        mean ((d_hat - d_true) / sigma_d)^2 (``window_nees_d``): the scenario suite's
        definitions (aicon_ros/experiments/scenarios.py). {} when the run is shorter."""
        a, b = (int(v) for v in window)
        if self.t_gt.size < b:
            return {}
        out = {'window': [a, b],
               'window_task_error': float(np.mean(self.task_error[a:b]))}
        if self.t_est.size:
            lo, hi = self.t_gt[a], self.t_gt[b - 1]
            sel = (self.t_est >= lo - 1e-9) & (self.t_est <= hi + 1e-9)
            err = self.d_hat[sel] - self.d_true_at_est[sel]
            z2 = (err / np.maximum(self.sigma_d[sel], 1e-12)) ** 2
            if np.any(np.isfinite(z2)):
                out['window_nees_d'] = float(np.nanmean(z2))
                out['window_estimate_error'] = float(np.nanmean(np.abs(err)))
        return out

    def episode_summary(self, last: int = 100) -> dict:
        """aicon-run's summary: ``steps`` (ground-truth sets received, paired by stamp), d*,
        mean |d_true − d*| over the last ``last`` of them and the final distance.

        With sim_node's ``episode_stats`` (:attr:`sim_stats`) also ``sim_steps`` (its own
        count), ``expected_sets`` (steps + 1: step 0 and one per step), ``missing_sets``
        (expected stamps without a received set) and ``unexpected_sets`` (received stamps that
        sim_node did not publish in this episode); ``complete`` is true when both are 0. A
        gap is reported as these counts: the errors are means over received sets only."""
        out = {'steps': int(self.t_gt.size), 'd_star': self.d_star}
        if self.t_gt.size:
            out['mean_abs_error_last'] = float(np.mean(self.task_error[-last:]))
            out['last_steps'] = int(min(last, self.t_gt.size))
            out['final_distance'] = float(self.d_true[-1])
        if self.sim_stats:
            st = self.sim_stats
            expected = st['first_stamp_ns'] + st['dt_ns'] * np.arange(st['steps'] + 1,
                                                                       dtype=np.int64)
            got = np.asarray(self.gt_stamps, dtype=np.int64)
            out.update({'sim_steps': int(st['steps']), 'expected_sets': int(expected.size),
                        'missing_sets': int(np.setdiff1d(expected, got).size),
                        'unexpected_sets': int(np.setdiff1d(got, expected).size)})
            out['complete'] = out['missing_sets'] == 0 and out['unexpected_sets'] == 0
        return out


def parse_episode_stats(msg) -> dict:
    """sim_node's ``episode_stats`` (DiagnosticStatus; rclpy or bag message) as {key: int};
    {} when it is not one (keys steps, first_stamp_ns, dt_ns missing or not integers)."""
    try:
        values = {kv.key: int(kv.value) for kv in msg.values}
    except (AttributeError, TypeError, ValueError):
        return {}
    return values if {'steps', 'first_stamp_ns', 'dt_ns'} <= set(values) else {}


def _topic_key(topic: str, namespace: str) -> str | None:
    bare = topic.lstrip('/')
    ns = namespace.strip('/')
    if ns:
        if not bare.startswith(ns + '/'):
            return None
        bare = bare[len(ns) + 1:]
    return bare


def bag_custom_data(path: str | os.PathLike[str]) -> dict:
    from aicon_ros.bag.reader import bag_dir, read_metadata

    if not (bag_dir(path) / 'metadata.yaml').exists():
        return {}
    return read_metadata(path).get('custom_data') or {}


def bag_label(path: str | os.PathLike[str]) -> str:
    """A bag's name in tables and figure files: the bag directory's own name, or its run
    folder's when the directory is called ``bag`` (aicon-run's ``results/<run>/bag``)."""
    from aicon_ros.bag.reader import bag_dir

    directory = bag_dir(path).resolve()
    return directory.parent.name if directory.name == 'bag' else directory.name


def unique_names(names: list[str]) -> list[str]:
    """``names`` with repeats told apart (``name``, ``name-2``, ...), first ones unchanged."""
    seen: dict[str, int] = {}
    taken = set(names)
    out = []
    for name in names:
        n = seen.get(name, 0) + 1
        seen[name] = n
        label = name
        while n > 1 and (label := f'{name}-{n}') in taken:
            n += 1
        seen[name] = n
        taken.add(label)
        out.append(label)
    return out


def load_runs(path: str | os.PathLike[str], *, d_star: float | None = None, namespace: str = '',
              estimator: str = 'target', label: str = 'd',
              split_episodes: bool = True) -> list[Run]:
    """Runs of one bag (one per episode when it has `episode_end` messages, unless not
    ``split_episodes``), named by :func:`bag_label`, with ``#k`` (k from 0) when the bag holds
    more than one episode with data."""
    path = Path(path)
    base = bag_label(path)
    meta = bag_custom_data(path)
    if d_star is None:
        d_star = float(meta.get('d_star', DEFAULT_D_STAR))
    wanted = {GT_ROBOT, GT_TARGET, BELIEFS, STATUS, EPISODE_END, EPISODE_STATS}
    series: dict[str, list] = {k: [] for k in wanted}
    ns = namespace.strip('/')
    topics = [('/' + ns + '/' if ns else '/') + k for k in wanted]
    for topic, _, stamp, msg in iter_messages(path, topics):
        key = _topic_key(topic, namespace)
        if key in series:
            series[key].append((stamp, msg))
    ends = [stamp for stamp, _ in series[EPISODE_END]] if split_episodes else []
    bounds = _episode_bounds(series, ends)
    runs = []
    for lo, hi in bounds:
        run = build_run(base, d_star, {key: [(s, m) for s, m in v if lo <= s < hi]
                                       for key, v in series.items()}, estimator, label)
        if run.t_gt.size or run.t_est.size:
            run.meta = dict(meta)
            runs.append(run)
    if len(runs) > 1:
        for k, run in enumerate(runs):
            run.name = f'{base}#{k}'
    return runs


def _episode_bounds(series, ends: list[int]) -> list[tuple[int, int]]:
    if not ends:
        return [(-(2**63), 2**63)]
    edges = [-(2**63)] + [e + 1 for e in sorted(ends)] + [2**63]
    return list(zip(edges[:-1], edges[1:], strict=True))


def build_run(name: str, d_star: float, series: dict, estimator: str = 'target',
              label: str = 'd') -> Run:
    """A Run from {topic key: [(stamp ns, message)]} (keys as the module constants; messages
    from a bag or live from rclpy alike)."""
    stats = [parse_episode_stats(m) for _, m in series.get(EPISODE_STATS, [])]
    series = {k: series.get(k, []) for k in (GT_ROBOT, GT_TARGET, BELIEFS, STATUS)}
    stamps = [s for v in series.values() for s, _ in v]
    t0 = min(stamps) if stamps else 0
    run = Run(name=name, d_star=d_star, t0_ns=t0, sim_stats=next(
        (st for st in reversed(stats) if st), {}))

    def sec(s):
        return (s - t0) / 1e9

    robot = {s: odometry_xy(m) for s, m in series[GT_ROBOT]}
    yaw = {s: odometry_yaw(m) for s, m in series[GT_ROBOT]}
    target = {s: odometry_xy(m) for s, m in series[GT_TARGET]}
    common = sorted(set(robot) & set(target))
    if common:
        run.gt_stamps = np.array(common, dtype=np.int64)
        run.t_gt = np.array([sec(s) for s in common])
        run.robot_xy = np.array([robot[s] for s in common]).reshape(-1, 2)
        run.robot_yaw = np.array([yaw[s] for s in common], dtype=float)
        run.target_xy = np.array([target[s] for s in common]).reshape(-1, 2)
    elif robot and target:  # different stamps: target interpolated onto robot times
        ts_r = np.array(sorted(robot))
        ts_t = np.array(sorted(target))
        run.gt_stamps = ts_r.astype(np.int64)
        run.t_gt = (ts_r - t0) / 1e9
        run.robot_xy = np.array([robot[s] for s in ts_r]).reshape(-1, 2)
        run.robot_yaw = np.array([yaw[s] for s in ts_r], dtype=float)
        run.target_xy = np.stack([np.interp(ts_r, ts_t, [target[s][i] for s in ts_t])
                                  for i in (0, 1)], axis=1)
    if run.t_gt.size:
        run.d_true = np.linalg.norm(run.target_xy - run.robot_xy, axis=1)

    est = [(s, belief_entry(m, estimator, label)) for s, m in series[BELIEFS]]
    est = [(s, v) for s, v in est if v is not None]
    if est:
        run.t_est = np.array([sec(s) for s, _ in est])
        run.d_hat = np.array([v[0] for _, v in est])
        run.sigma_d = np.array([v[1] for _, v in est])

    status = series[STATUS]
    if status:
        n_a = max(len(m.action) for _, m in status)
        first = status[-1][1]
        run.action_labels = tuple(first.action_labels)
        run.contribution_names = tuple(first.contribution_names)
        n_r = len(run.contribution_names)
        run.t_act = np.array([sec(s) for s, _ in status])
        run.action = np.full((len(status), n_a), np.nan)
        run.contributions = np.full((len(status), n_r, n_a), np.nan)
        run.goal = np.array([m.goal for _, m in status], dtype=float)
        for k, (_, m) in enumerate(status):
            a = np.asarray(m.action, dtype=float)
            run.action[k, :a.size] = a
            c = np.asarray(m.contributions, dtype=float)
            same = tuple(m.contribution_names) == run.contribution_names
            if n_r and same and c.size == n_r * a.size:
                run.contributions[k, :, :a.size] = c.reshape(n_r, a.size)
    return run
