"""Read rosbag2 MCAP bags with checks: a truncated or corrupt bag gives a :class:`BagError`
naming the file and the byte offset instead of a traceback from deep inside a reader; ``info``.

Reading checks the MCAP stream record by record first. This module does not import rclpy.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
import struct
from typing import Any, Iterator, Sequence
import zlib

from rosbags.highlevel import AnyReader

from launch_scripts.bags.catalogue import TYPESTORE
from launch_scripts.common.errors import BagError


def reindex_hint(bag: Path) -> str:
    """What to tell a user whose bag was not finished or whose metadata.yaml is bad."""
    return f'run `fsw-cell reindex {bag}`'


def mcap_files(bag: Path) -> list[Path]:
    """The MCAP files of a bag folder (or the file itself), refusing a folder without any and
    a folder without metadata.yaml (a writer that did not finish: reindex it)."""
    bag = Path(bag)
    if bag.is_file():
        return [bag]
    if not bag.is_dir():
        raise BagError(bag, 0, 'no such bag folder or file')
    files = sorted(bag.glob('*.mcap'))
    if not (bag / 'metadata.yaml').exists():
        if files:
            raise BagError(bag / 'metadata.yaml', 0, f'missing; {reindex_hint(bag)} to '
                           'rebuild it')
        raise BagError(bag / 'metadata.yaml', 0, 'missing: not a rosbag2 folder')
    if not files:
        raise BagError(bag, 0, 'holds no .mcap file')
    return files


def verify_mcap(path: Path, *, bag: Path | None = None) -> int:
    """Read every record of an MCAP file with ``mcap``'s StreamReader, CRCs checked (chunks,
    data section); return the number of messages.

    Parameters
    ----------
    path : Path
        The MCAP file.
    bag : Path, optional
        The bag folder, named in the message that says to reindex it (default: ``path``).

    Raises
    ------
    BagError
        Naming the file and the byte offset of the first record that cannot be used: the file
        ends inside a record or before its summary (the writer did not finish it), a chunk
        fails its CRC, bad magic, garbage. The message says to run ``fsw-cell reindex``.
    """
    from mcap.exceptions import McapError
    from mcap.records import Footer, Message
    from mcap.stream_reader import StreamReader

    path = Path(path)
    count = 0
    at = 0
    footer = None
    with open(path, 'rb') as f:
        reader = StreamReader(f, validate_crcs=True)
        try:
            for record in reader.records:
                if isinstance(record, Message):
                    count += 1
                elif isinstance(record, Footer):
                    footer = record
                # The records of a chunk come after the whole chunk was read: the file
                # position is then the end of the chunk, where the next record starts.
                at = f.tell()
        except (McapError, EOFError, struct.error, ValueError, OSError, OverflowError,
                MemoryError, KeyError, IndexError, UnicodeDecodeError) as exc:
            raise _diagnose(path, bag or path, at, exc) from None
        # The summary CRC (StreamReader does not check it): from the summary start through
        # the footer's summary_offset_start field; ``at`` is the end of the footer record,
        # whose last 4 bytes are the CRC.
        if footer is not None and footer.summary_crc:
            f.seek(footer.summary_start)
            crc = zlib.crc32(f.read(max(0, at - 4 - footer.summary_start)))
            if crc != footer.summary_crc:
                raise BagError(path, footer.summary_start, f'summary section fails its CRC '
                               f'(stored {footer.summary_crc:#010x}, computed {crc:#010x}); '
                               f'{reindex_hint(bag or path)}')
    return count


def _diagnose(path: Path, bag: Path, at: int, exc: Exception) -> BagError:
    """A BagError for an MCAP file the StreamReader gave up on at ``at``: what the record scan
    of :mod:`launch_scripts.bags.reindex` finds there (more precise), else the reader's error."""
    from launch_scripts.bags.reindex import scan_mcap
    hint = reindex_hint(bag)
    try:
        scan = scan_mcap(path)
    except BagError as err:
        return err
    if scan.dropped:
        d = scan.dropped[0]
        return BagError(path, d.offset, f'{d.why}; {hint} (keeps the {scan.messages} messages '
                        'of the intact chunks)')
    if not scan.finished:
        return BagError(path, scan.size, f'ends after its last chunk, without the MCAP summary '
                        f'(the writer did not finish it); {hint}')
    return BagError(path, at, f'unreadable MCAP record ({type(exc).__name__}: {exc}); {hint}')


def check_bag(bag: Path) -> list[Path]:
    """Verify a bag: metadata.yaml readable and consistent, every MCAP file intact; return the
    MCAP files."""
    from launch_scripts.bags.metadata import read_metadata
    bag = Path(bag)
    files = mcap_files(bag)
    if bag.is_file():
        verify_mcap(bag)
        return files
    meta = bag / 'metadata.yaml'
    info = read_metadata(meta)
    for name in info['relative_file_paths']:
        if not (bag / name).is_file():
            raise BagError(meta, 0, f'lists {name}, which is not in the bag; '
                           f'{reindex_hint(bag)}')
    total = sum(verify_mcap(f, bag=bag) for f in files)
    if total != info['message_count']:
        raise BagError(meta, 0, f"says {info['message_count']} messages, the MCAP files hold "
                       f'{total}; {reindex_hint(bag)}')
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
        """[s]; 0 for a bag without messages."""
        return max(0, self.end_ns - self.start_ns) * 1e-9 if self.count else 0.0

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


def open_reader(bag: Path, *, check: bool = True) -> AnyReader:
    """A rosbags AnyReader on a verified bag (call ``.open()`` or use as a context manager).
    ``check=False`` skips the CRC pass over the files (:func:`check_bag`), for a bag this
    process has just written and closed."""
    if check:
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
            count = sum(counts.values())
            # rosbags gives start 2**63 - 1 and end 0 for a bag without messages.
            start, end = (reader.start_time, reader.end_time) if count else (0, 0)
            return BagInfo(path=Path(bag), files=files, size=sum(f.stat().st_size for f in files),
                           start_ns=start, end_ns=end, count=count, topics=topics)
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


def read_decoded(bag: Path, topics: Sequence[str] | None = None, *, check: bool = True
                 ) -> dict[str, list[tuple[int, Any]]]:
    """Topic -> list of ``(timestamp_ns, decoded message)`` (rosbags' typestore classes);
    ``check``: as :func:`open_reader`."""
    out: dict[str, list[tuple[int, Any]]] = {}
    with open_reader(bag, check=check) as reader:
        conns = [c for c in reader.connections if topics is None or c.topic in topics]
        for conn, timestamp, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            out.setdefault(conn.topic, []).append((timestamp, msg))
    return out
