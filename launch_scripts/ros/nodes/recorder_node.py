"""bag_recorder: write the graph's topics into a rosbag2 MCAP bag, raw CDR, nothing lost.

Subscriptions (raw=True, so the stored bytes are exactly those published):
    every topic of the graph description (or the ``topics`` parameter), each with the QoS
    its publisher offers (reliable depth 1000 for streams, transient-local for events; /clock
    best effort, or reliable with ``clock_reliability:=reliable``, as the live runner asks).

Timestamps: the message's own stamp (header or Clock time, sim time) for stamped types; for the
others the recorder's sim-time clock at receipt. SIGINT/SIGTERM close the bag properly: every
message received before the signal is in it. A kill (SIGKILL, out of memory) loses at most the
last chunk's worth, ~25 ms of wall time (``BagWriter``'s ChunkPolicy): metadata.yaml is kept
current and each chunk reaches the OS when it is closed, and ``fsw-cell reindex BAG`` rebuilds
the summary the recorder could not write.
"""

from __future__ import annotations

import os
from pathlib import Path
import sys
import time
from typing import Any

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from launch_scripts.bags.catalogue import header_stamp_ns, STAMPED_TYPES, topics_of
from launch_scripts.bags.recorder import RecorderParams
from launch_scripts.bags.writer import BagWriter
from launch_scripts.graph.description import CELL, Graph
from launch_scripts.graph.scenario import default_output
from launch_scripts.ros import qos
from launch_scripts.ros.env import apply_defaults, die_with_parent, StopFlag
from launch_scripts.ros.msgconv import msg_class
from launch_scripts.ros.node import CountingNode
from launch_scripts.ros.params import declare_params, topic_counts

_STREAM = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                     reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
_SUB_QOS = {'sensor': _STREAM, 'event': qos.EVENT_SUB, 'clock': qos.CLOCK}
# /clock is subscribed best effort by default, so that both a reliable publisher (robot_plant)
# and a best-effort one (bag_player --clock, ros2 bag play) match; deep enough to drop nothing
# the transport delivered. Reliable on request: what a starved process's transport dropped is
# then sent again (the live runner's recorder, whose /clock publisher is robot_plant).
_CLOCK_SUB = {r: QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                            reliability=getattr(ReliabilityPolicy, r.upper()),
                            durability=DurabilityPolicy.VOLATILE)
              for r in ('best_effort', 'reliable')}


class BagRecorderNode(CountingNode):
    """Record topics to an MCAP bag (see module docstring)."""

    def __init__(self, *, output: Path | None = None, graph: Graph = CELL, **node_kwargs):
        super().__init__('bag_recorder', **node_kwargs)
        (self.params,) = declare_params(self, RecorderParams)
        catalogue = topics_of(graph)
        wanted = [t for t in self.params.topics if t] or list(catalogue)
        unknown = [t for t in wanted if t not in catalogue]
        if unknown:
            raise ValueError(f"bag_recorder: parameter 'topics' names unknown topic(s) {unknown}"
                             f'; known: {list(catalogue)}')
        self.output = Path(output or self.params.output or default_output())
        if self.output.exists():
            raise ValueError(f'bag_recorder: output {self.output} exists already; a bag is '
                             "never overwritten: name a new folder (parameter 'output')")
        self.output.parent.mkdir(parents=True, exist_ok=True)
        self.writer = BagWriter(self.output, {t: catalogue[t] for t in wanted})
        self.view = None
        if self.params.foxglove:
            from launch_scripts.bags.live_view import LiveView, parse_address
            self.view = LiveView({t: catalogue[t] for t in wanted}, address=parse_address(
                self.params.foxglove, where="bag_recorder parameter 'foxglove'"))
            self.get_logger().info(f'serving the recorded topics to Foxglove at {self.view.url}')
        self._subs: dict[str, Any] = {}
        subs = self._subs
        for topic in wanted:
            msgtype, kind = catalogue[topic]
            subs[topic] = self.create_subscription(
                msg_class(msgtype), topic, self._callback(topic, msgtype in STAMPED_TYPES),
                (_CLOCK_SUB[self.params.clock_reliability]
                 if graph.topic(topic).sub_qos == 'clock' else _SUB_QOS[kind]),
                raw=True)
        self.get_logger().info(f'recording {len(wanted)} topics to {self.output}')
        need = topic_counts(self.params.writers)
        unknown = sorted(set(need) - set(subs))
        if unknown:
            raise ValueError(f"bag_recorder: parameter 'writers' names {unknown}, not recorded")
        if need and os.environ.get('FSW_CELL_COUNTS_DIR'):
            def check_ready():
                if all(subs[t].get_publisher_count() >= n for t, n in need.items()):
                    folder = Path(os.environ['FSW_CELL_COUNTS_DIR'])
                    (folder / 'bag_recorder.ready').write_text('ready\n')
                    self.destroy_timer(timer)
            timer = self.create_timer(0.01, check_ready,
                                      clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _callback(self, topic, stamped):
        def on_message(raw):
            if self.writer.closed:
                return
            t = header_stamp_ns(raw) if stamped else self.get_clock().now().nanoseconds
            self.writer.write(topic, t, raw)
            if view is not None:
                view.message(topic, t, raw)
        view = self.view
        return on_message

    def close(self):
        """Finish the bag and stop the Foxglove server (idempotent); returns per-topic
        counts."""
        self.writer.close()
        if self.view is not None:
            self._view_stats = self.view.close()
        return dict(self.writer.counts)

    def stats(self):
        out = super().stats()
        if self.view is not None:
            out.update(getattr(self, '_view_stats', None) or self.view.stats())
        return out

    def drain(self):
        """Write what DDS already delivered (after a signal): every subscription is taken from
        directly until it is empty, in rounds until two in a row (20 ms apart) bring nothing.

        Spinning the executor instead left messages behind under load: a burst acknowledged
        by this reader could wait longer in its cache than a few idle spin rounds (CI kept
        1 message of 500)."""
        idle = 0
        while idle < 2:
            got = 0
            for sub in self._subs.values():
                while True:
                    with sub.handle:
                        taken = sub.handle.take_message(sub.msg_type, sub.raw)
                    if taken is None:
                        break
                    sub.callback(taken[0])
                    got += 1
            idle = 0 if got else idle + 1
            if idle == 1:
                time.sleep(0.02)  # a message still in flight from a writer's last burst


def usage() -> str:
    """``bag_recorder --help``."""
    from launch_scripts.ros.usage import tool_usage
    return tool_usage(
        'bag_recorder', summary=' '.join(__doc__.split('\n\n')[0].split()),
        params=RecorderParams,
        topics='Subscribes every topic of the graph (or the topics parameter), each with the '
        'QoS its publisher offers, and writes the raw CDR into a rosbag2 MCAP bag '
        '(output, default bags/runs/<UTC time>_record under the current folder); SIGINT or '
        'SIGTERM closes the bag. The topics:',
        examples=['ros2 run fsw_cell bag_recorder --ros-args -p output:=my_bag',
                  "ros2 run fsw_cell bag_recorder --ros-args -p 'topics:=[/fsw/wrench, /clock]'",
                  'fsw-cell info my_bag    # what was recorded'])


def main(args=None):
    from launch_scripts.ros.usage import exit_if_help
    exit_if_help(usage, argv=(sys.argv if args is None else args)[1:])
    apply_defaults()
    die_with_parent()
    # Our own signal handling: rclpy's would shut the context down at once, and messages that
    # DDS had delivered but the executor not yet taken would be lost.
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    code = 0
    try:
        with StopFlag() as stop:
            try:
                node = BagRecorderNode()
            except (ValueError, OSError) as exc:   # a parameter or the output refused
                if os.environ.get('FSW_CELL_DEBUG'):
                    raise
                print(str(exc) if str(exc).startswith('bag_recorder') else
                      f'bag_recorder: error: {exc}', file=sys.stderr)
                code = 2
                return
            # EventsExecutor: cheaper per message than the SingleThreadedExecutor, so the
            # recorder keeps up with the whole graph (~4000 messages/s) in its own process;
            # raw callbacks take one argument, which it supports.
            executor = EventsExecutor()
            executor.add_node(node)
            while not stop.stopped:
                executor.spin_once(timeout_sec=0.01)
                # Close a chunk whose wall-time bound passed while no message came.
                node.writer.poll()
            node.drain()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            counts = node.close()
            print(f'bag_recorder: wrote {sum(counts.values())} messages to {node.output}')
            node.destroy_node()
        rclpy.try_shutdown()
        if code:
            sys.exit(code)


if __name__ == '__main__':
    main()
