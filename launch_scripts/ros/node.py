"""The node base of every fsw_cell node: counted publishers and subscriptions, ``run_node``.

Every node of the graph is a :class:`CountingNode`: its publishers and subscriptions report to
a tally shared by all nodes of the same rclpy Context. A publish on topic ``T`` adds the number of
in-graph subscriptions of ``T`` to the count of pending deliveries; a subscription callback
that returns removes one. The lockstep harness (``launch_scripts.runners.lockstep``) ends a step
when nothing is pending. In live mode (one process per node) the counting costs two integer
updates per message and is otherwise inert.
"""

from __future__ import annotations

from collections import defaultdict
from contextlib import contextmanager
import gc
import json
import os
from pathlib import Path
import signal
import sys
import threading
import time
from typing import Any, Callable, Iterator
import weakref

from rclpy.context import Context
from rclpy.executors import Executor, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.publisher import Publisher


class Tally:
    """Published and processed message counts of all CountingNodes of one Context."""

    _by_context: 'weakref.WeakKeyDictionary[Context, Tally]' = weakref.WeakKeyDictionary()

    def __init__(self) -> None:
        self.published: dict[str, int] = defaultdict(int)
        self.processed: dict[tuple[str, str], int] = defaultdict(int)
        self.subscriptions: dict[str, list[str]] = defaultdict(list)
        self.publishers: dict[str, list[str]] = defaultdict(list)
        self.pending = 0

    @classmethod
    def of(cls, context: Context) -> 'Tally':
        """The tally of ``context`` (created on first use)."""
        tally = cls._by_context.get(context)
        if tally is None:
            tally = cls._by_context[context] = Tally()
        return tally

    def on_publish(self, topic: str) -> None:
        self.published[topic] += 1
        self.pending += len(self.subscriptions.get(topic, ()))

    def on_processed(self, node: str, topic: str) -> None:
        self.processed[(node, topic)] += 1
        self.pending -= 1

    def forget(self, name: str) -> None:
        """Drop node ``name``'s subscriptions and publishers (it was destroyed)."""
        for table in (self.subscriptions, self.publishers):
            for topic in list(table):
                table[topic] = [n for n in table[topic] if n != name]
                if not table[topic]:
                    del table[topic]

    def reset(self) -> None:
        """Forget every count (after discovery: what was published before it is settled)."""
        self.published.clear()
        self.processed.clear()
        self.pending = 0

    def report(self) -> str:
        """Per-topic published vs processed counts, for error messages."""
        lines = []
        for topic, subs in sorted(self.subscriptions.items()):
            n = self.published.get(topic, 0)
            for node in subs:
                got = self.processed.get((node, topic), 0)
                if got != n:
                    lines.append(f'  {topic}: published {n}, processed by {node} {got}')
        return '\n'.join(lines) or '  (all counts match)'


class _CountingPublisher(Publisher):
    _tally: Tally
    _topic: str
    count: int = 0

    def publish(self, msg: Any) -> None:
        super().publish(msg)
        self.count += 1
        self._tally.on_publish(self._topic)


class CountingNode(Node):
    """A Node whose messages are counted for the lockstep harness (otherwise a plain Node).

    With ``FSW_CELL_COUNTS_DIR`` set in the environment, :meth:`destroy_node` writes
    ``<dir>/<node name>.json`` with the number of messages the node published per topic (and its
    integer counters such as ``late_steps``, ``bad_messages``), so a live run (one process per
    node) can check that its bag lost nothing.
    """

    def published_counts(self) -> dict[str, int]:
        """Topic -> number of messages this node published."""
        out: dict[str, int] = {}
        for pub in self.publishers:
            if isinstance(pub, _CountingPublisher):
                out[pub.topic_name] = out.get(pub.topic_name, 0) + pub.count
        return out

    callback_errors: dict[str, int]

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        self.callback_errors = {}  # topic -> messages a callback raised on (before super:
        # rclpy creates the TimeSource subscription inside Node.__init__)
        super().__init__(*args, **kwargs)

    def stats(self) -> dict[str, int]:
        """Integer counters of the node for the run summary (subclasses add theirs)."""
        return {'callback_errors': sum(self.callback_errors.values())} if \
            self.callback_errors else {}

    def reports(self) -> dict[str, list[str]]:
        """``errors`` and ``faults`` the node reported (subclasses fill them)."""
        return {'errors': [], 'faults': []}

    def destroy_node(self) -> None:
        Tally.of(self.context).forget(self.get_fully_qualified_name())
        folder = os.environ.get('FSW_CELL_COUNTS_DIR')
        if folder:
            path = Path(folder) / f'{self.get_name()}.json'
            path.write_text(json.dumps({'published': self.published_counts(),
                                        'stats': self.stats(), **self.reports()}))
        super().destroy_node()

    def create_publisher(self, msg_type: Any, topic: str, qos_profile: Any,
                         **kwargs: Any) -> Publisher:
        kwargs.setdefault('publisher_class', _CountingPublisher)
        pub = super().create_publisher(msg_type, topic, qos_profile, **kwargs)
        if isinstance(pub, _CountingPublisher):
            pub._tally = Tally.of(self.context)
            pub._topic = pub.topic_name
            pub._tally.publishers[pub.topic_name].append(self.get_fully_qualified_name())
        return pub

    def create_subscription(self, msg_type: Any, topic: str, callback: Callable[..., Any],
                            qos_profile: Any, **kwargs: Any) -> Any:
        tally = Tally.of(self.context)
        name = self.get_fully_qualified_name()
        resolved = self.resolve_topic_name(topic)

        def counted(msg: Any) -> None:
            try:
                callback(msg)
            except Exception as exc:  # no message may crash the node (rclpy's TimeSource
                # refuses a /clock before the epoch with a ValueError, for one)
                self.callback_errors[resolved] = self.callback_errors.get(resolved, 0) + 1
                self.get_logger().warning(f'{resolved}: message refused: '
                                          f'{type(exc).__name__}: {exc}',
                                          throttle_duration_sec=1.0)
            finally:
                tally.on_processed(name, resolved)

        sub = super().create_subscription(msg_type, topic, counted, qos_profile, **kwargs)
        tally.subscriptions[resolved].append(name)
        return sub


def make_executor(context: Context, kind: str = 'events') -> Executor:
    """Executor for ``context``: ``events`` (rclpy EventsExecutor, the cheaper per callback) or
    ``single``."""
    if kind == 'events':
        return EventsExecutor(context=context)
    if kind == 'single':
        return SingleThreadedExecutor(context=context)
    raise ValueError(f"executor kind {kind!r} is not 'events' or 'single'")


def spin(node: Node) -> None:
    """Spin one node with the EventsExecutor (cheaper per callback than rclpy.spin's
    SingleThreadedExecutor, which matters for a node that keeps up with the 4 ms exchange in
    its own process). Raises what rclpy.spin raises on shutdown."""
    executor = EventsExecutor(context=node.context)
    executor.add_node(node)
    try:
        # spin_once in a loop: EventsExecutor.spin() does not return when rclpy's SIGINT
        # handler shuts the context down.
        while node.context.ok():
            executor.spin_once(timeout_sec=0.1)
    finally:
        executor.remove_node(node)
        executor.shutdown()


@contextmanager
def _signals_end_construction() -> Iterator[None]:
    """SIGINT/SIGTERM take their default action inside the block (main thread only): a node
    interrupted while it is being built ends at once, having published nothing yet.

    Not a KeyboardInterrupt raised by a handler: Python swallows one raised while a ctypes
    callback runs ("Exception ignored on calling ctypes callback function", llvmlite's object
    cache during numba's code generation, in CI), and the node went on being built and then
    spun, or stopped only after its compilation (9.5 s)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = {sig: signal.signal(sig, signal.SIG_DFL) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)


def _exit_if_help(node_class: Callable[[], Node], argv: list[str]) -> None:
    """``-h``/``--help``: the node's usage from the graph description, exit 0, nothing started
    (``launch_scripts.ros.usage``)."""
    from launch_scripts.ros.usage import exit_if_help, wants_help
    if not wants_help(argv[1:]):
        return
    from launch_scripts.graph.description import CELL
    name = getattr(node_class, 'node_name', '')
    module = sys.modules.get(getattr(node_class, '__module__', ''))
    if name in CELL.names:
        exit_if_help(spec=CELL.node(name), doc=getattr(module, '__doc__', None), argv=argv[1:])
    exit_if_help(f'usage: {name or "node"} [-h] [--ros-args ...]\n', argv=argv[1:])


def run_node(node_class: Callable[[], Node], args: list[str] | None = None, *,
             events: bool = True) -> None:
    """The Jazzy ``main()`` of every fsw_cell node, written once.

    Environment defaults (and, started by a runner, death with the parent process),
    ``rclpy.init``, construct, spin (EventsExecutor, or the SingleThreadedExecutor with
    ``events=False``) until SIGINT/SIGTERM — or until the node's block reports an error (a
    refused program, a state gone NaN: the node stops, exit status 1) — then wait (up to 2 s)
    until every reliable message already published is acknowledged by its subscribers, so a
    recorder still catching up loses nothing; destroy, ``try_shutdown``. The signals set a flag
    instead of rclpy's default handler, which would invalidate the context at once. A bad
    params file or parameter is one line on stderr and exit status 2 (the traceback with
    ``FSW_CELL_DEBUG=1``).
    """
    import rclpy
    from rclpy.duration import Duration
    from rclpy.executors import ExternalShutdownException
    from rclpy.signals import SignalHandlerOptions

    from launch_scripts.ros.env import apply_defaults, die_with_parent, StopFlag

    _exit_if_help(node_class, sys.argv if args is None else args)
    from launch_scripts.ros.first_start import watch_compilation

    apply_defaults()
    die_with_parent()
    debug = bool(os.environ.get('FSW_CELL_DEBUG'))
    name = getattr(node_class, 'node_name', '') or getattr(node_class, '__name__', 'node')
    watch_compilation(name)
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except RuntimeError as exc:  # rcl refused the arguments (e.g. a params file it cannot parse)
        if debug:
            raise
        print(f'{name}: error: {str(exc).splitlines()[0]}', file=sys.stderr)
        sys.exit(2)
    node = None
    code = 0
    try:
        with StopFlag() as stop:
            try:
                with _signals_end_construction():  # Ctrl-C during construction ends it there
                    node = node_class()
            except (ValueError, FileNotFoundError) as exc:  # a parameter or a file refused
                if debug:
                    raise
                print(f'{name}: error: {exc}', file=sys.stderr)
                code = 2
                return
            # Everything built so far lives as long as the process: move it out of the
            # collector's generations so that a full collection during the run walks only what
            # the run allocates (shorter pauses in the paced steps).
            gc.collect()
            gc.freeze()
            executor = make_executor(node.context, 'events' if events else 'single')
            executor.add_node(node)
            failed = getattr(node, 'failed', None)
            while not stop.stopped and node.context.ok():
                executor.spin_once(timeout_sec=0.1)
                if failed is not None and failed():
                    code = 1
                    break
        # One 2 s bound for all publishers together (a subscriber that died never acks).
        until = time.monotonic() + 2.0
        for pub in node.publishers:
            left = until - time.monotonic()
            if left <= 0.0 or not pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))):
                break
        executor.remove_node(node)
        executor.shutdown()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        if code:
            sys.exit(code)
