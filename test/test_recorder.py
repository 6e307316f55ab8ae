"""bag_recorder: raw CDR into MCAP, read back by two independent readers; SIGINT keeps the bag."""

from __future__ import annotations

import json
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

from conftest import node_kwargs
from geometry_msgs.msg import PoseStamped, WrenchStamped
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import pytest
import rclpy
from rclpy.context import Context
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, String
import yaml

from launch_scripts.bags.metadata import read_metadata
from launch_scripts.bags.reader import bag_info, check_bag, read_decoded
from launch_scripts.common.errors import BagError
from launch_scripts.ros import qos
from launch_scripts.ros.msgconv import ns_to_msg
from launch_scripts.ros.node import CountingNode
from launch_scripts.ros.nodes.recorder_node import BagRecorderNode
from launch_scripts.runners.lockstep import LockstepRunner

TOPICS = ['/clock', '/fsw/wrench', '/fsw/plunge_depth', '/fsw/phase']


class Source(CountingNode):
    """Publishes a clock, a wrench, a depth every step and a phase every 10 steps."""

    def __init__(self, **kw):
        super().__init__('source', **kw)
        self.k = 0
        self.clock = self.create_publisher(Clock, '/clock', qos.CLOCK)
        self.wrench = self.create_publisher(WrenchStamped, '/fsw/wrench', qos.SENSOR)
        self.depth = self.create_publisher(Float64, '/fsw/plunge_depth', qos.SENSOR)
        self.phase = self.create_publisher(String, '/fsw/phase', qos.EVENT)

    def advance(self):
        self.k += 1
        t = ns_to_msg(self.k * 4_000_000)
        self.clock.publish(Clock(clock=t))
        msg = WrenchStamped()
        msg.header.stamp = t
        msg.header.frame_id = 'tool'
        msg.wrench.force.z = -7000.0 - self.k
        self.wrench.publish(msg)
        self.depth.publish(Float64(data=1e-5 * self.k))
        if self.k % 10 == 1:
            self.phase.publish(String(data=f'phase{self.k // 10}'))


def _record(ctx, out: Path, steps: int):
    kw = node_kwargs(ctx, use_sim_time=True, topics=TOPICS)
    src = Source(**node_kwargs(ctx))
    rec = BagRecorderNode(output=out, **kw)
    runner = LockstepRunner(ctx, [src, rec], advance=src.advance)
    runner.wait_for_discovery()
    runner.step(steps)
    counts = rec.close()
    runner.shutdown()
    rec.destroy_node()
    src.destroy_node()
    return counts


def test_recorded_bag_reads_back_with_rosbags_and_mcap(ros_context, tmp_path):
    out = tmp_path / 'bag'
    counts = _record(ros_context, out, 100)
    assert counts == {'/clock': 100, '/fsw/wrench': 100, '/fsw/plunge_depth': 100,
                      '/fsw/phase': 10}
    meta = yaml.safe_load((out / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['version'] == 9 and meta['ros_distro'] == 'jazzy'
    assert meta['storage_identifier'] == 'mcap'
    by_topic = {t['topic_metadata']['name']: t for t in meta['topics_with_message_count']}
    assert by_topic['/fsw/wrench']['topic_metadata']['type_description_hash'].startswith('RIHS01_')
    assert by_topic['/fsw/phase']['topic_metadata']['offered_qos_profiles'][0]['durability'] == \
        'transient_local'
    # Reader 1: rosbags.
    msgs = read_decoded(out)
    forces = [m.wrench.force.z for _, m in msgs['/fsw/wrench']]
    assert forces == [-7000.0 - k for k in range(1, 101)]
    assert [ts for ts, _ in msgs['/fsw/wrench']] == [k * 4_000_000 for k in range(1, 101)]
    # Reader 2: mcap + mcap_ros2 decoder, every message decodes.
    seen = {}
    with open(next(out.glob('*.mcap')), 'rb') as f:
        for _, channel, message, decoded in make_reader(
                f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            seen[channel.topic] = seen.get(channel.topic, 0) + 1
            if channel.topic == '/fsw/plunge_depth':
                assert decoded.data > 0.0
    assert seen == counts
    info = bag_info(out)
    assert {t.name: t.count for t in info.topics} == counts
    assert 'Topic: /fsw/wrench' in info.text() and 'Count: 100' in info.text()


def test_truncated_and_corrupt_bags_are_refused_naming_file_and_offset(ros_context, tmp_path):
    out = tmp_path / 'bag'
    _record(ros_context, out, 50)
    mcap = next(out.glob('*.mcap'))
    data = mcap.read_bytes()
    mcap.write_bytes(data[: len(data) // 2])
    with pytest.raises(BagError) as info:
        check_bag(out)
    assert str(mcap) in str(info.value) and 'byte offset' in str(info.value)
    corrupt = bytearray(data)
    corrupt[len(data) // 3: len(data) // 3 + 64] = b'\xff' * 64
    mcap.write_bytes(bytes(corrupt))
    with pytest.raises(BagError, match=str(mcap)):
        bag_info(out)
    with pytest.raises(BagError, match='not a rosbag2 folder'):
        check_bag(tmp_path)


@pytest.mark.slow
def test_sigint_leaves_a_readable_bag_with_every_message_received(tmp_path):
    out = tmp_path / 'interrupted'
    env = dict(os.environ)
    proc = subprocess.Popen(
        [sys.executable, '-m', 'launch_scripts.ros.nodes.recorder_node', '--ros-args', '-p',
         f'output:={out}', '-p', 'topics:=[/fsw/plunge_depth]'],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    ctx = Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node('feeder', context=ctx)
    # History deep enough for the whole burst: the feeder may see the match before the
    # recorder's reader is ready, and a keep-last-100 writer would drop the start meanwhile.
    deep = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    pub = node.create_publisher(Float64, '/fsw/plunge_depth', deep)
    try:
        deadline = time.monotonic() + 30.0
        while pub.get_subscription_count() < 1:
            assert time.monotonic() < deadline and proc.poll() is None, 'recorder never subscribed'
            time.sleep(0.02)  # polling another process's discovery, not synchronising data
        for k in range(500):
            pub.publish(Float64(data=float(k)))
        assert pub.wait_for_all_acked(rclpy.duration.Duration(seconds=10.0))
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=10.0) == 0, proc.stdout.read()
    finally:
        if proc.poll() is None:
            proc.kill()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    msgs = read_decoded(out)
    assert [m.data for _, m in msgs['/fsw/plunge_depth']] == [float(k) for k in range(500)]


_STREAMS = {'/joint_command': JointState, '/joint_states': JointState, '/motor_states': JointState,
            '/tcp_pose': PoseStamped, '/tcp_pose_nominal': PoseStamped,
            '/tcp_pose_programmed': PoseStamped, '/fsw/wrench': WrenchStamped,
            '/ft_sensor/wrench': WrenchStamped, '/fsw/plunge_depth': Float64,
            '/fsw/plunge_depth_nominal': Float64}


def _on_disk(folder: Path, topics: list[str]) -> list[int]:
    """How many messages of each of ``topics`` a recorder has on disk so far (its
    metadata.yaml; 0 before the file or the topic is there)."""
    try:
        info = read_metadata(folder / 'metadata.yaml')
    except BagError:   # not written yet, or being replaced
        return [0] * len(topics)
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in info['topics_with_message_count']}
    return [counts.get(t, 0) for t in topics]


def _record_with_a_stop(out: Path, ticks: int = 300, burst: int = 90
                        ) -> dict[str, dict[str, int]]:
    """Counts recorded by two ``bag_recorder`` processes, /clock subscribed best effort by one
    and reliably by the other, while a reliable /clock and ten streams (robot_plant's QoS, a
    deeper history) are published every 4 ms; both recorders are stopped (SIGSTOP) while
    ``burst`` ticks of all eleven are published back to back: 990 messages, about twice what
    the transport of a process that reads nothing holds (~500 here: ~46 ticks of the eleven)."""
    procs = {r: subprocess.Popen(
        [sys.executable, '-m', 'launch_scripts.ros.nodes.recorder_node', '--ros-args', '-p',
         f'output:={out / r}', '-p', f'topics:={json.dumps(["/clock", *_STREAMS])}', '-p',
         f'clock_reliability:={r}'], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        for r in ('best_effort', 'reliable')}
    ctx = Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node('starver', context=ctx)
    # robot_plant's QoS with a history deep enough for the burst and whatever a loaded reader
    # had not acknowledged before it (the plant's 100 samples cover 0.4 s: the limit of what a
    # reliable reader gets back, measured separately); the subscriptions' reliability is what
    # this test is about.
    deep = QoSProfile(history=qos.SENSOR.history, depth=1000, reliability=qos.SENSOR.reliability,
                      durability=qos.SENSOR.durability)
    clock = node.create_publisher(Clock, '/clock', deep)
    pubs = [(node.create_publisher(kind, topic, deep), kind()) for topic, kind in _STREAMS.items()]
    every = [clock] + [p for p, _ in pubs]
    stopped = False

    def signal_all(sig):
        for proc in procs.values():
            os.kill(proc.pid, sig)
    try:
        deadline = time.monotonic() + 30.0
        while any(p.get_subscription_count() < 2 for p in every):
            assert time.monotonic() < deadline and all(
                p.poll() is None for p in procs.values()), 'the recorders never subscribed'
            time.sleep(0.02)  # polling other processes' discovery, not synchronising data
        time.sleep(0.5)  # the readers' side of the matches
        for k in range(1, ticks + 1):
            clock.publish(Clock(clock=ns_to_msg(k * 4_000_000)))
            for pub, msg in pubs:
                pub.publish(msg)
            if k == ticks // 4:
                signal_all(signal.SIGSTOP)
                stopped = True
            elif stopped and k == ticks // 4 + burst:
                signal_all(signal.SIGCONT)
                stopped = False
            if not stopped:
                time.sleep(0.004)
        for pub in every:
            assert pub.wait_for_all_acked(rclpy.duration.Duration(seconds=10.0))
        # Acknowledged is not yet written: wait until the recorders have the last tick of
        # the reliable streams on disk (metadata.yaml, rewritten at each chunk), at most 15 s.
        deadline = time.monotonic() + 15.0
        while time.monotonic() < deadline and any(
                min(_on_disk(out / r, [*_STREAMS] + (['/clock'] if r == 'reliable' else [])))
                < ticks for r in procs):
            time.sleep(0.05)
        time.sleep(0.2)  # best effort: nothing to wait for but the transport
        signal_all(signal.SIGINT)
        for proc in procs.values():
            assert proc.wait(timeout=10.0) == 0, proc.stdout.read()
    finally:
        if stopped:
            signal_all(signal.SIGCONT)
        for proc in procs.values():
            if proc.poll() is None:
                proc.kill()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    return {r: {t.name: t.count for t in bag_info(out / r).topics} for r in procs}


@pytest.mark.slow
def test_a_starved_recorder_keeps_every_clock_tick_when_it_subscribes_reliably(tmp_path):
    """A recorder process that got no CPU for a while (a loaded host: CI lost 53 /clock
    messages of a live run) finds its transport overflowed: reliable streams are sent again,
    a best-effort /clock is not. The live runner's recorder subscribes /clock reliably."""
    ticks = 300
    got = _record_with_a_stop(tmp_path, ticks)
    print({r: {t: n for t, n in c.items() if n < ticks} for r, c in got.items()})
    # The stop overflowed the transport: what the best-effort reader shows (else this test
    # would show nothing about the reliable one).
    assert got['best_effort']['/clock'] < ticks, got
    assert got['reliable'] == dict.fromkeys(['/clock', *_STREAMS], ticks), got
