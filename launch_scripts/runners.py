"""Run a scenario three ways over the same cores (DESIGN.md §1): direct, lockstep, live.

- ``direct``: the cores wired in plain Python (``launch_scripts.direct``), messages built with
  rosbags' Jazzy types and written to the bag; no ROS at all.
- ``lockstep``: every node in this process, one executor, sim time driven by ``robot_plant``;
  each exchange period completes (every message processed) before the next.
- ``live``: one OS process per executable, found the way ``ros2 run`` finds them, paced to wall
  clock by ``robot_plant`` (``real_time_factor``); the bag_recorder is a process of its own.

Every mode writes ``<out>/`` with the rosbag2 MCAP bag (``<out>/bag``), ``parameters.yaml`` (the
resolved parameters), ``summary.json`` and ``report.png``.
"""

from __future__ import annotations

from dataclasses import dataclass
import json
import os
from pathlib import Path
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from typing import Any, Sequence

from launch_scripts.bags import TOPICS
from launch_scripts.env import StopFlag
from launch_scripts.scenario import default_output, load_scenario, NODES, Scenario

# Node -> executable and node class (module, class name).
EXECUTABLES = {'robot_plant': 'robot_plant', 'trajectory_generator': 'trajectory_generator',
               'fsw_process': 'fsw_process', 'force_controller': 'force_controller'}
NODE_CLASSES = {
    'robot_plant': ('fsw_robot_sim.plant_node', 'PlantNode'),
    'trajectory_generator': ('fsw_robot_sim.trajectory_node', 'TrajectoryGeneratorNode'),
    'fsw_process': ('fsw_process_model.process_node', 'FswProcessNode'),
    'force_controller': ('fsw_force_controller.controller_node', 'ForceControllerNode'),
}


@dataclass
class RunResult:
    """Where a run went and what it measured."""

    out: Path
    bag: Path
    summary: dict[str, Any]
    summary_json: Path | None
    report_png: Path | None
    interrupted: bool
    sim_time: float
    wall_time: float
    published: dict[str, int]
    recorded: dict[str, int]


class Progress:
    """A one-line progress bar on stderr: sim time, share done, real-time factor."""

    def __init__(self, total: float, *, enabled: bool = True, label: str = '') -> None:
        self.total = total
        self.enabled = enabled and total > 0
        self.label = label
        self.t0 = time.perf_counter()
        self._last = 0.0

    def update(self, sim: float, *, force: bool = False) -> None:
        now = time.perf_counter()
        if not self.enabled or (not force and now - self._last < 0.25):
            return
        self._last = now
        wall = max(now - self.t0, 1e-9)
        frac = min(sim / self.total, 1.0)
        bar = '#' * int(30 * frac) + '.' * (30 - int(30 * frac))
        sys.stderr.write(f'\r{self.label} [{bar}] {sim:6.2f}/{self.total:.2f} s sim  '
                         f'{100 * frac:5.1f} %  RTF {sim / wall:5.2f}x')
        sys.stderr.flush()

    def close(self, sim: float) -> None:
        if self.enabled:
            self.update(sim, force=True)
            sys.stderr.write('\n')


def resolve(name: str, overrides: Sequence[str] = (), duration: float | None = None
            ) -> Scenario:
    """Scenario with command-line overrides, seeds and duration applied."""
    sc = load_scenario(name).with_overrides(overrides)
    if duration is not None:
        if not 0.0 < duration <= 3600.0:
            raise ValueError(f'--duration {duration} is out of range; allowed (0, 3600] s')
        sc = Scenario(sc.name, sc.path, sc.description, sc.program, duration, sc.seed, sc.params)
    return sc


def _prepare_out(sc: Scenario, out: str | Path | None) -> Path:
    folder = Path(out) if out else default_output(sc.name)
    if (folder / 'bag').exists():
        raise ValueError(f'{folder / "bag"} exists already; choose another --out')
    folder.mkdir(parents=True, exist_ok=True)
    (folder / 'parameters.yaml').write_text(sc.params_yaml())
    return folder


def _node_kwargs(ctx: Any, params: dict[str, Any]) -> dict[str, Any]:
    from rclpy.parameter import Parameter
    overrides = [Parameter('use_sim_time', value=True)]
    overrides += [Parameter(k, value=list(v) if isinstance(v, tuple) else v)
                  for k, v in params.items()]
    return {'context': ctx, 'parameter_overrides': overrides}


def _node_class(name: str) -> type:
    import importlib
    module, cls = NODE_CLASSES[name]
    return getattr(importlib.import_module(module), cls)


def run_lockstep(sc: Scenario, folder: Path, *, progress: bool = True,
                 executor: str = 'events', topics: Sequence[str] | None = None
                 ) -> tuple[dict[str, int], dict[str, int], bool, float]:
    """All nodes in one process (see module docstring). Returns published and recorded counts,
    whether Ctrl-C stopped it, and the sim time reached."""
    import rclpy
    from rclpy.context import Context

    from launch_scripts.lockstep import LockstepRunner
    from launch_scripts.recorder_node import BagRecorderNode

    from rclpy.signals import SignalHandlerOptions

    ctx = Context()
    # Ctrl-C must reach the step loop as KeyboardInterrupt (rclpy's own handler would shut the
    # context down under the recorder's feet).
    rclpy.init(context=ctx, signal_handler_options=SignalHandlerOptions.NO)
    nodes: list[Any] = []
    interrupted = False
    sim = 0.0
    try:
        # The plant first: its t = 0 publish at construction reaches nobody; it is published
        # again once the graph is matched, so every node starts from the same t = 0 inputs.
        for name in NODES:
            nodes.append(_node_class(name)(**_node_kwargs(ctx, sc.params[name])))
        plant = nodes[0]
        recorder = BagRecorderNode(output=folder / 'bag', **_node_kwargs(
            ctx, {'topics': list(topics)} if topics else {}))
        nodes.append(recorder)
        runner = LockstepRunner(ctx, nodes, advance=plant.advance, executor=executor)
        runner.wait_for_discovery()
        # What was published before the graph was matched reached nobody: not counted.
        baseline = [node.published_counts() for node in nodes[:-1]]
        plant.publish_initial()
        runner.spin_until_quiescent()
        period = plant.params.exchange_period
        steps = int(round(sc.duration / period))
        bar = Progress(sc.duration, enabled=progress, label=f'{sc.name} lockstep')
        with StopFlag() as stop:
            for k in range(steps):
                if stop.stopped:
                    interrupted = True
                    break
                runner.step()
                sim = (k + 1) * period
                bar.update(sim)
        bar.close(sim)
        recorded = recorder.close()
        published: dict[str, int] = {}
        for node, base in zip(nodes[:-1], baseline):
            for topic, n in node.published_counts().items():
                if topic in (topics or TOPICS):
                    published[topic] = published.get(topic, 0) + n - base.get(topic, 0)
        runner.shutdown()
        return published, recorded, interrupted, sim
    finally:
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown(context=ctx)


def _executable(exe: str) -> list[str]:
    """Command for an executable: ros2run resolution (colcon install), else this venv's bin."""
    from launch_scripts.ros2run import find_executable
    try:
        return [str(find_executable(exe))]
    except FileNotFoundError:
        path = shutil.which(exe, path=os.pathsep.join([str(Path(sys.executable).parent),
                                                      os.environ.get('PATH', '')]))
        if path is None:
            raise FileNotFoundError(f'executable {exe!r} not found: build with colcon (ros2 '
                                    'run layout) or `make install`') from None
        return [path]


def run_live(sc: Scenario, folder: Path, *, progress: bool = True,
             real_time_factor: float = 1.0) -> tuple[dict[str, int], dict[str, int], bool, float]:
    """One process per node, paced to wall clock (see module docstring)."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rosgraph_msgs.msg import Clock

    from launch_scripts import qos
    from launch_scripts.msgconv import PLANT_OUTPUTS

    counts_dir = Path(tempfile.mkdtemp(prefix='fsw_counts_'))
    env = dict(os.environ, FSW_CELL_COUNTS_DIR=str(counts_dir))
    params_file = folder / 'parameters.yaml'
    procs: dict[str, subprocess.Popen[bytes]] = {}
    logs = folder / 'logs'
    logs.mkdir(exist_ok=True)

    def start(name: str, exe: str, extra: list[str]) -> None:
        cmd = _executable(exe) + ['--ros-args', '--params-file', str(params_file), '-p',
                                  'use_sim_time:=true'] + extra
        with open(logs / f'{name}.log', 'wb') as log:
            procs[name] = subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT)

    ctx = Context()
    rclpy.init(context=ctx)
    watcher = rclpy.create_node('fsw_cell_run', context=ctx)
    sim = [0.0]
    watcher.create_subscription(Clock, '/clock', lambda m: sim.__setitem__(
        0, m.clock.sec + 1e-9 * m.clock.nanosec), qos.CLOCK)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(watcher)
    interrupted = False
    try:
        start('bag_recorder', 'bag_recorder', ['-p', f'output:={folder / "bag"}'])
        for name in ('force_controller', 'fsw_process', 'trajectory_generator'):
            start(name, EXECUTABLES[name], [])
        # Wait until every node is up and its outputs are known to the graph (endpoint
        # discovery reaches every participant at about the same time, the recorder included)
        # before the time master starts.
        deadline = time.monotonic() + 60.0
        want = {'bag_recorder', 'force_controller', 'fsw_process', 'trajectory_generator'}
        outputs = ('/rsi/correction', '/force_controller/state', '/fsw/wrench',
                   '/fsw/contact_jacobian', '/fsw/plunge_depth', '/joint_command',
                   '/tcp_pose_programmed')
        while not (want <= set(watcher.get_node_names())
                   and all(watcher.count_publishers(t) >= 1 for t in outputs)
                   and watcher.count_subscribers('/rsi/correction') >= 2):
            if time.monotonic() > deadline:
                raise RuntimeError(f'nodes did not start: {want - set(watcher.get_node_names())}'
                                   f'; logs in {logs}')
            ex.spin_once(timeout_sec=0.05)
        time.sleep(1.0)  # margin for the last endpoint matches (discovery is asynchronous)
        ex.spin_once(timeout_sec=0.05)
        # The plant publishes t = 0 and starts the clock once every subscription of its outputs
        # in the graph (recorder, consumers, this watcher's /clock) has matched: nothing is
        # published into the void and no consumer misses the start.
        # (+1: started with use_sim_time, the plant's own TimeSource subscribes /clock too.)
        matches = sum(watcher.count_subscribers(t) for t in PLANT_OUTPUTS) + 1
        start('robot_plant', 'robot_plant', ['-p', 'lockstep:=false', '-p',
                                             f'real_time_factor:={float(real_time_factor)}',
                                             '-p', 'wait_for_subscribers:=1',
                                             '-p', f'wait_for_matches:={matches}',
                                             '-p', f'stop_at:={float(sc.duration)}'])
        bar = Progress(sc.duration, enabled=progress, label=f'{sc.name} live')
        # Matching, the plant's 1 s grace and its first steps, at any real_time_factor.
        start_by = time.monotonic() + 30.0 + 3 * 0.004 / float(real_time_factor)
        with StopFlag() as stop:
            while sim[0] < sc.duration and not stop.stopped:
                ex.spin_once(timeout_sec=0.05)
                bar.update(sim[0])
                dead = [n for n, p in procs.items() if p.poll() is not None]
                if dead:
                    raise RuntimeError(f'{dead} exited early; logs in {logs}')
                if sim[0] == 0.0 and time.monotonic() > start_by:
                    raise RuntimeError(f'robot_plant did not start the clock in time (it '
                                       f'waits for {matches} matched subscriptions of its '
                                       f'outputs); logs in {logs}')
            interrupted = stop.stopped
        bar.close(sim[0])
        # The plant stops by itself at the duration; let the last messages settle so that
        # every node is idle when it is interrupted.
        time.sleep(1.0)
    finally:
        # Producers first, the recorder last, so it receives everything they published.
        for name in ('robot_plant', 'trajectory_generator', 'fsw_process', 'force_controller',
                     'bag_recorder'):
            p = procs.get(name)
            if p is not None and p.poll() is None:
                p.send_signal(signal.SIGINT)
                try:
                    p.wait(timeout=20.0)
                except subprocess.TimeoutExpired:
                    p.kill()
            if name == 'force_controller':
                time.sleep(0.5)  # the recorder's last messages are in flight
        watcher.destroy_node()
        rclpy.try_shutdown(context=ctx)
    published: dict[str, int] = {}
    stats: dict[str, dict[str, int]] = {}
    for f in counts_dir.glob('*.json'):
        doc = json.loads(f.read_text())
        stats[f.stem] = doc['stats']
        if f.stem == 'bag_recorder':
            continue
        for topic, n in doc['published'].items():
            if topic in TOPICS:
                published[topic] = published.get(topic, 0) + n
    (folder / 'node_stats.json').write_text(json.dumps(stats, indent=2) + '\n')
    shutil.rmtree(counts_dir, ignore_errors=True)
    from launch_scripts.bags import bag_info
    recorded = {t.name: t.count for t in bag_info(folder / 'bag').topics}
    return published, recorded, interrupted, sim[0]


def run_scenario(name: str, *, mode: str = 'lockstep', duration: float | None = None,
                 overrides: Sequence[str] = (), out: str | Path | None = None,
                 report: bool = True, progress: bool = True,
                 real_time_factor: float = 1.0, topics: Sequence[str] | None = None
                 ) -> RunResult:
    """Run scenario ``name`` in ``mode`` and write bag, parameters, summary and report."""
    sc = resolve(name, overrides, duration)
    if mode not in ('direct', 'lockstep', 'live'):
        raise ValueError(f"mode {mode!r} is not 'direct', 'lockstep' or 'live'")
    folder = _prepare_out(sc, out)
    t0 = time.perf_counter()
    if mode == 'direct':
        from launch_scripts.direct import run_direct
        published, recorded, interrupted, sim = run_direct(sc, folder / 'bag',
                                                           progress=progress, topics=topics)
    elif mode == 'lockstep':
        published, recorded, interrupted, sim = run_lockstep(sc, folder, progress=progress,
                                                             topics=topics)
    else:
        published, recorded, interrupted, sim = run_live(sc, folder, progress=progress,
                                                         real_time_factor=real_time_factor)
    wall = time.perf_counter() - t0
    lost = {t: n - recorded.get(t, 0) for t, n in published.items() if n != recorded.get(t, 0)}
    summary: dict[str, Any] = {'scenario': sc.name, 'mode': mode, 'sim_time': sim,
                               'wall_time': wall, 'interrupted': interrupted,
                               'messages_published': sum(published.values()),
                               'messages_recorded': sum(recorded.values()),
                               'messages_lost': lost}
    if (folder / 'node_stats.json').exists():
        stats = json.loads((folder / 'node_stats.json').read_text())
        summary['node_stats'] = stats
        plant = stats.get('robot_plant', {})
        late = plant.get('late_steps')
        if late is not None and sim > 0:
            summary['late_plant_steps'] = late
            summary['late_plant_step_share'] = late / max(1.0, sim / 0.004)
        if plant.get('paced_wall_us') and plant.get('paced_steps', 0) > 1:
            # Sim time per wall time while the plant was pacing (start-up and shutdown of the
            # processes excluded): what "holds 1.0x real time" is measured on.
            exchange = float(sc.params['robot_plant'].get('exchange_period', 0.004))
            summary['paced_real_time_factor'] = ((plant['paced_steps'] - 1) * exchange
                                                 / (plant['paced_wall_us'] * 1e-6))
    png = js = None
    if report:
        from launch_scripts.report import write_report
        figures, png, js = write_report(folder / 'bag', out_dir=folder,
                                        real_time_factor=sim / wall if wall > 0 else None)
        summary.update(figures)
        js.write_text(json.dumps(summary, indent=2) + '\n')
    return RunResult(out=folder, bag=folder / 'bag', summary=summary, summary_json=js,
                     report_png=png, interrupted=interrupted, sim_time=sim, wall_time=wall,
                     published=published, recorded=recorded)


def play_bag(bag: Path, overrides: dict[str, Any]) -> Any:
    """``fsw-cell play``: a bag_player node in this process, paced by wall clock."""
    import rclpy
    from rclpy.context import Context

    from launch_scripts.player_node import BagPlayerNode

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
            from launch_scripts.player_node import PlayStats
            return PlayStats([], [])
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown(context=ctx)
