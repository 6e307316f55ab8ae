"""The Foxglove / Lichtblick layout of a weld bag (``docs/foxglove_layout.json``).

Panels: a 3D view (the URDF from ``/robot_description``, the TF tree, ``/cell/markers``, world
as the display frame) beside five plots — axial force against its reference (the process force
``/fsw/wrench`` and the F/T sensor's ``/ft_sensor/wrench``, ``-force.z``: the axial force is
``-F_z`` in the tool/sensor frame), plunge depth, RSI correction along z_T, path deviation
(lateral and vertical, computed by the layout's user script from ``/tcp_pose`` and
``/tcp_pose_programmed``), and the joint torques. The layout is generated (``fsw-cell layout``)
so that its topic names and message paths are checked against the topic catalogue by the tests.

Pure module (json).
"""

from __future__ import annotations

import json
from typing import Any

SCRIPT_ID = 'path-deviation-script'
SCRIPT_OUTPUT = '/studio_script/path_deviation'

#: Lateral and vertical deviation of the actual TCP from the programmed path, as the run report
#: computes them: the programmed position at the pose's stamp (extrapolated from its two newest
#: samples: the stream gives no later one), lateral = horizontal component perpendicular to the
#: programmed direction of travel (left of travel positive), vertical = along world z [m].
PATH_DEVIATION_SCRIPT = '''\
// Path deviation of the actual TCP (/tcp_pose) from the programmed path (/tcp_pose_programmed).
// lateral [m]: horizontal, perpendicular to the programmed direction of travel (left positive);
// vertical [m]: along world z. Same definition as the fsw_cell run report.
import type { Input } from "./types";

export const inputs = ["/tcp_pose", "/tcp_pose_programmed"];
export const output = "/studio_script/path_deviation";

type Point = { t: number; x: number; y: number; z: number };
type Output = {
  header: { stamp: { sec: number; nanosec: number }; frame_id: string };
  lateral: number;
  vertical: number;
  lateral_mm: number;
  vertical_mm: number;
};

const programmed: Point[] = [];

function point(message: any): Point {
  const s = message.header.stamp;
  const p = message.pose.position;
  return { t: s.sec + 1e-9 * (s.nanosec ?? s.nsec ?? 0), x: p.x, y: p.y, z: p.z };
}

export default function script(
  event: Input<"/tcp_pose"> | Input<"/tcp_pose_programmed">,
): Output | undefined {
  const p = point(event.message);
  if (event.topic === "/tcp_pose_programmed") {
    programmed.push(p);
    if (programmed.length > 2) programmed.shift();
    return undefined;
  }
  if (programmed.length < 2) return undefined;
  const [a, b] = programmed;
  const dt = b.t - a.t;
  const vx = dt > 0 ? (b.x - a.x) / dt : 0;
  const vy = dt > 0 ? (b.y - a.y) / dt : 0;
  const vz = dt > 0 ? (b.z - a.z) / dt : 0;
  const h = p.t - b.t;
  const dx = p.x - (b.x + vx * h);
  const dy = p.y - (b.y + vy * h);
  const dz = p.z - (b.z + vz * h);
  const speed = Math.hypot(vx, vy);
  const lateral = speed > 1e-9 ? (vx * dy - vy * dx) / speed : 0;
  return {
    header: event.message.header,
    lateral,
    vertical: dz,
    lateral_mm: 1e3 * lateral,
    vertical_mm: 1e3 * dz,
  };
}
'''


def _plot(title: str, paths: list[tuple[str, str]], y_label: str) -> dict[str, Any]:
    return {
        'foxglovePanelTitle': title,
        'paths': [{'value': value, 'enabled': True, 'label': label,
                   'timestampMethod': 'headerStamp' if _stamped(value) else 'receiveTime'}
                  for value, label in paths],
        'showLegend': True,
        'legendDisplay': 'floating',
        'showPlotValuesInLegend': True,
        'showXAxisLabels': True,
        'showYAxisLabels': True,
        'isSynced': True,
        'xAxisVal': 'timestamp',
        'sidebarDimension': 240,
        'yAxisLabel': y_label,
    }


def _stamped(path: str) -> bool:
    return not path.startswith(('/fsw/force_reference', '/fsw/plunge_depth'))


def plot_paths(layout: dict[str, Any]) -> list[str]:
    """Every message path the layout's plots draw."""
    return [p['value'] for key, cfg in layout['configById'].items() if key.startswith('Plot!')
            for p in cfg['paths']]


#: The topics the user script reads (its ``inputs`` line).
SCRIPT_INPUTS = tuple(json.loads(next(
    line for line in PATH_DEVIATION_SCRIPT.splitlines()
    if line.startswith('export const inputs = ')).split('=', 1)[1].strip().rstrip(';')))


def panel_topics(layout: dict[str, Any]) -> dict[str, set[str]]:
    """Panel -> the topics it needs messages of to show something: a plot's paths (the user
    script's output by the script's inputs), the 3D panel's topics and TF (``/tf``,
    ``/tf_static``)."""
    out: dict[str, set[str]] = {}
    for key, cfg in layout['configById'].items():
        if key.startswith('Plot!'):
            topics = {p['value'].split('.')[0] for p in cfg['paths']}
            if SCRIPT_OUTPUT in topics:
                topics = (topics - {SCRIPT_OUTPUT}) | set(SCRIPT_INPUTS)
            out[key] = topics
        elif key.startswith('3D!'):
            out[key] = set(cfg['topics']) | {'/tf', '/tf_static'}
    return out


def layout() -> dict[str, Any]:
    """The layout as a dict (the JSON Foxglove and Lichtblick import)."""
    three_d = {
        'cameraState': {'distance': 6.5, 'perspective': True, 'phi': 55.0, 'thetaOffset': 40.0,
                        'targetOffset': [1.2, 0.0, 0.9], 'target': [0.0, 0.0, 0.0],
                        'targetOrientation': [0.0, 0.0, 0.0, 1.0], 'fovy': 45.0, 'near': 0.01,
                        'far': 500.0},
        'followMode': 'follow-pose',
        'followTf': 'world',
        'scene': {'transforms': {'showLabel': False, 'axisScale': 0.15, 'editable': False},
                  'labelScaleFactor': 1.0},
        'transforms': {},
        'topics': {'/robot_description': {'visible': True, 'displayMode': 'visual'},
                   '/cell/markers': {'visible': True}},
        'layers': {'grid': {'layerId': 'foxglove.Grid', 'instanceId': 'grid', 'visible': True,
                            'frameLocked': True, 'label': 'Grid (floor)', 'frameId': 'world',
                            'size': 6, 'divisions': 12, 'lineWidth': 1, 'color': '#248eff66',
                            'position': [1.0, 0.0, 0.0], 'rotation': [0.0, 0.0, 0.0],
                            'order': 1}},
        'publish': {'type': 'point', 'poseTopic': '/move_base_simple/goal',
                    'pointTopic': '/clicked_point', 'poseEstimateTopic': '/initialpose',
                    'poseEstimateXDeviation': 0.5, 'poseEstimateYDeviation': 0.5,
                    'poseEstimateThetaDeviation': 0.26179939},
        'imageMode': {},
        'foxglovePanelTitle': 'cell (URDF, TF, markers)',
    }
    plots = {
        'Plot!force': _plot('axial force vs reference [N]', [
            ('/fsw/wrench.wrench.force.z.@negative', 'axial force (process)'),
            ('/ft_sensor/wrench.wrench.force.z.@negative', 'axial force (F/T sensor)'),
            ('/fsw/force_reference.data', 'reference')], 'N'),
        'Plot!depth': _plot('plunge depth [m]', [
            ('/fsw/plunge_depth.data', 'plunge depth')], 'm'),
        'Plot!rsi': _plot('RSI correction along z_T [m]', [
            ('/rsi/correction.vector.z', 'correction z_T'),
            ('/rsi/correction.vector.x', 'correction x_T'),
            ('/rsi/correction.vector.y', 'correction y_T')], 'm'),
        'Plot!deviation': _plot('path deviation [mm]', [
            (f'{SCRIPT_OUTPUT}.lateral_mm', 'lateral'),
            (f'{SCRIPT_OUTPUT}.vertical_mm', 'vertical')], 'mm'),
        'Plot!torque': _plot('joint torques [N·m]', [
            (f'/joint_states.effort[{j}]', f'a{j + 1}') for j in range(6)], 'N·m'),
    }
    return {
        'configById': {'3D!cell': three_d, **plots},
        'globalVariables': {},
        'userNodes': {SCRIPT_ID: {'name': 'path deviation', 'sourceCode': PATH_DEVIATION_SCRIPT}},
        'playbackConfig': {'speed': 1.0},
        'layout': {
            'direction': 'row', 'splitPercentage': 50, 'first': '3D!cell',
            'second': {
                'direction': 'column', 'splitPercentage': 40,
                'first': {'direction': 'column', 'splitPercentage': 50, 'first': 'Plot!force',
                          'second': 'Plot!depth'},
                'second': {'direction': 'column', 'splitPercentage': 34, 'first': 'Plot!rsi',
                           'second': {'direction': 'column', 'splitPercentage': 50,
                                      'first': 'Plot!deviation', 'second': 'Plot!torque'}},
            },
        },
    }


def layout_json() -> str:
    """The layout as the text of ``docs/foxglove_layout.json``."""
    return json.dumps(layout(), indent=2, ensure_ascii=False) + '\n'
