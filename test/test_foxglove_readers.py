"""The visualisation topics of a bag decode in Foxglove's own TypeScript readers (@mcap/core,
@foxglove/rosmsg2-serialization) exactly as in rosbags: a tiny MCAP bag with
/robot_description, /tf_static, /tf and /cell/markers (and the topics the layout plots),
written by BagWriter, read by both.

The readers are npm packages pinned in test/ts_readers/package-lock.json and installed into
test/ts_readers/node_modules (git-ignored) by `make test` (`make ts-readers`); Node.js 18 or
newer is needed. This test never skips: a missing Node.js or install is a failure.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
import shutil
import subprocess

import numpy as np
from rosbags.highlevel import AnyReader

from fsw_process_model import markers as mk
from fsw_process_model.params import ProcessParams
from fsw_process_model.workpiece import X_WP
from fsw_robot_sim import tf_tree as tft
from fsw_robot_sim.description import load_robot_params, WELD_POSTURE_Q
from fsw_robot_sim.urdf import urdf_xml
from launch_scripts.bags.catalogue import TOPICS, TYPESTORE
from launch_scripts.bags.writer import BagWriter
from launch_scripts.common import cdr

READERS = Path(__file__).resolve().parent / 'ts_readers'
NEW_TOPICS = ('/robot_description', '/tf_static', '/tf', '/cell/markers')
PLOTTED = ('/fsw/wrench', '/ft_sensor/wrench', '/fsw/force_reference', '/fsw/plunge_depth',
           '/rsi/correction', '/tcp_pose', '/tcp_pose_programmed')


def _write_bag(path: Path) -> None:
    robot = load_robot_params()
    proc = dataclasses.replace(ProcessParams(), profile_feature_start=(0.1,),
                               profile_feature_length=(0.0,), profile_feature_height=(0.001,))
    tree = tft.tf_tree(robot, X_WP(proc))
    params = mk.MarkerParams()
    scene = mk.cell_scene(proc, params, seam_W=np.array([[1.8, -0.15, 0.7941],
                                                         [1.8, 0.15, 0.7941]]))
    tf = cdr.TfMessage(tft.DYNAMIC_FRAMES)
    w = BagWriter(path, {t: TOPICS[t] for t in NEW_TOPICS + PLOTTED})
    w.write('/robot_description', 0, cdr.string(urdf_xml(robot)))
    static = [(0, p, c, v) for p, c, v in tft.static_transforms(tree)]
    w.write('/tf_static', 0, cdr.tf_message(static))
    path_state = mk.path_init()
    for k in range(5):
        ns = 30_000_000_000 + 20_000_000 * k
        q = np.array(WELD_POSTURE_Q) + 1e-3 * k
        w.write('/tf', ns, tf.pack(ns, tft.dynamic_transforms(tree, q)))
        p = np.array([1.8, -0.15 + 0.002 * k, 0.7941])
        path_state = mk.path_step(params, path_state, p)
        w.write('/cell/markers', ns, cdr.marker_array(mk.cell_markers(
            scene, params, stamp_ns=ns, path=path_state, p_WT=p,
            z_T_W=np.array([0.0, 0.0, -1.0]), force_axial=6900.0 + 50.0 * k,
            depth=0.0059 + 1e-5 * k, include_static=k % 2 == 0)))
        F = [1.0, -2.0, -(6900.0 + 50.0 * k), 0.1, 0.2, 0.3]
        w.write('/fsw/wrench', ns, cdr.wrench_stamped(ns, 'tool', F))
        w.write('/ft_sensor/wrench', ns, cdr.wrench_stamped(ns, 'ft_sensor', F))
        w.write('/fsw/plunge_depth', ns, cdr.float64(0.0059 + 1e-5 * k))
        w.write('/rsi/correction', ns, cdr.vector3_stamped(ns, 'tool', [0.0, 0.0, -1e-4 * k]))
        w.write('/tcp_pose', ns, cdr.pose_stamped(ns, 'world', p, [1.0, 0.0, 0.0, 0.0]))
        w.write('/tcp_pose_programmed', ns, cdr.pose_stamped(ns, 'world', p + 1e-4,
                                                             [1.0, 0.0, 0.0, 0.0]))
    w.write('/fsw/force_reference', 30_000_000_000, cdr.float64(7000.0))
    w.close()


def _plain(msg):
    """A rosbags message as nested dicts and lists (the shape of the JSON of decode.mjs)."""
    if isinstance(msg, np.ndarray):
        return [_plain(v) for v in msg.tolist()]
    if isinstance(msg, list):
        return [_plain(v) for v in msg]
    if dataclasses.is_dataclass(msg):
        # The message's fields (its constants, also attributes, are not fields on the wire).
        names = [name for name, _ in TYPESTORE.fielddefs[msg.__msgtype__][1]]
        return {name: _plain(getattr(msg, name)) for name in names}
    if isinstance(msg, float):
        assert math.isfinite(msg)
    return msg


def _node() -> str:
    node = shutil.which('node')
    assert node is not None, 'Node.js (18 or newer) is needed for the Foxglove reader check'
    version = subprocess.run([node, '--version'], capture_output=True, text=True).stdout
    assert int(version.strip().lstrip('v').split('.')[0]) >= 18, f'Node.js {version} < 18'
    assert (READERS / 'node_modules' / '@mcap' / 'core').is_dir(), (
        'the TypeScript readers are not installed: run `make ts-readers` (npm ci in '
        'test/ts_readers)')
    return node


def test_new_topics_decode_in_foxglove_readers_as_in_rosbags(tmp_path):
    node = _node()
    bag = tmp_path / 'bag'
    _write_bag(bag)
    (mcap,) = bag.glob('*.mcap')
    out = subprocess.run([node, str(READERS / 'decode.mjs'), str(mcap)], capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    ts = json.loads(out.stdout)
    with AnyReader([bag], default_typestore=TYPESTORE) as reader:
        ref = [(c.topic, ts_ns, _plain(reader.deserialize(raw, c.msgtype)))
               for c, ts_ns, raw in reader.messages()]
        expected_channels = {c.topic: c.msgtype for c in reader.connections}
    assert {t: c['schema'] for t, c in ts['channels'].items()} == expected_channels
    assert all(c['encoding'] == 'ros2msg' for c in ts['channels'].values())
    got = [(m['topic'], int(m['log_time']), m['message']) for m in ts['messages']]
    assert len(got) == len(ref) == 3 + 8 * 5
    for (t1, s1, m1), (t2, s2, m2) in zip(sorted(got, key=lambda r: (r[1], r[0])),
                                          sorted(ref, key=lambda r: (r[1], r[0]))):
        assert (t1, s1) == (t2, s2)
        assert m1 == m2, t1
    counts = {t: sum(1 for r in ref if r[0] == t) for t in expected_channels}
    assert ts['indexed_counts'] == counts
    assert {t: c['count'] for t, c in ts['channels'].items()} == counts
    # What a Foxglove 3D panel gets: the URDF text, the frames of the TF tree, the markers.
    by_topic = {}
    for topic, _, msg in got:
        by_topic.setdefault(topic, []).append(msg)
    assert by_topic['/robot_description'][0]['data'] == urdf_xml(load_robot_params())
    assert [t['child_frame_id'] for t in by_topic['/tf_static'][0]['transforms']] == [
        'base_link', 'workpiece', 'ft_sensor', 'tool']
    assert [t['child_frame_id'] for t in by_topic['/tf'][0]['transforms']] == [
        'link1', 'link2', 'link3', 'link4', 'link5', 'link6', 'flange']
    first = by_topic['/cell/markers'][0]['markers']
    assert [m['ns'] for m in first] == ['plate', 'seam', 'axial_force', 'plunge_depth']
    assert first[0]['type'] == cdr.TRIANGLE_LIST and first[0]['header']['frame_id'] == 'workpiece'


def test_the_ts_decoder_fails_on_a_damaged_bag(tmp_path):
    # The check above can fail: a bag cut short is refused by Foxglove's stream reader.
    node = _node()
    bag = tmp_path / 'bag'
    _write_bag(bag)
    (mcap,) = bag.glob('*.mcap')
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(mcap.read_bytes()[:-100])
    out = subprocess.run([node, str(READERS / 'decode.mjs'), str(cut)], capture_output=True,
                         text=True, timeout=120)
    assert out.returncode != 0
    assert 'decode.mjs:' in out.stderr
