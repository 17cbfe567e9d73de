"""aicon-analyze on synthetic bags (written with rosbags; no ROS)."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest
from bagutil import STEP_NS, synthetic_run
from scipy import stats as sps

from aicon_ros.analysis import cli
from aicon_ros.analysis.report import analyze
from aicon_ros.analysis.runs import load_runs
from aicon_ros.analysis.stats import mean_band, resample, scalar_band, t_quantile
from aicon_ros.bag.typestore import build_typestore
from aicon_ros.bag.writer import write_messages


@pytest.fixture(scope='module')
def bags(tmp_path_factory):
    root = tmp_path_factory.mktemp('runs')
    out = []
    for seed in range(3):
        msgs, truth = synthetic_run(60, seed=seed, d0=20.0 + seed, estimate_bias=0.3 * (seed + 1))
        path = write_messages(root / f'run{seed}', msgs, custom_data={'d_star': '10.0'})
        out.append((path, truth))
    return out


def test_run_series_match_what_was_written(bags):
    path, truth = bags[1]
    (run,) = load_runs(path)
    assert run.name == 'run1' and run.d_star == 10.0
    np.testing.assert_allclose(run.d_true, truth['d_true'], rtol=1e-12)
    np.testing.assert_allclose(run.d_hat, truth['d_hat'], rtol=1e-12)
    np.testing.assert_allclose(run.sigma_d, truth['sigma_d'], rtol=1e-12)
    np.testing.assert_allclose(run.estimation_error, np.abs(truth['d_hat'] - truth['d_true']),
                               atol=1e-12)
    np.testing.assert_allclose(run.task_error, np.abs(truth['d_true'] - 10.0), atol=1e-12)
    np.testing.assert_allclose(np.diff(run.t_est), STEP_NS / 1e9)
    assert run.action_labels == ('vx', 'vy', 'wz')
    assert run.contribution_names == ('R3', 'R4')
    norms = run.contribution_norms
    np.testing.assert_allclose(norms[:, 0], 0.1 * np.arange(60), atol=1e-12)
    np.testing.assert_allclose(norms[:, 1], 0.2)
    m = run.metrics(settle_s=1.0)
    sel = run.t_gt >= 1.0
    assert m['task_error_settled'] == pytest.approx(np.mean(np.abs(truth['d_true'][sel] - 10)))
    assert m['steps'] == 60
    assert m['sigma_d_final'] == pytest.approx(truth['sigma_d'][-1])


def test_d_star_from_argument_overrides_bag(bags):
    (run,) = load_runs(bags[0][0], d_star=12.0)
    assert run.d_star == 12.0
    assert run.task_error[0] == pytest.approx(abs(20.0 - 12.0))


def test_bands_are_student_t_intervals(bags, tmp_path):
    result = analyze([p for p, _ in bags], tmp_path / 'out', settle_s=1.0)
    assert len(result.runs) == 3 and not result.failed
    # across-run scalar band against scipy directly
    vals = np.array([m['task_error_settled'] for m in result.metrics])
    mean, half, n = result.across['task_error_settled']
    assert n == 3 and mean == pytest.approx(vals.mean())
    assert half == pytest.approx(sps.t.ppf(0.995, 2) * vals.std(ddof=1) / math.sqrt(3))
    # time band: at t = 0.5 s all three runs exist; compare with the hand-computed interval
    label = 'estimation error |d̂ − d_true| [m]'
    m_t, h_t, n_t = result.bands[label]
    k = int(np.argmin(np.abs(result.grid - 0.5)))
    errs = np.array([abs(t['d_hat'][10] - t['d_true'][10]) for _, t in bags])
    assert n_t[k] == 3
    assert m_t[k] == pytest.approx(errs.mean())
    assert h_t[k] == pytest.approx(sps.t.ppf(0.995, 2) * errs.std(ddof=1) / math.sqrt(3))
    names = {f.name for f in result.files}
    assert {'runs.csv', 'bands.csv', 'across_runs.png', 'summary.md', 'run_run0.png'} <= names
    for f in result.files:
        assert f.stat().st_size > 0
    rows = list(csv.DictReader(open(tmp_path / 'out' / 'runs.csv')))
    assert [r['run'] for r in rows] == ['run0', 'run1', 'run2']
    text = (tmp_path / 'out' / 'summary.md').read_text()
    assert '3 run(s)' in text and 'task_error_settled' in text and '99%' in text
    assert (tmp_path / 'out' / 'across_runs.png').read_bytes()[:4] == b'\x89PNG'


def test_broken_bag_is_skipped_not_fatal(bags, tmp_path):
    broken = tmp_path / 'broken'
    broken.mkdir()
    (broken / 'broken.mcap').write_bytes(b'not an mcap file')
    result = analyze([bags[0][0], broken], None)
    assert len(result.runs) == 1
    assert str(broken) in result.failed


def test_episodes_split_at_episode_end(tmp_path):
    ts = build_typestore()
    first, _ = synthetic_run(20, t0_ns=10**9)
    second, _ = synthetic_run(30, t0_ns=10**9 + 21 * STEP_NS, d0=25.0)
    end = ts.types['std_msgs/msg/UInt64'](data=0)
    msgs = first + [('/episode_end', 'std_msgs/msg/UInt64', 10**9 + 20 * STEP_NS, end)] + second
    path = write_messages(tmp_path / 'two', msgs)
    runs = load_runs(path)
    assert [r.name for r in runs] == ['two#0', 'two#1']
    assert [r.t_est.size for r in runs] == [20, 30]
    assert runs[1].t_est[0] == 0.0 and runs[1].d_true[0] == pytest.approx(25.0)


def test_stats_helpers():
    assert float(t_quantile(0.995, 10)) == pytest.approx(sps.t.ppf(0.995, 10))
    grid = np.arange(0, 1.01, 0.25)
    x = resample(grid, np.array([0.0, 0.5]), np.array([0.0, 1.0]))
    np.testing.assert_allclose(x[:3], [0.0, 0.5, 1.0])
    assert np.all(np.isnan(x[3:]))
    mean, half, n = mean_band(np.array([[1.0, np.nan], [3.0, 2.0]]))
    assert list(n) == [2, 1] and mean[1] == 2.0 and np.isnan(half[1])
    assert scalar_band([1.0, float('nan')])[2] == 1


def test_cli(bags, tmp_path, capsys):
    out = tmp_path / 'cli'
    assert cli.main([str(bags[0][0]), str(bags[1][0]), '-o', str(out), '--no-run-plots']) == 0
    assert '2 run(s)' in capsys.readouterr().out
    assert not list(out.glob('run_*.png'))
    assert cli.main([str(tmp_path / 'nothing'), '-o', str(out)]) == 1
    with pytest.raises(SystemExit):
        cli.main([])


def test_episode_summary_trajectory_and_plot(bags, tmp_path):
    from aicon_ros.analysis.plots import plot_run

    path, truth = bags[2]
    (run,) = load_runs(path)
    s = run.episode_summary(last=10)
    assert s['steps'] == 60 and s['d_star'] == 10.0 and s['last_steps'] == 10
    assert s['mean_abs_error_last'] == pytest.approx(np.mean(np.abs(truth['d_true'][-10:] - 10)))
    assert s['final_distance'] == pytest.approx(truth['d_true'][-1])
    np.testing.assert_allclose(np.linalg.norm(run.target_xy - run.robot_xy, axis=1),
                               truth['d_true'], rtol=1e-12)
    png = plot_run(run, tmp_path / 'run.png', 'base / base (lockstep)')
    assert png.read_bytes()[:4] == b'\x89PNG' and png.stat().st_size > 10_000


def test_build_run_from_live_messages_equals_the_bag(bags):
    """aicon-run without a bag builds its Run from received messages: same numbers."""
    from aicon_ros.analysis.runs import build_run
    from aicon_ros.bag.reader import iter_messages

    path, _ = bags[0]
    series = {}
    for topic, _, stamp, msg in iter_messages(path, None):
        series.setdefault(topic.lstrip('/'), []).append((stamp, msg))
    live = build_run('live', 10.0, series)
    (recorded,) = load_runs(path)
    assert live.episode_summary() == recorded.episode_summary()
    np.testing.assert_array_equal(live.sigma_d, recorded.sigma_d)


def test_one_run_without_episode_split(tmp_path):
    ts = build_typestore()
    first, _ = synthetic_run(20, t0_ns=10**9)
    end = ts.types['std_msgs/msg/UInt64'](data=0)
    late, _ = synthetic_run(1, t0_ns=10**9 + 20 * STEP_NS)  # logged after episode_end
    path = write_messages(tmp_path / 'one', first + [
        ('/episode_end', 'std_msgs/msg/UInt64', 10**9 + 19 * STEP_NS, end)] + late)
    assert len(load_runs(path)) == 2
    (run,) = load_runs(path, split_episodes=False)
    assert run.episode_summary()['steps'] == 21


def test_episode_summary_counts_gaps_against_sim_nodes_own_count(tmp_path):
    """A lost ground-truth set shows as missing (not as a shorter, shifted run); sets sim_node
    did not publish in the episode show as unexpected."""
    ts = build_typestore()
    KV = ts.types['diagnostic_msgs/msg/KeyValue']
    DS = ts.types['diagnostic_msgs/msg/DiagnosticStatus']
    msgs, truth = synthetic_run(21, t0_ns=10**9)
    stats = DS(level=0, name='/sim_node', message='', hardware_id='', values=[
        KV(key=k, value=str(v)) for k, v in
        {'episode': 0, 'steps': 20, 'first_stamp_ns': 10**9, 'dt_ns': STEP_NS}.items()])
    lost = {10**9 + 5 * STEP_NS, 10**9 + 6 * STEP_NS}
    kept = [m for m in msgs if not (m[0] == '/ground_truth/robot' and m[2] in lost)]
    path = write_messages(tmp_path / 'gaps', kept + [
        ('/episode_stats', 'diagnostic_msgs/msg/DiagnosticStatus', 10**9 + 20 * STEP_NS, stats)])
    (run,) = load_runs(path)
    s = run.episode_summary(last=10)
    assert (s['sim_steps'], s['expected_sets'], s['steps']) == (20, 21, 19)
    assert (s['missing_sets'], s['unexpected_sets'], s['complete']) == (2, 0, False)
    # pairs by stamp: the sets after the gap keep their own distances
    assert s['final_distance'] == pytest.approx(truth['d_true'][-1])
    assert s['mean_abs_error_last'] == pytest.approx(np.mean(np.abs(truth['d_true'][-10:] - 10)))
    full, _ = synthetic_run(22, t0_ns=10**9)  # one set more than sim_node published
    path = write_messages(tmp_path / 'extra', full + [
        ('/episode_stats', 'diagnostic_msgs/msg/DiagnosticStatus', 10**9 + 20 * STEP_NS, stats)])
    (run,) = load_runs(path, split_episodes=False)
    s = run.episode_summary()
    assert (s['missing_sets'], s['unexpected_sets'], s['complete']) == (0, 1, False)
    (run,) = load_runs(write_messages(tmp_path / 'none', msgs))
    assert 'sim_steps' not in run.episode_summary()  # no count: nothing claimed


def test_runs_are_named_after_their_run_folder_and_never_share_a_figure(tmp_path):
    # aicon-run writes results/<run>/bag, with episode_end after its one episode
    ts = build_typestore()
    end = ts.types['std_msgs/msg/UInt64'](data=0)
    bags = []
    for where in ('a/base-base-1', 'a/base-no_r4-2', 'b/base-base-1'):
        msgs, _ = synthetic_run(20, t0_ns=10**9)
        msgs.append(('/episode_end', 'std_msgs/msg/UInt64', 10**9 + 20 * STEP_NS, end))
        bags.append(write_messages(tmp_path / where / 'bag', msgs))
    (first,) = load_runs(bags[0])  # one episode with data: no "#0"
    assert first.name == 'base-base-1'
    mcap = next(bags[0].glob('*.mcap'))
    assert load_runs(mcap)[0].name == 'base-base-1'  # the bag named by one of its files too
    result = analyze(bags, tmp_path / 'out', run_plots=True)
    names = [r.name for r in result.runs]
    assert names == ['base-base-1', 'base-no_r4-2', 'base-base-1-2']
    figures = sorted(f.name for f in result.files if f.name.startswith('run_'))
    assert figures == sorted(f'run_{n}.png' for n in names)
    rows = list(csv.DictReader(open(tmp_path / 'out' / 'runs.csv', encoding='utf8')))
    assert [r['run'] for r in rows] == names


def test_log_scale_bands_stay_above_zero():
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    from aicon_ros.analysis.plots import draw_band

    grid = np.linspace(0.0, 10.0, 50)
    mean = np.exp(-grid)  # positive: a log axis
    half = 2.0 * mean  # the band reaches far below zero
    fig, ax = plt.subplots()
    draw_band(ax, grid, mean, half)
    assert ax.get_yscale() == 'log'
    ys = np.concatenate([p.vertices[:, 1] for c in ax.collections for p in c.get_paths()])
    assert ys.size and np.all(ys[np.isfinite(ys)] > 0)
    assert ax.get_ylim()[0] > 0
    plt.close(fig)


def test_run_plot_leaves_out_the_contributions_panel_when_none_were_recorded(bags, tmp_path,
                                                                           monkeypatch):
    from aicon_ros.analysis import plots

    figures = []
    monkeypatch.setattr(plots.plt, 'close', figures.append)
    (run,) = load_runs(bags[0][0])
    assert run.contribution_names  # the synthetic runs record them
    plots.plot_run(run, tmp_path / 'with.png')
    run.contribution_names, run.contributions = (), np.zeros((run.t_act.size, 0, 0))
    plots.plot_run(run, tmp_path / 'without.png')
    with_panel, without = (len(f.axes) for f in figures)
    assert with_panel == without + 1
    labels = [ax.get_ylabel() for ax in figures[1].axes]
    assert '|gradient contribution|' not in labels and 'action' in labels
