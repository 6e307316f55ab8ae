"""BagWriter's direct MCAP append writes the same bag, byte for byte, as rosbags' Writer.write."""

from __future__ import annotations

import random

from launch_scripts.bags.catalogue import TOPICS
from launch_scripts.bags.reader import read_raw
from launch_scripts.bags.writer import BagWriter


def _write(folder, messages, *, fast):
    w = BagWriter(folder, TOPICS, fast=fast)
    assert w._fast is fast
    for topic, ts, raw in messages:
        w.write(topic, ts, raw)
    w.close()
    return w.counts


def test_fast_append_gives_the_bytes_of_rosbags_writer_across_chunks(tmp_path):
    rng = random.Random(3)
    topics = list(TOPICS)
    messages = []
    ts = 10**9
    for _ in range(6000):
        # Mostly increasing stamps with some out-of-order ones (start/end bookkeeping).
        ts += rng.choice([0, 1, 4_000_000, 12_000_000])
        stamp = ts - rng.choice([0, 0, 0, 8_000_000])
        raw = rng.randbytes(rng.choice([5, 12, 100, 333, 2000]))
        messages.append((rng.choice(topics), stamp, raw))
    assert sum(len(m[2]) for m in messages) > 2.5 * 2**20  # several 1 MiB chunks
    (tmp_path / 'a').mkdir()
    (tmp_path / 'b').mkdir()
    counts_fast = _write(tmp_path / 'a' / 'bag', messages, fast=True)
    counts_plain = _write(tmp_path / 'b' / 'bag', messages, fast=False)
    assert counts_fast == counts_plain
    for name in ('bag.mcap', 'metadata.yaml'):
        assert (tmp_path / 'a' / 'bag' / name).read_bytes() == \
            (tmp_path / 'b' / 'bag' / name).read_bytes(), name
    got = sorted((t, s, r) for t, _, s, r in read_raw(tmp_path / 'a' / 'bag'))
    assert got == sorted(messages)


def test_a_buffer_that_is_not_bytes_is_written_as_its_bytes_and_closed_bags_refuse(tmp_path):
    import numpy as np
    import pytest
    raw = np.arange(3, dtype=np.uint32)          # 3 elements, 12 bytes
    w = BagWriter(tmp_path / 'bag', {'/clock': TOPICS['/clock']})
    assert w._fast
    w.write('/clock', 1, raw)                   # a buffer whose len() is not its size
    w.write('/clock', 2, bytearray(raw.tobytes()))
    w.close()
    assert [r for _, _, _, r in read_raw(tmp_path / 'bag')] == [raw.tobytes()] * 2
    with pytest.raises(RuntimeError, match='bag: write to /clock after the bag was closed'):
        w.write('/clock', 3, b'1234')
