"""`aicon-analyze BAG...`: per-run and across-run metrics, figures, offline re-filtering.

Writes to --output (default `analysis/`): summary.md, runs.csv, bands.csv, across_runs.png,
run_<name>.png (up to 10 runs, or all with --run-plots), refilter_<bag>.png/.csv with --refilter.
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

from aicon_ros.errors import summary


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='aicon-analyze', description=__doc__.splitlines()[0])
    p.add_argument('bags', nargs='+', help='rosbag2 directories (several: across-run statistics)')
    p.add_argument('-o', '--output', default='analysis', help='output directory')
    p.add_argument('--d-star', type=float, default=None,
                   help="desired distance (default: bag custom_data 'd_star', else 10)")
    p.add_argument('--settle', type=float, default=5.0,
                   help='settled metrics: mean over t >= this many seconds')
    p.add_argument('--namespace', default='', help='topics under this namespace')
    p.add_argument('--confidence', type=float, default=0.99, help='band confidence level')
    p.add_argument('--run-plots', action='store_true', help='one figure per run, for any count')
    p.add_argument('--no-run-plots', action='store_true', help='no per-run figures')
    p.add_argument('--refilter', metavar='MODEL', default=None,
                   help='re-run this model configuration (e.g. base, no_r4) over each bag')
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from .report import analyze

    out = Path(args.output)
    run_plots = True if args.run_plots else (False if args.no_run_plots else None)
    try:
        result = analyze(args.bags, out, d_star=args.d_star, settle_s=args.settle,
                         namespace=args.namespace, confidence=args.confidence,
                         run_plots=run_plots, progress=sys.stderr.isatty())
    except Exception as exc:  # noqa: BLE001 - one line, whatever went wrong
        print(f'aicon-analyze: error: {summary(exc)}', file=sys.stderr)
        return 1
    for bag, why in result.failed.items():  # one line each, naming the bag's file
        print(f'aicon-analyze: error: {why if bag in why else f"{bag}: {why}"}',
              file=sys.stderr)
    if not result.runs:
        if not result.failed:
            print('aicon-analyze: error: no run found in the given bags', file=sys.stderr)
        return 1
    print((out / 'summary.md').read_text(encoding='utf8'))
    code = 1 if result.failed else 0  # the others were analysed; the failures still count
    if args.refilter:
        code = _refilter_all(args, out) or code
    return code


def _refilter_all(args, out: Path) -> int:
    from .plots import plot_refilter
    from .refilter import refilter

    from .runs import bag_label, unique_names

    code = 0
    rows = []
    labels = []
    for bag in args.bags:
        try:
            labels.append(bag_label(bag))
        except FileNotFoundError:
            labels.append(Path(bag).name)
    for bag, name in zip(args.bags, unique_names(labels), strict=True):
        try:
            res = refilter(bag, args.refilter, namespace=args.namespace)
        except Exception as exc:  # noqa: BLE001 - report per bag
            print(f'aicon-analyze: error: refilter {bag}: {summary(exc)}', file=sys.stderr)
            code = 1
            continue
        plot_refilter(res, out / f'refilter_{name}.png')
        with open(out / f'refilter_{name}.csv', 'w', newline='', encoding='utf8') as fh:
            w = csv.writer(fh)
            w.writerow(['t_s', 'd_true', 'd_recorded', 'sigma_recorded', 'd_refiltered',
                        'sigma_refiltered'])
            for row in zip(res.t, res.d_true, res.d_recorded, res.sigma_recorded,
                           res.d_refiltered, res.sigma_refiltered, strict=True):
                w.writerow([f'{x:.9g}' for x in row])
        rows.append((name, res.summary()))
    if rows:
        keys = list(rows[0][1])
        print(f'\n## Re-filtering with model {args.refilter}\n')
        print('| bag | ' + ' | '.join(keys) + ' |')
        print('|---|' + '---|' * len(keys))
        for name, s in rows:
            print(f'| {name} | ' + ' | '.join(f'{s[k]:.4g}' for k in keys) + ' |')
    return code


if __name__ == '__main__':
    sys.exit(main())
