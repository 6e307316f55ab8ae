"""What rclpy itself costs per message, and the real-time factor it leaves a lockstep graph.

(JSON on stdout.) docs/architecture.md §8 asks the lockstep graph for >= 5x real time. A
lockstep exchange period (4 ms of sim) publishes every 4 ms topic of docs/architecture.md §3
once, each delivered to the bag recorder (raw) and to its in-graph consumer(s). This script
measures, in one process with the EventsExecutor (the lockstep executor), the wall time of one
publish of a ``sensor_msgs/JointState`` (as a message object, and as the CDR bytes the nodes
publish) delivered to one deserialising and one raw subscription (the typical fan-out), and of a
publish alone; then it runs the lockstep ``linear_weld`` graph for a few seconds to count
messages published per exchange period. ``lockstep_floor_rtf`` = period / (messages per period x
cost per message): the real-time factor the graph could not exceed even if every core took no
time at all.

Usage: python bench/bench_rclpy_floor.py [--messages N] [--duration S]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
import tempfile
import time

import rclpy
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from launch_scripts.app.run import run_scenario
from launch_scripts.ros.env import apply_defaults


def message_cost(n: int) -> dict[str, float]:
    """Per-message wall time [µs]: publish + two deliveries (one raw), and publish alone."""
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    qos = QoSProfile(depth=n + 10, reliability=ReliabilityPolicy.RELIABLE,
                     history=HistoryPolicy.KEEP_LAST)
    nodes = [Node(name, context=ctx) for name in ('floor_pub', 'floor_sub', 'floor_raw')]
    got = [0]

    def on_msg(_msg: object) -> None:
        got[0] += 1

    try:
        pub = nodes[0].create_publisher(JointState, '/floor_js', qos)
        nodes[1].create_subscription(JointState, '/floor_js', on_msg, qos)
        nodes[2].create_subscription(JointState, '/floor_js', on_msg, qos, raw=True)
        ex = EventsExecutor(context=ctx)
        for node in nodes:
            ex.add_node(node)
        t_end = time.monotonic() + 10.0
        while pub.get_subscription_count() < 2 and time.monotonic() < t_end:
            ex.spin_once(timeout_sec=0.05)
        msg = JointState(name=['a1', 'a2', 'a3', 'a4', 'a5', 'a6'], position=[0.1] * 6,
                         velocity=[0.2] * 6, effort=[0.3] * 6)
        # Warm up until both readers take messages (late endpoint matching).
        pub.publish(msg)
        while got[0] < 2 and time.monotonic() < t_end:
            ex.spin_once(timeout_sec=0.05)
        raw = serialize_message(msg)
        cost = {}
        for label, item in (('message', msg), ('bytes', raw)):
            got[0] = 0
            t0 = time.perf_counter()
            for i in range(n):
                pub.publish(item)
                while got[0] < 2 * (i + 1):
                    ex.spin_once(timeout_sec=1.0)
            cost[label] = (time.perf_counter() - t0) / n
        t0 = time.perf_counter()
        for _ in range(n):
            pub.publish(msg)
        alone = (time.perf_counter() - t0) / n
        ex.shutdown()
    finally:
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    return {'publish_and_two_deliveries_us': cost['message'] * 1e6,
            'publish_bytes_and_two_deliveries_us': cost['bytes'] * 1e6,
            'publish_only_us': alone * 1e6}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument('--messages', type=int, default=3000)
    ap.add_argument('--duration', type=float, default=4.0, help='sim time of the lockstep run')
    args = ap.parse_args()
    apply_defaults()
    out: dict[str, object] = dict(message_cost(args.messages))
    with tempfile.TemporaryDirectory() as d:
        r = run_scenario('linear_weld', mode='lockstep', duration=args.duration,
                         out=Path(d) / 'run', report=False, progress=False)
    periods = r.sim_time / 0.004
    per_period = sum(r.published.values()) / periods
    # The nodes publish CDR bytes (launch_scripts.common.cdr), so the bytes figure is the floor.
    floor_s = per_period * float(out['publish_bytes_and_two_deliveries_us']) * 1e-6
    out.update({'lockstep_messages_per_exchange': per_period,
                'lockstep_floor_rtf': 0.004 / floor_s,
                'target_lockstep_rtf': 5.0})
    print(json.dumps(out, indent=2))


if __name__ == '__main__':
    main()
