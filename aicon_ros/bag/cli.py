"""`aicon-bag`: record / play / info / repair / export rosbag2 (MCAP) bags.

Arguments after `--ros-args` go to rclpy (remaps, `-p use_sim_time:=true`, ...), as with any
ROS executable. record and play need rclpy; info, repair and export do not.
"""

from __future__ import annotations

import argparse
import sys

from aicon_ros.rosargs import split_ros_args


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog='aicon-bag', description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest='command', required=True)

    rec = sub.add_parser('record', help='record topics into a rosbag2 v9 MCAP bag')
    rec.add_argument('topics', nargs='*', metavar='TOPIC[:TYPE]',
                     help='topic names (default: all, see -a/-e); with :TYPE (e.g. '
                     'cmd_vel:geometry_msgs/msg/TwistStamped) subscribed at once, before any '
                     'publisher exists')
    rec.add_argument('-o', '--output', help='bag directory (default: bags/run_<time>)')
    rec.add_argument('-a', '--all', action='store_true', help='record all topics (default)')
    rec.add_argument('-e', '--regex', help='record topics matching this regex')
    rec.add_argument('-x', '--exclude', help='do not record topics matching this regex')
    rec.add_argument('--no-tf', action='store_true',
                     help='do not add /tf and /tf_static (recorded by default, whatever the '
                     'selection)')
    rec.add_argument('--no-compress', action='store_true', help='uncompressed chunks')
    rec.add_argument('--flush-interval', type=float, default=1.0,
                     help='close and flush a chunk at least this often, s (bounds SIGKILL loss)')
    rec.add_argument('--discovery-period', type=float, default=0.2,
                     help='look for new topics this often, s')
    rec.add_argument('--duration', type=float, default=None,
                     help='stop after this many seconds (wall clock)')
    rec.add_argument('--max-messages', type=int, default=None,
                     help='stop after writing this many messages in all')
    rec.add_argument('--qos-depth', type=int, default=1000,
                     help='subscription queue depth (large: nothing dropped in bursts)')
    rec.add_argument('--ready-file', help='touch this file once subscribed to everything '
                     'selected and resolvable: every TOPIC:TYPE, and every matching topic the '
                     'graph knows a type for (topics appearing later are added when seen)')
    rec.add_argument('--custom', action='append', metavar='KEY=VALUE',
                     help="custom_data entry in metadata.yaml (e.g. d_star=10, scenario=base)")

    play = sub.add_parser('play', help='publish a bag with its recorded timing')
    play.add_argument('bag')
    play.add_argument('-r', '--rate', type=float, default=1.0, help='rate factor (0: no waiting)')
    play.add_argument('--start-offset', type=float, default=0.0, help='skip the first N s')
    play.add_argument('-l', '--loop', action='store_true')
    play.add_argument('--topics', nargs='+', default=None, help='only these topics')
    play.add_argument('--regex', default=None, help='only topics matching this regex')
    play.add_argument('--remap', nargs='+', default=[], metavar='FROM:=TO',
                      help='publish topic FROM as TO')
    play.add_argument('--clock', type=float, default=100.0, metavar='HZ',
                      help='publish /clock from bag time at this rate (0: off)')
    play.add_argument('--no-clock', action='store_true', help='do not publish /clock')
    play.add_argument('--wait-for-subscribers', type=float, default=0.0, metavar='S',
                      help='wait up to S seconds until every publisher has a subscriber')
    play.add_argument('--lockstep-topic', default=None, metavar='TOPIC',
                      help='lock-step: publish the messages of one log time, then wait for a '
                      'message on TOPIC stamped with it (e.g. cmd_vel); timing ignored')
    play.add_argument('--lockstep-timeout', type=float, default=10.0, metavar='S',
                      help='lock-step: go on after S seconds without an answer')

    info = sub.add_parser('info', help='like `ros2 bag info`')
    info.add_argument('bag')

    rep = sub.add_parser('repair', help='rebuild metadata.yaml / MCAP summary of a killed bag')
    rep.add_argument('bag')
    rep.add_argument('-o', '--output', help='write the repaired bag here (default: in place)')
    rep.add_argument('--no-backup', action='store_true', help='in place: delete the original')
    rep.add_argument('--force', action='store_true', help='repair even if the bag looks fine')

    exp = sub.add_parser('export', help='export one topic to CSV (or .parquet with pyarrow)')
    exp.add_argument('bag')
    exp.add_argument('topic')
    exp.add_argument('-o', '--output', help='output file (default: <topic>.csv)')
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    ours, ros_args = split_ros_args(argv)
    args = build_parser().parse_args(ours)
    try:
        from aicon_ros.rosargs import check_params_file, params_files_in

        for path in params_files_in(ros_args):  # rcl's own report takes two lines
            check_params_file(path)
        if args.command == 'record':
            from .recorder import main as record_main

            return record_main(args, ros_args)
        if args.command == 'play':
            from .player import main as play_main

            return play_main(args, ros_args)
        if args.command == 'info':
            from .info import bag_info

            info = bag_info(args.bag)
            print(info.text())
            if info.problems:  # what could be read is shown; the damage is the error
                (where, why), more = info.problems[0], len(info.problems) - 1
                print(f'aicon-bag info: error: {where}: {why}'
                      + (f' (and {more} more file(s))' if more else ''), file=sys.stderr)
                return 1
            return 0
        if args.command == 'repair':
            from .repair import needs_repair, repair

            if not args.force and not needs_repair(args.bag):
                print(f'{args.bag}: metadata.yaml and MCAP summary are fine (use --force)')
                return 0
            report = repair(args.bag, args.output, keep_backup=not args.no_backup,
                            progress=sys.stderr.isatty())
            print(report.text())
            return 0
        if args.command == 'export':
            from .export import export_topic

            name = args.topic.strip('/').replace('/', '_') + '.csv'
            print(export_topic(args.bag, args.topic, args.output or name))
            return 0
    except Exception as exc:  # noqa: BLE001 - bad input of any kind: one line naming it
        from aicon_ros.errors import summary

        print(f'aicon-bag {args.command}: error: {summary(exc)}', file=sys.stderr)
        return 1
    return 2


if __name__ == '__main__':
    sys.exit(main())
