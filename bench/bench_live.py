"""Live runs of a scenario as a user starts them: start-up (from the command to the first
/clock, the t = 0 of /joint_states), the whole wall time, late plant steps and the verdict of
each run, and their spread (JSON on stdout).

Each run is ``fsw-cell run SCENARIO --mode live --no-report`` in a process of its own, one
after the other (live runs must not share the machine). ``--observer`` adds, in another
process, one plain rclpy node subscribed best effort to every topic of the graph at full rate
(what ``ros2 topic echo`` or a bridge does) to measure what it costs the live budget.
``--foxglove PORT`` serves the run to Foxglove (``--foxglove PORT`` of ``fsw-cell run``) with
one of Foxglove's own clients connected, subscribed to every channel (``test/ts_readers``,
``make ts-readers``): the summary's frames sent and dropped per run. ``--start exec`` starts the
node processes by exec instead of forking them (``FSW_CELL_LIVE_START``).

Usage: python bench/bench_live.py [--scenario short_weld] [--runs 5] [--duration S]
                                  [--observer] [--foxglove PORT] [--start fork|exec]
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = Path(__file__).resolve().parents[1]

OBSERVER = '''
import signal, sys, rclpy
from rclpy.context import Context
from rclpy.experimental import EventsExecutor
from rclpy.qos import qos_profile_sensor_data
from launch_scripts.graph.description import CELL
from launch_scripts.ros.env import apply_defaults
from launch_scripts.ros.msgconv import msg_class
apply_defaults()
ctx = Context()
rclpy.init(context=ctx)
node = rclpy.create_node('observer', context=ctx)
counts = {}
for t in CELL.topics:
    counts[t.name] = 0
    def cb(raw, name=t.name):
        counts[name] += 1
    node.create_subscription(msg_class(t.msgtype), t.name, cb, qos_profile_sensor_data, raw=True)
ex = EventsExecutor(context=ctx)
ex.add_node(node)
stop = []
signal.signal(signal.SIGTERM, lambda *a: stop.append(1))
while not stop:
    ex.spin_once(timeout_sec=0.1)
print(sum(counts.values()), flush=True)
'''


def one_run(scenario: str, duration: float | None, observer: bool, foxglove: int | None = None,
            start: str | None = None) -> dict[str, object]:
    out = Path(tempfile.mkdtemp(prefix='bench_live_')) / 'run'
    env = dict(os.environ)
    if start:
        env['FSW_CELL_LIVE_START'] = start
    obs = None
    if observer:
        obs = subprocess.Popen([sys.executable, '-c', OBSERVER], cwd=ROOT, env=env,
                               stdout=subprocess.PIPE, text=True)
        time.sleep(2.0)   # the observer is up before the cell, as a bridge would be
    cmd = [sys.executable, '-m', 'launch_scripts.app.cli', 'run', scenario, '--mode', 'live',
           '--no-report', '-q', '--out', str(out)]
    if duration:
        cmd += ['--duration', str(duration)]
    viewer = None
    if foxglove:
        cmd += ['--foxglove', str(foxglove)]
        viewer = subprocess.Popen(['node', str(ROOT / 'test' / 'ts_readers' / 'ws_client.mjs'),
                                   f'ws://127.0.0.1:{foxglove}', '--seconds', '600'],
                                  cwd=ROOT, stdout=subprocess.PIPE, text=True)
    t0 = time.monotonic()
    done = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
    wall = time.monotonic() - t0
    viewed = None
    if viewer is not None:
        got = json.loads(viewer.communicate(timeout=60)[0] or '{}')
        viewed = len(got.get('messages', []))
    seen = None
    if obs is not None:
        obs.terminate()
        seen = int((obs.communicate(timeout=30)[0] or '0').strip() or 0)
    s = json.loads((out / 'summary.json').read_text())
    return {'exit': done.returncode, 'status': s['status'], 'reasons': s['reasons'],
            'startup_s': s.get('startup_wall_time'), 'wall_s': wall,
            'late_steps': s.get('late_plant_steps'),
            'late_share': s.get('late_plant_step_share'),
            'max_late_ms': s['node_stats'].get('robot_plant', {}).get('max_late_us', 0) * 1e-3,
            'force_error_rms_filtered': s.get('force_error_rms_filtered'),
            'observer_messages': seen, 'node_start': s.get('node_start'),
            'viewer_messages': viewed, 'foxglove': s.get('foxglove'),
            'startup_steps': s.get('startup_steps')}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--scenario', default='short_weld')
    ap.add_argument('--runs', type=int, default=5)
    ap.add_argument('--duration', type=float, default=None)
    ap.add_argument('--observer', action='store_true')
    ap.add_argument('--foxglove', type=int, default=None, metavar='PORT')
    ap.add_argument('--start', choices=('fork', 'exec'), default=None)
    args = ap.parse_args()
    runs = [one_run(args.scenario, args.duration, args.observer, args.foxglove, args.start)
            for _ in range(args.runs)]
    starts = [r['startup_s'] for r in runs if r['startup_s']]
    print(json.dumps({
        'scenario': args.scenario, 'observer': args.observer, 'foxglove': args.foxglove,
        'runs': runs,
        'startup_s_median': statistics.median(starts) if starts else None,
        'startup_s_max': max(starts) if starts else None,
        'startup_steps_median': {k: statistics.median(r['startup_steps'][k] for r in runs)
                                 for k in (runs[0].get('startup_steps') or {})},
        'ok': sum(r['status'] == 'ok' for r in runs),
        'late_share_max': max((r['late_share'] or 0.0) for r in runs),
        'load_average': os.getloadavg(),
    }, indent=2))


if __name__ == '__main__':
    main()
