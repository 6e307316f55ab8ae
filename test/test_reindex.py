"""Crash-safe recording: a SIGKILLed bag_recorder's bag, ``fsw-cell reindex``, damaged bags.

The recorder is the real executable in its own process, fed by an rclpy publisher in this one;
the bags are read back by two independent readers (rosbags' AnyReader, and ``mcap`` with the
``mcap_ros2`` decoder).
"""

from __future__ import annotations

import os
from pathlib import Path
import re
import shutil
import signal
import subprocess
import sys
import time

from mcap.reader import make_reader
from mcap.records import Chunk, Footer, Message
from mcap.stream_reader import breakup_chunk, StreamReader
from mcap_ros2.decoder import DecoderFactory
import numpy as np
import pytest
import rclpy
from rclpy.context import Context
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosbags.highlevel import AnyReader
import yaml

from launch_scripts.app.cli import main
from launch_scripts.bags.catalogue import TOPICS, TYPESTORE
from launch_scripts.bags.reader import bag_info, check_bag, read_raw
from launch_scripts.bags.reindex import reindex
from launch_scripts.bags.writer import BagWriter, ChunkPolicy
from launch_scripts.common import cdr
from launch_scripts.common.errors import BagError
from launch_scripts.ros.msgconv import msg_class


REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
JOINTS = ['a1', 'a2', 'a3', 'a4', 'a5', 'a6']
FED = ['/joint_states', '/tcp_pose', '/fsw/wrench', '/fsw/plunge_depth']
PERIOD = 0.004  # 250 Hz per topic, 1000 messages/s
T0_NS = 1_000_000_000


def _env() -> dict[str, str]:
    """The test's environment (its ROS domain), running the source tree under test."""
    env = dict(os.environ)
    env['PYTHONPATH'] = os.pathsep.join([str(REPO)] + [p for p in env.get(
        'PYTHONPATH', '').split(os.pathsep) if p])
    return env


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    """``fsw-cell`` in a process of its own."""
    return subprocess.run([str(BIN / 'fsw-cell'), *args], env=_env(), capture_output=True,
                          text=True, timeout=120)


def _main(capsys, *args: str) -> tuple[int, str, str]:
    """``fsw-cell`` in this process (``main``, which a traceback would escape): rc, out, err."""
    capsys.readouterr()
    rc = main(list(args))
    out, err = capsys.readouterr()
    return rc, out, err


class Feed:
    """Deterministic values of cycle k for the fed topics, and their CDR bytes."""

    def __init__(self, n: int) -> None:
        rng = np.random.default_rng(11)
        self.q, self.v, self.tau = rng.standard_normal((3, n, 6))
        self.pose = rng.standard_normal((n, 7))
        self.F = rng.standard_normal((n, 6)) * 1e3
        self.depth = rng.uniform(0.0, 4e-3, n)
        self.js = cdr.JointStates('', JOINTS)
        self.t0_ns = T0_NS

    def stamp(self, k: int) -> int:
        return self.t0_ns + k * int(PERIOD * 1e9)

    def raw(self, topic: str, k: int) -> bytes:
        ns = self.stamp(k)
        if topic == '/joint_states':
            return self.js.pack(ns, self.q[k], self.v[k], self.tau[k])
        if topic == '/tcp_pose':
            return cdr.pose_stamped(ns, 'world', self.pose[k, :3], self.pose[k, 3:])
        if topic == '/fsw/wrench':
            return cdr.wrench_stamped(ns, 'tool', self.F[k])
        return cdr.float64(self.depth[k])

    def check(self, topic: str, k: int, msg) -> None:
        """``msg`` (rosbags or mcap_ros2 decoded) is what cycle k sent on ``topic``."""
        if topic == '/fsw/plunge_depth':
            assert msg.data == self.depth[k]
            return
        assert msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec == self.stamp(k)
        if topic == '/joint_states':
            assert list(msg.name) == JOINTS
            for got, want in ((msg.position, self.q), (msg.velocity, self.v),
                              (msg.effort, self.tau)):
                assert list(got) == want[k].tolist()
        elif topic == '/tcp_pose':
            p, o = msg.pose.position, msg.pose.orientation
            assert [p.x, p.y, p.z, o.x, o.y, o.z, o.w] == self.pose[k].tolist()
        else:
            f, t = msg.wrench.force, msg.wrench.torque
            assert [f.x, f.y, f.z, t.x, t.y, t.z] == self.F[k].tolist()
            assert msg.header.frame_id == 'tool'


def _start_recorder(out: Path) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [str(BIN / 'bag_recorder'), '--ros-args', '-p', f'output:={out}', '-p',
         f'topics:=[{",".join(FED)}]'], env=_env(), stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT, text=True)


def _feed_then_kill(proc: subprocess.Popen[str], feed: Feed, seconds: float) -> int:
    """Publish every fed topic at 250 Hz for ``seconds``, SIGKILL the recorder right after the
    last cycle (while the stream is on); return the cycles published."""
    ctx = Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node('feeder', context=ctx)
    deep = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    pubs = {t: node.create_publisher(msg_class(TOPICS[t][0]), t, deep) for t in FED}
    try:
        deadline = time.monotonic() + 60.0
        while min(p.get_subscription_count() for p in pubs.values()) < 1:
            assert time.monotonic() < deadline and proc.poll() is None, 'recorder never subscribed'
            time.sleep(0.02)  # polling another process's discovery, not synchronising data
        start = time.monotonic()
        # Header stamps on the wall clock, the recorder's receipt stamps (Float64) too.
        feed.t0_ns = time.time_ns()
        k = 0
        while True:
            for topic, pub in pubs.items():
                pub.publish(feed.raw(topic, k))
            k += 1
            if k * PERIOD >= seconds:
                break
            wait = start + k * PERIOD - time.monotonic()
            if wait > 0:
                time.sleep(wait)  # pacing the stream at its rate
        proc.send_signal(signal.SIGKILL)
        assert proc.wait(timeout=10.0) == -signal.SIGKILL
    finally:
        if proc.poll() is None:
            proc.kill()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    return k


@pytest.mark.slow
def test_a_sigkilled_recorder_loses_under_one_percent_and_reindex_recovers_the_rest(tmp_path):
    out = tmp_path / 'killed'
    feed = Feed(4000)
    cycles = _feed_then_kill(_start_recorder(out), feed, 6.0)
    published = cycles * len(FED)
    # The killed recorder left chunks and a current metadata.yaml, but no MCAP summary.
    meta = yaml.safe_load((out / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    on_disk = meta['message_count']
    assert 0.99 * published <= on_disk <= published
    info = _cli('info', str(out))
    assert info.returncode == 2 and 'Traceback' not in info.stderr
    assert info.stderr.count('\n') == 1 and f'fsw-cell reindex {out}' in info.stderr
    assert str(out / 'killed.mcap') in info.stderr

    done = _cli('reindex', str(out))
    assert done.returncode == 0, done.stderr
    assert 'had no summary' in done.stdout
    # The writer flushes a chunk, then rewrites metadata.yaml: a kill between the two leaves
    # the file one chunk (at most 50 ms of bag time) ahead of metadata.yaml's count.
    recovered = int(re.search(r'recovered (\d+) messages', done.stdout).group(1))
    assert on_disk <= recovered <= min(published, on_disk + len(FED) * int(0.05 / PERIOD + 1))
    on_disk = recovered
    check_bag(out)  # CRCs of every chunk and of the data section
    assert bag_info(out).count == on_disk
    # Reader 1: rosbags; every topic holds its first messages in order, equal to those sent.
    seen: dict[str, int] = {t: 0 for t in FED}
    with AnyReader([out], default_typestore=TYPESTORE) as reader:
        for conn, _, raw in reader.messages():
            feed.check(conn.topic, seen[conn.topic], reader.deserialize(raw, conn.msgtype))
            seen[conn.topic] += 1
    assert sum(seen.values()) == on_disk
    assert all(n <= cycles for n in seen.values())
    # Reader 2: mcap's indexed reader with the mcap_ros2 decoder.
    seen2: dict[str, int] = {t: 0 for t in FED}
    with open(out / 'killed.mcap', 'rb') as f:
        for _, channel, _, decoded in make_reader(
                f, decoder_factories=[DecoderFactory()]).iter_decoded_messages(
                    log_time_order=False):
            feed.check(channel.topic, seen2[channel.topic], decoded)
            seen2[channel.topic] += 1
    assert seen2 == seen
    print(f'published {published}, recovered {on_disk} ({100 * (1 - on_disk / published):.2f} '
          '% lost)')


def _bag(folder: Path, n: int = 3000) -> list[tuple[str, int, bytes]]:
    """A finished bag of ``n`` messages on four topics, in 50 ms chunks; its messages."""
    feed = Feed(n)
    w = BagWriter(folder, {t: TOPICS[t] for t in FED}, chunking=ChunkPolicy(period=0.0))
    messages = []
    for k in range(n // len(FED)):
        for topic in FED:
            messages.append((topic, feed.stamp(k), feed.raw(topic, k)))
            w.write(*messages[-1])
    w.close()
    return messages


def _chunks(mcap: Path) -> list[tuple[int, int]]:
    """(offset, messages) of each chunk, read by mcap's StreamReader."""
    out = []
    with open(mcap, 'rb') as f:
        reader = StreamReader(f, emit_chunks=True)
        at = 8
        for record in reader.records:
            if isinstance(record, Chunk):
                out.append((at, sum(isinstance(r, Message) for r in breakup_chunk(record))))
            at = f.tell()
    return out


def test_a_corrupted_byte_inside_a_chunk_is_named_and_reindex_drops_only_that_chunk(tmp_path):
    bag = tmp_path / 'bag'
    messages = _bag(bag)
    mcap = bag / 'bag.mcap'
    chunks = _chunks(mcap)
    assert len(chunks) > 5
    offset, lost = chunks[2]
    data = bytearray(mcap.read_bytes())
    data[offset + 9 + 40 + 500] ^= 0x10  # one bit of a message in chunk 2
    mcap.write_bytes(bytes(data))
    with pytest.raises(BagError) as err:
        check_bag(bag)
    assert err.value.path == mcap and err.value.offset == offset
    assert 'fails its CRC' in str(err.value) and f'fsw-cell reindex {bag}' in str(err.value)
    info = _cli('info', str(bag))
    assert info.returncode == 2 and info.stderr.count('\n') == 1
    assert f'at byte offset {offset}' in info.stderr and 'fails its CRC' in info.stderr

    report = reindex(bag)
    assert [(d.offset, d.messages) for d in report.dropped] == [(offset, lost)]
    assert 'fails its CRC' in report.dropped[0].why
    assert f'at byte offset {offset}: Chunk fails its CRC' in report.text()
    first = chunks[0][1] + chunks[1][1]
    assert report.messages == len(messages) - lost
    got = [(t, s, r) for t, _, s, r in read_raw(bag)]
    assert sorted(got) == sorted(messages[:first] + messages[first + lost:])


def test_a_truncated_bag_is_refused_then_reindexed_without_its_last_chunk(tmp_path, capsys):
    bag = tmp_path / 'bag'
    messages = _bag(bag)
    mcap = bag / 'bag.mcap'
    chunks = _chunks(mcap)
    offset, in_cut = chunks[-3]
    cut = offset + 1000
    mcap.write_bytes(mcap.read_bytes()[:cut])
    for command in ('info', 'report', 'play', 'identify'):
        rc, _, err = _main(capsys, *command.replace('identify', 'identify process').split(),
                           str(bag))
        assert rc == 2 and err.count('\n') == 1, (command, err)
        assert f'{mcap}: truncated Chunk record' in err and f'fsw-cell reindex {bag}' in err
    rc, out, _ = _main(capsys, 'reindex', str(bag))
    assert rc == 0
    assert f'dropped {cut - offset} bytes at byte offset {offset}: truncated Chunk' in out
    kept = sum(n for _, n in chunks[:-3])
    assert f'recovered {kept} messages in {len(chunks) - 3} chunks' in out
    assert 0 < in_cut and sorted((t, s, r) for t, _, s, r in read_raw(bag)) == sorted(
        messages[:kept])


def test_a_cut_bag_of_zstd_chunks_from_another_writer_keeps_its_whole_chunks(tmp_path):
    # rosbags' own writer, compressing each 1 MiB chunk with zstd (decompressed by mcap).
    from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer
    from launch_scripts.bags.catalogue import qos_of
    bag = tmp_path / 'zstd'
    rng = np.random.default_rng(5)
    messages = [(FED[k % 4], T0_NS + k * 1000, rng.integers(0, 8, 1500, dtype=np.uint8)
                 .tobytes()) for k in range(4000)]
    writer = Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP)
    writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    with writer:
        conns = {t: writer.add_connection(t, TOPICS[t][0], typestore=TYPESTORE,
                                          offered_qos_profiles=[qos_of(TOPICS[t][1])])
                 for t in FED}
        for topic, stamp, raw in messages:
            writer.write(conns[topic], stamp, raw)
    mcap = bag / 'zstd.mcap'
    chunks = _chunks(mcap)
    assert len(chunks) >= 5 and all(c.compression == 'zstd' for c in StreamReader(
        str(mcap), emit_chunks=True).records if isinstance(c, Chunk))
    offset = chunks[3][0]
    mcap.write_bytes(mcap.read_bytes()[:offset + 5000])
    report = reindex(bag)
    assert [(d.offset, d.length) for d in report.dropped] == [(offset, 5000)]
    assert report.dropped[0].why.startswith('truncated Chunk record (5000 of ')
    kept = sum(n for _, n in chunks[:3])
    assert report.chunks == 3 and report.messages == kept and not report.finished
    check_bag(bag)
    assert [(t, s, r) for t, _, s, r in read_raw(bag)] == messages[:kept]


def test_a_corrupted_summary_is_named_and_reindex_rebuilds_it(tmp_path):
    bag = tmp_path / 'bag'
    _bag(bag, 400)
    mcap = bag / 'bag.mcap'
    data = bytearray(mcap.read_bytes())
    footer = next(r for r in StreamReader(str(mcap)).records if isinstance(r, Footer))
    data[footer.summary_start + 300] ^= 0x01
    mcap.write_bytes(bytes(data))
    with pytest.raises(BagError, match='summary section fails its CRC') as err:
        check_bag(bag)
    assert err.value.offset == footer.summary_start and err.value.path == mcap
    report = reindex(bag)
    assert report.finished and not report.dropped and report.messages == 400
    assert check_bag(bag) == [mcap]


def test_reindex_refuses_a_bag_whose_writer_is_still_running(tmp_path):
    w = BagWriter(tmp_path / 'live', {'/clock': TOPICS['/clock']})
    w.write('/clock', 5, cdr.clock(5))
    w.flush()
    with pytest.raises(BagError, match='live.mcap: is being written by a running process'):
        reindex(tmp_path / 'live')
    w.close()
    assert reindex(tmp_path / 'live').messages == 1


def test_reindex_of_a_finished_bag_rewrites_the_same_bytes_even_without_metadata(tmp_path):
    bag = tmp_path / 'bag'
    _bag(bag, 400)
    before = {p.name: p.read_bytes() for p in bag.iterdir()}
    report = reindex(bag)
    assert report.finished and not report.dropped and report.messages == 400
    assert {p.name: p.read_bytes() for p in bag.iterdir()} == before
    (bag / 'metadata.yaml').unlink()
    with pytest.raises(BagError, match='metadata.yaml: missing; run .fsw-cell reindex'):
        check_bag(bag)
    reindex(bag)  # the type hashes come from the schemas now
    assert {p.name: p.read_bytes() for p in bag.iterdir()} == before


def test_a_bag_without_messages_has_duration_zero(tmp_path):
    bag = tmp_path / 'empty'
    BagWriter(bag, {'/clock': TOPICS['/clock']}).close()
    r = _cli('info', str(bag))
    assert r.returncode == 0, r.stderr
    assert 'Duration:          0.000s' in r.stdout and 'Messages:          0' in r.stdout
    assert 'Start:             0.000000000' in r.stdout


def test_a_corrupt_metadata_yaml_gives_one_line_from_info_report_and_play(tmp_path, capsys):
    bag = tmp_path / 'bag'
    _bag(bag, 40)
    meta = bag / 'metadata.yaml'
    text = meta.read_text()
    meta.write_text(text[:300] + '\n  topics: [\n')
    r = _cli('report', str(bag))
    assert r.returncode == 2 and r.stderr.count('\n') == 1, r.stderr
    assert f'{meta}: is not valid YAML' in r.stderr and f'fsw-cell reindex {bag}' in r.stderr
    for command in ('info', 'play'):
        rc, _, err = _main(capsys, command, str(bag))
        assert rc == 2 and err.count('\n') == 1, (command, err)
        assert f'{meta}: is not valid YAML' in err and f'fsw-cell reindex {bag}' in err
    meta.write_text(re.sub(r'(?m)^  message_count: 40$', '  message_count: 41', text))
    with pytest.raises(BagError, match='says 41 messages, the MCAP files hold 40'):
        check_bag(bag)
    shutil.rmtree(bag)
