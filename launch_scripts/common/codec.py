"""Message values <-> CDR bytes for the cell's message types, one codec per topic.

A block (``launch_scripts.common.block``) works with plain values; a codec turns a value and a
stamp into the CDR bytes a node publishes and a bag stores (``launch_scripts.common.cdr``, byte
for byte what rosbags' serialiser gives) and back. Values by type:

==================================  ========================================================
``rosgraph_msgs/msg/Clock``         None (the stamp is the time)
``sensor_msgs/msg/JointState``      ``(position, velocity, effort)`` float64 arrays (6,) or (0,)
``geometry_msgs/msg/PoseStamped``   ``(p (3,), quat (4,) [x, y, z, w])``
``geometry_msgs/msg/TwistStamped``  array (6,) ``[v, w]``
``geometry_msgs/msg/WrenchStamped`` array (6,) ``[f, tau]``
``geometry_msgs/msg/Vector3Stamped`` array (3,)
``sensor_msgs/msg/Temperature``     ``(temperature, variance)``
``std_msgs/msg/Float64MultiArray``  array (n,) (empty layout)
``std_msgs/msg/Float64`` / ``Bool`` / ``String``   float / bool / str
``tf2_msgs/msg/TFMessage``, ``visualization_msgs/msg/MarkerArray``  their CDR bytes
==================================  ========================================================

:meth:`Codec.encode_many` encodes N values of one topic in one call (numpy, the fixed layouts
of ``launch_scripts.common.cdr``): the same bytes as N :meth:`Codec.encode` calls, which it
falls back on for the variable layouts and for values of unequal lengths.

Decoding takes every valid plain-CDR encoding of the type — little- or big-endian as the
encapsulation header says, XCDR1 alignment, any padding bytes, and the trailing padding that DDS
(to a multiple of 4 bytes) and rclpy's ``serialize_message`` (its buffer sized with the
alignment of empty float64 sequences) leave after the last field. It checks the structure —
encapsulation, length, ``frame_id``, joint names and the lengths of the joint vectors — and
raises :class:`~launch_scripts.common.errors.BadMessage` with the reason (``frame``, ``names``,
``length``, ``malformed``) and a one-line text; values (finite, within physical limits) are the
block's to check. Pure: no rclpy.
"""

from __future__ import annotations

import struct
from typing import Any, Callable, Sequence

import numpy as np
from numpy.typing import NDArray

from launch_scripts.common import cdr
from launch_scripts.common.errors import BadMessage

_NS = 1_000_000_000
# Little- and big-endian structs, chosen by the encapsulation header of each message.
_TIME = {True: struct.Struct('<iI'), False: struct.Struct('>iI')}
_U32 = {True: struct.Struct('<I'), False: struct.Struct('>I')}
_F64 = {True: struct.Struct('<d'), False: struct.Struct('>d')}
_FLOATS: dict[tuple[bool, int], struct.Struct] = {}


def _floats_struct(le: bool, n: int) -> struct.Struct:
    s = _FLOATS.get((le, n))
    if s is None:
        s = _FLOATS[(le, n)] = struct.Struct(f'{"<" if le else ">"}{n}d')
    return s


def _endian(raw: bytes, what: str) -> bool:
    """Whether ``raw`` is little-endian plain CDR (encapsulation ``00 01``; ``00 00`` is
    big-endian); anything else is refused."""
    if len(raw) < 4 or raw[0] != 0 or raw[1] > 1:
        head = bytes(raw[:4]).hex() or 'empty'
        raise BadMessage(f'{what}: not a plain CDR encapsulation ({head})', reason='malformed')
    return raw[1] == 1


def _align(pos: int, size: int) -> int:
    """``pos`` (from the start of the message) aligned to ``size``, counted from the end of the
    4-byte encapsulation header (XCDR1)."""
    return pos + (-(pos - 4) % size)


def _trailing(raw: bytes, end: int, what: str, empty_f64: int = 0) -> None:
    """Refuse bytes after the last field beyond what a serialiser may leave there: DDS pads a
    payload to a multiple of 4 bytes, and rclpy's ``serialize_message`` sizes its buffer with
    the alignment of every empty float64 sequence (4 bytes each) and a final alignment to 8."""
    if len(raw) < end:
        raise BadMessage(f'{what}: {len(raw)} bytes, truncated (its fields need {end})',
                         reason='malformed')
    if len(raw) - end > 7 + 4 * empty_f64:
        raise BadMessage(f'{what}: {len(raw)} bytes, expected {end} (+ at most '
                         f'{7 + 4 * empty_f64} of padding)', reason='length')


def _string(raw: bytes, pos: int, le: bool, what: str, field: str) -> tuple[str, int]:
    """(string, offset after it) of the CDR string at ``pos`` (aligned here)."""
    pos = _align(pos, 4)
    if pos + 4 > len(raw):
        raise BadMessage(f'{what}: truncated before {field}', reason='malformed')
    (n,) = _U32[le].unpack_from(raw, pos)
    end = pos + 4 + n
    if n < 1 or end > len(raw) or raw[end - 1] != 0:
        raise BadMessage(f'{what}: bad {field} length {n}', reason='malformed')
    return bytes(raw[pos + 4:end - 1]).decode('utf-8', 'replace'), end


def _header(raw: bytes, what: str) -> tuple[bool, int, str, int]:
    """(little-endian, stamp [ns], frame_id, offset after the Header) of a stamped message."""
    le = _endian(raw, what)
    if len(raw) < 16:
        raise BadMessage(f'{what}: {len(raw)} bytes, too short for a Header', reason='malformed')
    sec, nsec = _TIME[le].unpack_from(raw, 4)
    frame, pos = _string(raw, 12, le, what, 'frame_id')
    return le, int(sec) * _NS + int(nsec), frame, pos


def _f64_seq(raw: bytes, pos: int, le: bool, what: str) -> tuple[tuple[float, ...], int]:
    """(values, offset after them) of the ``float64[]`` at ``pos``."""
    pos = _align(pos, 4)
    if pos + 4 > len(raw):
        raise BadMessage(f'{what}: truncated', reason='malformed')
    (n,) = _U32[le].unpack_from(raw, pos)
    pos += 4
    if not n:
        return (), pos
    pos = _align(pos, 8)
    if pos + 8 * n > len(raw):
        raise BadMessage(f'{what}: {n} float64 values announced, {len(raw)} bytes',
                         reason='malformed')
    return _floats_struct(le, n).unpack_from(raw, pos), pos + 8 * n


def _names(raw: bytes, pos: int, le: bool, what: str) -> tuple[list[str], int]:
    """(joint names, offset after them) of the ``string[]`` at ``pos``."""
    pos = _align(pos, 4)
    if pos + 4 > len(raw):
        raise BadMessage(f'{what}: truncated JointState', reason='malformed')
    (count,) = _U32[le].unpack_from(raw, pos)
    if count > len(raw):
        raise BadMessage(f'{what}: {count} joint names announced in {len(raw)} bytes',
                         reason='malformed')
    pos += 4
    names = []
    for _ in range(count):
        name, pos = _string(raw, pos, le, what, 'joint name')
        names.append(name)
    return names, pos


#: The stamped fixed-length types: how many float64 follow the Header.
_STAMPED_KINDS = {'PoseStamped': 7, 'TwistStamped': 6, 'WrenchStamped': 6, 'Vector3Stamped': 3,
                  'Temperature': 2}


def _rows(vectors: list[Any]) -> Any:
    """``(N, m)`` float64 of N vectors of one length m; the list itself when they differ."""
    if len({len(v) for v in vectors}) > 1:
        return vectors
    return np.array(vectors, dtype=np.float64).reshape(len(vectors), -1)


class Codec:
    """Encoder and decoder of one topic (type, expected ``frame_id``, joint names)."""

    @classmethod
    def of_message(cls, msgtype: str, raw: bytes, *, topic: str = '') -> Codec:
        """The codec of ``msgtype`` whose ``frame_id`` and joint names are those of the
        message ``raw`` (a recorded topic read without its graph description)."""
        kind = msgtype.rsplit('/', 1)[-1]
        frame, names = '', list[str]()
        if kind in _STAMPED_KINDS or kind == 'JointState':
            le, _, frame, pos = _header(raw, topic or msgtype)
            if kind == 'JointState':
                names, _ = _names(raw, pos, le, topic or msgtype)
        return cls(msgtype, topic=topic, frame=frame, names=names)

    def __init__(self, msgtype: str, *, topic: str = '', frame: str = '',
                 names: Sequence[str] = ()) -> None:
        self.msgtype, self.topic, self.frame = msgtype, topic or msgtype, frame
        self.names = tuple(names)
        kind = msgtype.rsplit('/', 1)[-1]
        #: Whether the messages carry their stamp (a Header, or the Clock's time).
        self.stamped = kind in _STAMPED_KINDS or kind in ('JointState', 'Clock')
        self.encode: Callable[[int, Any], bytes]
        self.decode: Callable[[bytes], tuple[int, Any]]
        # (stamps (N,) int64, N values) -> (buf, offsets) of the fixed layouts, else None.
        self._many: Callable[[NDArray[np.int64], list[Any]],
                             tuple[bytes, NDArray[np.int64]]] | None = None
        n = _STAMPED_KINDS.get(kind)
        if n is not None:
            self._n = n
            self._stamped = cdr.Stamped(frame, n)
            self._floats = struct.Struct(f'<{n}d')
            self.encode = self._enc_pose if n == 7 and kind == 'PoseStamped' else (
                self._enc_temp if kind == 'Temperature' else self._enc_stamped)
            self.decode = self._dec_stamped
            self._split = kind
            self._many = self._many_stamped
        elif kind == 'JointState':
            self._js = cdr.JointStates(frame, self.names)
            # The layout of this topic's own messages (every vector one value per joint).
            self._js_own = self._js.batch((len(self.names),) * 3)
            self.encode = self._enc_js
            self.decode = self._dec_js
            self._many = self._many_js
        elif kind == 'Clock':
            self.encode, self.decode = self._enc_clock, self._dec_clock
            self._many = self._many_clock
        elif kind == 'Float64':
            self.encode, self.decode = self._enc_f64, self._dec_f64
            self._many = self._many_f64
        elif kind == 'Bool':
            self.encode, self.decode = self._enc_bool, self._dec_bool
        elif kind == 'String':
            self.encode, self.decode = self._enc_str, self._dec_str
        elif kind == 'Float64MultiArray':
            self.encode, self.decode = self._enc_multi, self._dec_multi
            self._many = self._many_multi
        elif kind in ('TFMessage', 'MarkerArray'):
            # Variable-layout observation messages: the block encodes them (``cdr.tf_message``,
            # ``cdr.marker_array``); the value is the CDR bytes.
            self.encode, self.decode = self._enc_raw, self._dec_raw
        else:
            raise ValueError(f'no codec for message type {msgtype!r}')

    def encode_many(self, stamps_ns: Sequence[int] | NDArray[np.int64], values: Sequence[Any]
                    ) -> tuple[bytes, NDArray[np.int64]]:
        """``(buf, offsets)`` of N messages: message i, ``encode(stamps_ns[i], values[i])``, is
        ``buf[offsets[i]:offsets[i + 1]]`` (offsets (N + 1,), from 0)."""
        stamps = np.asarray(stamps_ns, dtype=np.int64)
        values = list(values)
        if stamps.shape != (len(values),):
            raise ValueError(f'{self.topic}: {stamps.size} stamps for {len(values)} values')
        if self._many is not None and values:
            try:
                return self._many(stamps, values)
            except ValueError:   # unequal lengths (ragged) or a malformed value:
                pass             # per message, which encodes or names what is wrong
        raws = [self.encode(ns, v) for ns, v in zip(stamps.tolist(), values)]
        offsets = np.zeros(len(raws) + 1, dtype=np.int64)
        np.cumsum([len(r) for r in raws], out=offsets[1:])
        return b''.join(raws), offsets

    def decode_many(self, data: NDArray[np.uint8], lo: NDArray[np.int64],
                    hi: NDArray[np.int64]) -> tuple[NDArray[np.int64], Any]:
        """N messages at once, message i the bytes ``data[lo[i]:hi[i]]``: ``(stamps, values)``,
        the stamps (N,) [ns] (0 for unstamped types) and the values as columns —
        ``(N, n)`` float64 for the stamped types (PoseStamped: position then x, y, z, w),
        three ``(N, m)`` arrays for JointState, ``(N,)`` for Float64 and Bool, ``(N, m)`` for
        Float64MultiArray (a list of the vectors where their lengths differ), a list for String
        and the raw types, None for Clock.

        One structured view over the N messages when they share the layout of the first
        (``cdr`` batch layouts: same length, frame id, names and sequence lengths); else
        message by message (:attr:`decode`, which raises BadMessage naming what is wrong)."""
        n = lo.size
        size = int(hi[0] - lo[0]) if n else 0
        if n and self._layout_of is not None and bool(np.all(hi - lo == size)):
            batch = self._layout_of(bytes(data[lo[0]:hi[0]]))
            if batch is not None:
                view = batch.unpack(data[lo[:, None] + np.arange(size)])
                if view is not None:
                    return self._from_view(view)
        decoded = [self.decode(bytes(data[a:b])) for a, b in zip(lo.tolist(), hi.tolist())]
        stamps = np.array([d[0] for d in decoded], dtype=np.int64)
        return stamps, self._stack([d[1] for d in decoded])

    def _layout_of(self, first: bytes) -> Any:
        """The ``cdr`` batch layout of messages like ``first`` (None: no fixed layout)."""
        kind = self.msgtype.rsplit('/', 1)[-1]
        if kind in _STAMPED_KINDS:
            return self._stamped.batch
        if kind == 'JointState':
            _, value = self._dec_js(first)
            return self._js.batch((value[0].size, value[1].size, value[2].size))
        if kind == 'Clock':
            return cdr.CLOCK_BATCH
        if kind == 'Float64':
            return cdr.F64_BATCH
        if kind == 'Float64MultiArray':
            return cdr.multi_array_batch(self._dec_multi(first)[1].size)
        return None

    def _from_view(self, view: NDArray[np.void]) -> tuple[NDArray[np.int64], Any]:
        n = view.shape[0]
        names = view.dtype.names or ()
        stamps = (view['sec'].astype(np.int64) * _NS + view['nanosec'].astype(np.int64)
                  if 'sec' in names else np.zeros(n, dtype=np.int64))

        def column(name: str) -> NDArray[np.float64]:
            """(N, m) of a vector field; (N, 0) for an empty sequence (no field)."""
            if name not in names:
                return np.zeros((n, 0))
            return np.array(view[name], dtype=np.float64).reshape(n, -1)

        kind = self.msgtype.rsplit('/', 1)[-1]
        if kind in _STAMPED_KINDS:
            return stamps, column('values')
        if kind == 'JointState':
            return stamps, tuple(column(k) for k in ('position', 'velocity', 'effort'))
        if kind == 'Float64':
            return stamps, np.array(view['data'], dtype=np.float64)
        if kind == 'Float64MultiArray':
            return stamps, column('data')
        return stamps, None   # Clock

    def _stack(self, values: list[Any]) -> Any:
        """The columns of :meth:`decode_many` from per-message values."""
        kind = self.msgtype.rsplit('/', 1)[-1]
        n = len(values)
        if kind == 'PoseStamped':
            return np.array([np.concatenate(v) for v in values], dtype=np.float64).reshape(n, 7)
        if kind in _STAMPED_KINDS:
            return np.array(values, dtype=np.float64).reshape(n, self._n)
        if kind == 'JointState':
            return tuple(_rows([v[k] for v in values]) for k in range(3))
        if kind in ('Float64', 'Bool'):
            return np.array(values, dtype=np.float64 if kind == 'Float64' else bool)
        if kind == 'Float64MultiArray':
            return _rows(values)
        return None if kind == 'Clock' else values

    def _many_stamped(self, stamps: NDArray[np.int64], values: list[Any]
                      ) -> tuple[bytes, NDArray[np.int64]]:
        if self._split == 'PoseStamped':
            rows = np.concatenate([np.array([v[0] for v in values], dtype=np.float64),
                                   np.array([v[1] for v in values], dtype=np.float64)], axis=1)
        else:
            rows = np.array(values, dtype=np.float64)
        return self._stamped.pack_many(stamps, rows)

    def _many_js(self, stamps: NDArray[np.int64], values: list[Any]
                 ) -> tuple[bytes, NDArray[np.int64]]:
        cols = [np.array([v[k] for v in values], dtype=np.float64).reshape(len(values), -1)
                for k in range(3)]
        return self._js.pack_many(stamps, *cols)

    def _many_clock(self, stamps: NDArray[np.int64], values: list[Any]
                    ) -> tuple[bytes, NDArray[np.int64]]:
        return cdr.clock_many(stamps)

    def _many_f64(self, stamps: NDArray[np.int64], values: list[Any]
                  ) -> tuple[bytes, NDArray[np.int64]]:
        return cdr.float64_many(np.array(values, dtype=np.float64))

    def _many_multi(self, stamps: NDArray[np.int64], values: list[Any]
                    ) -> tuple[bytes, NDArray[np.int64]]:
        return cdr.float64_multi_array_many(np.array(values, dtype=np.float64))

    # --- stamped fixed-length types ----------------------------------------------------------

    def _enc_stamped(self, ns: int, value: Any) -> bytes:
        return self._stamped.pack(ns, value.tolist())

    def _enc_pose(self, ns: int, value: Any) -> bytes:
        p, quat = value
        return self._stamped.pack(ns, p.tolist() + quat.tolist())

    def _enc_temp(self, ns: int, value: Any) -> bytes:
        return self._stamped.pack(ns, (float(value[0]), float(value[1])))

    def _dec_stamped(self, raw: bytes) -> tuple[int, Any]:
        fields = self._stamped.batch.unpack_one(raw)
        if fields is not None:   # this topic's layout (frame id and all): the values at once
            return self._stamped_value(fields[0] * _NS + fields[1], fields[2:])
        what = self.topic
        le, ns, frame, pos = _header(raw, what)
        if frame != self.frame:
            raise BadMessage(f'{what}: frame_id {frame!r} is not {self.frame!r}', reason='frame')
        pos = _align(pos, 8)
        end = pos + 8 * self._n
        _trailing(raw, end, what)
        vals = (self._floats if le else _floats_struct(False, self._n)).unpack_from(raw, pos)
        return self._stamped_value(ns, vals)

    def _stamped_value(self, ns: int, vals: tuple[float, ...]) -> tuple[int, Any]:
        if self._split == 'PoseStamped':
            return ns, (np.array(vals[:3]), np.array(vals[3:]))
        if self._split == 'Temperature':
            return ns, (vals[0], vals[1])
        return ns, np.array(vals)

    # --- JointState ------------------------------------------------------------------------

    def _enc_js(self, ns: int, value: Any) -> bytes:
        return self._js.pack(ns, *value)

    def _dec_js(self, raw: bytes) -> tuple[int, Any]:
        f = self._js_own.unpack_one(raw)
        if f is not None:   # this topic's frame id, names and vector lengths: the values at once
            n = len(self.names)
            return f[0] * _NS + f[1], (np.array(f[2:2 + n]), np.array(f[2 + n:2 + 2 * n]),
                                       np.array(f[2 + 2 * n:]))
        what = self.topic
        le, ns, frame, pos = _header(raw, what)
        names, pos = _names(raw, pos, le, what)
        vectors = []
        for key in ('position', 'velocity', 'effort'):
            vals, pos = _f64_seq(raw, pos, le, f'{what}.{key}')
            vectors.append(np.array(vals))
        _trailing(raw, pos, what, sum(not v.size for v in vectors))
        if frame != self.frame:
            raise BadMessage(f'{what}: frame_id {frame!r} is not {self.frame!r}',
                             reason='frame')
        if tuple(names) != self.names:
            raise BadMessage(f'{what}: joint names {names} are not {list(self.names)}',
                             reason='names')
        for key, vec in zip(('position', 'velocity', 'effort'), vectors):
            if vec.size not in (0, len(self.names)):
                raise BadMessage(f'{what}.{key}: expected {len(self.names)} values, '
                                 f'got {vec.size}', reason='length')
        return ns, (vectors[0], vectors[1], vectors[2])

    # --- pre-encoded observation messages ---------------------------------------------------

    def _enc_raw(self, ns: int, value: Any) -> bytes:
        return bytes(value)

    def _dec_raw(self, raw: bytes) -> tuple[int, Any]:
        return 0, bytes(raw)

    # --- unstamped and small types ---------------------------------------------------------

    def _enc_clock(self, ns: int, value: Any) -> bytes:
        return cdr.clock(ns)

    def _dec_clock(self, raw: bytes) -> tuple[int, Any]:
        le = _endian(raw, self.topic)
        _trailing(raw, 12, self.topic)
        sec, nsec = _TIME[le].unpack_from(raw, 4)
        return int(sec) * _NS + int(nsec), None

    def _enc_f64(self, ns: int, value: Any) -> bytes:
        return cdr.float64(value)

    def _dec_f64(self, raw: bytes) -> tuple[int, Any]:
        le = _endian(raw, self.topic)
        _trailing(raw, 12, self.topic)
        return 0, _F64[le].unpack_from(raw, 4)[0]

    def _enc_bool(self, ns: int, value: Any) -> bytes:
        return cdr.boolean(value)

    def _dec_bool(self, raw: bytes) -> tuple[int, Any]:
        _endian(raw, self.topic)
        _trailing(raw, 5, self.topic)
        if raw[4] > 1:
            raise BadMessage(f'{self.topic}: boolean byte {raw[4]}, not 0 or 1',
                             reason='malformed')
        return 0, bool(raw[4])

    def _enc_str(self, ns: int, value: Any) -> bytes:
        return cdr.string(value)

    def _dec_str(self, raw: bytes) -> tuple[int, Any]:
        le = _endian(raw, self.topic)
        text, end = _string(raw, 4, le, self.topic, 'string')
        _trailing(raw, end, self.topic)
        return 0, text

    def _enc_multi(self, ns: int, value: Any) -> bytes:
        return cdr.float64_multi_array(value)

    def _dec_multi(self, raw: bytes) -> tuple[int, Any]:
        what = self.topic
        le = _endian(raw, what)
        if len(raw) < 16:
            raise BadMessage(f'{what}: {len(raw)} bytes, truncated Float64MultiArray',
                             reason='malformed')
        (dims,) = _U32[le].unpack_from(raw, 4)
        if dims:
            raise BadMessage(f'{what}: a layout with dimensions is not used', reason='malformed')
        data, end = _f64_seq(raw, 12, le, what)   # after dim (empty) and data_offset
        _trailing(raw, end, what, not data)
        return 0, np.array(data)


__all__ = ['Codec']
