"""Read rosbag2 MCAP bags with checks: a truncated or corrupt bag gives a :class:`BagError`
naming the file and the byte offset instead of a traceback from deep inside a reader; ``info``.

Reading checks the MCAP stream record by record first. This module does not import rclpy.
"""

from __future__ import annotations

from dataclasses import dataclass
import io
from pathlib import Path
import struct
from typing import Any, Iterator, Sequence

from rosbags.highlevel import AnyReader

from launch_scripts.bags.catalogue import TYPESTORE
from launch_scripts.common.errors import BagError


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
