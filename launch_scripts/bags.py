"""rosbag2 MCAP bags: the topic catalogue, a raw-CDR writer, checked readers, ``info``.

Writing goes through ``rosbags`` (metadata.yaml version 9, MCAP storage, RIHS01 type hashes,
offered QoS). Messages are stored as the CDR bytes received from a raw subscription, never
re-serialised (ROS_NOTES.md: rclpy's serialiser leaves padding uninitialised). Reading checks
the MCAP stream record by record first, so a truncated or corrupt bag gives a :class:`BagError`
naming the file and the byte offset instead of a traceback from deep inside a reader.

This module does not import rclpy.
"""

from __future__ import annotations

import collections
from dataclasses import dataclass
import importlib.metadata
import io
import itertools
from pathlib import Path
import struct
from typing import Any, Iterator, Sequence

from rosbags.highlevel import AnyReader
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability
from rosbags.interfaces import QosTime
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import get_typestore, Stores

from launch_scripts.errors import BagError
from launch_scripts.paramspec import param

# DESIGN.md §3 and CONTRIBUTING.md: topic -> (type, QoS kind). The recorder records these by
# default; the player and the tests use the same table.
TOPICS: dict[str, tuple[str, str]] = {
    '/clock': ('rosgraph_msgs/msg/Clock', 'sensor'),  # robot_plant offers it reliable
    '/joint_command': ('sensor_msgs/msg/JointState', 'sensor'),
    '/joint_states': ('sensor_msgs/msg/JointState', 'sensor'),
    '/motor_states': ('sensor_msgs/msg/JointState', 'sensor'),
    '/tcp_pose': ('geometry_msgs/msg/PoseStamped', 'sensor'),
    '/tcp_twist': ('geometry_msgs/msg/TwistStamped', 'sensor'),
    '/tcp_pose_nominal': ('geometry_msgs/msg/PoseStamped', 'sensor'),
    '/tcp_pose_programmed': ('geometry_msgs/msg/PoseStamped', 'sensor'),
    '/fsw/wrench': ('geometry_msgs/msg/WrenchStamped', 'sensor'),
    '/fsw/contact_jacobian': ('std_msgs/msg/Float64MultiArray', 'sensor'),
    '/fsw/plunge_depth': ('std_msgs/msg/Float64', 'sensor'),
    '/fsw/plunge_depth_nominal': ('std_msgs/msg/Float64', 'sensor'),
    '/fsw/plunge_depth_compensated': ('std_msgs/msg/Float64', 'sensor'),
    '/fsw/phase': ('std_msgs/msg/String', 'event'),
    '/fsw/fault': ('std_msgs/msg/String', 'event'),
    '/fsw/tool_temperature': ('sensor_msgs/msg/Temperature', 'sensor'),
    '/fsw/spindle_speed': ('std_msgs/msg/Float64', 'event'),
    '/fsw/force_control_enable': ('std_msgs/msg/Bool', 'event'),
    '/ft_sensor/wrench': ('geometry_msgs/msg/WrenchStamped', 'sensor'),
    '/fsw/force_reference': ('std_msgs/msg/Float64', 'event'),
    '/rsi/correction': ('geometry_msgs/msg/Vector3Stamped', 'sensor'),
    '/force_controller/state': ('std_msgs/msg/String', 'sensor'),
}

# Types whose CDR payload starts with a std_msgs/Header or a builtin Time (sec, nanosec).
STAMPED_TYPES = frozenset({
    'rosgraph_msgs/msg/Clock', 'sensor_msgs/msg/JointState', 'geometry_msgs/msg/PoseStamped',
    'geometry_msgs/msg/TwistStamped', 'geometry_msgs/msg/WrenchStamped',
    'geometry_msgs/msg/Vector3Stamped', 'sensor_msgs/msg/Temperature',
})

_ZERO = QosTime(sec=0, nsec=0)
_INFINITE = QosTime(sec=2147483647, nsec=4294967295)


def qos_of(kind: str) -> Qos:
    """rosbags Qos equal to ``launch_scripts.qos`` of that kind (offered QoS in metadata)."""
    reliable = QosReliability.BEST_EFFORT if kind == 'clock' else QosReliability.RELIABLE
    durable = QosDurability.TRANSIENT_LOCAL if kind == 'event' else QosDurability.VOLATILE
    depth = 100 if kind == 'sensor' else 1
    return Qos(history=QosHistory.KEEP_LAST, depth=depth, reliability=reliable,
               durability=durable, deadline=_INFINITE, lifespan=_INFINITE,
               liveliness=QosLiveliness.AUTOMATIC, liveliness_lease_duration=_INFINITE,
               avoid_ros_namespace_conventions=False)


def header_stamp_ns(raw: bytes) -> int:
    """Stamp [ns] of a CDR message whose first field is a Header or a Time."""
    if len(raw) < 12:
        raise BagError('<message>', 0, 'too short to hold a stamp')
    little = raw[1] == 1  # encapsulation id 0x0001 = CDR little endian
    sec, nsec = struct.unpack_from('<iI' if little else '>iI', raw, 4)
    return int(sec) * 1_000_000_000 + int(nsec)


TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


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


def mcap_files(bag: Path) -> list[Path]:
    """The MCAP files of a bag folder (or the file itself), refusing a folder without any."""
    bag = Path(bag)
    if bag.is_file():
        return [bag]
    if not bag.is_dir():
        raise BagError(bag, 0, 'no such bag folder or file')
    if not (bag / 'metadata.yaml').exists():
        raise BagError(bag / 'metadata.yaml', 0, 'missing: not a rosbag2 folder')
    files = sorted(bag.glob('*.mcap'))
    if not files:
        raise BagError(bag, 0, 'holds no .mcap file')
    return files


class _CountingIO(io.RawIOBase):
    def __init__(self, f: io.BufferedReader) -> None:
        self.f = f
        self.pos = 0

    def readable(self) -> bool:
        return True

    def readinto(self, b: Any) -> int:
        n = self.f.readinto(b)
        self.pos += n or 0
        return n or 0


def verify_mcap(path: Path) -> int:
    """Read every record of an MCAP file; return the number of messages.

    Raises
    ------
    BagError
        Naming the file and the offset of the first record that cannot be read (truncation,
        bad magic, bad CRC, garbage).
    """
    from mcap.exceptions import McapError
    from mcap.records import Message
    from mcap.stream_reader import StreamReader

    count = 0
    with open(path, 'rb') as f:
        counting = _CountingIO(f)
        reader = StreamReader(io.BufferedReader(counting), validate_crcs=True)
        last = 0
        try:
            for record in reader.records:
                last = counting.pos
                if isinstance(record, Message):
                    count += 1
        except (McapError, EOFError, struct.error, ValueError, OSError, OverflowError,
                MemoryError, KeyError, IndexError) as exc:
            raise BagError(path, last, f'unreadable MCAP record ({type(exc).__name__}: {exc})'
                           ) from None
    size = path.stat().st_size
    if last == 0 and size > 0 and count == 0:
        raise BagError(path, 0, 'no MCAP records')
    return count


def check_bag(bag: Path) -> list[Path]:
    """Verify every MCAP file of ``bag``; return them."""
    files = mcap_files(bag)
    for f in files:
        verify_mcap(f)
    return files


@dataclass(frozen=True)
class TopicInfo:
    """One topic of a bag, as ``ros2 bag info`` lists it."""

    name: str
    msgtype: str
    count: int


@dataclass(frozen=True)
class BagInfo:
    """What ``ros2 bag info`` prints: files, duration, start/end, per-topic type and count."""

    path: Path
    files: list[Path]
    size: int
    start_ns: int
    end_ns: int
    count: int
    topics: list[TopicInfo]

    @property
    def duration(self) -> float:
        return (self.end_ns - self.start_ns) * 1e-9

    def text(self) -> str:
        """The table ``fsw-cell info`` prints."""
        lines = [
            f'Files:             {", ".join(f.name for f in self.files)}',
            f'Bag size:          {self.size / 1e6:.3f} MB',
            'Storage id:        mcap',
            f'Duration:          {self.duration:.3f}s',
            f'Start:             {self.start_ns * 1e-9:.9f}',
            f'End:               {self.end_ns * 1e-9:.9f}',
            f'Messages:          {self.count}',
            'Topic information:',
        ]
        width = max((len(t.name) for t in self.topics), default=0)
        for t in self.topics:
            lines.append(f'  Topic: {t.name:<{width}} | Type: {t.msgtype} | Count: {t.count} | '
                         'Serialization Format: cdr')
        return '\n'.join(lines)


def open_reader(bag: Path) -> AnyReader:
    """A rosbags AnyReader on a verified bag (call ``.open()`` or use as a context manager)."""
    check_bag(bag)
    return AnyReader([Path(bag)], default_typestore=TYPESTORE)


def bag_info(bag: Path) -> BagInfo:
    """Summary of a bag after verifying it."""
    files = check_bag(Path(bag))
    try:
        with AnyReader([Path(bag)], default_typestore=TYPESTORE) as reader:
            counts: dict[str, int] = {}
            types: dict[str, str] = {}
            for c in reader.connections:
                counts[c.topic] = counts.get(c.topic, 0) + c.msgcount
                types[c.topic] = c.msgtype
            topics = [TopicInfo(n, types[n], counts[n]) for n in sorted(counts)]
            return BagInfo(path=Path(bag), files=files, size=sum(f.stat().st_size for f in files),
                           start_ns=reader.start_time, end_ns=reader.end_time,
                           count=sum(counts.values()), topics=topics)
    except BagError:
        raise
    except Exception as exc:  # rosbags raises several types for a damaged bag
        raise BagError(Path(bag), 0, f'cannot be read: {exc}') from None


def read_raw(bag: Path, topics: Sequence[str] | None = None
             ) -> Iterator[tuple[str, str, int, bytes]]:
    """Yield ``(topic, msgtype, timestamp_ns, raw)`` in timestamp order."""
    with open_reader(bag) as reader:
        conns = [c for c in reader.connections if topics is None or c.topic in topics]
        for conn, timestamp, raw in reader.messages(connections=conns):
            yield conn.topic, conn.msgtype, timestamp, bytes(raw)


def read_decoded(bag: Path, topics: Sequence[str] | None = None
                 ) -> dict[str, list[tuple[int, Any]]]:
    """Topic -> list of ``(timestamp_ns, decoded message)`` (rosbags' typestore classes)."""
    out: dict[str, list[tuple[int, Any]]] = {}
    with open_reader(bag) as reader:
        conns = [c for c in reader.connections if topics is None or c.topic in topics]
        for conn, timestamp, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            out.setdefault(conn.topic, []).append((timestamp, msg))
    return out


@dataclass(frozen=True)
class RecorderParams:
    """Parameters of the bag_recorder node."""

    output: str = param('', unit='', desc='bag folder to create (empty: bags/runs/<UTC time>_'
                        'record)', source='[est: rosbag2 default naming]')
    topics: tuple[str, ...] = param(('',), unit='', size=-1,
                                    desc="topics to record ('' or empty: every topic of "
                                    'DESIGN.md §3)', source='[est: record everything]')
