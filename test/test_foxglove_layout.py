"""docs/foxglove_layout.json: current, every plotted message path exists (topic in the
catalogue, fields of its Jazzy type, numeric at the end), the 3D panel shows the new topics in
the world frame, and the path-deviation user script type-checks with TypeScript and computes on
a bag what the run report computes."""

from __future__ import annotations

import json
from pathlib import Path
import re
import subprocess

import numpy as np
import pytest
from test_foxglove_readers import _node, READERS

from fsw_robot_sim import tf_tree as tft
from launch_scripts.app import foxglove_layout as fl
from launch_scripts.app import report
from launch_scripts.bags.catalogue import TOPICS, TYPESTORE
from launch_scripts.bags.writer import BagWriter
from launch_scripts.common import cdr

REPO = Path(__file__).resolve().parents[1]
NUMERIC = {'float64', 'float32', 'int8', 'int16', 'int32', 'int64', 'uint8', 'uint16', 'uint32',
           'uint64'}
MODIFIERS = {'negative', 'abs', 'rad2deg', 'deg2rad', 'sqrt'}


def test_committed_layout_is_the_generated_one():
    assert (REPO / 'docs' / 'foxglove_layout.json').read_text() == fl.layout_json(), (
        'docs/foxglove_layout.json is stale: run `fsw-cell layout -o docs/foxglove_layout.json`')


def _resolve(path: str) -> str:
    """Type name at the end of a message path (``/topic.field[i].field.@modifier``)."""
    topic = next((t for t in sorted(TOPICS, key=len, reverse=True) if path.startswith(t + '.')),
                 None)
    assert topic is not None, f'{path}: topic not in the catalogue'
    msgtype = TOPICS[topic][0]
    current: tuple = ('msg', msgtype)
    for part in path[len(topic) + 1:].split('.'):
        if part.startswith('@'):
            assert part[1:] in MODIFIERS, f'{path}: unknown modifier {part}'
            continue
        m = re.fullmatch(r'(\w+)(\[\d+\])?', part)
        assert m and current[0] == 'msg', f'{path}: cannot index {part} into {current}'
        fields = dict(TYPESTORE.fielddefs[current[1]][1])
        assert m.group(1) in fields, f'{path}: {current[1]} has no field {m.group(1)}'
        kind, spec = fields[m.group(1)]
        if m.group(2):  # a sequence or array element
            assert kind.name in ('SEQUENCE', 'ARRAY'), f'{path}: {part} is not an array'
            kind, spec = spec[0]
        current = ('msg', spec) if kind.name == 'NAME' else ('base', spec[0])
    assert current[0] == 'base', f'{path}: ends at a message ({current[1]})'
    return current[1]


def test_every_plotted_path_names_a_numeric_field_of_a_catalogue_topic():
    paths = fl.plot_paths(fl.layout())
    assert len(paths) == 15
    for path in paths:
        if path.startswith(fl.SCRIPT_OUTPUT + '.'):
            continue  # the user script's output, checked below
        assert _resolve(path) in NUMERIC, path
    # The check can fail: a wrong field or a message-valued path is refused.
    for bad in ('/fsw/wrench.wrench.force.q', '/fsw/wrench.wrench.force', '/no/topic.data'):
        with pytest.raises(AssertionError):
            _resolve(bad)


def test_every_panel_reads_catalogue_topics_the_live_view_serves():
    # What the live view test checks a connected client receives (test_live_view.py).
    panels = fl.panel_topics(fl.layout())
    assert set(panels) == set(fl.layout()['configById'])
    assert panels['Plot!deviation'] == set(fl.SCRIPT_INPUTS)
    assert set(fl.SCRIPT_INPUTS) == {'/tcp_pose', '/tcp_pose_programmed'}
    assert set().union(*panels.values()) <= set(TOPICS) | {'/robot_description'}


def test_3d_panel_shows_urdf_markers_and_tf_in_world():
    cfg = fl.layout()['configById']['3D!cell']
    assert cfg['followTf'] == 'world'
    assert 'world' in {p for p, _ in tft.STATIC_FRAMES}
    for topic, msgtype in (('/robot_description', 'std_msgs/msg/String'),
                           ('/cell/markers', 'visualization_msgs/msg/MarkerArray')):
        assert cfg['topics'][topic]['visible'] is True
        assert TOPICS[topic][0] == msgtype
    assert TOPICS['/tf'][0] == TOPICS['/tf_static'][0] == 'tf2_msgs/msg/TFMessage'
    # Every panel of the mosaic has a config and vice versa.
    ids = set()

    def walk(node):
        if isinstance(node, str):
            ids.add(node)
        else:
            walk(node['first'])
            walk(node['second'])
    walk(fl.layout()['layout'])
    assert ids == set(fl.layout()['configById'])


def _deviation_bag(path: Path) -> None:
    """A weld along +y at 8.33 mm/s; the actual TCP off by a known lateral and vertical
    amount that varies along the weld, poses every 4 ms (programmed ones first or second)."""
    w = BagWriter(path, {t: TOPICS[t] for t in ('/tcp_pose', '/tcp_pose_programmed')})
    quat = [1.0, 0.0, 0.0, 0.0]
    for k in range(400):
        ns = 30_000_000_000 + 4_000_000 * k
        t = 4e-3 * k
        prog = np.array([1.8, -0.15 + 0.00833 * t, 0.7941])
        actual = prog + [-0.0007 * np.sin(3 * t), 0.0, 0.0002 * np.cos(2 * t) - 0.0023]
        msgs = [('/tcp_pose_programmed', cdr.pose_stamped(ns, 'world', prog, quat)),
                ('/tcp_pose', cdr.pose_stamped(ns, 'world', actual, quat))]
        for topic, raw in (msgs if k % 2 else msgs[::-1]):
            w.write(topic, ns, raw)
    w.close()


def test_path_deviation_user_script_type_checks_and_matches_the_report(tmp_path):
    node = _node()
    layout_file = tmp_path / 'layout.json'
    layout_file.write_text(fl.layout_json())
    bag = tmp_path / 'bag'
    _deviation_bag(bag)
    (mcap,) = bag.glob('*.mcap')
    decoded = tmp_path / 'decoded.json'
    out = subprocess.run([node, str(READERS / 'decode.mjs'), str(mcap)], capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    decoded.write_text(out.stdout)
    out = subprocess.run([node, str(READERS / 'user_script.mjs'), str(layout_file),
                          fl.SCRIPT_ID, str(decoded)], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    res = json.loads(out.stdout)
    assert res['diagnostics'] == []
    assert res['output'] == fl.SCRIPT_OUTPUT and res['inputs'] == ['/tcp_pose',
                                                                   '/tcp_pose_programmed']
    got = {int(r['log_time']): r['value'] for r in res['results']}
    run = report.load_run(bag)
    lat, vert = report.path_deviation(run, -np.inf, np.inf)
    tp = run['pose'][0]
    tq = run['programmed'][0]
    sel = (tp >= tq[0]) & (tp < tq[-1])
    ref = {int(round(t * 1e9)): (la, ve) for t, la, ve in zip(tp[sel], lat, vert)}
    common = sorted(set(got) & set(ref))[2:]  # the script needs two programmed samples first
    assert len(common) > 390
    for ns in common:
        assert got[ns]['lateral'] == pytest.approx(ref[ns][0], abs=1e-9)
        assert got[ns]['vertical'] == pytest.approx(ref[ns][1], abs=1e-9)
        assert got[ns]['lateral_mm'] == pytest.approx(1e3 * got[ns]['lateral'])
    # Left of travel (+y) is -x: the actual TCP at x < programmed gives a positive lateral.
    assert max(got[ns]['lateral'] for ns in common) == pytest.approx(0.0007, abs=2e-5)
    assert np.mean([got[ns]['vertical'] for ns in common]) == pytest.approx(-0.0023, abs=2e-4)


def test_the_type_check_of_the_user_script_can_fail(tmp_path):
    node = _node()
    bad = fl.layout()
    bad['userNodes'][fl.SCRIPT_ID]['sourceCode'] = fl.PATH_DEVIATION_SCRIPT.replace(
        'const speed = Math.hypot(vx, vy);', 'const speed: string = Math.hypot(vx, vy);')
    layout_file = tmp_path / 'layout.json'
    layout_file.write_text(json.dumps(bad))
    decoded = tmp_path / 'decoded.json'
    decoded.write_text(json.dumps({'messages': []}))
    out = subprocess.run([node, str(READERS / 'user_script.mjs'), str(layout_file),
                          fl.SCRIPT_ID, str(decoded)], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    assert any("'number' is not assignable to type 'string'" in d
               for d in json.loads(out.stdout)['diagnostics'])


def test_rviz_config_shows_the_same_topics_frames_and_marker_namespaces():
    import yaml

    from fsw_process_model.markers import IDS
    cfg = yaml.safe_load((REPO / 'docs' / 'fsw_cell.rviz').read_text())
    manager = cfg['Visualization Manager']
    assert manager['Global Options']['Fixed Frame'] == 'world'
    displays = {d['Class']: d for d in manager['Displays']}
    robot = displays['rviz_default_plugins/RobotModel']
    assert robot['Description Source'] == 'Topic'
    assert robot['Description Topic']['Value'] == '/robot_description'
    # What the publisher offers (catalogue kind 'event': reliable, transient local).
    assert TOPICS['/robot_description'][1] == 'event'
    assert robot['Description Topic']['Durability Policy'] == 'Transient Local'
    markers = displays['rviz_default_plugins/MarkerArray']
    assert markers['Topic']['Value'] == '/cell/markers'
    assert set(markers['Namespaces']) == set(IDS)
    frames = {f for pair in tft.STATIC_FRAMES + tft.DYNAMIC_FRAMES for f in pair}
    shown = set(displays['rviz_default_plugins/TF']['Frames']) - {'All Enabled'}
    assert shown <= frames
