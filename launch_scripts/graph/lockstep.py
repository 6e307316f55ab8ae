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

No sleeps: the step ends on explicit counts (DESIGN.md §4). A message lost to a too-shallow
QoS history shows up as a step that never completes; :meth:`LockstepRunner.step` then raises
with the per-topic counts instead of hanging.

In live mode (one process per node) the counting costs two integer updates per message and is
otherwise inert.
"""

from __future__ import annotations

from pathlib import Path
import time
from typing import Any, Callable, Iterable, Sequence

from rclpy.context import Context
from rclpy.node import Node

from launch_scripts.graph.outcome import block_reports, RunOutcome
from launch_scripts.graph.progress import Progress
from launch_scripts.graph.scenario import Scenario
from launch_scripts.ros.env import StopFlag

from launch_scripts.ros.node import CountingNode, make_executor, Tally


class LockstepError(RuntimeError):
    """A lockstep step or the discovery before it did not complete."""


class LockstepRunner:
    """Run in-process nodes step by step, each step complete before the next (no sleeps).

    Parameters
    ----------
    context : rclpy.context.Context
        The context all ``nodes`` were created in.
    nodes : iterable of CountingNode
        The graph; all must be created before the runner.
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
                raise TypeError(f'node {node.get_name()!r} is not a CountingNode; the lockstep '
                                'harness cannot see its messages')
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


class ForeignGraphError(RuntimeError):
    """Another graph publishes this graph's topics in the same ROS domain."""


def refuse_foreign_graph(node: Node, expected: dict[str, int]) -> None:
    """Refuse to run next to another graph: ``expected`` is topic -> publishers of this run.

    Its messages would reach this run's nodes and recorder. The message names the domain and how
    to choose another one.
    """
    import os
    domain = int(os.environ.get('ROS_DOMAIN_ID', '0') or 0)
    for topic, n in expected.items():
        have = node.count_publishers(topic)
        if have > n:
            other = 1 + (domain % 100)
            raise ForeignGraphError(
                f'another ROS graph is running in ROS_DOMAIN_ID={domain}: {topic} has {have} '
                f'publishers, this run {n}; stop it or run this one in another domain '
                f'(e.g. ROS_DOMAIN_ID={other} fsw-cell run ...)')


def _node_kwargs(ctx: Any, params: dict[str, Any]) -> dict[str, Any]:
    from rclpy.parameter import Parameter
    overrides = [Parameter('use_sim_time', value=True)]
    overrides += [Parameter(k, value=list(v) if isinstance(v, tuple) else v)
                  for k, v in params.items()]
    return {'context': ctx, 'parameter_overrides': overrides}


def run_lockstep(sc: Scenario, folder: Path, *, progress: bool = True,
                 executor: str = 'events', topics: Sequence[str] | None = None
                 ) -> RunOutcome:
    """All nodes in one process (see module docstring): published and recorded counts, whether
    Ctrl-C stopped it, the sim time reached, the nodes' counters, errors and faults. The run
    stops at the first error a block reports (a refused program, a state gone NaN)."""
    import rclpy
    from rclpy.context import Context

    from rclpy.signals import SignalHandlerOptions

    from launch_scripts.bags.catalogue import topics_of
    from launch_scripts.bags.recorder_node import BagRecorderNode
    from launch_scripts.ros.block_node import node_class

    ctx = Context()
    # Ctrl-C must reach the step loop as KeyboardInterrupt (rclpy's own handler would shut the
    # context down under the recorder's feet).
    rclpy.init(context=ctx, signal_handler_options=SignalHandlerOptions.NO)
    nodes: list[Any] = []
    interrupted = False
    sim = 0.0
    try:
        # The time master publishes t = 0 once the graph is matched, so every node starts from
        # the same t = 0 inputs.
        graph = sc.graph
        for spec in graph.nodes:
            nodes.append(node_class(spec)(spec, graph=graph,
                                          **_node_kwargs(ctx, sc.params[spec.name])))
        plant = nodes[graph.names.index(graph.time_master.name)]
        catalogue = topics_of(graph)
        recorder = BagRecorderNode(output=folder / 'bag', graph=graph, **_node_kwargs(
            ctx, {'topics': list(topics)} if topics else {}))
        nodes.append(recorder)
        runner = LockstepRunner(ctx, nodes, advance=plant.advance, executor=executor)
        runner.wait_for_discovery()
        refuse_foreign_graph(recorder, {t: len(runner.tally.publishers.get(t, ()))
                                        for t in catalogue})
        # What was published before the graph was matched reached nobody: not counted.
        baseline = [node.published_counts() for node in nodes[:-1]]
        plant.publish_initial()
        runner.spin_until_quiescent()
        period = plant.block.params.exchange_period
        steps = int(round(sc.duration / period))
        bar = Progress(sc.duration, enabled=progress, label=f'{sc.name} lockstep')
        with StopFlag() as stop:
            blocks = [node.block for node in nodes[:-1]]
            for k in range(steps):
                if stop.stopped:
                    interrupted = True
                    break
                if any(b.errors for b in blocks):
                    break
                runner.step()
                sim = (k + 1) * period
                bar.update(sim)
        bar.close(sim)
        recorded = recorder.close()
        published: dict[str, int] = {}
        for node, base in zip(nodes[:-1], baseline):
            for topic, n in node.published_counts().items():
                if topic in (topics or catalogue):
                    published[topic] = published.get(topic, 0) + n - base.get(topic, 0)
        runner.shutdown()
        stats, errors, faults = block_reports((n.get_name(), n.block) for n in nodes[:-1])
        for node in nodes[:-1]:
            stats[node.get_name()] = node.stats()
        return RunOutcome(published, recorded, interrupted, sim, stats, errors, faults)
    finally:
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown(context=ctx)
