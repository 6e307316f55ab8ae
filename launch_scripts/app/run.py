"""Run a scenario three ways over the same blocks: direct, lockstep, live.

- ``direct``: the cores wired in plain Python (``launch_scripts.runners.direct``), messages
  built with rosbags' Jazzy types and written to the bag; no ROS at all.
- ``lockstep``: every node in this process, one executor, sim time driven by ``robot_plant``;
  each exchange period completes (every message processed) before the next.
- ``live``: one OS process per executable, found the way ``ros2 run`` finds them, paced to wall
  clock by ``robot_plant`` (``real_time_factor``); the bag_recorder is a process of its own.

Every mode writes ``<out>/`` with the rosbag2 MCAP bag (``<out>/bag``), ``parameters.yaml`` (the
resolved parameters), ``node_stats.json`` (every node's counters), ``summary.json`` (figures and
the verdict: ``status`` ok / fault / interrupted / failed with ``reasons``) and ``report.png``.
"""
from __future__ import annotations

from dataclasses import dataclass
import errno
import json
from pathlib import Path
import sys
import time
from typing import Any, Sequence

from launch_scripts.graph.scenario import check_possible, default_output, load_scenario
from launch_scripts.graph.scenario import Scenario


@dataclass
class RunResult:
    """Where a run went and what it measured."""

    out: Path
    bag: Path
    summary: dict[str, Any]
    summary_json: Path | None          # None: it could not be written (a full disk)
    report_png: Path | None
    interrupted: bool
    sim_time: float
    wall_time: float
    published: dict[str, int]
    recorded: dict[str, int]


def resolve(name: str, overrides: Sequence[str] = (), duration: float | None = None,
            params_files: Sequence[str | Path] = ()) -> Scenario:
    """Scenario with command-line params files, overrides, seeds and duration applied, and
    checked to be possible (``scenario.check_possible``: a program that would take the tool
    through the plate is refused, before any node is built, in every mode)."""
    sc = load_scenario(name)
    if params_files:
        sc = sc.with_params_files(params_files)
    sc = sc.with_overrides(overrides)
    if duration is not None:
        if not 0.0 < duration <= 3600.0:
            raise ValueError(f'--duration {duration} is out of range; allowed (0, 3600] s')
        sc = sc.replace(duration=float(duration))
    check_possible(sc)
    return sc


def parse_replace(items: Sequence[str], sc: Scenario, mode: str) -> dict[str, Any]:
    """``--replace`` values: node -> its factory (lockstep, ``NODE=MODULE:FACTORY``) or None
    (live: a node started elsewhere).

    Raises
    ------
    ValueError
        A node the graph does not have (or the time master in lockstep), a mode without ROS,
        a factory that cannot be imported or a live replacement given as a factory.
    """
    out: dict[str, Any] = {}
    for item in items:
        name, _, target = item.partition('=')
        if name not in sc.graph.names:
            raise ValueError(f'--replace {item}: {name!r} is not a node of the graph; nodes: '
                             f'{", ".join(sc.graph.names)}')
        if mode == 'direct':
            raise ValueError(f'--replace {item}: a direct run has no ROS nodes to replace; use '
                             '--mode live (your node in another process) or --mode lockstep '
                             f'({name}=MODULE:FACTORY, in this process)')
        if mode == 'lockstep':
            if not target:
                raise ValueError(f'--replace {item}: lockstep builds the replacement in this '
                                 f'process: give {name}=MODULE:FACTORY (e.g. {name}='
                                 'my_pkg.my_node:MyNode), or use --mode live')
            out[name] = load_factory(target, what=f'--replace {item}')
        else:
            if target:
                raise ValueError(f'--replace {item}: in live mode start your node yourself '
                                 f'(another shell, same ROS domain) and give --replace {name}')
            out[name] = None
    return out


def load_factory(target: str, *, what: str) -> Any:
    """``module:attribute`` imported (the current folder on the path, as ``python -m``)."""
    import importlib
    module, _, attr = target.partition(':')
    if not module or not attr:
        raise ValueError(f'{what}: {target!r} is not MODULE:FACTORY')
    if '' not in sys.path and '.' not in sys.path:
        sys.path.insert(0, '')
    try:
        found = getattr(importlib.import_module(module), attr)
    except (ImportError, AttributeError) as exc:
        raise ValueError(f'{what}: cannot import {target!r}: {exc}') from None
    if not callable(found):
        raise ValueError(f'{what}: {target!r} is not callable')
    return found


def _prepare_out(sc: Scenario, out: str | Path | None) -> Path:
    folder = Path(out) if out else default_output(sc.name)
    if (folder / 'bag').exists():
        raise ValueError(f'{folder / "bag"} exists already; choose another --out')
    folder.mkdir(parents=True, exist_ok=True)
    params = folder / 'parameters.yaml'
    try:
        from launch_scripts.bags.metadata import write_atomic
        write_atomic(params, sc.params_yaml())
    except OSError as exc:   # name the file (a full disk says only its errno)
        raise OSError(exc.errno, exc.strerror or str(exc), str(params)) from None
    return folder


# Every key run_scenario itself writes into a summary (the report adds its figures).
RUN_KEYS = ('scenario', 'mode', 'sim_time', 'wall_time', 'interrupted', 'messages_published',
            'messages_recorded', 'messages_lost', 'node_stats', 'loop_real_time_factor',
            'late_plant_steps', 'late_plant_step_share', 'paced_real_time_factor', 'foxglove',
            'replaced', 'startup_wall_time', 'startup_steps', 'node_start',
            'force_error_rms_filtered', 'status', 'reasons')


def run_scenario(name: str, *, mode: str = 'lockstep', duration: float | None = None,
                 overrides: Sequence[str] = (), out: str | Path | None = None,
                 report: bool = True, progress: bool = True,
                 real_time_factor: float = 1.0, topics: Sequence[str] | None = None,
                 plot: bool = True, view: Any = None, replace: Sequence[str] = (),
                 replace_wait: float = 60.0, params_files: Sequence[str | Path] = ()
                 ) -> RunResult:
    """Run scenario ``name`` in ``mode`` and write bag, parameters, summary (with the run's
    verdict, ``launch_scripts.app.verdict``) and report (``report``: the report's figures in
    the summary; ``plot``: and its ``report.png``). ``view``
    (``launch_scripts.bags.live_view.ViewRequest``): serve the recorded topics to Foxglove as
    they are recorded (summary ``foxglove``)."""
    if mode not in ('direct', 'lockstep', 'live'):
        raise ValueError(f"mode {mode!r} is not 'direct', 'lockstep' or 'live'")
    look = None
    if mode == 'live':
        # The second of discovery a live run looks for another graph, beside the scenario's
        # resolution and the blocks' warm-up instead of after them (runners.forked).
        from launch_scripts.graph.description import CELL
        from launch_scripts.runners.foreign import FOREIGN_LOOK
        from launch_scripts.runners.forked import start_look
        from launch_scripts.runners.live import look_topics
        look = start_look(FOREIGN_LOOK, look_topics(CELL))
    try:
        return _run_scenario(name, mode=mode, duration=duration, overrides=overrides, out=out,
                             report=report, progress=progress,
                             real_time_factor=real_time_factor, topics=topics, plot=plot,
                             view=view, replace=replace, replace_wait=replace_wait,
                             params_files=params_files, look=look)
    finally:
        if look is not None:
            look.close()


def _run_scenario(name: str, *, mode: str, duration: float | None, overrides: Sequence[str],
                  out: str | Path | None, report: bool, progress: bool,
                  real_time_factor: float, topics: Sequence[str] | None, plot: bool,
                  view: Any, replace: Sequence[str], replace_wait: float,
                  params_files: Sequence[str | Path], look: Any) -> RunResult:
    from launch_scripts.app.verdict import verdict
    sc = resolve(name, overrides, duration, params_files)
    replaced = parse_replace(replace, sc, mode)
    folder = _prepare_out(sc, out)
    tap = None
    if view is not None and mode != 'live':
        from launch_scripts.bags.catalogue import topics_of
        tap = view.start({t: k for t, k in topics_of(sc.graph).items()
                          if topics is None or t in topics})
    t0 = time.perf_counter()
    try:
        if mode == 'direct':
            from launch_scripts.runners.direct import run_direct
            o = run_direct(sc, folder / 'bag', progress=progress, topics=topics, tap=tap)
        elif mode == 'lockstep':
            from launch_scripts.runners.lockstep import run_lockstep
            o = run_lockstep(sc, folder, progress=progress, topics=topics, tap=tap,
                             replace=replaced)
        else:
            from launch_scripts.runners.live import run_live
            o = run_live(sc, folder, progress=progress, real_time_factor=real_time_factor,
                         recorder_params=[f'foxglove:={view.param()}'] if view else [],
                         replace=tuple(replaced), replace_wait=replace_wait, look=look)
    except OSError as exc:
        if exc.errno not in DISK_ERRORS:
            raise
        # The output cannot be written (a full disk): a failed run, not a user error; the bag
        # keeps what reached the disk (``fsw-cell reindex`` recovers it).
        from launch_scripts.runners.outcome import RunOutcome
        o = RunOutcome({}, {}, False, 0.0, died=[
            f'the run could not write its output: {exc} (the bag keeps what reached the disk; '
            f'fsw-cell reindex {folder / "bag"} recovers it)'])
        report = False
    finally:
        view_stats = tap.close() if tap is not None else None
    wall = time.perf_counter() - t0
    sim = o.sim_time
    lost = {t: n - o.recorded.get(t, 0) for t, n in o.published.items()
            if n != o.recorded.get(t, 0)}
    summary: dict[str, Any] = {'scenario': sc.name, 'mode': mode, 'sim_time': sim,
                               'wall_time': wall, 'interrupted': o.interrupted,
                               'messages_published': sum(o.published.values()),
                               'messages_recorded': sum(o.recorded.values()),
                               'messages_lost': lost, 'node_stats': o.node_stats}
    if o.replaced:
        summary['replaced'] = o.replaced
    if o.startup_wall_time:
        summary['startup_wall_time'] = o.startup_wall_time
    if o.startup_steps:
        summary['startup_steps'] = o.startup_steps
    if o.node_start:
        summary['node_start'] = o.node_start
    if o.loop_wall_time > 0 and sim > 0:
        # The exchanges alone (the nodes' start-up, the controller design, the bag's close
        # excluded): what the speed targets of the direct and lockstep modes are measured on.
        summary['loop_real_time_factor'] = sim / o.loop_wall_time
    if view is not None:
        from launch_scripts.bags.live_view import summary_of
        summary['foxglove'] = summary_of(view_stats if view_stats is not None else
                                         o.node_stats.get('bag_recorder', {}),
                                         view.address.host)
    _write(folder / 'node_stats.json', json.dumps(o.node_stats, indent=2) + '\n')
    late_share = None
    plant = o.node_stats.get(sc.graph.time_master.name, {})
    exchange = float(sc.params[sc.graph.time_master.name].get('exchange_period', 0.004))
    if mode == 'live' and plant.get('paced_steps'):
        late_share = plant['late_steps'] / plant['paced_steps']
        summary['late_plant_steps'] = plant['late_steps']
        summary['late_plant_step_share'] = late_share
        if plant.get('paced_wall_us') and plant['paced_steps'] > 1:
            # Sim time per wall time while the plant was pacing (start-up and shutdown of the
            # processes excluded): what "holds 1.0x real time" is measured on.
            summary['paced_real_time_factor'] = ((plant['paced_steps'] - 1) * exchange
                                                 / (plant['paced_wall_us'] * 1e-6))
    # The force loop's figure the verdict judges, from the bag whatever the report does (the
    # bag read once: all the report's topics when there is a report). A direct or lockstep
    # bag was written and closed by this process: no CRC pass over it (a live bag comes from
    # the recorder process and is verified).
    force = None
    data = None
    if o.recorded.get('/fsw/wrench'):
        from launch_scripts.app.report import FORCE_TOPICS, force_figures, load_run, TOPICS
        data = load_run(folder / 'bag', topics=TOPICS if report else FORCE_TOPICS,
                        check=mode == 'live')
        force = force_figures(data)['force_error_rms_filtered']
        summary['force_error_rms_filtered'] = force
    status, reasons = verdict(
        interrupted=o.interrupted, lost=lost, node_errors=o.errors, node_faults=o.faults,
        late_share=late_share, died=o.died, node_stats=o.node_stats, live=mode == 'live',
        exchange_period=exchange,
        force_error=force, force_error_tolerance=sc.force_error_tolerance)
    summary.update(status=status, reasons=reasons)
    png = None
    js = folder / 'summary.json'
    if report and not (mode == 'live' and not o.recorded):
        from launch_scripts.app.report import write_report
        figures, png, _ = write_report(folder / 'bag', out_dir=folder, summary=summary,
                                       real_time_factor=sim / wall if wall > 0 else None,
                                       plot=plot, check=mode == 'live', run=data)
        summary.update(figures)
    summary['status'], summary['reasons'] = status, reasons  # the report's figures never win
    written = _write(js, json.dumps(summary, indent=2) + '\n')
    return RunResult(out=folder, bag=folder / 'bag', summary=summary,
                     summary_json=js if written else None,
                     report_png=png, interrupted=o.interrupted, sim_time=sim, wall_time=wall,
                     published=o.published, recorded=o.recorded)


#: errno values that mean the output cannot be written (full disk, quota, read-only, I/O).
DISK_ERRORS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EROFS, errno.EIO})


def _write(path: Path, text: str) -> bool:
    """Write ``path`` whole or not at all; False (and the reason on stderr) when the disk
    refuses it."""
    from launch_scripts.bags.metadata import write_atomic
    try:
        write_atomic(path, text)
    except OSError as exc:
        if exc.errno not in DISK_ERRORS:
            raise
        print(f'fsw-cell: {path} not written: {exc.strerror or exc}', file=sys.stderr)
        return False
    return True


def play_bag(bag: Path, overrides: dict[str, Any], *, view_stats: dict[str, int] | None = None
             ) -> Any:
    """``fsw-cell play``: a bag_player node in this process, paced by wall clock; with a
    ``foxglove`` override it serves what it plays (its counters into ``view_stats``)."""
    import rclpy
    from rclpy.context import Context

    from launch_scripts.ros.nodes.player_node import BagPlayerNode

    ctx = Context()
    rclpy.init(context=ctx)
    node = None
    try:
        from rclpy.parameter import Parameter
        params = [Parameter(k, value=v) for k, v in overrides.items()]
        node = BagPlayerNode(bag=bag, context=ctx, parameter_overrides=params)
        try:
            return node.play()
        except KeyboardInterrupt:
            from launch_scripts.ros.nodes.player_node import PlayStats
            return PlayStats([], [])
    finally:
        if node is not None:
            if view_stats is not None:
                view_stats.update(node.close_view())
            node.destroy_node()
        rclpy.try_shutdown(context=ctx)
