"""Lockstep harness: all nodes in one process, one executor, sim time, deterministic steps.

Every node of the graph is a :class:`CountingNode`: its publishers and subscriptions report to
a tally shared by all nodes of the same rclpy Context. A publish on topic ``T`` adds the number of
in-graph subscriptions of ``T`` to the count of pending deliveries; a subscription callback
that returns removes one. One lockstep step is

1. the time master advances (``advance()``: integrate one exchange period, publish ``/clock``
   and its outputs);
2. the executor spins until no delivery is pending — every message published in the step,
   including those published by callbacks in reaction, has been processed by every in-graph
   subscriber.

No sleeps: the step ends on explicit counts (docs/architecture.md §4). A message lost to a
too-shallow QoS history shows up as a step that never completes; :meth:`LockstepRunner.step`
then raises with the per-topic counts instead of hanging.

In live mode (one process per node) the counting costs two integer updates per message and is
otherwise inert.
"""

from __future__ import annotations

from pathlib import Path
import time
from typing import Any, Callable, Iterable, Mapping, Sequence

from rclpy.context import Context
from rclpy.node import Node

from launch_scripts.graph.description import codec
from launch_scripts.graph.scenario import Scenario
from launch_scripts.ros.env import StopFlag
from launch_scripts.ros.node import CountingNode, make_executor, Tally
from launch_scripts.runners.foreign import foreign_graph, FOREIGN_LOOK, refuse_foreign_graph
from launch_scripts.runners.outcome import block_reports, RunOutcome
from launch_scripts.runners.progress import Progress


class LockstepError(RuntimeError):
    """A lockstep step or the discovery before it did not complete."""


def instrument(node: Node, tally: Tally,
               tap: Callable[[str, Any], None] | None = None) -> None:
    """Count a plain rclpy node's messages in ``tally`` as a :class:`CountingNode`'s are,
    without asking it to subclass anything: each of its subscriptions' callbacks reports when
    it returns, each of its publishers when it publishes (and hands the message to ``tap``,
    ``tap(topic, msg)``, when given).

    The one requirement on the node: everything it publishes, it publishes from a subscription
    callback (a reaction to a message; its inputs carry sim time) with the publishers and
    subscriptions it created in its constructor. A timer would fire outside the counted
    deliveries — a step could end before it fired, or not, from run to run — so a node with a
    timer is refused.

    Raises
    ------
    TypeError
        When the node has a timer.
    """
    if getattr(node, '_lockstep_tally', None) is tally:
        return   # counted already
    name = node.get_fully_qualified_name()
    if list(node.timers):
        raise TypeError(f'node {name!r} has {len(list(node.timers))} timer(s): the lockstep '
                        'harness completes a step by counting messages and cannot wait for a '
                        'timer; publish from subscription callbacks instead')
    originals: list[tuple[Any, str, Any]] = []
    for sub in node.subscriptions:
        topic = sub.topic_name
        tally.subscriptions[topic].append(name)
        originals.append((sub, 'callback', sub.callback))
        sub.callback = _counted_callback(sub.callback, tally, name, topic)
    for pub in node.publishers:
        originals.append((pub, 'publish', None))
        pub.publish = _counted_publish(pub.publish, tally, pub.topic_name, tap)  # type: ignore
        tally.publishers[pub.topic_name].append(name)
    node._lockstep_tally = tally   # type: ignore[attr-defined]
    node._lockstep_originals = originals   # type: ignore[attr-defined]


def uninstrument(node: Node) -> None:
    """Undo :func:`instrument`: the node's callbacks and publishers as they were, its entries
    out of the tally (so that the node can join another harness)."""
    tally = getattr(node, '_lockstep_tally', None)
    if tally is None:
        return
    for obj, attr, value in node._lockstep_originals:   # type: ignore[attr-defined]
        if value is None:
            del obj.__dict__[attr]   # the class's publish again
        else:
            setattr(obj, attr, value)
    tally.forget(node.get_fully_qualified_name())
    del node._lockstep_tally, node._lockstep_originals   # type: ignore[attr-defined]


def _counted_callback(callback: Callable[..., Any], tally: Tally, name: str, topic: str
                      ) -> Callable[..., Any]:
    def counted(*args: Any) -> Any:
        try:
            return callback(*args)
        finally:
            tally.on_processed(name, topic)
    return counted


def _counted_publish(publish: Callable[[Any], None], tally: Tally, topic: str,
                     tap: Callable[[str, Any], None] | None) -> Callable[[Any], None]:
    def counted(msg: Any) -> None:
        publish(msg)
        tally.on_publish(topic)
        if tap is not None:
            tap(topic, msg)
    return counted


class LockstepRunner:
    """Run in-process nodes step by step, each step complete before the next (no sleeps).

    Parameters
    ----------
    context : rclpy.context.Context
        The context all ``nodes`` were created in.
    nodes : iterable of Node
        The graph; all must be created before the runner. A node that is not a
        :class:`CountingNode` (a user's plain rclpy node) is counted by :func:`instrument`,
        which states the one requirement it must meet.
    advance : callable
        Called at the start of each step (the time master's one-exchange-period advance).
    executor : {'events', 'single'}
        Executor kind.
    timeout : float
        Wall-clock bound [s] on one step or on discovery, after which LockstepError is raised
        with the unmatched counts. A bound, never a pacing.
    """

    def __init__(self, context: Context, nodes: Iterable[Node], *, advance: Callable[[], Any],
                 executor: str = 'events', timeout: float = 10.0) -> None:
        self.context = context
        self.nodes = list(nodes)
        self.advance = advance
        self.timeout = timeout
        self.tally = Tally.of(context)
        self.executor = make_executor(context, executor)
        for node in self.nodes:
            if not isinstance(node, CountingNode):
                instrument(node, self.tally)
            self.executor.add_node(node)
        self.steps = 0

    def wait_for_discovery(self) -> None:
        """Spin until every in-graph publisher is matched with every in-graph subscription."""
        deadline = time.monotonic() + self.timeout
        while True:
            missing = self._unmatched()
            if not missing:
                break
            if time.monotonic() > deadline:
                raise LockstepError('discovery did not complete: ' + '; '.join(missing))
            self.executor.spin_once(timeout_sec=0.01)
        # Messages published before their subscriptions matched (e.g. a node's t = 0 state at
        # construction) were delivered or lost; process what arrived, then start counting.
        idle = 0
        while idle < 3:
            before = sum(self.tally.processed.values())
            self.executor.spin_once(timeout_sec=0.01)
            idle = idle + 1 if sum(self.tally.processed.values()) == before else 0
        self.tally.reset()

    def _unmatched(self) -> list[str]:
        out = []
        for node in self.nodes:
            for pub in node.publishers:
                want = len(self.tally.subscriptions.get(pub.topic_name, ()))
                have = pub.get_subscription_count()
                if have < want:
                    out.append(f'{pub.topic_name}: {have}/{want} subscriptions matched')
        return out

    def spin_until_quiescent(self) -> None:
        """Process callbacks until no published message awaits an in-graph subscriber."""
        deadline = time.monotonic() + self.timeout
        spin = self.executor.spin_once
        tally = self.tally
        while tally.pending > 0:
            spin(timeout_sec=0.05)
            if tally.pending > 0 and time.monotonic() > deadline:
                raise LockstepError(f'step {self.steps} did not complete within '
                                    f'{self.timeout} s; pending deliveries {tally.pending}:\n'
                                    + tally.report())

    def step(self, n: int = 1) -> None:
        """Run ``n`` complete steps."""
        for _ in range(n):
            self.advance()
            self.spin_until_quiescent()
            self.steps += 1

    def shutdown(self) -> None:
        """Remove the nodes from the executor and shut it down (nodes are not destroyed)."""
        for node in self.nodes:
            self.executor.remove_node(node)
        self.executor.shutdown()


def _node_kwargs(ctx: Any, params: dict[str, Any], *, sim_time: bool = True
                 ) -> dict[str, Any]:
    from rclpy.parameter import Parameter
    overrides = [Parameter('use_sim_time', value=sim_time)]
    overrides += [Parameter(k, value=list(v) if isinstance(v, tuple) else v)
                  for k, v in params.items()]
    return {'context': ctx, 'parameter_overrides': overrides}


class LockstepCell:
    """The lockstep graph of a scenario in one rclpy Context, built, checked and stepped: what
    :func:`run_lockstep` runs and the in-process test harness (``launch_scripts.testing``)
    drives.

    Parameters
    ----------
    sc : Scenario
        What to run (its graph and resolved parameters).
    context : rclpy.context.Context
        An initialised context the nodes are created in (and destroyed with :meth:`close`).
    tap : callable, optional
        ``tap(topic, stamp_ns, cdr)`` gets every message the graph publishes, the replacements'
        included (their messages in canonical CDR, as the cell's own nodes publish them).
    replace : mapping, optional
        Node name -> a node (any ``rclpy.node.Node`` created in ``context``, with
        ``use_sim_time`` on) that takes the place of the graph's node of that name: it must
        publish every topic the rest of the graph consumes from it (its other outputs are
        optional) and meets the one requirement of :func:`instrument`.
    executor : {'events', 'single'}
    check_foreign : bool
        Refuse to run next to another graph in the domain (``ForeignGraphError``).

    Raises
    ------
    ValueError
        An unknown node to replace, or a replacement that does not publish what the graph
        consumes from it (naming the topics).
    """

    def __init__(self, sc: Scenario, context: Context, *,
                 tap: Callable[[str, int, bytes], None] | None = None,
                 replace: Mapping[str, Node] | None = None, executor: str = 'events',
                 check_foreign: bool = True) -> None:
        from launch_scripts.ros.block_node import node_class

        discovering_since = time.monotonic()
        self.sc, self.context = sc, context
        graph = sc.graph
        replace = dict(replace or {})
        unknown = sorted(set(replace) - set(graph.names))
        if unknown:
            raise ValueError(f'replace: {unknown} are not nodes of the graph; nodes: '
                             f'{list(graph.names)}')
        if graph.time_master.name in replace:
            raise ValueError(f'replace: {graph.time_master.name} owns sim time and cannot be '
                             'replaced in lockstep (a lockstep step is its advance)')
        for name, node in replace.items():
            missing = sorted(set(graph.required_outputs(name))
                             - {p.topic_name for p in node.publishers})
            if missing:
                raise ValueError(f'replace: the node replacing {name} '
                                 f'({node.get_fully_qualified_name()}) does not publish {missing}'
                                 ', which the rest of the graph consumes from it')
        self.replaced = replace
        self.tap = tap
        catalogue = graph.catalogue
        codecs = {t.name: codec(t) for t in graph.topics}
        consumed = {i.topic for n in graph.nodes if n.name not in replace for i in n.inputs}
        consumed |= {s.topic_name for node in replace.values() for s in node.subscriptions}
        self.master: Any = None
        self.nodes: list[Any] = []
        self.foreign_published: dict[str, int] = {}

        def foreign_tap(topic: str, msg: Any) -> None:
            self.foreign_published[topic] = self.foreign_published.get(topic, 0) + 1
            c = codecs.get(topic)
            if tap is None or c is None:
                return
            from rclpy.serialization import serialize_message
            try:
                ns, value = c.decode(serialize_message(msg))
            except Exception:   # our nodes refuse it too (counted there); not recordable
                return
            if not catalogue[topic].stamped:
                ns = self.master.block.t_ns
            tap(topic, ns, c.encode(ns, value))

        try:
            # The time master first: the others' sim clock is its time.
            order = [graph.time_master] + [n for n in graph.nodes
                                           if not n.time_master and n.name not in replace]
            for spec in order:
                self.nodes.append(node_class(spec)(
                    spec, graph=graph, tap=tap, dds_topics=consumed,
                    sim_clock=(lambda: self.master.block.t_ns) if self.master else None,
                    **_node_kwargs(context, dict(sc.params[spec.name]), sim_time=False)))
                if self.master is None:
                    self.master = self.nodes[0]
            tally = Tally.of(context)
            for node in replace.values():
                instrument(node, tally, foreign_tap)
            self.runner = LockstepRunner(context, self.nodes + list(replace.values()),
                                         advance=self.master.advance, executor=executor)
            self.runner.wait_for_discovery()
            # Another graph's participants are discovered by the middleware's own threads:
            # give them FOREIGN_LOOK seconds from the context's start (mostly spent building
            # the nodes already) before looking.
            self.expected = {t: len(self.runner.tally.publishers.get(t, ())) for t in catalogue}
            if check_foreign:
                time.sleep(max(0.0, discovering_since + FOREIGN_LOOK - time.monotonic()))
                refuse_foreign_graph(self.master, self.expected)
        except BaseException:
            self.close()
            raise
        self.steps = 0

    @property
    def t_ns(self) -> int:
        """Sim time [ns] (the time master's)."""
        return int(self.master.block.t_ns)

    @property
    def period(self) -> float:
        """The exchange period [s]."""
        return float(self.master.block.params.exchange_period)

    def start(self) -> None:
        """Publish t = 0 and let every node answer it."""
        self.master.publish_initial()
        self.runner.spin_until_quiescent()

    def step(self, n: int = 1) -> None:
        """``n`` exchange periods, each complete before the next."""
        self.runner.step(n)
        self.steps += n

    @property
    def failed(self) -> bool:
        """A block of the cell reported an error (the run cannot go on meaningfully)."""
        return any(node.block.errors for node in self.nodes)

    def reports(self) -> tuple[dict[str, dict[str, int]], dict[str, list[str]],
                               dict[str, list[str]]]:
        """``(node_stats, errors, faults)`` of the cell's own nodes; a replacement's stats are
        the messages it published per topic."""
        stats, errors, faults = block_reports((n.get_name(), n.block) for n in self.nodes)
        for node in self.nodes:
            stats[node.get_name()] = node.stats()
        for name, node in self.replaced.items():
            stats[name] = {f'published {t}': n for t, n in
                           sorted(self.foreign_published.items())}
        return stats, errors, faults

    def foreign_graph(self) -> str | None:
        """Why another graph is in this domain now, or None."""
        return foreign_graph(self.master, self.expected)

    def close(self) -> None:
        """Shut the executor down and destroy the cell's own nodes (the replacements are the
        caller's)."""
        runner = getattr(self, 'runner', None)
        if runner is not None and not getattr(self, '_shut', False):
            runner.shutdown()
            self._shut = True
        for node in self.nodes:
            node.destroy_node()
        self.nodes = []
        for node in getattr(self, 'replaced', {}).values():
            uninstrument(node)


def run_lockstep(sc: Scenario, folder: Path, *, progress: bool = True,
                 executor: str = 'events', topics: Sequence[str] | None = None,
                 replace: Mapping[str, Callable[..., Node]] | None = None,
                 tap: Any = None) -> RunOutcome:
    """All nodes in one process, one executor: published and recorded counts, whether Ctrl-C
    stopped it, the sim time reached, the nodes' counters, errors and faults. The run stops at
    the first error a block reports (a refused program, a state gone NaN). It claims its ROS
    domain on this host first (``launch_scripts.ros.leftovers.DomainLock``) and removes what
    killed runs left behind.

    Only what the loop needs goes over DDS: the outputs some node of the graph subscribes.
    Every output's bytes — exactly what a node publishes — go to the bag in-process (the
    nodes' ``tap``), and no node keeps a ROS clock (``use_sim_time`` is off; a message without
    a stamp is stamped with the time master's sim time, which is what a sim-time clock would
    read in the step that published it). ``ros2 bag record`` semantics are the live mode's.

    ``replace``: node name -> a factory of the node that takes its place (called with the
    rclpy keyword arguments ``context`` and ``parameter_overrides``, ``use_sim_time`` on; see
    :class:`LockstepCell`). ``tap`` (``launch_scripts.runners.direct.Tap``) gets every message
    the bag gets, and may pace the steps.
    """
    from launch_scripts.ros.leftovers import clean_leftovers, DomainLock
    clean_leftovers()
    with DomainLock(f'{sc.name}, lockstep'):
        return _run_lockstep(sc, folder, progress=progress, executor=executor, topics=topics,
                             replace=replace or {}, view=tap)


def _run_lockstep(sc: Scenario, folder: Path, *, progress: bool, executor: str,
                  topics: Sequence[str] | None,
                  replace: Mapping[str, Callable[..., Node]], view: Any) -> RunOutcome:
    import rclpy
    from rclpy.context import Context
    from rclpy.parameter import Parameter
    from rclpy.signals import SignalHandlerOptions

    from launch_scripts.bags.catalogue import topics_of
    from launch_scripts.bags.writer import BagWriter, ChunkPolicy

    ctx = Context()
    # Ctrl-C must reach the step loop (rclpy's own handler would shut the context down).
    rclpy.init(context=ctx, signal_handler_options=SignalHandlerOptions.NO)
    interrupted = False
    died: list[str] = []
    sim = 0.0
    loop = 0.0
    catalogue = topics_of(sc.graph)
    recorded_topics = list(topics or catalogue)
    # Closed by size and message time only: the same file every run.
    writer = BagWriter(folder / 'bag', {t: catalogue[t] for t in recorded_topics},
                       chunking=ChunkPolicy(period=0.0))
    published: dict[str, int] = {}
    wanted = set(recorded_topics)
    write = writer.write

    def tap(topic: str, ns: int, raw: bytes) -> None:
        published[topic] = published.get(topic, 0) + 1
        if topic in wanted:
            write(topic, ns, raw)
            if view is not None:
                view.message(topic, ns, raw)

    cell = None
    users: list[Node] = []
    try:
        for name, factory in replace.items():
            users.append(factory(context=ctx, parameter_overrides=[
                Parameter('use_sim_time', value=True)]))
        cell = LockstepCell(sc, ctx, tap=tap, replace=dict(zip(replace, users)),
                            executor=executor)
        cell.start()
        steps = int(round(sc.duration / cell.period))
        bar = Progress(sc.duration, enabled=progress, label=f'{sc.name} lockstep')
        t0 = time.perf_counter()
        with StopFlag() as stop:
            for k in range(steps):
                if stop.stopped:
                    interrupted = True
                    break
                if cell.failed:
                    break
                cell.step()
                sim = (k + 1) * cell.period
                bar.update(sim)
                if view is not None:
                    view.pace(cell.t_ns)
        loop = time.perf_counter() - t0
        bar.close(sim)
        # Discovered only during the run (a slow discovery, or started meanwhile): the run
        # fails rather than passing for a clean one.
        late = cell.foreign_graph()
        if late is not None:
            died.append(f'{late} (seen at the end of the run)')
        stats, errors, faults = cell.reports()
        replaced = {name: f'{node.get_fully_qualified_name()} (in this process)'
                    for name, node in zip(replace, users)}
    finally:
        writer.close()
        if cell is not None:
            cell.close()
        for node in users:
            node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    recorded = dict(writer.counts)
    # A replacement's messages are recorded, not counted as the cell's (no loss to judge).
    mine = {t for name in replace for t in sc.graph.node(name).output_topics().values()}
    published = {t: n for t, n in published.items() if t in wanted and t not in mine}
    return RunOutcome(published, recorded, interrupted, sim, stats, errors, faults, died,
                      loop_wall_time=loop, replaced=replaced)
