"""Live mode: one OS process per executable, found the way ``ros2 run`` finds them, paced to
wall clock by ``robot_plant`` (``real_time_factor``); the bag_recorder is a process of its own."""

from __future__ import annotations

from dataclasses import fields
import json
import os
from pathlib import Path
import shutil
import signal
import subprocess
import sys
import time
from typing import Any, Sequence

from launch_scripts.bags.catalogue import topics_of
from launch_scripts.graph.description import Graph
from launch_scripts.graph.scenario import Scenario
from launch_scripts.ros.env import PARENT_ENV, StopFlag
from launch_scripts.ros.leftovers import clean_leftovers, counts_dir, DomainLock
from launch_scripts.runners.foreign import FOREIGN_LOOK, ForeignGraphError, refuse_foreign_graph, \
    Seen
from launch_scripts.runners.forked import fork_allowed, fork_main, ForkedProcess, freeze_heap, \
    Look, preload_interfaces, start_look, warm_blocks
from launch_scripts.runners.outcome import RunOutcome
from launch_scripts.runners.progress import Progress


def _executable(exe: str) -> list[str]:
    """Command for an executable: ros2run resolution (colcon install), else this venv's bin."""
    from launch_scripts.ros.ros2run import find_executable
    try:
        return [str(find_executable(exe))]
    except FileNotFoundError:
        path = shutil.which(exe, path=os.pathsep.join([str(Path(sys.executable).parent),
                                                      os.environ.get('PATH', '')]))
        if path is None:
            raise FileNotFoundError(f'executable {exe!r} not found: build with colcon (ros2 '
                                    'run layout) or `make install`') from None
        return [path]


def _last_line(log: Path) -> str:
    """The last non-empty line of a node's log (its error, when it died)."""
    try:
        lines = [ln for ln in log.read_text(errors='replace').splitlines() if ln.strip()]
    except OSError:
        return '(no log)'
    return lines[-1].strip() if lines else '(empty log)'


def run_live(sc: Scenario, folder: Path, *, progress: bool = True,
             real_time_factor: float = 1.0, recorder_params: Sequence[str] = (),
             replace: Sequence[str] = (), replace_wait: float = 60.0,
             look: Look | None = None) -> RunOutcome:
    """One process per node, paced to wall clock (see module docstring). Every node process dies
    with this one (``PR_SET_PDEATHSIG``); a node that exits during the run ends it (its last log
    line in :attr:`RunOutcome.died`). ``recorder_params`` (``name:=value``) go to the recorder
    (``foxglove:=HOST:PORT``: the live view served from what it records). The run claims its
    ROS domain on this host first (:class:`~launch_scripts.ros.leftovers.DomainLock`: a second
    run in the domain is refused, whichever of the two is still starting) and removes what
    killed runs left behind. ``replace``: nodes of the graph not started; the run waits up to
    ``replace_wait`` seconds for nodes of the domain (any process) that publish what the rest
    of the graph consumes from them, and fails naming the topics nobody publishes.

    The node processes are forked from this one once it has built every block (their modules
    and compiled kernels loaded once instead of in each process), when it may fork
    (:mod:`launch_scripts.runners.forked`); otherwise each executable is exec'ed. ``look``: the
    look for another graph in the domain, started earlier by the caller (:func:`start_look`
    with :data:`~launch_scripts.runners.foreign.FOREIGN_LOOK`); started here when not given.
    """
    clean_leftovers()
    with DomainLock(f'{sc.name}, live'):
        look = look or start_look(FOREIGN_LOOK, look_topics(sc.graph))
        try:
            return _run_live(sc, folder, progress=progress, real_time_factor=real_time_factor,
                             recorder_params=recorder_params, replace=set(replace),
                             replace_wait=replace_wait, look=look)
        finally:
            look.close()


def look_topics(graph: Graph) -> list[str]:
    """The topics a look for another graph counts publishers of: the time master's outputs
    (what :func:`~launch_scripts.runners.foreign.refuse_foreign_graph` is asked about)."""
    return [o.topic for o in graph.time_master.outputs]


def _run_live(sc: Scenario, folder: Path, *, progress: bool, real_time_factor: float,
              recorder_params: Sequence[str], replace: set[str], replace_wait: float,
              look: Look) -> RunOutcome:
    graph = sc.graph
    master = graph.time_master
    others = [n for n in graph.nodes if not n.time_master and n.name not in replace]
    ours = tuple(n for n in graph.names if n not in replace) + ('bag_recorder',)
    replaced: dict[str, str] = {}

    counts = counts_dir()
    env = dict(os.environ, FSW_CELL_COUNTS_DIR=str(counts),
               **{PARENT_ENV: str(os.getpid())})
    params_file = folder / 'parameters.yaml'
    procs: dict[str, subprocess.Popen[bytes] | ForkedProcess] = {}
    logs = folder / 'logs'
    logs.mkdir(exist_ok=True)

    def start(name: str, exe: str, extra: list[str]) -> None:
        cmd = _executable(exe) + ['--ros-args', '--params-file', str(params_file), '-p',
                                  'use_sim_time:=true'] + extra
        if name in graph.names:
            # The optional outputs this graph consumes, fixed: a subscriber from outside the
            # graph (an echo, a bridge) must not change what the node publishes. And the
            # readers each output must have matched before the node says it is ready.
            spec = graph.node(name)
            optional = [o.topic for o in spec.outputs if o.optional] or ['']
            readers = [f'{o.topic}={_readers(graph, o.topic, replace, clock_topic)}'
                       for o in spec.outputs] + [
                f'{i.topic}={graph.writers(i.topic, replace)}' for i in spec.inputs]
            cmd += ['-p', f'output.optional:={json.dumps(optional)}',
                    '-p', f'output.readers:={json.dumps(readers)}']
        if forking and Path(cmd[0]).parent == Path(sys.executable).parent and exe in targets:
            procs[name] = fork_main(targets[exe], cmd, env, logs / f'{name}.log')
            return
        with open(logs / f'{name}.log', 'wb') as log:
            procs[name] = subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT)

    clock_topic = next(o.topic for o in master.outputs if o.port == 'clock')
    # Fork the node processes from this one once every block was built here (module docstring
    # of launch_scripts.runners.forked), or exec them.
    why_not = fork_allowed()
    targets: dict[str, str] = {}
    if why_not is None:
        from launch_scripts.graph.description import CELL
        targets = CELL.executables()
        warm_blocks([_builder(spec, sc.params.get(spec.name, {})) for spec in others]
                    + [_records_kernel], master=_builder(master, sc.params.get(master.name, {})))
        preload_interfaces(t.msgtype for t in CELL.topics)
        freeze_heap()
        why_not = fork_allowed()   # a block that left a thread behind
    # Another graph in this domain would mix its messages into this run (the look ran beside
    # this process's start-up).
    seen = look.result()
    clash = sorted(set(seen['nodes']) & set(ours))
    if clash:
        domain = os.environ.get('ROS_DOMAIN_ID', '0') or '0'
        raise ForeignGraphError(
            f'another ROS graph is running in ROS_DOMAIN_ID={domain} (nodes {clash}); stop '
            f'it or run this one in another domain (e.g. ROS_DOMAIN_ID='
            f'{1 + int(domain) % 100} fsw-cell run ...)')
    refuse_foreign_graph(Seen(seen['publishers']), dict.fromkeys(look_topics(graph), 0))
    forking = why_not is None
    node_start = 'fork' if forking else f'exec ({why_not})'
    interrupted = False
    died: list[str] = []
    watcher = ctx = None
    steps: dict[str, float] = {}
    try:
        # Every process at once, the plant behind its start gate: it publishes t = 0 once the
        # gate is opened and its outputs have the matches the graph needs.
        matches = sum(_readers(graph, o.topic, replace, clock_topic) for o in master.outputs)
        start(master.name, master.executable, [
            '-p', 'lockstep:=false', '-p', f'real_time_factor:={float(real_time_factor)}',
            '-p', 'wait_for_subscribers:=1', '-p', f'wait_for_matches:={matches}',
            '-p', 'start_gate:=true', '-p', f'stop_at:={float(sc.duration)}'])
        writers = [f'{t}={graph.writers(t, replace)}' for t in topics_of(graph)]
        start('bag_recorder', 'bag_recorder', ['-p', f'output:={folder / "bag"}', '-p',
                                               f'topics:={json.dumps(list(topics_of(graph)))}',
                                               '-p', f'writers:={json.dumps(writers)}',
                                               # robot_plant's /clock is reliable: a tick this
                                               # process's transport dropped is sent again.
                                               '-p', 'clock_reliability:=reliable']
              + [x for p in recorder_params for x in ('-p', p)])
        for spec in others:
            # RSI Ethernet in live runs: real deadlines of one RSI cycle (rsi.live).
            rsi = any(g.prefix == 'rsi.' and 'live' in {f.name for f in fields(g.load())}
                      for g in spec.params)
            start(spec.name, spec.executable, ['-p', 'rsi.live:=true'] if rsi else [])
        steps['nodes_started'] = round(process_age(), 3)

        # rclpy only now: no fork follows.
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rosgraph_msgs.msg import Clock

        from launch_scripts.ros import qos
        ctx = Context()
        rclpy.init(context=ctx)
        watcher = rclpy.create_node('fsw_cell_run', context=ctx)
        sim = [0.0]
        first_clock: list[float] = []

        def on_clock(m: Any) -> None:
            sim[0] = m.clock.sec + 1e-9 * m.clock.nanosec
            if not first_clock:
                first_clock.append(process_age())
        watcher.create_subscription(Clock, clock_topic, on_clock, qos.CLOCK)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(watcher)
        # The replacements first: each node and the recorder waits until it matched them too.
        missing = _wait_for_replacements(watcher, ex, graph, replace, replace_wait, replaced,
                                         progress)
        if missing:
            died.append(missing)
        else:
            _wait_until_ready(watcher, ex, set(ours), [
                counts / f'{name}.ready' for name in
                [spec.name for spec in [master] + others] + ['bag_recorder']], procs, logs)
            steps['nodes_ready'] = round(process_age(), 3)
            _open_gate(watcher, ex, master.name, logs)
            steps['gate_opened'] = round(process_age(), 3)
            bar = Progress(sc.duration, enabled=progress, label=f'{sc.name} live')
            # Matching, the plant's 1 s grace and its first steps, at any real_time_factor.
            start_by = time.monotonic() + 30.0 + 3 * 0.004 / float(real_time_factor)
            look_at = time.monotonic() + 1.0
            with StopFlag() as stop:
                while sim[0] < sc.duration and not stop.stopped:
                    ex.spin_once(timeout_sec=0.05)
                    bar.update(sim[0])
                    if time.monotonic() > look_at:   # a second graph joining this domain
                        look_at = time.monotonic() + 1.0
                        twice = _twice(watcher.get_node_names(), ours)
                        if twice:
                            died.append(f'another graph joined ROS_DOMAIN_ID='
                                        f'{os.environ.get("ROS_DOMAIN_ID", "0") or "0"} at '
                                        f'{sim[0]:.3f} s (nodes {twice} twice)')
                            break
                    dead = [n for n, p in procs.items() if p.poll() is not None]
                    if dead:
                        died = [f'{n} exited at {sim[0]:.3f} s (status {procs[n].returncode}): '
                                f'{_last_line(logs / (n + ".log"))}' for n in dead]
                        break
                    if sim[0] == 0.0 and time.monotonic() > start_by:
                        raise RuntimeError(f'{master.name} did not start the clock in time (it '
                                           f'waits for {matches} matched subscriptions of its '
                                           f'outputs); logs in {logs}')
                interrupted = stop.stopped
            bar.close(sim[0])
            # The plant stops by itself at the duration; let the last messages settle so that
            # every node is idle when it is interrupted.
            time.sleep(1.0)
            died += [f'{n} exited at {sim[0]:.3f} s (status {p.returncode}): '
                     f'{_last_line(logs / (n + ".log"))}' for n, p in procs.items()
                     if p.poll() is not None and not any(d.startswith(n + ' ') for d in died)]
    finally:
        # The producers first (all at once: each is idle, its last messages sent), the
        # recorder last, so it receives everything they published.
        producers = [master.name] + [spec.name for spec in others]
        _interrupt([procs[n] for n in producers if n in procs])
        time.sleep(0.5)  # the recorder's last messages are in flight
        _interrupt([procs[n] for n in ['bag_recorder'] if n in procs])
        if watcher is not None:
            watcher.destroy_node()
        if ctx is not None:
            rclpy.try_shutdown(context=ctx)
        published, stats, errors, faults = _read_counts(counts, set(topics_of(graph)))
        shutil.rmtree(counts, ignore_errors=True)
    from launch_scripts.bags.reader import bag_info
    from launch_scripts.common.errors import BagError
    try:
        recorded = {t.name: t.count for t in bag_info(folder / 'bag').topics}
    except BagError as exc:  # the recorder died without finishing its bag
        recorded = {}
        died.append(f'the bag cannot be read: {exc}')
    return RunOutcome(published, recorded, interrupted, sim[0], stats, errors, faults, died,
                      replaced=replaced, startup_wall_time=first_clock[0] if first_clock else 0.0,
                      node_start=node_start, startup_steps=steps)


def _interrupt(procs: Sequence[Any], timeout: float = 20.0) -> None:
    """SIGINT to each running process of ``procs``, then wait for all of them together (a
    process still running after ``timeout`` seconds is killed)."""
    running = [p for p in procs if p.poll() is None]
    for p in running:
        p.send_signal(signal.SIGINT)
    end = time.monotonic() + timeout
    for p in running:
        try:
            p.wait(timeout=max(0.0, end - time.monotonic()))
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def _wait_until_ready(watcher: Any, ex: Any, want: set[str], ready: list[Path],
                      procs: dict[str, Any], logs: Path, timeout: float = 60.0) -> None:
    """Wait until every node of ``want`` is up and has said (its ``ready`` file) that each of
    its publishers matched all its readers in the graph, the recorder and (/clock) the watcher,
    and each subscription its writers (the node's own counts: what the endpoint knows, not what
    discovery shows the watcher).

    Raises
    ------
    RuntimeError
        A process that exited meanwhile (its last log line), or nodes not ready in time.
    """
    deadline = time.monotonic() + timeout
    while not (want <= set(watcher.get_node_names()) and all(p.exists() for p in ready)):
        dead = [n for n, p in procs.items() if p.poll() is not None]
        if dead:
            raise RuntimeError(f'{", ".join(dead)} exited at start-up: '
                               f'{_last_line(logs / (dead[0] + ".log"))} (logs in {logs})')
        if time.monotonic() > deadline:
            late = sorted(want - set(watcher.get_node_names())) or [
                p.stem for p in ready if not p.exists()]
            raise RuntimeError(f'nodes did not start or match their readers: {late}; logs '
                               f'in {logs}')
        ex.spin_once(timeout_sec=0.02)


def _builder(spec: Any, values: dict[str, Any]) -> Any:
    """What building ``spec``'s block with ``values`` is, for :func:`warm_blocks`."""
    return lambda: spec.build_block(values)


def _records_kernel() -> None:
    """The recorder's record assembly (what ``bag_recorder`` loads at its first write)."""
    from launch_scripts.bags.writer import records_kernel
    records_kernel()


def process_age() -> float:
    """Wall time [s] since this process started (the command was typed), from /proc."""
    try:
        with open('/proc/self/stat') as f:
            start_ticks = int(f.read().rsplit(')', 1)[1].split()[19])
        with open('/proc/uptime') as f:
            uptime = float(f.read().split()[0])
    except (OSError, ValueError, IndexError):
        return 0.0
    return uptime - start_ticks / os.sysconf('SC_CLK_TCK')


def _wait_for_replacements(watcher: Any, ex: Any, graph: Any, replace: set[str], wait: float,
                           found: dict[str, str], progress: bool) -> str | None:
    """Wait up to ``wait`` seconds until every topic the graph consumes from a replaced node
    has a publisher; ``found``: node -> who publishes them. Why not, or None."""
    need = {name: graph.required_outputs(name) for name in sorted(replace)}
    if not need:
        return None
    deadline = time.monotonic() + wait
    told = False
    while True:
        missing = {name: [t for t in topics if not watcher.count_publishers(t)]
                   for name, topics in need.items()}
        missing = {k: v for k, v in missing.items() if v}
        if not missing:
            break
        if time.monotonic() > deadline:
            text = '; '.join(f'{k}: {", ".join(v)}' for k, v in missing.items())
            return (f'no replacement appeared within {wait:g} s (--replace): nobody publishes '
                    f'{text}')
        if not told and progress:
            print(f'waiting up to {wait:g} s for your node(s) in place of '
                  f'{", ".join(sorted(missing))}: they must publish '
                  f'{", ".join(t for v in missing.values() for t in v)} (same ROS domain, '
                  'use_sim_time:=true)', file=sys.stderr)
            told = True
        ex.spin_once(timeout_sec=0.05)
    # Who they are: a publisher is discovered before the name of its node (rmw's
    # '_NODE_NAME_UNKNOWN_' until then); up to 5 s more for the names.
    names_by = time.monotonic() + 5.0
    while True:
        infos = {name: [i for t in topics for i in watcher.get_publishers_info_by_topic(t)]
                 for name, topics in need.items()}
        if time.monotonic() > names_by or not any(
                'UNKNOWN' in i.node_name for v in infos.values() for i in v):
            break
        ex.spin_once(timeout_sec=0.02)
    for name, found_infos in infos.items():
        who = {f'{i.node_namespace.rstrip("/")}/{i.node_name}' for i in found_infos}
        found[name] = ', '.join(sorted(who))
    return None


def _readers(graph: Any, topic: str, replace: set[str], clock_topic: str) -> int:
    """Subscriptions ``topic`` needs before its first message: the recorder, each consumer in
    the graph (a replacement's are its own business) and, for the clock, the runner's watcher."""
    return (1 + sum(node not in replace for node, _ in graph.consumers(topic))
            + (topic == clock_topic))


def _open_gate(watcher: Any, ex: Any, name: str, logs: Path) -> None:
    """Call the time master's ``~/start`` (its start gate)."""
    from std_srvs.srv import Trigger
    client = watcher.create_client(Trigger, f'/{name}/start')
    deadline = time.monotonic() + 30.0
    while not client.service_is_ready():
        if time.monotonic() > deadline:
            raise RuntimeError(f'{name} offers no /{name}/start service; logs in {logs}')
        ex.spin_once(timeout_sec=0.02)
    future = client.call_async(Trigger.Request())
    while not future.done():
        if time.monotonic() > deadline:
            raise RuntimeError(f'{name} did not answer /{name}/start; logs in {logs}')
        ex.spin_once(timeout_sec=0.02)
    watcher.destroy_client(client)


def _twice(names: list[str], ours: tuple[str, ...]) -> list[str]:
    """The graph's node names that appear more than once among ``names``."""
    return sorted(n for n in set(ours) if names.count(n) > 1)


def _read_counts(counts_dir: Path, recorded: set[str]
                 ) -> tuple[dict[str, int], dict[str, dict[str, int]], dict[str, list[str]],
                            dict[str, list[str]]]:
    """What the node processes wrote at exit: published counts (of the ``recorded`` topics:
    what the graph's recorder was to record), counters, errors, faults."""
    published: dict[str, int] = {}
    stats: dict[str, dict[str, int]] = {}
    errors: dict[str, list[str]] = {}
    faults: dict[str, list[str]] = {}
    for f in counts_dir.glob('*.json'):
        doc = json.loads(f.read_text())
        stats[f.stem] = doc['stats']
        if doc.get('errors'):
            errors[f.stem] = doc['errors']
        if doc.get('faults'):
            faults[f.stem] = doc['faults']
        if f.stem == 'bag_recorder':
            continue
        for topic, n in doc['published'].items():
            if topic in recorded:
                published[topic] = published.get(topic, 0) + n
    return published, stats, errors, faults
