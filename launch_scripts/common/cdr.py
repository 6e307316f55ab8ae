"""CDR bytes of the message types of the fsw_cell topics, without building message objects.

The direct runner writes ~17 messages per 4 ms exchange, too many to build rosbags message
objects and serialise each with ``TYPESTORE.serialize_cdr``: this module packs the values.
The output is byte for byte what ``TYPESTORE.serialize_cdr`` gives (test_cdr.py checks every
topic type of :data:`launch_scripts.bags.TOPICS`): little-endian CDR (encapsulation header
``00 01 00 00``), XCDR1 alignment of every primitive to its size counted from the end of that
header, zero padding (none before the elements of an empty sequence), strings as ``uint32``
length (with the NUL) + bytes + NUL, sequences as ``uint32`` count + elements, and no padding
after the last field.

Each serialiser is one ``struct.Struct.pack`` call whose format (with the padding) is computed
once per combination of the variable lengths (frame id, sequence lengths) and cached; the
:class:`Stamped` and :class:`JointStates` objects keep their constant fields, for a caller that
writes the same topic every exchange.

Batch encoders (``pack_many`` and the ``*_many`` functions) give the bytes of N messages of one
fixed layout at once: a numpy structured array over copies of a constant template (the frame
id, names and sequence lengths), whose stamp and value fields are assigned column-wise. They
return ``(buf, offsets)``: message i is ``buf[offsets[i]:offsets[i + 1]]``, the same bytes as
the per-message encoder (test_cdr.py checks it), ready for ``BagWriter.write_records``. The
same layouts read N messages back (``_Batch.unpack``: a structured view of their bytes, when
every byte outside the stamp and value fields is the template's), for
:meth:`launch_scripts.common.codec.Codec.decode_many`.

``tf2_msgs/TFMessage`` (:class:`TfMessage`, :func:`tf_message`) follows the same scheme;
``visualization_msgs/MarkerArray`` (:func:`marker_array`), whose markers vary in kind and
length, is written field by field into one buffer (:class:`Marker` holds every field).

This module does not import rclpy.
"""

from __future__ import annotations

import struct
from typing import Any, Callable, NamedTuple, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

ENCAPSULATION = b'\x00\x01\x00\x00'
_NS = 1_000_000_000


class _Layout:
    """Builds a ``struct`` format field by field, with the XCDR1 padding between fields."""

    def __init__(self) -> None:
        self.fmt = ['<4s']
        self.pos = 0  # offset from the end of the encapsulation header
        # Named fields: name -> (offset from the start of the message, struct code, count).
        self.fields: dict[str, tuple[int, str, int]] = {}
        # The alignment padding: (offset from the start of the message, bytes).
        self.pads: list[tuple[int, int]] = []

    def _align(self, size: int) -> None:
        pad = -self.pos % size
        if pad:
            self.fmt.append(f'{pad}x')
            self.pads.append((len(ENCAPSULATION) + self.pos, pad))
            self.pos += pad

    def prim(self, code: str, count: int = 1, name: str = '') -> _Layout:
        """``count`` primitives of struct code ``code`` (i, I, d, B), optionally named."""
        if not count:  # an empty sequence's elements add no padding either
            return self
        size = struct.calcsize('<' + code)
        self._align(size)
        if name:
            self.fields[name] = (len(ENCAPSULATION) + self.pos, code, count)
        self.fmt.append(f'{count}{code}')
        self.pos += size * count
        return self

    def string(self, n_bytes: int) -> _Layout:
        """A string of ``n_bytes`` encoded bytes: length, the bytes (an ``s`` field), NUL."""
        self.prim('I')
        self.fmt.append(f'{n_bytes + 1}s')  # struct pads the NUL
        self.pos += n_bytes + 1
        return self

    def double_seq(self, n: int, name: str = '') -> _Layout:
        """A ``float64[]`` of ``n`` elements (the elements named ``name``)."""
        return self.prim('I').prim('d', n, name)

    def header(self, frame: bytes) -> _Layout:
        """``std_msgs/Header``: stamp (int32 ``sec``, uint32 ``nanosec``), frame_id."""
        return self.prim('i', name='sec').prim('I', name='nanosec').string(len(frame))

    def build(self) -> struct.Struct:
        return struct.Struct(''.join(self.fmt))


_NUMPY_CODE = {'i': '<i4', 'I': '<u4', 'd': '<f8', 'B': 'u1'}


class _Batch:
    """N messages of one fixed layout: copies of a template with named fields assigned."""

    def __init__(self, layout: _Layout, template: bytes) -> None:
        self.size = len(template)
        self._template = np.frombuffer(template, dtype=np.uint8)
        names = list(layout.fields)
        self.dtype = np.dtype({
            'names': names,
            'formats': [(_NUMPY_CODE[c], (n,)) if n > 1 else _NUMPY_CODE[c]
                        for _, c, n in layout.fields.values()],
            'offsets': [o for o, _, _ in layout.fields.values()],
            'itemsize': self.size})
        self.shapes = {k: (n,) if n > 1 else () for k, (_, _, n) in layout.fields.items()}
        # The bytes outside the named fields: encapsulation, padding, frame id, names, lengths.
        self._fixed = np.ones(self.size, dtype=bool)
        for off, code, n in layout.fields.values():
            self._fixed[off:off + struct.calcsize('<' + code) * n] = False
        # For one message: the runs of those bytes but the padding, whose content serialisers
        # leave as it was (rclpy's is not zeroed), as (start, end, the template's bytes), and
        # a struct that reads the named fields only, in offset order.
        #: The alignment padding of the layout: (offset from the message start, bytes).
        self.pads = list(layout.pads)
        checked = self._fixed.copy()
        for off, n in self.pads:
            checked[off:off + n] = False
        edges = np.flatnonzero(np.diff(np.concatenate(([0], checked.view(np.int8), [0]))))
        self._runs = [(int(a), int(b), template[a:b]) for a, b in zip(edges[::2], edges[1::2])]
        fmt, pos = ['<'], 0
        for off, code, n in sorted(layout.fields.values()):
            fmt.append(f'{off - pos}x{n}{code}')
            pos = off + struct.calcsize('<' + code) * n
        self._one = struct.Struct(''.join(fmt))

    def unpack(self, rows: NDArray[np.uint8]) -> NDArray[np.void] | None:
        """The fields of N messages, ``rows`` (N, size) of their bytes, as a structured array
        (N,), when every byte outside the named fields is the template's (same frame id,
        names, sequence lengths, encoding); else None."""
        if rows.ndim != 2 or rows.shape[1] != self.size:
            return None
        if not (rows[:, self._fixed] == self._template[self._fixed]).all():
            return None
        return np.ascontiguousarray(rows).view(self.dtype).reshape(rows.shape[0])

    def unpack_one(self, raw: bytes | memoryview) -> tuple[Any, ...] | None:
        """The named fields of one message, flat in offset order (a vector's elements one by
        one), when every byte outside them and the alignment padding is the template's and at
        most 7 bytes follow (what serialisers may add); else None."""
        if not 0 <= len(raw) - self.size <= 7:
            return None
        for a, b, fixed in self._runs:
            if raw[a:b] != fixed:
                return None
        return self._one.unpack_from(raw)

    def pack(self, n: int, values: dict[str, Any]) -> tuple[bytes, NDArray[np.int64]]:
        """``(buf, offsets)`` of ``n`` messages; ``values`` maps field names to arrays of shape
        ``(n, *field shape)``."""
        out = np.empty((n, self.size), dtype=np.uint8)
        out[:] = self._template
        view = out.view(self.dtype).reshape(n)
        for name, v in values.items():
            view[name] = v
        return out.tobytes(), np.arange(n + 1, dtype=np.int64) * self.size


def _stamps(stamps_ns: ArrayLike) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """(sec, nanosec) arrays of integer nanosecond stamps, seconds within int32."""
    ns = np.asarray(stamps_ns)
    if ns.ndim != 1 or ns.dtype.kind not in 'iu':
        raise ValueError(f'stamps_ns must be a 1-D integer array, got shape {ns.shape} of '
                         f'{ns.dtype}')
    sec, nsec = np.divmod(ns.astype(np.int64), _NS)
    if sec.size and (sec.min() < -2**31 or sec.max() >= 2**31):
        raise ValueError(f'stamps_ns must lie within int32 seconds, got [{ns.min()}, '
                         f'{ns.max()}] ns')
    return sec, nsec


def _columns(name: str, values: ArrayLike, n: int, width: int | None) -> NDArray[np.float64]:
    """``values`` as float64 of shape (n, width) (or (n,) for ``width`` None), else ValueError."""
    a = np.asarray(values, dtype=np.float64)
    want = (n,) if width is None else (n, width)
    if a.shape != want:
        raise ValueError(f'{name} must have shape {want}, got {a.shape}')
    return a


def _floats(values: Any) -> list[float]:
    """Python floats of a numpy array or a sequence (bit patterns kept: -0.0, NaN)."""
    tolist = getattr(values, 'tolist', None)
    out: list[float] = tolist() if tolist is not None else list(values)
    return out


def stamp(ns: int) -> tuple[int, int]:
    """``builtin_interfaces/Time`` (sec, nanosec) of an integer nanosecond stamp."""
    sec, nsec = divmod(int(ns), _NS)
    return sec, nsec


class Stamped:
    """Serialiser of a message that is a Header followed by ``n`` float64 fields.

    ``PoseStamped`` (n = 7: position, orientation x y z w), ``TwistStamped`` and
    ``WrenchStamped`` (6), ``Vector3Stamped`` (3), ``Temperature`` (2: temperature, variance).
    """

    def __init__(self, frame: str, n: int) -> None:
        f = frame.encode()
        layout = _Layout().header(f).prim('d', n, 'values')
        self._pack = layout.build().pack
        self._frame = (len(f) + 1, f)
        self.n = n
        self._batch = _Batch(layout, self.pack(0, [0.0] * n))

    @property
    def batch(self) -> _Batch:
        """The fixed layout of these messages (fields ``sec``, ``nanosec``, ``values``)."""
        return self._batch

    def pack(self, ns: int, values: Sequence[float]) -> bytes:
        """CDR bytes of the message stamped ``ns`` with the ``n`` ``values``."""
        sec, nsec = divmod(int(ns), _NS)
        return self._pack(ENCAPSULATION, sec, nsec, *self._frame, *values)

    def pack_many(self, stamps_ns: ArrayLike, values: ArrayLike
                  ) -> tuple[bytes, NDArray[np.int64]]:
        """``(buf, offsets)`` of N messages: ``stamps_ns`` (N,) [ns], ``values`` (N, n)."""
        sec, nsec = _stamps(stamps_ns)
        v = _columns('values', values, sec.size, self.n)
        return self._batch.pack(sec.size, {'sec': sec, 'nanosec': nsec,
                                           'values': v if self.n > 1 else v[:, 0]})


class JointStates:
    """Serialiser of ``sensor_msgs/JointState`` with a fixed frame and joint names."""

    def __init__(self, frame: str, names: Sequence[str]) -> None:
        self._f = frame.encode()
        self._names = tuple(n.encode() for n in names)
        self._const: list[Any] = [len(self._f) + 1, self._f, len(self._names)]
        for n in self._names:
            self._const += (len(n) + 1, n)
        self._packs: dict[tuple[int, int, int], Callable[..., bytes]] = {}
        self._batches: dict[tuple[int, int, int], _Batch] = {}

    def _layout(self, key: tuple[int, int, int]) -> _Layout:
        lay = _Layout().header(self._f).prim('I')
        for name in self._names:
            lay.string(len(name))
        return lay.double_seq(key[0], 'position').double_seq(key[1], 'velocity').double_seq(
            key[2], 'effort')

    def _struct(self, key: tuple[int, int, int]) -> Callable[..., bytes]:
        pack = self._layout(key).build().pack
        self._packs[key] = pack
        return pack

    def pack(self, ns: int, position: Any, velocity: Any, effort: Any) -> bytes:
        """CDR bytes stamped ``ns``; arrays or sequences of floats (``effort`` may be empty)."""
        p, v, e = _floats(position), _floats(velocity), _floats(effort)
        key = (len(p), len(v), len(e))
        pack = self._packs.get(key) or self._struct(key)
        sec, nsec = divmod(int(ns), _NS)
        return pack(ENCAPSULATION, sec, nsec, *self._const, key[0], *p, key[1], *v, key[2], *e)

    def batch(self, key: tuple[int, int, int]) -> _Batch:
        """The fixed layout of the messages with ``key`` = (len(position), len(velocity),
        len(effort)) (fields ``sec``, ``nanosec`` and the non-empty vectors)."""
        batch = self._batches.get(key)
        if batch is None:
            template = self.pack(0, *(np.zeros(m) for m in key))
            batch = self._batches[key] = _Batch(self._layout(key), template)
        return batch

    def pack_many(self, stamps_ns: ArrayLike, position: ArrayLike, velocity: ArrayLike,
                  effort: ArrayLike) -> tuple[bytes, NDArray[np.int64]]:
        """``(buf, offsets)`` of N messages: ``stamps_ns`` (N,) [ns]; ``position``,
        ``velocity``, ``effort`` of shape (N, m) each (m may differ between them; (N, 0) for an
        empty sequence)."""
        sec, nsec = _stamps(stamps_ns)
        n = sec.size
        cols = {}
        for name, given in (('position', position), ('velocity', velocity),
                            ('effort', effort)):
            a = np.asarray(given, dtype=np.float64)
            if a.ndim != 2 or a.shape[0] != n:
                raise ValueError(f'{name} must have shape ({n}, m), got {a.shape}')
            cols[name] = a
        key = (cols['position'].shape[1], cols['velocity'].shape[1], cols['effort'].shape[1])
        batch = self.batch(key)
        values: dict[str, Any] = {'sec': sec, 'nanosec': nsec}
        for (name, a), m in zip(cols.items(), key):
            if m:
                values[name] = a if m > 1 else a[:, 0]
        return batch.pack(n, values)


_CLOCK_LAYOUT = _Layout().prim('i', name='sec').prim('I', name='nanosec')
_CLOCK = _CLOCK_LAYOUT.build()


def clock(ns: int) -> bytes:
    """``rosgraph_msgs/Clock``."""
    sec, nsec = divmod(int(ns), _NS)
    return _CLOCK.pack(ENCAPSULATION, sec, nsec)


CLOCK_BATCH = _Batch(_CLOCK_LAYOUT, clock(0))


def clock_many(stamps_ns: ArrayLike) -> tuple[bytes, NDArray[np.int64]]:
    """N ``rosgraph_msgs/Clock`` messages: ``(buf, offsets)``."""
    sec, nsec = _stamps(stamps_ns)
    return CLOCK_BATCH.pack(sec.size, {'sec': sec, 'nanosec': nsec})


_STAMPED: dict[tuple[str, int], Stamped] = {}
_JOINT_STATES: dict[tuple[str, tuple[str, ...]], JointStates] = {}


def _stamped(frame: str, n: int) -> Stamped:
    s = _STAMPED.get((frame, n))
    if s is None:
        s = _STAMPED[frame, n] = Stamped(frame, n)
    return s


def pose_stamped(ns: int, frame: str, p: Any, quat: Any) -> bytes:
    """``geometry_msgs/PoseStamped``: position ``p`` (3), orientation ``quat`` [x, y, z, w]."""
    return _stamped(frame, 7).pack(ns, _floats(p)[:3] + _floats(quat)[:4])


def twist_stamped(ns: int, frame: str, V: Any) -> bytes:
    """``geometry_msgs/TwistStamped``: ``V = [vx, vy, vz, wx, wy, wz]``."""
    return _stamped(frame, 6).pack(ns, _floats(V)[:6])


def wrench_stamped(ns: int, frame: str, F: Any) -> bytes:
    """``geometry_msgs/WrenchStamped``: ``F = [fx, fy, fz, tx, ty, tz]``."""
    return _stamped(frame, 6).pack(ns, _floats(F)[:6])


def vector3_stamped(ns: int, frame: str, v: Any) -> bytes:
    """``geometry_msgs/Vector3Stamped``."""
    return _stamped(frame, 3).pack(ns, _floats(v)[:3])


def temperature(ns: int, frame: str, value: float, variance: float) -> bytes:
    """``sensor_msgs/Temperature``: temperature [°C] and its variance."""
    return _stamped(frame, 2).pack(ns, (float(value), float(variance)))


def _joint_states(frame: str, names: Sequence[str]) -> JointStates:
    key = (frame, tuple(names))
    js = _JOINT_STATES.get(key)
    if js is None:
        js = _JOINT_STATES[key] = JointStates(frame, names)
    return js


def joint_state(ns: int, frame: str, names: Sequence[str], position: Any, velocity: Any,
                effort: Any) -> bytes:
    """``sensor_msgs/JointState`` (``effort`` may be empty)."""
    return _joint_states(frame, names).pack(ns, position, velocity, effort)


def joint_state_many(stamps_ns: ArrayLike, frame: str, names: Sequence[str],
                     position: ArrayLike, velocity: ArrayLike, effort: ArrayLike
                     ) -> tuple[bytes, NDArray[np.int64]]:
    """N ``sensor_msgs/JointState`` messages (see :meth:`JointStates.pack_many`)."""
    return _joint_states(frame, names).pack_many(stamps_ns, position, velocity, effort)


def pose_stamped_many(stamps_ns: ArrayLike, frame: str, p: ArrayLike, quat: ArrayLike
                      ) -> tuple[bytes, NDArray[np.int64]]:
    """N ``geometry_msgs/PoseStamped``: ``p`` (N, 3), ``quat`` (N, 4) [x, y, z, w]."""
    n = np.asarray(stamps_ns).shape[0]
    values = np.hstack((_columns('p', p, n, 3), _columns('quat', quat, n, 4)))
    return _stamped(frame, 7).pack_many(stamps_ns, values)


def twist_stamped_many(stamps_ns: ArrayLike, frame: str, V: ArrayLike
                       ) -> tuple[bytes, NDArray[np.int64]]:
    """N ``geometry_msgs/TwistStamped``: ``V`` (N, 6) = [vx, vy, vz, wx, wy, wz]."""
    return _stamped(frame, 6).pack_many(stamps_ns, V)


def wrench_stamped_many(stamps_ns: ArrayLike, frame: str, F: ArrayLike
                        ) -> tuple[bytes, NDArray[np.int64]]:
    """N ``geometry_msgs/WrenchStamped``: ``F`` (N, 6) = [fx, fy, fz, tx, ty, tz]."""
    return _stamped(frame, 6).pack_many(stamps_ns, F)


def vector3_stamped_many(stamps_ns: ArrayLike, frame: str, v: ArrayLike
                         ) -> tuple[bytes, NDArray[np.int64]]:
    """N ``geometry_msgs/Vector3Stamped``: ``v`` (N, 3)."""
    return _stamped(frame, 3).pack_many(stamps_ns, v)


def temperature_many(stamps_ns: ArrayLike, frame: str, value: ArrayLike, variance: ArrayLike
                     ) -> tuple[bytes, NDArray[np.int64]]:
    """N ``sensor_msgs/Temperature``: ``value`` (N,) [°C], ``variance`` (N,)."""
    n = np.asarray(stamps_ns).shape[0]
    values = np.stack((_columns('value', value, n, None),
                       _columns('variance', variance, n, None)), axis=1)
    return _stamped(frame, 2).pack_many(stamps_ns, values)


_MULTI_ARRAY: dict[int, Callable[..., bytes]] = {}


def float64_multi_array(data: Any) -> bytes:
    """``std_msgs/Float64MultiArray`` with an empty layout (no dims, data_offset 0)."""
    d = _floats(data)
    pack = _MULTI_ARRAY.get(len(d))
    if pack is None:
        # layout: dim (empty sequence of MultiArrayDimension), data_offset; then data.
        pack = _MULTI_ARRAY[len(d)] = _Layout().prim('I').prim('I').double_seq(len(d)).build(
            ).pack
    return pack(ENCAPSULATION, 0, 0, len(d), *d)


_MULTI_ARRAY_BATCH: dict[int, _Batch] = {}


def multi_array_batch(m: int) -> _Batch:
    """The fixed layout of ``Float64MultiArray`` messages of ``m`` elements (field ``data``)."""
    batch = _MULTI_ARRAY_BATCH.get(m)
    if batch is None:
        layout = _Layout().prim('I').prim('I').double_seq(m, 'data')
        batch = _MULTI_ARRAY_BATCH[m] = _Batch(layout, float64_multi_array(np.zeros(m)))
    return batch


def float64_multi_array_many(data: ArrayLike) -> tuple[bytes, NDArray[np.int64]]:
    """N ``std_msgs/Float64MultiArray`` of m elements each (empty layout): ``data`` (N, m)."""
    d = np.asarray(data, dtype=np.float64)
    if d.ndim != 2:
        raise ValueError(f'data must have shape (N, m), got {d.shape}')
    m = d.shape[1]
    return multi_array_batch(m).pack(d.shape[0], {'data': d if m > 1 else d[:, 0]} if m else {})


_F64_LAYOUT = _Layout().prim('d', name='data')
_F64 = _F64_LAYOUT.build()
_BOOL = _Layout().prim('B').build()


def float64(value: float) -> bytes:
    """``std_msgs/Float64``."""
    return _F64.pack(ENCAPSULATION, float(value))


F64_BATCH = _Batch(_F64_LAYOUT, float64(0.0))


def float64_many(values: ArrayLike) -> tuple[bytes, NDArray[np.int64]]:
    """N ``std_msgs/Float64``: ``values`` (N,)."""
    v = np.asarray(values, dtype=np.float64)
    if v.ndim != 1:
        raise ValueError(f'values must have shape (N,), got {v.shape}')
    return F64_BATCH.pack(v.size, {'data': v})


def boolean(value: bool) -> bytes:
    """``std_msgs/Bool``."""
    return _BOOL.pack(ENCAPSULATION, 1 if value else 0)


_U32 = struct.Struct('<I')


def string(value: str) -> bytes:
    """``std_msgs/String`` (UTF-8)."""
    b = value.encode()
    return b''.join((ENCAPSULATION, _U32.pack(len(b) + 1), b, b'\x00'))


class TfMessage:
    """Serialiser of ``tf2_msgs/TFMessage`` with fixed (parent, child) frame pairs.

    Every transform carries the same stamp (what a publisher of one tree snapshot writes); for
    a stamp per transform use :func:`tf_message`.
    """

    def __init__(self, pairs: Sequence[tuple[str, str]]) -> None:
        self.pairs = tuple((str(p), str(c)) for p, c in pairs)
        self._pack = _tf_layout(self.pairs)
        self._const = [(len(p.encode()) + 1, p.encode(), len(c.encode()) + 1, c.encode())
                       for p, c in self.pairs]

    def pack(self, ns: int, values: Any) -> bytes:
        """CDR bytes stamped ``ns`` of ``7 n`` values ``[tx, ty, tz, qx, qy, qz, qw] * n``."""
        v = _floats(values)
        if len(v) != 7 * len(self.pairs):
            raise ValueError(f'values has {len(v)} elements, expected {7 * len(self.pairs)} '
                             f'(7 per transform, {len(self.pairs)} transforms)')
        sec, nsec = divmod(int(ns), _NS)
        args: list[Any] = [ENCAPSULATION, len(self.pairs)]
        for k, const in enumerate(self._const):
            args += (sec, nsec, *const, *v[7 * k:7 * k + 7])
        return self._pack(*args)


_TF_LAYOUTS: dict[tuple[tuple[str, str], ...], Callable[..., bytes]] = {}


def _tf_layout(pairs: tuple[tuple[str, str], ...]) -> Callable[..., bytes]:
    pack = _TF_LAYOUTS.get(pairs)
    if pack is None:
        lay = _Layout().prim('I')
        for parent, child in pairs:
            # TransformStamped: header, child_frame_id, translation (3 d), rotation (4 d).
            lay.header(parent.encode()).string(len(child.encode())).prim('d', 7)
        pack = _TF_LAYOUTS[pairs] = lay.build().pack
    return pack


def transform_values(X: NDArray[np.float64]) -> tuple[float, ...]:
    """``[tx, ty, tz, qx, qy, qz, qw]`` of a 4×4 pose (quaternion with ``qw >= 0``, the kernels'
    ``launch_scripts.common.math_kernel.quat_from_rot``): a transform as :func:`tf_message`
    takes it."""
    from launch_scripts.common.math_kernel import quat_from_rot   # numba, loaded when used
    quat = np.empty(4)
    quat_from_rot(np.ascontiguousarray(X[:3, :3], dtype=np.float64), quat)
    return tuple(float(v) for v in X[:3, 3]) + tuple(float(v) for v in quat)


def tf_message(transforms: Sequence[tuple[int, str, str, Sequence[float]]]) -> bytes:
    """``tf2_msgs/TFMessage`` of ``(stamp_ns, parent, child, [tx, ty, tz, qx, qy, qz, qw])``."""
    pairs = tuple((str(p), str(c)) for _, p, c, _ in transforms)
    args: list[Any] = [ENCAPSULATION, len(pairs)]
    for ns, parent, child, values in transforms:
        v = _floats(values)
        if len(v) != 7:
            raise ValueError(f'transform {parent} -> {child} has {len(v)} values, expected 7 '
                             '(tx, ty, tz, qx, qy, qz, qw)')
        sec, nsec = divmod(int(ns), _NS)
        p, c = parent.encode(), child.encode()
        args += (sec, nsec, len(p) + 1, p, len(c) + 1, c, *v)
    return _tf_layout(pairs)(*args)


class Marker(NamedTuple):
    """One ``visualization_msgs/Marker`` (Jazzy), every field; arrays as numpy or sequences.

    ``pose`` is ``[x, y, z, qx, qy, qz, qw]``, ``scale`` 3, ``color`` RGBA (float32 on the wire),
    ``points`` (n, 3) [m], ``colors`` (n, 4), ``uv_coordinates`` (n, 2); the texture is a
    ``sensor_msgs/CompressedImage`` (stamp, frame, format, data), the mesh file a
    ``visualization_msgs/MeshFile`` (filename, data).
    """

    frame_id: str = ''
    stamp_ns: int = 0
    ns: str = ''
    id: int = 0
    type: int = 0
    action: int = 0
    pose: Sequence[float] = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)
    scale: Sequence[float] = (1.0, 1.0, 1.0)
    color: Sequence[float] = (1.0, 1.0, 1.0, 1.0)
    lifetime_ns: int = 0
    frame_locked: bool = False
    points: Any = ()
    colors: Any = ()
    texture_resource: str = ''
    texture_stamp_ns: int = 0
    texture_frame_id: str = ''
    texture_format: str = ''
    texture_data: bytes = b''
    uv_coordinates: Any = ()
    text: str = ''
    mesh_resource: str = ''
    mesh_file_name: str = ''
    mesh_file_data: bytes = b''
    mesh_use_embedded_materials: bool = False


# visualization_msgs/Marker type and action constants.
ARROW, CUBE, SPHERE, CYLINDER, LINE_STRIP, LINE_LIST, CUBE_LIST, SPHERE_LIST, POINTS = range(9)
TEXT_VIEW_FACING, MESH_RESOURCE, TRIANGLE_LIST, ARROW_STRIP = 9, 10, 11, 12
ADD, DELETE, DELETEALL = 0, 2, 3

_ZEROS = tuple(bytes(n) for n in range(8))
_II = struct.Struct('<iI')


class _Writer:
    """Appends CDR fields to a buffer with the XCDR1 alignment (from the header's end)."""

    __slots__ = ('buf',)

    def __init__(self) -> None:
        self.buf = bytearray(ENCAPSULATION)

    def align(self, size: int) -> None:
        pad = -(len(self.buf) - 4) % size
        if pad:
            self.buf += _ZEROS[pad]

    def u32(self, value: int) -> None:
        self.align(4)
        self.buf += _U32.pack(value)

    def string(self, value: str) -> None:
        b = value.encode()
        self.u32(len(b) + 1)
        self.buf += b
        self.buf += b'\x00'

    def octets(self, data: bytes) -> None:
        """A ``uint8[]``: count, then the bytes (no alignment)."""
        self.u32(len(data))
        self.buf += data

    def header(self, ns: int, frame: str) -> None:
        self.align(4)
        self.buf += _II.pack(*divmod(int(ns), _NS))
        self.string(frame)

    def float64_rows(self, rows: Any, width: int) -> None:
        """A sequence of messages of ``width`` float64 fields (Point: 3)."""
        arr = np.ascontiguousarray(rows, dtype='<f8').reshape(-1)
        n = arr.size // width
        if arr.size != n * width:
            raise ValueError(f'points must have {width} values per row, got {arr.size} values')
        self.u32(n)
        if n:
            self.align(8)
            self.buf += arr.tobytes()

    def float32_rows(self, rows: Any, width: int) -> None:
        """A sequence of messages of ``width`` float32 fields (ColorRGBA: 4, UVCoordinate: 2)."""
        flat = _floats(np.asarray(rows, dtype=np.float64).reshape(-1)) if len(rows) else []
        n = len(flat) // width
        if len(flat) != n * width:
            raise ValueError(f'rows must have {width} values each, got {len(flat)} values')
        self.u32(n)
        if n:
            self.align(4)
            self.buf += struct.pack(f'<{len(flat)}f', *flat)


_HEADS: dict[tuple[int, str, str], Callable[..., bytes]] = {}


def _head(offset: int, frame: str, ns: str) -> Callable[..., bytes]:
    """Packer of a Marker's fields from ``header`` to ``frame_locked`` starting at ``offset``
    (mod 8) from the end of the encapsulation header: one ``struct`` call with the padding."""
    key = (offset % 8, frame, ns)
    pack = _HEADS.get(key)
    if pack is None:
        if len(_HEADS) > 4096:  # bounded: a caller with ever new names gets no unbounded cache
            _HEADS.clear()
        lay = _Layout()
        lay.fmt, lay.pos = ['<'], offset % 8
        lay.header(frame.encode()).string(len(ns.encode())).prim('i', 3).prim('d', 10)
        pack = _HEADS[key] = lay.prim('f', 4).prim('i').prim('I').prim('B').build().pack
    return pack


def _empty_runs() -> tuple[tuple[bytes, ...], tuple[bytes, ...]]:
    """Bytes of the default texture/uv fields and of the default mesh fields, for each start
    offset mod 4 (the largest alignment inside them is 4)."""
    first: list[bytes] = []
    second: list[bytes] = []
    for r in range(4):
        for out, fields in ((first, 'texture'), (second, 'mesh')):
            w = _Writer()
            w.buf += bytes(r)
            start = len(w.buf)
            if fields == 'texture':
                w.string('')
                w.header(0, '')
                w.string('')
                w.octets(b'')
                w.u32(0)
            else:
                w.string('')
                w.string('')
                w.octets(b'')
            out.append(bytes(w.buf[start:]))
    return tuple(first), tuple(second)


_TEXTURE_DEFAULT, _MESH_DEFAULT = _empty_runs()


def _marker(w: _Writer, m: Marker) -> None:
    buf = w.buf
    sec, nsec = divmod(int(m.stamp_ns), _NS)
    lsec, lnsec = divmod(int(m.lifetime_ns), _NS)
    f, n = m.frame_id.encode(), m.ns.encode()
    buf += _head(len(buf) - 4, m.frame_id, m.ns)(
        sec, nsec, len(f) + 1, f, len(n) + 1, n, int(m.id), int(m.type), int(m.action),
        *_floats(m.pose)[:7], *_floats(m.scale)[:3], *_floats(m.color)[:4], lsec, lnsec,
        1 if m.frame_locked else 0)
    w.float64_rows(m.points, 3)
    w.float32_rows(m.colors, 4)
    default_texture = (not m.texture_resource and not m.texture_stamp_ns
                       and not m.texture_frame_id and not m.texture_format
                       and not m.texture_data and not len(m.uv_coordinates))
    if default_texture:
        buf += _TEXTURE_DEFAULT[(len(buf) - 4) % 4]
    else:
        w.string(m.texture_resource)
        w.header(m.texture_stamp_ns, m.texture_frame_id)
        w.string(m.texture_format)
        w.octets(bytes(m.texture_data))
        w.float32_rows(m.uv_coordinates, 2)
    w.string(m.text)
    if not m.mesh_resource and not m.mesh_file_name and not m.mesh_file_data:
        buf += _MESH_DEFAULT[(len(buf) - 4) % 4]
    else:
        w.string(m.mesh_resource)
        w.string(m.mesh_file_name)
        w.octets(bytes(m.mesh_file_data))
    buf += b'\x01' if m.mesh_use_embedded_materials else b'\x00'


def marker_array(markers: Sequence[Marker]) -> bytes:
    """``visualization_msgs/MarkerArray`` of ``markers``."""
    w = _Writer()
    w.u32(len(markers))
    for m in markers:
        _marker(w, m)
    return bytes(w.buf)


class MarkerArrayPacker:
    """``visualization_msgs/MarkerArray`` whose first markers are fixed (a scene's static part).

    The fixed markers always start right after the array's count, so their bytes are encoded
    once; :meth:`pack` appends the varying markers. Same bytes as :func:`marker_array`.
    """

    def __init__(self, fixed: Sequence[Marker]) -> None:
        self.fixed = tuple(fixed)
        w = _Writer()
        w.u32(0)
        for m in self.fixed:
            _marker(w, m)
        self._body = bytes(w.buf[8:])  # after the encapsulation header and the count

    def pack(self, markers: Sequence[Marker], *, include_fixed: bool = True) -> bytes:
        """CDR bytes of the fixed markers (when ``include_fixed``) followed by ``markers``."""
        if not include_fixed:
            return marker_array(markers)
        w = _Writer()
        w.u32(len(self.fixed) + len(markers))
        w.buf += self._body
        for m in markers:
            _marker(w, m)
        return bytes(w.buf)
