"""BagWriter: rosbags' records, CRCs an independent reader agrees with, a bag on disk that is
complete up to its last closed chunk at any moment, bulk writing equal to write(), and a
rosbags without the API the writer uses refused in one line."""

from __future__ import annotations

import importlib.metadata
import os
from pathlib import Path
import random
import shutil
import struct
import subprocess
import sys
import time
import zlib

from mcap.reader import make_reader
from mcap.records import Chunk, ChunkIndex, DataEnd, Footer, MessageIndex, MetadataIndex
from mcap.records import Statistics, SummaryOffset
from mcap.stream_reader import CRCValidationError, StreamReader
import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin, Writer
import yaml

from launch_scripts.bags.catalogue import qos_of, TOPICS, TYPESTORE
from launch_scripts.bags.reader import read_raw
from launch_scripts.bags.reindex import reindex
from launch_scripts.bags.writer import BagWriter, ChunkPolicy, interleave
from launch_scripts.common import cdr
from launch_scripts.common.errors import UnsupportedLibrary

ROOT = Path(__file__).resolve().parents[1]

UNBOUNDED = ChunkPolicy(period=0.0, span=0.0)  # rosbags' chunking: 1 MiB only


def _messages(n=6000, seed=3):
    rng = random.Random(seed)
    topics = list(TOPICS)
    messages = []
    ts = 10**9
    for _ in range(n):
        # Mostly increasing stamps with some out-of-order ones (start/end bookkeeping).
        ts += rng.choice([0, 1, 4_000_000, 12_000_000])
        stamp = ts - rng.choice([0, 0, 0, 8_000_000])
        raw = rng.randbytes(rng.choice([5, 12, 100, 333, 2000]))
        messages.append((rng.choice(topics), stamp, raw))
    return messages


def _write(folder, messages, **kw):
    folder.parent.mkdir(parents=True, exist_ok=True)
    w = BagWriter(folder, TOPICS, **kw)
    for topic, ts, raw in messages:
        w.write(topic, ts, raw)
    w.close()
    return w


def _rosbags(folder, messages):
    """The same messages through rosbags' own writer (its public API): the reference layout,
    with the distro of the bag's types in metadata.yaml (rosbags writes its own name)."""
    folder.parent.mkdir(parents=True, exist_ok=True)
    with Writer(folder, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conns = {t: w.add_connection(t, msgtype, typestore=TYPESTORE,
                                     offered_qos_profiles=[qos_of(kind)])
                 for t, (msgtype, kind) in TOPICS.items()}
        for topic, ts, raw in messages:
            w.write(conns[topic], ts, raw)
    meta = folder / 'metadata.yaml'
    meta.write_text(meta.read_text().replace('ros_distro: rosbags', 'ros_distro: jazzy'))


def _records(mcap, **kw):
    """(offset, record) of every record of an MCAP file, read by the mcap package."""
    out = []
    with open(mcap, 'rb') as f:
        at = 8
        for record in StreamReader(f, **kw).records:
            out.append((at, record))
            at = f.tell()
    return out


def test_chunked_alike_the_file_is_rosbags_byte_for_byte_apart_from_the_crc_fields(tmp_path):
    messages = _messages()
    assert sum(len(m[2]) for m in messages) > 2.5 * 2**20  # several 1 MiB chunks
    ours = _write(tmp_path / 'a' / 'bag', messages, chunking=UNBOUNDED)
    _rosbags(tmp_path / 'b' / 'bag', messages)
    data = bytearray((tmp_path / 'a' / 'bag' / 'bag.mcap').read_bytes())
    crcs = 0
    for at, record in _records(tmp_path / 'a' / 'bag' / 'bag.mcap', emit_chunks=True):
        field = {Chunk: 9 + 24, DataEnd: 9, Footer: 9 + 16}.get(type(record))
        if field is not None:
            assert data[at + field:at + field + 4] != b'\0\0\0\0'
            data[at + field:at + field + 4] = b'\0\0\0\0'  # rosbags writes no CRCs
            crcs += 1
    assert crcs == ours.chunk_count + 2 and ours.chunk_count >= 3
    assert bytes(data) == (tmp_path / 'b' / 'bag' / 'bag.mcap').read_bytes()
    assert (tmp_path / 'a' / 'bag' / 'metadata.yaml').read_bytes() == \
        (tmp_path / 'b' / 'bag' / 'metadata.yaml').read_bytes()


def test_default_chunking_changes_only_the_chunking_record_by_record(tmp_path):
    messages = _messages()
    ours = _write(tmp_path / 'a' / 'bag', messages)
    _rosbags(tmp_path / 'b' / 'bag', messages)
    chunking = (MessageIndex, ChunkIndex, SummaryOffset, Footer, DataEnd)

    def content(folder):
        out = []
        for _, r in _records(folder / 'bag' / 'bag.mcap'):
            if isinstance(r, MetadataIndex):
                out.append(('metadata index', r.length, r.name))
            elif isinstance(r, Statistics):
                out.append(('statistics', r.message_count, r.schema_count, r.channel_count,
                            r.message_start_time, r.message_end_time,
                            r.channel_message_counts))
            elif not isinstance(r, chunking):
                out.append(r)
        return out
    a, b = content(tmp_path / 'a'), content(tmp_path / 'b')
    # Header, Schema and Channel records (again in the summary), Metadata, its index,
    # Statistics.
    types = {msgtype for msgtype, _ in TOPICS.values()}
    assert len(a) == len(messages) + 2 * (len(types) + len(TOPICS)) + 4
    assert a == b
    assert ours.chunk_count > 100
    assert (tmp_path / 'a' / 'bag' / 'metadata.yaml').read_bytes() == \
        (tmp_path / 'b' / 'bag' / 'metadata.yaml').read_bytes()
    got = sorted((t, s, r) for t, _, s, r in read_raw(tmp_path / 'a' / 'bag'))
    assert got == sorted(messages)


def test_every_crc_is_what_an_independent_reader_computes_and_a_flipped_bit_fails(tmp_path):
    _write(tmp_path / 'bag', _messages(2000))
    mcap = tmp_path / 'bag' / 'bag.mcap'
    data = mcap.read_bytes()
    records = _records(mcap, emit_chunks=True)
    chunks = [(at, r) for at, r in records if isinstance(r, Chunk)]
    assert len(chunks) > 20
    for _, c in chunks:
        assert c.compression == '' and c.uncompressed_crc == zlib.crc32(c.data) != 0
    (end_at, data_end), = [(at, r) for at, r in records if isinstance(r, DataEnd)]
    assert data_end.data_section_crc == zlib.crc32(data[:end_at]) != 0
    footer = records[-1][1]
    assert isinstance(footer, Footer)
    # Summary CRC: from the summary start through the footer's summary_offset_start field.
    assert footer.summary_crc == zlib.crc32(data[footer.summary_start:-8 - 4]) != 0
    assert sum(1 for _ in StreamReader(str(mcap), validate_crcs=True).records) > 2000
    with open(mcap, 'rb') as f:
        assert make_reader(f).get_summary().statistics.message_count == 2000
    at = chunks[5][0] + 9 + 40 + 100
    mcap.write_bytes(data[:at] + bytes([data[at] ^ 1]) + data[at + 1:])
    with pytest.raises(CRCValidationError):
        for _ in StreamReader(str(mcap), validate_crcs=True).records:
            pass


def test_at_any_moment_the_bag_on_disk_holds_every_message_up_to_its_last_chunk(tmp_path):
    messages = _messages(2000, seed=5)
    w = BagWriter(tmp_path / 'bag', TOPICS, chunking=ChunkPolicy(period=0.0, span=0.02))
    meta = yaml.safe_load((tmp_path / 'bag' / 'metadata.yaml').read_text())
    assert meta['rosbag2_bagfile_information']['message_count'] == 0  # written at open
    rng = random.Random(1)
    closed_at = 0  # messages written when the last chunk was closed
    snapshots = 0
    for i, m in enumerate(messages, 1):
        before = w.chunk_count
        w.write(*m)
        if w.chunk_count != before:
            closed_at = i
        if rng.random() < 0.003:  # "killed" here: take the files as they are on disk
            snapshots += 1
            copy = tmp_path / f'copy{snapshots}'
            shutil.copytree(tmp_path / 'bag', copy)
            (copy / 'bag.mcap').rename(copy / f'copy{snapshots}.mcap')
            info = yaml.safe_load((copy / 'metadata.yaml').read_text())[
                'rosbag2_bagfile_information']
            assert info['message_count'] == closed_at
            counts = {t['topic_metadata']['name']: t['message_count']
                      for t in info['topics_with_message_count']}
            live = (copy / 'metadata.yaml').read_text()
            live = live.replace('bag.mcap', f'copy{snapshots}.mcap')
            report = reindex(copy)
            assert not report.finished and not report.dropped
            assert (copy / 'metadata.yaml').read_text() == live  # the same text, rebuilt
            assert report.messages == closed_at and report.topics == counts
            got = sorted((t, s, r) for t, _, s, r in read_raw(copy))
            assert got == sorted(messages[:closed_at])
    w.close()
    assert snapshots >= 4 and w.chunk_count > 50


def test_poll_closes_the_open_chunk_once_its_wall_time_bound_has_passed(tmp_path):
    # A bound long enough that the write itself does not reach it (a write after the bound
    # closes the chunk at once: with 1 ms, a fresh-clone CI run under load saw the write close
    # it, and then poll had nothing left to close).
    w = BagWriter(tmp_path / 'bag', TOPICS, chunking=ChunkPolicy(period=0.2, span=0.0))
    assert not w.poll()  # nothing to close
    w.write('/clock', 1, cdr.clock(1))
    assert w.chunk_count == 0   # within the bound: kept open
    time.sleep(0.25)  # let the bound pass
    assert w.poll() and w.chunk_count == 1
    info = yaml.safe_load((tmp_path / 'bag' / 'metadata.yaml').read_text())
    assert info['rosbag2_bagfile_information']['message_count'] == 1
    w.write('/clock', 2, cdr.clock(2))
    w.flush()
    assert w.chunk_count == 2
    w.close()
    assert [ts for _, _, ts, _ in read_raw(tmp_path / 'bag')] == [1, 2]


def _batches(messages, rng, sizes):
    """Consecutive slices of ``messages`` of sizes drawn from ``sizes`` (lazily: the caller may
    draw from ``rng`` between two slices)."""
    i = 0
    while i < len(messages):
        j = min(len(messages), i + rng.choice(sizes))
        yield messages[i:j]
        i = j


def _same_files(a, b):
    for name in ('bag.mcap', 'metadata.yaml'):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name


@pytest.mark.parametrize('ordered', [False, True])
def test_write_records_gives_the_file_of_the_same_write_calls(tmp_path, ordered):
    messages = _messages(5000, seed=7)
    if ordered:  # non-decreasing stamps take another path through write_records
        messages = [(t, s, r) for (t, _, r), s in zip(messages, sorted(m[1] for m in messages))]
    policy = ChunkPolicy(period=0.0, size=65536, span=0.03, span_min_size=2000)
    _write(tmp_path / 'a' / 'bag', messages, chunking=policy)
    (tmp_path / 'b').mkdir()
    w = BagWriter(tmp_path / 'b' / 'bag', TOPICS, chunking=policy)
    for batch in _batches(messages, random.Random(2), [1, 2, 17, 300, 1500]):
        offsets = np.cumsum([0] + [len(r) for _, _, r in batch])
        w.write_records([t for t, _, _ in batch], np.array([s for _, s, _ in batch]),
                        b''.join(r for _, _, r in batch), offsets)
    w.close()
    assert w.chunk_count > 50
    _same_files(tmp_path / 'a' / 'bag', tmp_path / 'b' / 'bag')


def test_write_gathered_gives_the_file_of_the_same_write_calls(tmp_path):
    # Payloads anywhere in the buffer (shuffled, some empty): the records are assembled by the
    # compiled kernel (launch_scripts.bags.records_kernel); write() packs each head with struct.
    messages = _messages(4000, seed=11)
    messages[5:8] = [(t, s, b'') for t, s, _ in messages[5:8]]
    policy = ChunkPolicy(period=0.0, size=65536, span=0.03, span_min_size=2000)
    _write(tmp_path / 'a' / 'bag', messages, chunking=policy)
    (tmp_path / 'b').mkdir()
    w = BagWriter(tmp_path / 'b' / 'bag', TOPICS, chunking=policy)
    rng = random.Random(5)
    for batch in _batches(messages, rng, [1, 3, 400, 1200]):
        place = list(range(len(batch)))
        rng.shuffle(place)
        lo = np.zeros(len(batch), dtype=np.int64)
        hi = np.zeros(len(batch), dtype=np.int64)
        pos = 7   # bytes before the first payload belong to no message
        for k in place:
            lo[k], hi[k] = pos, pos + len(batch[k][2])
            pos = int(hi[k])
        buf = bytearray(rng.randbytes(pos + 5))
        for k, (_, _, raw) in enumerate(batch):
            buf[lo[k]:hi[k]] = raw
        names = sorted({t for t, _, _ in batch})
        which = np.array([names.index(t) for t, _, _ in batch])
        w.write_gathered(names, which, np.array([s for _, s, _ in batch]), bytes(buf), lo, hi)
    w.close()
    assert w.chunk_count > 40
    _same_files(tmp_path / 'a' / 'bag', tmp_path / 'b' / 'bag')


def test_records_kernel_gives_the_same_bytes_with_and_without_numba_jit():
    from conftest import digest_with_and_without_jit

    script = '''
import hashlib
import numpy as np
from launch_scripts.bags.records_kernel import HEAD_SIZE, message_records
rng = np.random.default_rng(1)
n = 3000
sizes = rng.integers(0, 300, n)
src = rng.integers(0, 256, int(sizes.sum()) + 10, dtype=np.uint8)
lo = rng.permutation(np.cumsum(sizes) - sizes)[:n]
hi = lo + sizes[:n]
lo, hi = lo.astype(np.int64), np.minimum(hi, src.size).astype(np.int64)
starts = np.zeros(n + 1, dtype=np.int64)
np.cumsum(hi - lo + HEAD_SIZE, out=starts[1:])
out = np.empty(int(starts[-1]), dtype=np.uint8)
stamps = rng.integers(0, 2**63 - 1, n, dtype=np.int64)
message_records(rng.integers(0, 2**16, n, dtype=np.uint16), stamps, src, lo, hi, starts, out)
print(hashlib.sha256(out.tobytes()).hexdigest())
'''
    jit, plain = digest_with_and_without_jit(script)
    assert len(jit) == 64 and jit == plain


def test_interleaved_batches_give_the_file_of_per_message_encoding(tmp_path):
    rng = np.random.default_rng(4)
    (tmp_path / 'a').mkdir()
    (tmp_path / 'b').mkdir()
    k = 2500
    stamps = np.arange(k, dtype=np.int64) * 4_000_000 + 123
    q, v, e = rng.standard_normal((3, k, 6))
    F, x = rng.standard_normal((k, 6)), rng.standard_normal(k)
    js = cdr.JointStates('', ['a1', 'a2', 'a3', 'a4', 'a5', 'a6'])
    topics = {t: TOPICS[t] for t in ('/clock', '/joint_states', '/fsw/wrench', '/fsw/phase',
                                     '/fsw/plunge_depth')}
    a = BagWriter(tmp_path / 'a' / 'bag', topics, chunking=ChunkPolicy(period=0.0))
    for i in range(k):
        s = int(stamps[i])
        a.write('/clock', s, cdr.clock(s))
        a.write('/joint_states', s, js.pack(s, q[i], v[i], e[i]))
        a.write('/fsw/wrench', s, cdr.wrench_stamped(s, 'tool', F[i]))
        a.write('/fsw/plunge_depth', s, cdr.float64(x[i]))
        if i == 1000:
            a.write('/fsw/phase', s, cdr.string('weld'))
    a.close()
    b = BagWriter(tmp_path / 'b' / 'bag', topics, chunking=ChunkPolicy(period=0.0))
    parts = [('/clock', stamps, *cdr.clock_many(stamps)),
             ('/joint_states', stamps, *js.pack_many(stamps, q, v, e)),
             ('/fsw/wrench', stamps, *cdr.wrench_stamped_many(stamps, 'tool', F)),
             ('/fsw/plunge_depth', stamps, *cdr.float64_many(x))]
    for lo, hi in ((0, 1001), (1001, k)):  # the event between exchanges 1000 and 1001
        b.write_records(*interleave([(t, s[lo:hi], buf[off[lo]:off[hi]], off[lo:hi + 1] - off[lo])
                                     for t, s, buf, off in parts]))
        if lo == 0:
            b.write('/fsw/phase', int(stamps[1000]), cdr.string('weld'))
    b.close()
    assert a.chunk_count > 100 and b.counts == a.counts
    _same_files(tmp_path / 'a' / 'bag', tmp_path / 'b' / 'bag')


def test_bad_chunking_and_bad_batches_are_refused_naming_the_argument(tmp_path):
    with pytest.raises(ValueError, match="parameter 'period' = -1.0 is out of range"):
        BagWriter(tmp_path / 'x', TOPICS, chunking=ChunkPolicy(period=-1.0))
    w = BagWriter(tmp_path / 'bag', {'/clock': TOPICS['/clock']})
    with pytest.raises(ValueError, match="topic '/nope' is not in this bag"):
        w.write_records('/nope', np.array([1]), b'12345678', np.array([0, 8]))
    with pytest.raises(ValueError, match='offsets must be 2 non-decreasing offsets into the 8'):
        w.write_records('/clock', np.array([1]), b'12345678', np.array([0, 9]))
    with pytest.raises(ValueError, match='stamps_ns must lie in'):
        w.write_records('/clock', np.array([-1]), b'12345678', np.array([0, 8]))
    with pytest.raises(ValueError, match='2 topics for 1 messages'):
        w.write_records(['/clock'] * 2, np.array([1]), b'12345678', np.array([0, 8]))
    one, zero = np.array([1]), np.array([0])
    with pytest.raises(ValueError, match=r'payload bounds 0 <= lo <= hi <= 8 \(the bytes of buf'):
        w.write_gathered(['/clock'], zero, one, b'12345678', np.array([4]), np.array([9]))
    with pytest.raises(ValueError, match='1 messages need 1 topic indexes into the 1 topics, 1 '
                       'stamps >= 0'):
        w.write_gathered(['/clock'], zero, np.array([-1]), b'12345678', zero, np.array([8]))
    with pytest.raises(ValueError, match='1 messages need 1 topic indexes into the 1 topics'):
        w.write_gathered(['/clock'], one, one, b'12345678', zero, np.array([8]))
    with pytest.raises(ValueError, match='2 messages need 2 topic indexes'):
        w.write_gathered(['/clock'], np.array([0, 0]), one, b'12345678', zero, np.array([8]))
    with pytest.raises(ValueError, match="topic '/nope' is not in this bag"):
        w.write_gathered(['/nope'], zero, one, b'12345678', zero, np.array([8]))
    w.close()
    assert w.counts == {'/clock': 0}


def test_a_buffer_that_is_not_bytes_is_written_as_its_bytes_and_closed_bags_refuse(tmp_path):
    raw = np.arange(3, dtype=np.uint32)          # 3 elements, 12 bytes
    w = BagWriter(tmp_path / 'bag', {'/clock': TOPICS['/clock']})
    w.write('/clock', 1, raw)                   # a buffer whose len() is not its size
    w.write('/clock', 2, bytearray(raw.tobytes()))
    w.close()
    assert [r for _, _, _, r in read_raw(tmp_path / 'bag')] == [raw.tobytes()] * 2
    with pytest.raises(RuntimeError, match='bag: write to /clock after the bag was closed'):
        w.write('/clock', 3, b'1234')
    assert struct.unpack('<II', raw.tobytes()[:8]) == (0, 1)


def test_a_rosbags_without_the_typestore_api_is_refused_in_one_line_creating_nothing(
        tmp_path, monkeypatch):
    version = importlib.metadata.version('rosbags')
    store = type(TYPESTORE)
    monkeypatch.delattr(store, 'hash_rihs01')
    with pytest.raises(UnsupportedLibrary) as err:
        BagWriter(tmp_path / 'bag', TOPICS)
    assert str(err.value) == (f'rosbags {version} lacks Typestore.hash_rihs01, which the bag '
                              'writer uses; install the rosbags of requirements.lock')
    monkeypatch.setattr(store, 'generate_msgdef', lambda self, typename: ('', ''))
    with pytest.raises(UnsupportedLibrary, match=r'lacks Typestore\.generate_msgdef\(ros_version='
                       r'\), Typestore\.hash_rihs01, which'):
        BagWriter(tmp_path / 'bag', TOPICS)
    assert not (tmp_path / 'bag').exists()


def test_the_file_does_not_depend_on_the_version_rosbags_says_it_is(tmp_path, monkeypatch):
    messages = _messages(500, seed=13)
    _write(tmp_path / 'a' / 'bag', messages)
    monkeypatch.setattr(importlib.metadata, 'version',
                        lambda name: '0.99.0' if name == 'rosbags' else '0')
    _write(tmp_path / 'b' / 'bag', messages)
    _same_files(tmp_path / 'a' / 'bag', tmp_path / 'b' / 'bag')
    assert sum(1 for _ in StreamReader(str(tmp_path / 'b' / 'bag' / 'bag.mcap'),
                                       validate_crcs=True).records) > 500


@pytest.mark.slow
def test_fsw_cell_names_the_rosbags_version_and_what_it_lacks_in_one_line(tmp_path):
    # The installed rosbags without the typestore method, before anything imports the bags.
    script = ('import sys; import rosbags.typesys.store as s; del s.Typestore.hash_rihs01; '
              'from launch_scripts.app.cli import main; sys.exit(main(sys.argv[1:]))')
    r = subprocess.run([sys.executable, '-c', script, 'run', 'short_weld', '--mode', 'direct',
                        '--duration', '0.2', '--no-report', '-q', '--out', str(tmp_path / 'run')],
                       capture_output=True, text=True, timeout=120,
                       env=dict(os.environ, PYTHONPATH=str(ROOT)))
    version = importlib.metadata.version('rosbags')
    assert r.returncode == 2 and r.stderr.splitlines() == [
        f'fsw-cell run: error: rosbags {version} lacks Typestore.hash_rihs01, which the bag '
        'writer uses; install the rosbags of requirements.lock'], r.stderr
    assert not (tmp_path / 'run' / 'bag').exists()
