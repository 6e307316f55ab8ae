"""rosbag2 ``metadata.yaml`` (version 9) of a one-file MCAP bag: build, rewrite, read with checks.

The text is what rosbags 0.11.9's writer produces (ruamel safe dump, block style), with
``ros_distro: jazzy`` in the file. :class:`LiveMetadata` renders it again with new counts in a
few microseconds (the writer rewrites the file at every chunk it closes), and
:func:`write_atomic` replaces the file by renaming a complete temporary one, so a reader (or a
process killed mid-write) never sees half a file. This module does not import rclpy.
"""

from __future__ import annotations

from dataclasses import dataclass
import io
import os
from pathlib import Path
import re
from typing import Any, Sequence

from launch_scripts.common.errors import BagError

DISTRO = 'jazzy'


@dataclass(frozen=True)
class TopicMeta:
    """One topic's ``topic_metadata``: name, type, serialization, offered QoS, type hash."""

    name: str
    msgtype: str
    serialization_format: str
    offered_qos_profiles: Any  # list of QoS dicts, as rosbags' dump_qos_v9 gives them
    type_hash: str


def bag_metadata(topics: Sequence[TopicMeta], counts: Sequence[int], *, file: str, start: int,
                 end: int, distro: str = DISTRO) -> dict[str, Any]:
    """The ``rosbag2_bagfile_information`` mapping of a one-file bag.

    Parameters
    ----------
    topics : sequence of TopicMeta
        In channel order.
    counts : sequence of int
        Messages per topic (same order).
    file : str
        Name of the MCAP file (relative to the bag folder).
    start, end : int
        Stamps [ns] of the first and last message (an empty bag: ``NO_START`` and 0, as
        rosbags writes it).
    distro : str
        ``ros_distro`` value.
    """
    if len(topics) != len(counts):
        raise ValueError(f'counts has {len(counts)} entries for {len(topics)} topics')
    duration = max(0, end - start)
    count = int(sum(counts))
    return {
        'version': 9,
        'storage_identifier': 'mcap',
        'relative_file_paths': [file],
        'duration': {'nanoseconds': duration},
        'starting_time': {'nanoseconds_since_epoch': start},
        'message_count': count,
        'topics_with_message_count': [
            {'topic_metadata': {'name': t.name, 'type': t.msgtype,
                                'serialization_format': t.serialization_format,
                                'offered_qos_profiles': t.offered_qos_profiles,
                                'type_description_hash': t.type_hash},
             'message_count': int(c)}
            for t, c in zip(topics, counts)],
        'compression_format': '',
        'compression_mode': '',
        'files': [{'path': file, 'starting_time': {'nanoseconds_since_epoch': start},
                   'duration': {'nanoseconds': duration}, 'message_count': count}],
        'custom_data': None,
        'ros_distro': distro,
    }


def dump(data: Any) -> str:
    """YAML text as rosbags writes it (ruamel safe dumper, block style)."""
    from ruamel.yaml import YAML
    yaml = YAML(typ='safe')
    yaml.default_flow_style = False
    out = io.StringIO()
    yaml.dump(data, out)
    return out.getvalue()


def metadata_text(info: dict[str, Any]) -> str:
    """The whole ``metadata.yaml`` of a ``rosbag2_bagfile_information`` mapping."""
    return dump({'rosbag2_bagfile_information': info})


def serialized_metadata(info: dict[str, Any]) -> str:
    """The text rosbags stores in the MCAP ``rosbag2`` Metadata record (``ros_distro`` as given
    in ``info``; rosbags writes its own name there)."""
    return dump(info).strip()


def write_atomic(path: Path, text: str) -> None:
    """Replace ``path`` by ``text``: write a temporary file beside it, then rename it."""
    tmp = path.with_name(path.name + '.tmp')
    with open(tmp, 'w', encoding='utf8') as f:
        f.write(text)
    os.replace(tmp, path)


_SENTINEL = 8_765_432_100_000_000_000  # > any stamp a bag holds, < 2**63: dumped as digits


class LiveMetadata:
    """``metadata.yaml`` of a bag being written, re-rendered cheaply with the counts so far.

    The YAML is dumped once with distinct sentinel integers in place of every count and time,
    which become ``str.format`` fields; :meth:`text` then only formats numbers.
    """

    def __init__(self, topics: Sequence[TopicMeta], file: str) -> None:
        n = len(topics)
        if n + 3 > 1000:
            raise ValueError(f'topics: {n} topics; at most 997')
        # Fields 0..n-1: topic counts; n: start; n+1: duration; n+2: total count.
        info = bag_metadata(topics, [_SENTINEL + i for i in range(n)], file=file,
                            start=_SENTINEL + n, end=_SENTINEL + n)
        info['duration'] = info['files'][0]['duration'] = {'nanoseconds': _SENTINEL + n + 1}
        info['message_count'] = info['files'][0]['message_count'] = _SENTINEL + n + 2
        text = metadata_text(info).replace('{', '{{').replace('}', '}}')
        self._fmt = re.sub(r'\b8765432100000000(\d{3})\b', lambda m: '{%d}' % int(m[1]), text)
        self.n = n

    def text(self, counts: Sequence[int], start: int, end: int) -> str:
        """The file for ``counts`` per topic and messages stamped ``start`` .. ``end`` [ns]."""
        return self._fmt.format(*counts, start, max(0, end - start), sum(counts))


def read_metadata(path: Path) -> dict[str, Any]:
    """The ``rosbag2_bagfile_information`` of a metadata.yaml, checked for what readers need.

    Raises
    ------
    BagError
        Naming the file and the byte offset of a YAML error, or the missing or bad key; the
        message says to rebuild the file with ``fsw-cell reindex``.
    """
    import yaml
    hint = f'rebuild it with `fsw-cell reindex {path.parent}`'
    try:
        text = path.read_text(encoding='utf8')
    except (OSError, UnicodeDecodeError) as exc:
        raise BagError(path, 0, f'cannot be read ({exc}); {hint}') from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, 'problem_mark', None)
        offset = len(text[:mark.index].encode()) if mark is not None else 0
        why = str(getattr(exc, 'problem', None) or exc).strip().splitlines()[0]
        raise BagError(path, offset, f'is not valid YAML ({why}); {hint}') from None
    info = data.get('rosbag2_bagfile_information') if isinstance(data, dict) else None
    if not isinstance(info, dict):
        raise BagError(path, 0, f"has no 'rosbag2_bagfile_information' mapping; {hint}")

    def need(ok: bool, key: str) -> None:
        if not ok:
            raise BagError(path, 0, f'has no valid {key!r}; {hint}')
    need(isinstance(info.get('relative_file_paths'), list)
         and all(isinstance(f, str) for f in info['relative_file_paths']),
         'relative_file_paths')
    need(isinstance(info.get('message_count'), int), 'message_count')
    need(isinstance(info.get('storage_identifier'), str), 'storage_identifier')
    for key, sub in (('starting_time', 'nanoseconds_since_epoch'), ('duration', 'nanoseconds')):
        need(isinstance(info.get(key), dict) and isinstance(info[key].get(sub), int),
             f'{key}.{sub}')
    topics = info.get('topics_with_message_count')
    if not isinstance(topics, list):
        raise BagError(path, 0, f"has no valid 'topics_with_message_count'; {hint}")
    for t in topics:
        meta = t.get('topic_metadata') if isinstance(t, dict) else None
        need(isinstance(meta, dict) and isinstance(meta.get('name'), str)
             and isinstance(meta.get('type'), str) and isinstance(t.get('message_count'), int),
             'topics_with_message_count entry')
    return info
