"""The codecs read what other ROS 2 software puts on the wire, and rclpy reads what they write.

For every topic of the cell: random values made into rclpy messages and serialised by
``rclpy.serialization.serialize_message`` (the reference implementation's bytes, with its
padding and its buffer slack) decode to those values; the bytes of every encoder
deserialise in rclpy to the values given; big-endian CDR (rosbags' serialiser) decodes to the
same values; and what is truly malformed is still refused, naming the reason.
"""

from __future__ import annotations

import struct

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message

from launch_scripts.common.errors import BadMessage
from launch_scripts.graph.description import CELL, codec
from launch_scripts.ros.msgconv import msg_class, ns_to_msg

OBSERVATION = ('tf2_msgs/msg/TFMessage', 'visualization_msgs/msg/MarkerArray')
TOPICS = [t for t in CELL.catalogue.values() if t.msgtype not in OBSERVATION]


def _floats(rng: np.random.Generator, n: int) -> np.ndarray:
    """n float64 of every kind: random bit patterns (NaN payloads, subnormals, inf), -0.0,
    ordinary values."""
    bits = rng.integers(0, 2**63, size=n, dtype=np.int64).view(np.float64)
    normal = rng.normal(scale=1e3, size=n)
    pick = rng.integers(0, 3, size=n)
    out = np.where(pick == 0, bits, normal)
    out[pick == 2] = -0.0
    return out


def _value(topic, rng: np.random.Generator):
    kind = topic.msgtype.rsplit('/', 1)[-1]
    if kind == 'JointState':
        n = len(codec(topic).names)
        return tuple(_floats(rng, n if rng.random() < 0.7 else 0) for _ in range(3))
    if kind == 'PoseStamped':
        return _floats(rng, 3), _floats(rng, 4)
    size = {'TwistStamped': 6, 'WrenchStamped': 6, 'Vector3Stamped': 3}.get(kind)
    if size:
        return _floats(rng, size)
    if kind == 'Temperature':
        return tuple(_floats(rng, 2).tolist())
    if kind == 'Float64':
        return float(_floats(rng, 1)[0])
    if kind == 'Bool':
        return bool(rng.random() < 0.5)
    if kind == 'String':
        return ''.join(rng.choice(list('abcü{}": 0'), size=int(rng.integers(0, 9))))
    if kind == 'Float64MultiArray':
        return _floats(rng, int(rng.choice([0, 1, 6])))
    assert kind == 'Clock', kind
    return None


def _header(msg, topic, ns: int) -> None:
    msg.header.stamp = ns_to_msg(ns)
    msg.header.frame_id = topic.frame


def _to_msg(topic, ns: int, value):
    """The rclpy message that stands for ``value`` stamped ``ns`` on ``topic``."""
    cls = msg_class(topic.msgtype)
    kind = topic.msgtype.rsplit('/', 1)[-1]
    m = cls()
    if kind == 'JointState':
        _header(m, topic, ns)
        m.name = list(codec(topic).names)
        m.position, m.velocity, m.effort = (v.tolist() for v in value)
    elif kind == 'PoseStamped':
        _header(m, topic, ns)
        p, q = value
        m.pose.position.x, m.pose.position.y, m.pose.position.z = p.tolist()
        o = m.pose.orientation
        o.x, o.y, o.z, o.w = q.tolist()
    elif kind in ('TwistStamped', 'WrenchStamped'):
        _header(m, topic, ns)
        a, b = (m.twist.linear, m.twist.angular) if kind == 'TwistStamped' else (
            m.wrench.force, m.wrench.torque)
        a.x, a.y, a.z, b.x, b.y, b.z = value.tolist()
    elif kind == 'Vector3Stamped':
        _header(m, topic, ns)
        m.vector.x, m.vector.y, m.vector.z = value.tolist()
    elif kind == 'Temperature':
        _header(m, topic, ns)
        m.temperature, m.variance = value
    elif kind == 'Clock':
        m.clock = ns_to_msg(ns)
    elif kind == 'Float64MultiArray':
        m.data = value.tolist()
    else:   # Float64, Bool, String
        m.data = value
    return m


def _from_msg(topic, m):
    """``(stamp_ns or None, value)`` of an rclpy message, as the codec gives them."""
    kind = topic.msgtype.rsplit('/', 1)[-1]
    if kind == 'Clock':
        return m.clock.sec * 10**9 + m.clock.nanosec, None
    if not hasattr(m, 'header'):
        data = m.data
        return None, np.array(data) if kind == 'Float64MultiArray' else data
    assert m.header.frame_id == topic.frame
    ns = m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
    if kind == 'JointState':
        assert list(m.name) == list(codec(topic).names)
        return ns, tuple(np.array(v, dtype=np.float64) for v in (m.position, m.velocity,
                                                                 m.effort))
    if kind == 'PoseStamped':
        p, o = m.pose.position, m.pose.orientation
        return ns, (np.array([p.x, p.y, p.z]), np.array([o.x, o.y, o.z, o.w]))
    if kind in ('TwistStamped', 'WrenchStamped'):
        a, b = (m.twist.linear, m.twist.angular) if kind == 'TwistStamped' else (
            m.wrench.force, m.wrench.torque)
        return ns, np.array([a.x, a.y, a.z, b.x, b.y, b.z])
    if kind == 'Vector3Stamped':
        return ns, np.array([m.vector.x, m.vector.y, m.vector.z])
    assert kind == 'Temperature'
    return ns, (m.temperature, m.variance)


def _bits(value):
    """A comparable form of a value: floats by their bit patterns (NaN payloads, -0.0)."""
    if value is None or isinstance(value, (bool, int, str)):
        return value
    if isinstance(value, float):
        return struct.pack('<d', value)
    if isinstance(value, np.ndarray):
        return ('array', np.asarray(value, dtype=np.float64).tobytes())
    return tuple(_bits(v) for v in value)


STAMPS = [0, 1, 4_000_000, 68_004_000_123, 2**31 * 10**9 - 1]


@pytest.mark.parametrize('topic', TOPICS, ids=[t.name for t in TOPICS])
def test_rclpy_serialised_messages_decode_to_their_values(topic):
    rng = np.random.default_rng(abs(hash(topic.name)) % 2**32)
    c = codec(topic)
    for i in range(60):
        ns = STAMPS[i % len(STAMPS)]
        value = _value(topic, rng)
        raw = bytes(serialize_message(_to_msg(topic, ns, value)))
        got_ns, got = c.decode(raw)
        assert _bits(got) == _bits(value), (topic.name, raw.hex())
        if topic.stamped or topic.msgtype.endswith('/Clock'):
            assert got_ns == ns


@pytest.mark.parametrize('topic', TOPICS, ids=[t.name for t in TOPICS])
def test_the_encoders_bytes_deserialise_in_rclpy_to_the_values_given(topic):
    rng = np.random.default_rng(1 + abs(hash(topic.name)) % 2**32)
    c = codec(topic)
    cls = msg_class(topic.msgtype)
    for i in range(60):
        ns = STAMPS[i % len(STAMPS)]
        value = _value(topic, rng)
        got_ns, got = _from_msg(topic, deserialize_message(c.encode(ns, value), cls))
        assert _bits(got) == _bits(value), topic.name
        if got_ns is not None:
            assert got_ns == ns


@pytest.mark.parametrize('topic', TOPICS, ids=[t.name for t in TOPICS])
def test_big_endian_cdr_decodes_to_the_same_values(topic):
    from launch_scripts.bags.catalogue import TYPESTORE as ts
    rng = np.random.default_rng(2 + abs(hash(topic.name)) % 2**32)
    c = codec(topic)
    for i in range(30):
        ns = STAMPS[i % len(STAMPS)]
        value = _value(topic, rng)
        little = c.encode(ns, value)
        msg = ts.deserialize_cdr(little, topic.msgtype)
        big = bytes(ts.serialize_cdr(msg, topic.msgtype, little_endian=False))
        assert big[:2] == b'\x00\x00'
        assert _bits(c.decode(big)) == _bits(c.decode(little)), topic.name


def test_the_dds_forms_of_a_bool_and_a_short_string_decode():
    # What a subscription in another process receives: DDS pads the payload to 4 bytes.
    enable = codec(CELL.catalogue['/fsw/force_control_enable'])
    assert enable.decode(bytes.fromhex('0001000001000000')) == (0, True)
    assert enable.decode(bytes.fromhex('0001000000000000')) == (0, False)
    assert enable.decode(bytes.fromhex('0001000001')) == (0, True)
    phase = codec(CELL.catalogue['/fsw/phase'])
    assert phase.decode(bytes.fromhex('000100000300000061620000')) == (0, 'ab')


def test_truly_malformed_bytes_are_refused_naming_the_reason():
    enable = codec(CELL.catalogue['/fsw/force_control_enable'])
    wrench = codec(CELL.catalogue['/ft_sensor/wrench'])
    js = codec(CELL.catalogue['/joint_states'])
    phase = codec(CELL.catalogue['/fsw/phase'])
    good = wrench.encode(5, np.arange(6.0))
    cases = [
        (enable, b'', 'malformed', 'not a plain CDR encapsulation'),
        (enable, bytes.fromhex('0001000002000000'), 'malformed', 'boolean byte 2'),
        (enable, bytes.fromhex('00010000010000000000000000'), 'length', '13 bytes, expected 5'),
        (enable, bytes.fromhex('0002000001000000'), 'malformed', 'not a plain CDR'),
        (wrench, good[:-1], 'malformed', 'truncated'),
        (wrench, good + bytes(8), 'length', f'{len(good) + 8} bytes'),
        (js, js.encode(0, (np.zeros(6), np.zeros(6), np.zeros(6)))[:-9], 'malformed',
         r'effort: 6 float64 values announced, \d+ bytes'),
        (phase, bytes.fromhex('0001000003000000616263'), 'malformed', 'bad string length 3'),
        (phase, bytes.fromhex('00010000ff00000061626300'), 'malformed', 'bad string length'),
    ]
    for c, raw, reason, text in cases:
        with pytest.raises(BadMessage, match=text) as exc:
            c.decode(raw)
        assert exc.value.reason == reason, (raw.hex(), str(exc.value))


def _row(topic, value):
    """What ``decode_many`` gives for one message's ``value``: its row of the columns."""
    kind = topic.msgtype.rsplit('/', 1)[-1]
    if kind == 'PoseStamped':
        return np.concatenate(value)
    if kind == 'Temperature':
        return np.array(value)
    return value


def _column_rows(topic, values, n):
    """The N rows of ``decode_many``'s columns."""
    if values is None:
        return [None] * n
    if isinstance(values, tuple):   # JointState: position, velocity, effort
        return list(zip(*(list(v) for v in values)))
    if isinstance(values, np.ndarray) and values.ndim == 1:
        return values.tolist()   # Python floats and bools (bit patterns kept)
    return list(values)


@pytest.mark.parametrize('topic', TOPICS, ids=[t.name for t in TOPICS])
def test_decode_many_gives_the_values_of_one_decode_per_message(topic):
    """One view over messages of one layout, message by message otherwise (rclpy's padding,
    big-endian CDR, joint vectors of other lengths): the same stamps and values."""
    from launch_scripts.bags.catalogue import TYPESTORE as ts
    kind = topic.msgtype.rsplit('/', 1)[-1]
    rng = np.random.default_rng(3 + abs(hash(topic.name)) % 2**32)
    c = codec(topic)
    n = 40
    stamps = [STAMPS[i % len(STAMPS)] for i in range(n)]
    first = _value(topic, rng)
    same = [first]   # one layout: the first value's lengths throughout
    while len(same) < n:
        v = _value(topic, rng)
        if kind in ('JointState', 'Float64MultiArray') and _bits(
                [len(x) for x in (v if kind == 'JointState' else [v])]) != _bits(
                [len(x) for x in (first if kind == 'JointState' else [first])]):
            continue
        same.append(v)
    raws = [c.encode(ns, v) for ns, v in zip(stamps, same)]
    mixed = [raws[0]] + [bytes(serialize_message(_to_msg(topic, ns, v))) if i % 3 == 1 else
                         bytes(ts.serialize_cdr(ts.deserialize_cdr(raw, topic.msgtype),
                                                topic.msgtype, little_endian=False))
                         if i % 3 == 2 else raw
                         for i, (ns, v, raw) in enumerate(zip(stamps, same, raws))][1:]
    for batch in (raws, mixed):
        data = np.frombuffer(b''.join(batch), dtype=np.uint8)
        ends = np.cumsum([len(r) for r in batch])
        lo, hi = ends - [len(r) for r in batch], ends
        calls = []
        one = c.decode
        c.decode = lambda raw: calls.append(raw) or one(raw)
        try:
            got_ns, columns = c.decode_many(data, lo, hi)
        finally:
            c.decode = one
        want = [one(r) for r in batch]
        assert got_ns.tolist() == [w[0] for w in want], topic.name
        rows = _column_rows(topic, columns, n)
        assert [_bits(r) for r in rows] == [_bits(_row(topic, w[1])) for w in want], topic.name
        fixed = kind not in ('Bool', 'String')
        # One layout: read as one view (no per-message decode) where the type has a fixed one.
        assert (len(calls) == 0) == (fixed and batch is raws), (topic.name, len(calls))


ONE_LAYOUT = [t for t in TOPICS if t.msgtype.rsplit('/', 1)[-1] in (
    'JointState', 'PoseStamped', 'TwistStamped', 'WrenchStamped', 'Vector3Stamped',
    'Temperature')]


@pytest.mark.parametrize('topic', ONE_LAYOUT, ids=[t.name for t in ONE_LAYOUT])
def test_one_message_of_the_topics_own_layout_is_read_at_once_from_rclpys_bytes(topic):
    """The decoders' fast path (``cdr._Batch.unpack_one``: every byte outside the stamp and the
    values is the topic's own) takes rclpy's bytes of the topic's frame id and names, gives the
    stamp and values of the message, and passes over anything else (another frame id, other
    names or vector lengths, big-endian, more padding than a serialiser adds), which the full
    decoder then reads or refuses."""
    from launch_scripts.bags.catalogue import TYPESTORE as ts
    from launch_scripts.common import cdr
    kind = topic.msgtype.rsplit('/', 1)[-1]
    c = codec(topic)
    rng = np.random.default_rng(9)
    if kind == 'JointState':
        n = len(c.names)
        layout = cdr.JointStates(topic.frame, c.names).batch((n, n, n))
        value = tuple(_floats(rng, n) for _ in range(3))
        flat = np.concatenate(value)
        other = _to_msg(topic, 7, value)
        other.name = [*c.names[:-1], c.names[-1][:-1] + chr(ord(c.names[-1][-1]) ^ 1)]
    else:
        size = {'PoseStamped': 7, 'Temperature': 2, 'Vector3Stamped': 3}.get(kind, 6)
        layout = cdr.Stamped(topic.frame, size).batch
        value = _value(topic, rng)
        flat = np.concatenate(value) if kind == 'PoseStamped' else np.asarray(value)
        other = _to_msg(topic, 7, value)
        other.header.frame_id = topic.frame[:-1] + chr(ord(topic.frame[-1]) ^ 1)
    ns = 68_004_000_123
    raw = bytes(serialize_message(_to_msg(topic, ns, value)))
    fields = layout.unpack_one(raw)
    assert fields is not None, raw.hex()
    assert fields[0] * 10**9 + fields[1] == ns
    assert struct.pack(f'<{flat.size}d', *fields[2:]) == flat.tobytes()
    assert _bits(c.decode(raw)[1]) == _bits(value)
    # The padding is not compared: set to 0xAA, the same values at once.
    own = bytearray(c.encode(ns, value))
    assert layout.pads
    for off, n in layout.pads:
        own[off:off + n] = b'\xaa' * n
    fields_own = layout.unpack_one(bytes(own))
    assert fields_own is not None and struct.pack(f'<{flat.size}d', *fields_own[2:]) == \
        flat.tobytes()
    # Another frame id or joint name of the same length: same size, other bytes.
    foreign = bytes(serialize_message(other))
    assert len(foreign) == len(raw)
    big = bytes(ts.serialize_cdr(ts.deserialize_cdr(raw, topic.msgtype), topic.msgtype,
                                 little_endian=False))
    for bad in (foreign, big, raw + bytes(8), raw[:-1]):
        assert layout.unpack_one(bad) is None
    assert _bits(c.decode(big)[1]) == _bits(value)
    with pytest.raises(BadMessage, match='frame_id' if kind != 'JointState' else 'joint names'):
        c.decode(foreign)
