"""launch_scripts.common.cdr gives the bytes of rosbags' ``serialize_cdr`` for every topic type."""

from __future__ import annotations

import math
import random
import struct

import numpy as np
import pytest

from launch_scripts.bags.catalogue import TOPICS, TYPESTORE
from launch_scripts.common import cdr

T = TYPESTORE.types
FRAMES = ['', 'a', 'ab', 'abc', 'tool', 'world', 'ft_sensor', 'base_link_x', 'a_much_longer_frame']
SPECIAL = [0.0, -0.0, math.nan, math.inf, -math.inf, 5e-324, -1.7976931348623157e308, 1.0,
           -7000.000000000001]
STAMPS = [0, 1, 999_999_999, 1_000_000_000, 4_000_000, 68_000_000_000, 2**31 * 1_000_000_000 - 1]


def _values(rng: random.Random, n: int) -> list[float]:
    out = []
    for _ in range(n):
        r = rng.random()
        if r < 0.3:
            out.append(rng.choice(SPECIAL))
        elif r < 0.6:
            out.append(rng.uniform(-1e4, 1e4))
        else:
            out.append(struct.unpack('<d', rng.getrandbits(64).to_bytes(8, 'little'))[0])
    return out


def _time(ns):
    return T['builtin_interfaces/msg/Time'](sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def _header(ns, frame):
    return T['std_msgs/msg/Header'](stamp=_time(ns), frame_id=frame)


def _vec3(x):
    return T['geometry_msgs/msg/Vector3'](x=x[0], y=x[1], z=x[2])


def _case(msgtype: str, rng: random.Random):
    """(rosbags message, cdr bytes) of one random message of ``msgtype``."""
    ns = rng.choice(STAMPS + [rng.randrange(0, 2**31 * 1_000_000_000)])
    frame = rng.choice(FRAMES)
    if msgtype == 'rosgraph_msgs/msg/Clock':
        return T[msgtype](clock=_time(ns)), cdr.clock(ns)
    if msgtype == 'sensor_msgs/msg/JointState':
        n = rng.choice([0, 1, 6, 7])
        names = [''.join(rng.choice('abcxyz_0123') for _ in range(rng.randrange(0, 9)))
                 for _ in range(n)]
        p, v = _values(rng, n), _values(rng, n)
        e = _values(rng, rng.choice([0, n]))
        msg = T[msgtype](header=_header(ns, frame), name=names, position=np.array(p),
                         velocity=np.array(v), effort=np.array(e, dtype=np.float64))
        as_array = rng.random() < 0.5  # numpy arrays or plain lists give the same bytes
        conv = np.array if as_array else list
        return msg, cdr.joint_state(ns, frame, names, conv(p), conv(v), conv(e))
    if msgtype == 'geometry_msgs/msg/PoseStamped':
        x = _values(rng, 7)
        P = T['geometry_msgs/msg/Pose'](
            position=T['geometry_msgs/msg/Point'](x=x[0], y=x[1], z=x[2]),
            orientation=T['geometry_msgs/msg/Quaternion'](x=x[3], y=x[4], z=x[5], w=x[6]))
        return (T[msgtype](header=_header(ns, frame), pose=P),
                cdr.pose_stamped(ns, frame, np.array(x[:3]), np.array(x[3:])))
    if msgtype == 'geometry_msgs/msg/TwistStamped':
        x = _values(rng, 6)
        tw = T['geometry_msgs/msg/Twist'](linear=_vec3(x[:3]), angular=_vec3(x[3:]))
        return T[msgtype](header=_header(ns, frame), twist=tw), cdr.twist_stamped(
            ns, frame, np.array(x))
    if msgtype == 'geometry_msgs/msg/WrenchStamped':
        x = _values(rng, 6)
        W = T['geometry_msgs/msg/Wrench'](force=_vec3(x[:3]), torque=_vec3(x[3:]))
        return T[msgtype](header=_header(ns, frame), wrench=W), cdr.wrench_stamped(
            ns, frame, np.array(x))
    if msgtype == 'geometry_msgs/msg/Vector3Stamped':
        x = _values(rng, 3)
        return T[msgtype](header=_header(ns, frame), vector=_vec3(x)), cdr.vector3_stamped(
            ns, frame, np.array(x))
    if msgtype == 'sensor_msgs/msg/Temperature':
        x = _values(rng, 2)
        return (T[msgtype](header=_header(ns, frame), temperature=x[0], variance=x[1]),
                cdr.temperature(ns, frame, x[0], x[1]))
    if msgtype == 'std_msgs/msg/Float64MultiArray':
        x = _values(rng, rng.choice([0, 1, 5, 6]))
        msg = T[msgtype](layout=T['std_msgs/msg/MultiArrayLayout'](dim=[], data_offset=0),
                         data=np.array(x, dtype=np.float64))
        return msg, cdr.float64_multi_array(np.array(x))
    if msgtype == 'std_msgs/msg/Float64':
        x = _values(rng, 1)[0]
        return T[msgtype](data=x), cdr.float64(np.float64(x) if rng.random() < 0.5 else x)
    if msgtype == 'std_msgs/msg/Bool':
        b = rng.random() < 0.5
        return T[msgtype](data=b), cdr.boolean(b)
    if msgtype == 'tf2_msgs/msg/TFMessage':
        return _tf_case(rng)
    if msgtype == 'visualization_msgs/msg/MarkerArray':
        return _marker_array_case(rng)
    if msgtype == 'std_msgs/msg/String':
        s = ''.join(rng.choice('abc {}":,.-0123456789_') for _ in range(rng.randrange(0, 40)))
        return T[msgtype](data=s), cdr.string(s)
    raise AssertionError(f'no case for {msgtype}')


def _text(rng: random.Random, n: int = 12) -> str:
    return ''.join(rng.choice('abc_xyz/ {}ü0123') for _ in range(rng.randrange(0, n)))


def _tf_case(rng: random.Random):
    n = rng.choice([0, 1, 4, 7])
    items = []
    for _ in range(n):
        ns = rng.choice(STAMPS)
        items.append((ns, rng.choice(FRAMES), rng.choice(FRAMES), _values(rng, 7)))
    msg = T['tf2_msgs/msg/TFMessage'](transforms=[T['geometry_msgs/msg/TransformStamped'](
        header=_header(ns, parent), child_frame_id=child,
        transform=T['geometry_msgs/msg/Transform'](
            translation=_vec3(v[:3]),
            rotation=T['geometry_msgs/msg/Quaternion'](x=v[3], y=v[4], z=v[5], w=v[6])))
        for ns, parent, child, v in items])
    if items and len({ns for ns, *_ in items}) == 1 and rng.random() < 0.5:
        # One stamp for all: the fixed-frames serialiser of the TF publisher.
        packer = cdr.TfMessage([(p, c) for _, p, c, _ in items])
        return msg, packer.pack(items[0][0], [x for *_, v in items for x in v])
    return msg, cdr.tf_message(items)


F32 = [0.0, -0.0, 1.0, 0.5, -2.25, 1e-3, 3.4e38, math.nan, math.inf, -math.inf, 0.1]


def _f32(rng: random.Random, n: int) -> list[float]:
    return [rng.choice(F32) if rng.random() < 0.5 else rng.uniform(-1e3, 1e3) for _ in range(n)]


def _marker_case(rng: random.Random):
    n_pts = rng.choice([0, 1, 2, 5, 33])
    n_col = rng.choice([0, n_pts])
    n_uv = rng.choice([0, 1, 3])
    kw = dict(frame_id=rng.choice(FRAMES), stamp_ns=rng.choice(STAMPS), ns=_text(rng),
              id=rng.randrange(-2**31, 2**31), type=rng.randrange(0, 13),
              action=rng.choice([0, 2, 3]), pose=_values(rng, 7), scale=_values(rng, 3),
              color=_f32(rng, 4), lifetime_ns=rng.choice([0, 1, 999_999_999, 5_000_000_000]),
              frame_locked=rng.random() < 0.5, points=np.array(_values(rng, 3 * n_pts)).reshape(
                  n_pts, 3), colors=np.array(_f32(rng, 4 * n_col)).reshape(n_col, 4),
              texture_resource=_text(rng), texture_stamp_ns=rng.choice(STAMPS),
              texture_frame_id=rng.choice(FRAMES), texture_format=_text(rng, 5),
              texture_data=rng.randbytes(rng.choice([0, 1, 7])),
              uv_coordinates=[tuple(_f32(rng, 2)) for _ in range(n_uv)], text=_text(rng, 30),
              mesh_resource=_text(rng), mesh_file_name=_text(rng),
              mesh_file_data=rng.randbytes(rng.choice([0, 3])),
              mesh_use_embedded_materials=rng.random() < 0.5)
    if rng.random() < 0.3:
        kw['points'] = [tuple(p) for p in kw['points']]  # sequences serialise the same
    if rng.random() < 0.5:  # the default texture and mesh fields (the encoder's fast path)
        for key in ('texture_resource', 'texture_frame_id', 'texture_format'):
            kw[key] = ''
        kw.update(texture_stamp_ns=0, texture_data=b'', uv_coordinates=[])
    if rng.random() < 0.5:
        kw.update(mesh_resource='', mesh_file_name='', mesh_file_data=b'')
    m = cdr.Marker(**kw)
    point = T['geometry_msgs/msg/Point']
    color = T['std_msgs/msg/ColorRGBA']
    sec, nsec = divmod(m.lifetime_ns, 1_000_000_000)
    msg = T['visualization_msgs/msg/Marker'](
        header=_header(m.stamp_ns, m.frame_id), ns=m.ns, id=m.id, type=m.type, action=m.action,
        pose=T['geometry_msgs/msg/Pose'](
            position=point(x=m.pose[0], y=m.pose[1], z=m.pose[2]),
            orientation=T['geometry_msgs/msg/Quaternion'](x=m.pose[3], y=m.pose[4], z=m.pose[5],
                                                          w=m.pose[6])),
        scale=_vec3(m.scale), color=color(r=m.color[0], g=m.color[1], b=m.color[2],
                                          a=m.color[3]),
        lifetime=T['builtin_interfaces/msg/Duration'](sec=sec, nanosec=nsec),
        frame_locked=m.frame_locked, points=[point(x=p[0], y=p[1], z=p[2]) for p in m.points],
        colors=[color(r=c[0], g=c[1], b=c[2], a=c[3]) for c in m.colors],
        texture_resource=m.texture_resource,
        texture=T['sensor_msgs/msg/CompressedImage'](
            header=_header(m.texture_stamp_ns, m.texture_frame_id), format=m.texture_format,
            data=np.frombuffer(m.texture_data, dtype=np.uint8)),
        uv_coordinates=[T['visualization_msgs/msg/UVCoordinate'](u=u, v=v)
                        for u, v in m.uv_coordinates],
        text=m.text, mesh_resource=m.mesh_resource,
        mesh_file=T['visualization_msgs/msg/MeshFile'](
            filename=m.mesh_file_name, data=np.frombuffer(m.mesh_file_data, dtype=np.uint8)),
        mesh_use_embedded_materials=m.mesh_use_embedded_materials)
    return msg, m


def _marker_array_case(rng: random.Random):
    pairs = [_marker_case(rng) for _ in range(rng.choice([0, 1, 2, 5]))]
    msg = T['visualization_msgs/msg/MarkerArray'](markers=[m for m, _ in pairs])
    return msg, cdr.marker_array([m for _, m in pairs])


@pytest.mark.parametrize('msgtype', sorted({t for t, _ in TOPICS.values()}))
def test_cdr_bytes_equal_rosbags_serialize_cdr_on_varied_values(msgtype):
    rng = random.Random(msgtype)
    for _ in range(300):
        msg, raw = _case(msgtype, rng)
        assert raw == bytes(TYPESTORE.serialize_cdr(msg, msgtype)), msg


def test_cdr_keeps_negative_zero_and_nan_payloads():
    nan = struct.unpack('<d', bytes.fromhex('0100000000f8ff7f'))[0]  # a NaN with a payload
    raw = cdr.wrench_stamped(4_000_000, 'tool', np.array([-0.0, nan, 0.0, 1.0, 2.0, 3.0]))
    msg = T['geometry_msgs/msg/WrenchStamped'](
        header=_header(4_000_000, 'tool'), wrench=T['geometry_msgs/msg/Wrench'](
            force=_vec3([-0.0, nan, 0.0]), torque=_vec3([1.0, 2.0, 3.0])))
    assert raw == bytes(TYPESTORE.serialize_cdr(msg, 'geometry_msgs/msg/WrenchStamped'))
    assert raw[-48:-40] == bytes.fromhex('0000000000000080')
    assert raw[-40:-32] == bytes.fromhex('0100000000f8ff7f')


def test_every_topic_type_has_a_case():
    rng = random.Random(0)
    for msgtype, _ in TOPICS.values():
        _case(msgtype, rng)


def test_the_bytes_the_nodes_publish_decode_in_rclpy_to_the_values_given():
    # The nodes publish cdr bytes through rclpy (publish(bytes)): rclpy's own deserialiser
    # must read them back as the messages they stand for.
    from geometry_msgs.msg import PoseStamped, TwistStamped, Vector3Stamped, WrenchStamped
    from rclpy.serialization import deserialize_message
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState, Temperature
    from std_msgs.msg import Float64, Float64MultiArray, String
    from tf2_msgs.msg import TFMessage
    from visualization_msgs.msg import MarkerArray

    ns = 68_004_000_123
    names = ('a1', 'a2', 'a3', 'a4', 'a5', 'a6')
    q, v = [0.1 * k for k in range(6)], [-0.2 * k for k in range(6)]
    js = deserialize_message(cdr.joint_state(ns, '', names, q, v, ()), JointState)
    assert (js.header.stamp.sec, js.header.stamp.nanosec) == (68, 4_000_123)
    assert list(js.name) == list(names) and list(js.position) == q
    assert list(js.velocity) == v and list(js.effort) == []
    pose = deserialize_message(cdr.pose_stamped(ns, 'world', [1.0, 2.0, 3.0],
                                                [0.0, 0.6, 0.0, 0.8]), PoseStamped)
    assert pose.header.frame_id == 'world' and pose.pose.position.z == 3.0
    assert pose.pose.orientation.y == 0.6 and pose.pose.orientation.w == 0.8
    F = [1.0, -2.0, -7000.5, 0.25, -0.5, 4.0]
    w = deserialize_message(cdr.wrench_stamped(ns, 'ft_sensor', F), WrenchStamped)
    assert w.header.frame_id == 'ft_sensor'
    assert [w.wrench.force.x, w.wrench.force.y, w.wrench.force.z, w.wrench.torque.x,
            w.wrench.torque.y, w.wrench.torque.z] == F
    tw = deserialize_message(cdr.twist_stamped(ns, 'world', F), TwistStamped)
    assert tw.twist.linear.z == -7000.5 and tw.twist.angular.z == 4.0
    c = deserialize_message(cdr.vector3_stamped(ns, 'tool', [0.0, 0.0, -1e-3]), Vector3Stamped)
    assert c.header.frame_id == 'tool' and c.vector.z == -1e-3
    assert deserialize_message(cdr.clock(ns), Clock).clock.nanosec == 4_000_123
    t = deserialize_message(cdr.temperature(ns, 'tool', 412.5, 0.0), Temperature)
    assert t.temperature == 412.5 and t.header.frame_id == 'tool'
    assert deserialize_message(cdr.float64(0.0059), Float64).data == 0.0059
    jac = [3.5e6, 1e5, 0.0, 0.0, 1.0, float(ns)]
    assert list(deserialize_message(cdr.float64_multi_array(jac), Float64MultiArray).data) == jac
    text = '{"mode": "force", "fault": null}'
    assert deserialize_message(cdr.string(text), String).data == text
    tf = deserialize_message(cdr.TfMessage([('world', 'base_link'), ('link6', 'flange')]).pack(
        ns, [0.1, 0.2, 0.3, 0.0, 0.0, 0.6, 0.8, 0.0, 0.0, 0.29, 0.0, 0.0, 0.0, 1.0]), TFMessage)
    assert [(t.header.frame_id, t.child_frame_id) for t in tf.transforms] == [
        ('world', 'base_link'), ('link6', 'flange')]
    assert tf.transforms[0].header.stamp.nanosec == 4_000_123
    assert tf.transforms[0].transform.rotation.z == 0.6
    assert tf.transforms[1].transform.translation.z == 0.29
    markers = [cdr.Marker(frame_id='world', stamp_ns=ns, ns='path', id=3, type=cdr.LINE_STRIP,
                          scale=(0.004, 0.0, 0.0), color=(0.0, 0.5, 1.0, 1.0),
                          points=np.array([[1.8, -0.15, 0.79], [1.8, -0.14, 0.7941]])),
               cdr.Marker(frame_id='tool', ns='depth', id=1, type=cdr.TEXT_VIEW_FACING,
                          text='plunge 5.90 mm', frame_locked=True, lifetime_ns=1_500_000_000)]
    arr = deserialize_message(cdr.marker_array(markers), MarkerArray)
    assert [m.ns for m in arr.markers] == ['path', 'depth']
    assert arr.markers[0].type == 4 and arr.markers[0].points[1].z == 0.7941
    assert arr.markers[0].color.b == 1.0 and arr.markers[0].scale.x == 0.004
    assert arr.markers[1].text == 'plunge 5.90 mm' and arr.markers[1].frame_locked
    assert (arr.markers[1].lifetime.sec, arr.markers[1].lifetime.nanosec) == (1, 500_000_000)


BATCH_TYPES = ['rosgraph_msgs/msg/Clock', 'sensor_msgs/msg/JointState',
               'geometry_msgs/msg/PoseStamped', 'geometry_msgs/msg/TwistStamped',
               'geometry_msgs/msg/WrenchStamped', 'geometry_msgs/msg/Vector3Stamped',
               'sensor_msgs/msg/Temperature', 'std_msgs/msg/Float64',
               'std_msgs/msg/Float64MultiArray']


def _batch_case(msgtype: str, rng: random.Random, n: int):
    """(rosbags messages, per-message bytes, batch (buf, offsets)) of n random messages of one
    fixed layout (frame, names and lengths drawn once)."""
    stamps = np.array([rng.choice(STAMPS + [rng.randrange(-2**31 * 10**9, 2**31 * 10**9)])
                       for _ in range(n)], dtype=np.int64)
    frame = rng.choice(FRAMES)

    def cols(m):
        return np.array([_values(rng, m) for _ in range(n)]).reshape(n, m)
    s = [int(x) for x in stamps]
    if msgtype == 'rosgraph_msgs/msg/Clock':
        return ([T[msgtype](clock=_time(x)) for x in s], [cdr.clock(x) for x in s],
                cdr.clock_many(stamps))
    if msgtype == 'sensor_msgs/msg/JointState':
        m = rng.choice([1, 6, 7])
        names = [f'j{k}' * rng.randrange(1, 4) for k in range(m)]
        p, v, e = cols(m), cols(rng.choice([0, m])), cols(rng.choice([0, m]))
        msgs = [T[msgtype](header=_header(x, frame), name=names, position=p[i],
                           velocity=v[i], effort=e[i]) for i, x in enumerate(s)]
        js = cdr.JointStates(frame, names)
        return (msgs, [js.pack(x, p[i], v[i], e[i]) for i, x in enumerate(s)],
                js.pack_many(stamps, p, v, e))
    if msgtype == 'geometry_msgs/msg/PoseStamped':
        x = cols(7)
        msgs = [T[msgtype](header=_header(t, frame), pose=T['geometry_msgs/msg/Pose'](
            position=T['geometry_msgs/msg/Point'](x=r[0], y=r[1], z=r[2]),
            orientation=T['geometry_msgs/msg/Quaternion'](x=r[3], y=r[4], z=r[5], w=r[6])))
            for t, r in zip(s, x)]
        return (msgs, [cdr.pose_stamped(t, frame, r[:3], r[3:]) for t, r in zip(s, x)],
                cdr.pose_stamped_many(stamps, frame, x[:, :3], x[:, 3:]))
    if msgtype in ('geometry_msgs/msg/TwistStamped', 'geometry_msgs/msg/WrenchStamped'):
        x = cols(6)
        if msgtype.endswith('TwistStamped'):
            msgs = [T[msgtype](header=_header(t, frame), twist=T['geometry_msgs/msg/Twist'](
                linear=_vec3(r[:3]), angular=_vec3(r[3:]))) for t, r in zip(s, x)]
            return (msgs, [cdr.twist_stamped(t, frame, r) for t, r in zip(s, x)],
                    cdr.twist_stamped_many(stamps, frame, x))
        msgs = [T[msgtype](header=_header(t, frame), wrench=T['geometry_msgs/msg/Wrench'](
            force=_vec3(r[:3]), torque=_vec3(r[3:]))) for t, r in zip(s, x)]
        return (msgs, [cdr.wrench_stamped(t, frame, r) for t, r in zip(s, x)],
                cdr.wrench_stamped_many(stamps, frame, x))
    if msgtype == 'geometry_msgs/msg/Vector3Stamped':
        x = cols(3)
        return ([T[msgtype](header=_header(t, frame), vector=_vec3(r)) for t, r in zip(s, x)],
                [cdr.vector3_stamped(t, frame, r) for t, r in zip(s, x)],
                cdr.vector3_stamped_many(stamps, frame, x))
    if msgtype == 'sensor_msgs/msg/Temperature':
        x = cols(2)
        return ([T[msgtype](header=_header(t, frame), temperature=r[0], variance=r[1])
                 for t, r in zip(s, x)],
                [cdr.temperature(t, frame, r[0], r[1]) for t, r in zip(s, x)],
                cdr.temperature_many(stamps, frame, x[:, 0], x[:, 1]))
    if msgtype == 'std_msgs/msg/Float64':
        x = cols(1)[:, 0]
        return ([T[msgtype](data=v) for v in x], [cdr.float64(v) for v in x],
                cdr.float64_many(x))
    m = rng.choice([0, 1, 6])
    x = cols(m)
    layout = T['std_msgs/msg/MultiArrayLayout'](dim=[], data_offset=0)
    return ([T[msgtype](layout=layout, data=r) for r in x],
            [cdr.float64_multi_array(r) for r in x], cdr.float64_multi_array_many(x))


@pytest.mark.parametrize('msgtype', BATCH_TYPES)
def test_batch_bytes_equal_per_message_bytes_and_rosbags_serialize_cdr(msgtype):
    rng = random.Random('batch ' + msgtype)
    for n in (1, 2, 57, 200):
        msgs, singles, (buf, offsets) = _batch_case(msgtype, rng, n)
        assert offsets.shape == (n + 1,) and offsets[0] == 0 and offsets[-1] == len(buf)
        got = [buf[offsets[i]:offsets[i + 1]] for i in range(n)]
        assert got == singles
        assert got == [bytes(TYPESTORE.serialize_cdr(m, msgtype)) for m in msgs]


def test_batch_encoders_refuse_wrong_shapes_and_stamps_outside_int32_seconds():
    with pytest.raises(ValueError, match=r'values must have shape \(2, 6\), got \(2, 5\)'):
        cdr.Stamped('tool', 6).pack_many(np.array([1, 2]), np.zeros((2, 5)))
    with pytest.raises(ValueError, match=r'velocity must have shape \(2, m\), got \(3, 6\)'):
        cdr.JointStates('', ['a']).pack_many(np.array([1, 2]), np.zeros((2, 1)),
                                             np.zeros((3, 6)), np.zeros((2, 0)))
    with pytest.raises(ValueError, match='stamps_ns must lie within int32 seconds'):
        cdr.clock_many(np.array([2**31 * 10**9]))
    with pytest.raises(ValueError, match='stamps_ns must be a 1-D integer array'):
        cdr.clock_many(np.array([1.5]))


def _codec_values(msgtype: str, rng: random.Random, n: int, ragged: bool) -> list:
    """n values of a topic of type ``msgtype`` as its codec takes them
    (``launch_scripts.common.codec``); ``ragged``: vectors of unequal lengths where the type has
    sequences (the bulk encoder falls back on one encode per message)."""
    def vec(m):
        return np.array(_values(rng, m))
    kind = msgtype.rsplit('/', 1)[-1]
    out = []
    for i in range(n):
        if kind == 'Clock':
            out.append(None)
        elif kind == 'JointState':
            m = 0 if ragged and i % 3 == 1 else 6
            out.append((vec(6), vec(m), vec(6) if rng.random() < 0.5 and ragged else ()))
        elif kind == 'PoseStamped':
            out.append((vec(3), vec(4)))
        elif kind in ('TwistStamped', 'WrenchStamped'):
            out.append(vec(6))
        elif kind == 'Vector3Stamped':
            out.append(vec(3))
        elif kind == 'Temperature':
            out.append(tuple(_values(rng, 2)))
        elif kind == 'Float64':
            out.append(_values(rng, 1)[0])
        elif kind == 'Bool':
            out.append(rng.random() < 0.5)
        elif kind == 'String':
            out.append(rng.choice(['', 'weld', '{"a": 1}', 'ü' * rng.randrange(5)]))
        elif kind == 'Float64MultiArray':
            out.append(vec(rng.choice([0, 2, 9]) if ragged else 4))
        else:   # TFMessage, MarkerArray: the block's CDR bytes
            out.append(rng.randbytes(rng.randrange(4, 300)))
    return out


@pytest.mark.parametrize('ragged', [False, True])
def test_codec_encode_many_equals_one_encode_per_message_for_every_topic_of_the_cell(ragged):
    from launch_scripts.graph.description import CELL, codec

    rng = random.Random(f'encode_many {ragged}')
    for topic in CELL.catalogue.values():
        c = codec(topic)
        for n in (1, 3, 250):
            stamps = [rng.choice(STAMPS) for _ in range(n)]
            values = _codec_values(topic.msgtype, rng, n, ragged)
            buf, offsets = c.encode_many(stamps, values)
            assert offsets.dtype == np.int64 and offsets.shape == (n + 1,)
            assert offsets[0] == 0 and offsets[-1] == len(buf)
            assert [buf[offsets[i]:offsets[i + 1]] for i in range(n)] == \
                [c.encode(s, v) for s, v in zip(stamps, values)], topic.name
    empty, off = codec(CELL.catalogue['/clock']).encode_many([], [])
    assert empty == b'' and off.tolist() == [0]
    with pytest.raises(ValueError, match='/clock: 2 stamps for 1 values'):
        codec(CELL.catalogue['/clock']).encode_many([1, 2], [None])
