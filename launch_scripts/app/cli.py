"""``fsw-cell``: run scenarios, replay and inspect bags, identify, design, simplify.

::

    fsw-cell run SCENARIO [--mode direct|lockstep|live] [--duration S] [-p node.param:=value]
                          [--out DIR] [--no-report]
    fsw-cell play BAG [--rate R] [--loop] [--start-offset S] [--topics T ...]
                      [--remap FROM:=TO ...] [--clock [HZ]]
    fsw-cell info BAG
    fsw-cell report BAG [--out DIR]
    fsw-cell identify process BAG [--out FILE]
    fsw-cell identify displacement [--csv FILE] [--duration S]
    fsw-cell design [--period 0.004|0.012] [--params-file F] [--out-dir DIR]
    fsw-cell simplify [--domain workspace|identification|linear_weld|circular_weld] [--kt X]
                      [--kp Y] [--out DIR]
    fsw-cell sweep SPEC.yaml [--scheduler tcp://HOST:8786] [--workers N] [--out DIR]
                             [--mode direct|lockstep] [--keep-bags] [--dashboard] [-q]

Errors the user can fix (a bad bag, an unknown scenario, a bad parameter) print one line naming
what was wrong and exit with status 2.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
import sys
from typing import Callable, Sequence


def _cmd_run(args: argparse.Namespace) -> int:
    from launch_scripts.app.run import run_scenario
    result = run_scenario(args.scenario, mode=args.mode, duration=args.duration,
                          overrides=args.param, out=args.out, report=not args.no_report,
                          progress=not args.quiet)
    print(f'bag:     {result.bag}')
    if result.report_png is not None:
        print(f'report:  {result.report_png}')
        print(f'summary: {result.summary_json}')
    print(json.dumps(result.summary, indent=2))
    return 130 if result.interrupted else 0


def _cmd_play(args: argparse.Namespace) -> int:
    from launch_scripts.app.run import play_bag
    overrides = {'rate': args.rate, 'loop': args.loop, 'start_offset': args.start_offset,
                 'clock_hz': args.clock if args.clock is not None else 0.0,
                 'topics': args.topics or [''], 'remap': args.remap or ['']}
    stats = play_bag(Path(args.bag), overrides)
    errors = sorted(stats.timing_errors())
    if errors:
        print(f'played {len(errors)} messages; median timing error '
              f'{errors[len(errors) // 2] * 1e3:.3f} ms, max {errors[-1] * 1e3:.3f} ms')
    return 0


def _cmd_info(args: argparse.Namespace) -> int:
    from launch_scripts.bags.reader import bag_info
    print(bag_info(Path(args.bag)).text())
    return 0


def _cmd_report(args: argparse.Namespace) -> int:
    from launch_scripts.app.report import write_report
    summary, png, js = write_report(Path(args.bag), out_dir=args.out)
    print(f'report:  {png}\nsummary: {js}')
    print(json.dumps(summary, indent=2))
    return 0


def _cmd_identify(args: argparse.Namespace) -> int:
    if args.what == 'process':
        if not args.bag:
            raise ValueError('identify process needs a BAG')
        from fsw_process_model.identify import identify_from_bag
        from launch_scripts.bags.reader import check_bag
        check_bag(Path(args.bag))  # one clear message (file, offset) for a damaged bag
        result = identify_from_bag(Path(args.bag))
        print(result.table())
        out = Path(args.out) if args.out else Path(args.bag).parent / 'identification.json'
        out.write_text(result.to_json())
        print(f'written: {out}')
        return 0
    from fsw_force_controller import identify as ident
    return int(ident.main_identify_displacement(args.rest) or 0)


def _cmd_design(args: argparse.Namespace) -> int:
    from fsw_force_controller import design
    return int(design.main_design(args.rest) or 0)


def _cmd_simplify(args: argparse.Namespace) -> int:
    from fsw_robot_sim import simplify
    return int(simplify.simplify_main(args.rest) or 0)


def _cmd_sweep(args: argparse.Namespace) -> int:
    from datetime import datetime, timezone

    import yaml

    from launch_scripts.app import sweep, sweep_report
    spec = sweep.load_spec(args.spec)
    tasks = sweep.expand(spec, mode=args.mode)
    if args.out:
        out = Path(args.out)
    else:
        stamp = datetime.now(timezone.utc).strftime('%Y%m%dT%H%M%SZ')
        out = Path('sweeps') / f'{stamp}_{spec.name}'
    if (out / 'results.csv').exists():
        raise ValueError(f'{out / "results.csv"} exists already; choose another --out')
    from launch_scripts.app.sweep_dask import run_sweep, start_client
    client, cluster = start_client(scheduler=args.scheduler, workers=args.workers,
                                   dashboard=args.dashboard)
    try:
        out.mkdir(parents=True, exist_ok=True)
        if args.keep_bags:
            tasks = sweep.with_keep_dirs(tasks, out)
        (out / 'spec.yaml').write_text(yaml.safe_dump(sweep.resolved_doc(spec, tasks),
                                                      sort_keys=False, width=100,
                                                      default_flow_style=None))
        if args.dashboard and client.dashboard_link:
            print(f'dashboard: {client.dashboard_link}', file=sys.stderr)
        outcome = run_sweep(spec, tasks, client=client, out=out, progress=not args.quiet)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    summary = sweep_report.sweep_summary(spec, outcome.rows, total=len(tasks),
                                         interrupted=outcome.interrupted)
    (out / 'summary.json').write_text(json.dumps(summary, indent=2) + '\n')
    if outcome.rows:
        sweep_report.plot_sweep(spec, outcome.rows, out / 'sweep.png')
    print(sweep_report.summary_text(summary))
    print(f'results: {out / "results.csv"}')
    if outcome.rows:
        print(f'plot:    {out / "sweep.png"}')
    return 130 if outcome.interrupted else 0


def build_parser() -> argparse.ArgumentParser:
    """The ``fsw-cell`` argument parser."""
    p = argparse.ArgumentParser(prog='fsw-cell', description='Robotic FSW cell simulator '
                                '(KUKA KR500-2MT, ROS 2 Jazzy).')
    sub = p.add_subparsers(dest='command', required=True)

    run = sub.add_parser('run', help='run a scenario and record it')
    run.add_argument('scenario', help='scenario name (config/scenarios) or YAML path')
    run.add_argument('--mode', choices=('direct', 'lockstep', 'live'), default='lockstep')
    run.add_argument('--duration', type=float, default=None, help='sim time [s]')
    run.add_argument('-p', '--param', action='append', default=[],
                     metavar='NODE.PARAM:=VALUE', help='parameter override')
    run.add_argument('--out', default=None, help='bag folder (default bags/runs/<UTC>_<name>)')
    run.add_argument('--no-report', action='store_true', help='skip summary.json/report.png')
    run.add_argument('-q', '--quiet', action='store_true', help='no progress bar')
    run.set_defaults(func=_cmd_run)

    play = sub.add_parser('play', help='replay a bag (ros2 bag play semantics)')
    play.add_argument('bag')
    play.add_argument('--rate', type=float, default=1.0)
    play.add_argument('--loop', action='store_true')
    play.add_argument('--start-offset', type=float, default=0.0)
    play.add_argument('--topics', nargs='+', default=None)
    play.add_argument('--remap', nargs='+', default=None, metavar='FROM:=TO')
    play.add_argument('--clock', type=float, nargs='?', const=100.0, default=None,
                      metavar='HZ', help='publish /clock (default 100 Hz)')
    play.set_defaults(func=_cmd_play)

    info = sub.add_parser('info', help='bag summary (ros2 bag info)')
    info.add_argument('bag')
    info.set_defaults(func=_cmd_info)

    report = sub.add_parser('report', help='summary.json and report.png of a recorded run')
    report.add_argument('bag')
    report.add_argument('--out', default=None)
    report.set_defaults(func=_cmd_report)

    ident = sub.add_parser('identify', help='least-squares identification: process BAG '
                           '(axial-force models) or displacement (correction -> displacement; '
                           'options: --csv F, --duration S)')
    ident.add_argument('what', choices=('process', 'displacement'))
    ident.add_argument('bag', nargs='?', default=None)
    ident.add_argument('--out', default=None, help='identify process: JSON file to write')
    ident.set_defaults(func=_cmd_identify, passthrough=True)

    design = sub.add_parser('design', add_help=False,
                            help='robust force controller design (options: --period, '
                            '--params-file, --config-dir, --out-dir; --help for more)')
    design.set_defaults(func=_cmd_design, passthrough=True)

    simp = sub.add_parser('simplify', add_help=False,
                          help='interval-analysis simplification of the dynamics (options: '
                          '--domain, --kt, --kp, --n-sub, --no-further, --out; --help)')
    simp.set_defaults(func=_cmd_simplify, passthrough=True)

    sw = sub.add_parser('sweep', help='parameter sweep / Monte Carlo study on Dask')
    sw.add_argument('spec', help='sweep spec (YAML; e.g. config/sweeps/process_window.yaml)')
    sw.add_argument('--scheduler', default=None, metavar='tcp://HOST:8786',
                    help='existing Dask scheduler (default: a local cluster)')
    sw.add_argument('--workers', type=int, default=None,
                    help='local cluster workers (default: one per core)')
    sw.add_argument('--out', default=None, help='output folder (default sweeps/<UTC>_<name>)')
    sw.add_argument('--mode', choices=('direct', 'lockstep'), default=None,
                    help="runner of every run (default: the spec's, else direct)")
    sw.add_argument('--keep-bags', action='store_true',
                    help='keep each run folder (bag, summary, report) under OUT/runs/')
    sw.add_argument('--dashboard', action='store_true',
                    help='Dask dashboard of the local cluster on 127.0.0.1:8787 (needs bokeh)')
    sw.add_argument('-q', '--quiet', action='store_true', help='no progress bar')
    sw.set_defaults(func=_cmd_sweep)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``fsw-cell``."""
    from launch_scripts.ros.env import apply_defaults
    apply_defaults()
    parser = build_parser()
    args, rest = parser.parse_known_args(argv)
    if rest and not getattr(args, 'passthrough', False):
        parser.error(f'unrecognized arguments: {" ".join(rest)}')
    args.rest = rest
    func: Callable[[argparse.Namespace], int] = args.func
    try:
        return func(args)
    except (ValueError, FileNotFoundError) as exc:
        print(f'fsw-cell {args.command}: error: {exc}', file=sys.stderr)
        return 2


if __name__ == '__main__':
    sys.exit(main())
