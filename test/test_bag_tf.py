"""A recorded weld holds the cell for a 3D viewer: /robot_description (transient local, as
robot_state_publisher offers it), /tf_static and /tf that reproduce the recorded TCP pose."""

from __future__ import annotations

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from fsw_robot_sim.structure import catalogue_overrides
from launch_scripts.app.run import run_scenario
from launch_scripts.bags.catalogue import TYPESTORE


def _X(tr):
    """4x4 of a geometry_msgs/Transform (rosbags message)."""
    x, y, z, w = (tr.rotation.x, tr.rotation.y, tr.rotation.z, tr.rotation.w)
    R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                  [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                  [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    X = np.eye(4)
    X[:3, :3], X[:3, 3] = R, (tr.translation.x, tr.translation.y, tr.translation.z)
    return X


def _chain(edges, parent, child):
    """Compose parent -> child through ``edges`` {child: (parent, X)}."""
    X = np.eye(4)
    frame = child
    while frame != parent:
        up, X_up = edges[frame]
        X = X_up @ X
        frame = up
    return X


@pytest.fixture(scope='module')
def weld_bag(tmp_path_factory):
    # /tf is the joint chain of the link-side angles; /tcp_pose also carries the links' and
    # bearings' deflection under the process wrench (test_structure.py): the catalogue robot
    # here, where the two are the same pose.
    out = tmp_path_factory.mktemp('weld') / 'run'
    r = run_scenario('linear_weld', mode='direct', duration=10.0, out=out, report=False,
                     progress=False, overrides=catalogue_overrides())
    assert r.summary['status'] == 'ok'
    return r.bag


@pytest.mark.slow
def test_tf_static_and_tf_compose_world_to_tool_into_the_recorded_tcp_pose(weld_bag):
    static, dynamic, poses = {}, {}, {}
    with AnyReader([weld_bag], default_typestore=TYPESTORE) as reader:
        for conn, ts, raw in reader.messages():
            if conn.topic not in ('/tf_static', '/tf', '/tcp_pose'):
                continue
            msg = reader.deserialize(raw, conn.msgtype)
            if conn.topic == '/tcp_pose':
                poses[ts] = msg.pose
                continue
            for t in msg.transforms:
                stamp = t.header.stamp.sec * 10**9 + t.header.stamp.nanosec
                target = static if conn.topic == '/tf_static' else dynamic.setdefault(stamp, {})
                target[t.child_frame_id] = (t.header.frame_id, _X(t.transform))
    assert {'base_link', 'workpiece', 'ft_sensor', 'tool'} <= set(static)
    assert len(dynamic) == 501   # 50 Hz over 10 s
    worst_p = worst_r = 0.0
    for stamp, edges in dynamic.items():
        X = _chain({**static, **edges}, 'world', 'tool')
        pose = poses[stamp]
        p = np.array([pose.position.x, pose.position.y, pose.position.z])
        q = pose.orientation
        want = _X(type('T', (), {'translation': pose.position, 'rotation': q})())
        worst_p = max(worst_p, float(np.abs(X[:3, 3] - p).max()))
        dR = X[:3, :3].T @ want[:3, :3]
        # Angle of dR, accurate near 0 (arccos of the trace is not: ~1e-8 at 1e-16).
        s = np.linalg.norm([dR[2, 1] - dR[1, 2], dR[0, 2] - dR[2, 0], dR[1, 0] - dR[0, 1]]) / 2
        worst_r = max(worst_r, float(np.arctan2(s, (np.trace(dR) - 1) / 2)))
    print(f'\n/tf chain vs /tcp_pose over {len(dynamic)} stamps: {worst_p:.2e} m, '
          f'{worst_r:.2e} rad')
    assert worst_p < 1e-9 and worst_r < 1e-9


def test_robot_description_is_recorded_once_with_transient_local_qos(weld_bag):
    with AnyReader([weld_bag], default_typestore=TYPESTORE) as reader:
        conns = [c for c in reader.connections if c.topic == '/robot_description']
        assert len(conns) == 1 and conns[0].msgcount == 1
        qos = conns[0].ext.offered_qos_profiles[0]
        assert qos.durability.name == 'TRANSIENT_LOCAL' and qos.reliability.name == 'RELIABLE'
        (_, _, raw), = reader.messages(connections=conns)
        urdf = reader.deserialize(raw, conns[0].msgtype).data
    assert urdf.startswith('<?xml') and '<joint name="a1"' in urdf and 'link="tool"' in urdf
