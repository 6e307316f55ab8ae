"""What a SIGKILLed bag_recorder loses (JSON): messages published before the kill vs recovered.

The real ``bag_recorder`` executable records ``--topics`` of the cell's streams fed at ``--rate``
Hz each by an rclpy publisher in this process (CDR bytes of each topic's type), for
``--seconds``; it is then killed with SIGKILL while the stream is on, its bag completed with
``fsw-cell reindex``'s function, and the recovered messages counted. The cell publishes ~4000
messages/s (15 streams and /clock at 250 Hz; the default here: the 15 streams).

Usage: python bench/bench_recorder_kill.py [--topics 15] [--rate 250] [--seconds 6]
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import signal
import subprocess
import sys
import tempfile
import time

import rclpy
from rclpy.context import Context
from rclpy.qos import QoSProfile, ReliabilityPolicy

from launch_scripts.bags.catalogue import TOPICS
from launch_scripts.bags.reindex import reindex
from launch_scripts.common import cdr
from launch_scripts.ros.env import apply_defaults
from launch_scripts.ros.msgconv import msg_class

BIN = Path(sys.executable).parent
JS = cdr.JointStates('', ['a1', 'a2', 'a3', 'a4', 'a5', 'a6'])
# CDR bytes of exchange k stamped ns, per fixed-layout type of the cell's streams.
ENCODE = {
    'rosgraph_msgs/msg/Clock': lambda ns, k: cdr.clock(ns),
    'sensor_msgs/msg/JointState': lambda ns, k: JS.pack(ns, [k] * 6, [0.0] * 6, [0.0] * 6),
    'geometry_msgs/msg/PoseStamped': lambda ns, k: cdr.pose_stamped(ns, 'world', [k, 0, 0],
                                                                    [0, 0, 0, 1]),
    'geometry_msgs/msg/TwistStamped': lambda ns, k: cdr.twist_stamped(ns, 'world', [k] * 6),
    'geometry_msgs/msg/WrenchStamped': lambda ns, k: cdr.wrench_stamped(ns, 'tool', [k] * 6),
    'geometry_msgs/msg/Vector3Stamped': lambda ns, k: cdr.vector3_stamped(ns, 'tool', [k] * 3),
    'sensor_msgs/msg/Temperature': lambda ns, k: cdr.temperature(ns, 'tool', k, 0.0),
    'std_msgs/msg/Float64': lambda ns, k: cdr.float64(k),
    'std_msgs/msg/Float64MultiArray': lambda ns, k: cdr.float64_multi_array([k] * 6),
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument('--topics', type=int, default=15)
    ap.add_argument('--rate', type=float, default=250.0, help='per topic [Hz]')
    ap.add_argument('--seconds', type=float, default=6.0)
    args = ap.parse_args()
    apply_defaults()
    # The streams of the catalogue (fixed-layout types), as many as asked.
    names = [t for t in TOPICS if TOPICS[t][0] in ENCODE and TOPICS[t][1] == 'sensor'
             and t != '/clock'][:args.topics]
    with tempfile.TemporaryDirectory() as d:
        out = Path(d) / 'killed'
        proc = subprocess.Popen([str(BIN / 'bag_recorder'), '--ros-args', '-p',
                                 f'output:={out}', '-p', f'topics:=[{",".join(names)}]'],
                                env=dict(os.environ), stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL)
        ctx = Context()
        rclpy.init(context=ctx)
        node = rclpy.create_node('kill_feeder', context=ctx)
        deep = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        pubs = [(t, node.create_publisher(msg_class(TOPICS[t][0]), t, deep)) for t in names]
        deadline = time.monotonic() + 60.0
        while min(p.get_subscription_count() for _, p in pubs) < 1:
            if time.monotonic() > deadline or proc.poll() is not None:
                raise SystemExit('bag_recorder never subscribed')
            time.sleep(0.02)
        period = 1.0 / args.rate
        start = time.monotonic()
        t0 = time.time_ns()
        k = 0
        late = 0.0
        while k * period < args.seconds:
            ns = t0 + int(k * period * 1e9)
            for topic, pub in pubs:
                pub.publish(ENCODE[TOPICS[topic][0]](ns, float(k)))
            k += 1
            wait = start + k * period - time.monotonic()
            if wait > 0:
                time.sleep(wait)
            else:
                late = max(late, -wait)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10.0)
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
        published = k * len(pubs)
        report = reindex(out)
        print(json.dumps({
            'topics': len(pubs), 'rate_hz': args.rate, 'seconds': args.seconds,
            'messages_per_s': len(pubs) * args.rate, 'published': published,
            'recovered': report.messages, 'lost': published - report.messages,
            'lost_share': (published - report.messages) / published,
            'chunks': report.chunks, 'dropped_parts': len(report.dropped),
            'publisher_max_late_ms': late * 1e3, 'target_lost_share': 0.01}, indent=2))


if __name__ == '__main__':
    main()
