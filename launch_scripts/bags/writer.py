"""Write raw CDR messages into a rosbag2 MCAP bag (metadata.yaml version 9, MCAP storage).

Writing goes through ``rosbags`` (RIHS01 type hashes, offered QoS). Messages are stored as the
CDR bytes published, never re-serialised (rclpy's serialiser leaves padding uninitialised).
This module does not import rclpy.
"""

from __future__ import annotations

import collections
import importlib.metadata
import io
import itertools
from pathlib import Path
import struct
from typing import Any

from rosbags.rosbag2 import StoragePlugin, Writer

from launch_scripts.bags.catalogue import qos_of, TYPESTORE


# MCAP Message record: opcode 0x05, record length, then channel id, sequence, log time and
# publish time (ns), followed by the data; rosbags closes a chunk once it exceeds 1 MiB.
_MCAP_MESSAGE = struct.Struct('<BQHIQQ')
_MCAP_CHUNK_SIZE = 2**20


FAST_MCAP_ROSBAGS = '0.11.9'


def _fast_mcap_ok(writer: Writer) -> bool:
    """Whether ``writer`` is the uncompressed rosbags MCAP writer ``BagWriter._append`` mirrors."""
    from rosbags.rosbag2.enums import CompressionMode
    from rosbags.rosbag2.storage_mcap import McapWriter
    st = writer.storage
    chunk = getattr(st, 'chunk', None)
    needs = ((chunk, ('bio', 'msgs', 'message_start_time', 'message_end_time')),
             (st, ('channel_stats', 'message_start_time', 'message_end_time', 'chunks', 'bio')),
             (writer, ('counts', 'min_timestamp', 'max_timestamp')))
    try:
        version = importlib.metadata.version('rosbags')
    except importlib.metadata.PackageNotFoundError:
        return False
    # The record layout below is read off rosbags 0.11.9 (requirements.lock); another version
    # takes rosbags' own Writer.write.
    return (version == FAST_MCAP_ROSBAGS and type(st) is McapWriter
            and writer.compression_mode == CompressionMode.NONE
            and getattr(st, 'compression', None) == ''
            and all(hasattr(obj, a) for obj, names in needs for a in names))


def _close_chunk(st: Any) -> None:
    """``McapWriter.close_chunk`` of rosbags (uncompressed) with the message index packed in one
    ``struct`` call per channel instead of two helper calls per message (same bytes)."""
    from rosbags.rosbag2.storage_mcap import PendingChunk
    chunk = st.chunk
    data = chunk.bio.getvalue()
    head = struct.pack('<QQQII', chunk.message_start_time, chunk.message_end_time, len(data), 0,
                       0)  # uncompressed size, crc 0, compression '' (empty string)
    rec = b''.join((head, struct.pack('<Q', len(data)), data))
    bio = st.bio
    chunk_start = bio.tell()
    bio.write(struct.pack('<BQ', 0x06, len(rec)))
    bio.write(rec)
    chunk_end = bio.tell()
    offsets: list[tuple[int, int]] = []
    for cid, msgs in chunk.msgs.items():
        offsets.append((cid, bio.tell()))
        n = len(msgs)
        bio.write(struct.pack(f'<BQHI{2 * n}Q', 0x07, 6 + 16 * n, cid, 16 * n,
                              *itertools.chain.from_iterable(msgs)))
    index = io.BytesIO()
    index.write(struct.pack('<QQQQI', chunk.message_start_time, chunk.message_end_time,
                            chunk_start, chunk_end - chunk_start, len(offsets) * 10))
    for cid, offset in offsets:
        index.write(struct.pack('<HQ', cid, offset))
    index.write(struct.pack('<QIQQ', bio.tell() - chunk_end, 0, len(data), len(data)))
    st.chunks.append(index)
    st.chunk = PendingChunk(2**63 - 1, 0, io.BytesIO(), collections.defaultdict(list))


class BagWriter:
    """Write raw CDR messages into a new rosbag2 MCAP bag.

    Parameters
    ----------
    path : Path
        Bag folder; must not exist yet.
    topics : mapping
        Topic -> (type, QoS kind), a subset of :data:`TOPICS` or any Jazzy type.
    fast : bool
        Append the MCAP message records directly (the bytes rosbags' writer gives, at a fifth
        of its cost per message) when the writer is the uncompressed rosbags MCAP writer this
        mirrors; False: always through ``rosbags.rosbag2.Writer.write``.
    """

    def __init__(self, path: Path, topics: dict[str, tuple[str, str]], *,
                 fast: bool = True) -> None:
        self.path = Path(path)
        self._writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        self._writer.open()
        self._conns = {}
        self._ids: dict[str, int] = {}
        self.counts: dict[str, int] = {}
        for topic, (msgtype, kind) in topics.items():
            self._conns[topic] = self._writer.add_connection(
                topic, msgtype, typestore=TYPESTORE, offered_qos_profiles=[qos_of(kind)])
            self._ids[topic] = self._conns[topic].id
            self.counts[topic] = 0
        self._fast = fast and _fast_mcap_ok(self._writer)
        self.closed = False

    def write(self, topic: str, timestamp_ns: int, raw: bytes) -> None:
        """Append one message (its CDR bytes) received at ``timestamp_ns``."""
        if self.closed:
            raise RuntimeError(f'{self.path}: write to {topic} after the bag was closed')
        if self._fast:
            self._append(self._ids[topic], int(timestamp_ns),
                         raw if type(raw) is bytes else bytes(raw))
        else:
            self._writer.write(self._conns[topic], int(timestamp_ns), bytes(raw))
        self.counts[topic] += 1

    def _append(self, cid: int, ts: int, raw: bytes) -> None:
        """``Writer.write`` + ``McapWriter.write`` of rosbags (uncompressed MCAP) in one call.

        The same bookkeeping and the same Message record bytes (test_bag_writer.py compares the
        files), without the per-message BytesIO and the five helper calls: ~2 µs instead of
        ~9 µs a message.
        """
        w = self._writer
        st: Any = w.storage
        chunk = st.chunk
        if ts < st.message_start_time:
            st.message_start_time = ts
        if ts > st.message_end_time:
            st.message_end_time = ts
        st.channel_stats[cid] += 1
        if ts < chunk.message_start_time:
            chunk.message_start_time = ts
        if ts > chunk.message_end_time:
            chunk.message_end_time = ts
        bio = chunk.bio
        chunk.msgs[cid].append((ts, bio.tell()))
        bio.write(_MCAP_MESSAGE.pack(0x05, 22 + len(raw), cid, 0, ts, ts))
        bio.write(raw)
        if bio.tell() > _MCAP_CHUNK_SIZE:
            _close_chunk(st)
        w.counts[cid] += 1
        if ts < w.min_timestamp:
            w.min_timestamp = ts
        if ts > w.max_timestamp:
            w.max_timestamp = ts

    def close(self) -> None:
        """Finish the MCAP file (summary, index) and write metadata.yaml. Idempotent."""
        if self.closed:
            return
        self.closed = True
        if self._fast and self._writer.storage is not None and \
                self._writer.storage.chunk.bio.tell():  # type: ignore[attr-defined]
            _close_chunk(self._writer.storage)
        self._writer.close()
        meta = self.path / 'metadata.yaml'
        # rosbags writes its own name as the distro; the bag's messages are Jazzy's.
        meta.write_text(meta.read_text().replace('ros_distro: rosbags', 'ros_distro: jazzy'))
