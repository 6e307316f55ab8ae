"""Live runs that go wrong: a recorder killed with SIGKILL, a stalled node, a loaded machine
(a killed ``fsw-cell``: test_live_cells.py). Every case runs the real executables, one process
per node."""

from __future__ import annotations

import json
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

from live_helpers import alive, node_processes
import numpy as np
import pytest
import yaml

from launch_scripts.app.run import run_scenario
from launch_scripts.bags.reader import bag_info, read_decoded
from launch_scripts.bags.reindex import reindex

pytestmark = [pytest.mark.slow, pytest.mark.live]


def _start(args, out):
    return subprocess.Popen([sys.executable, '-m', 'launch_scripts.app.cli', 'run', *args,
                             '--out', str(out), '-q'], env=dict(os.environ),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_for(pred, timeout, what):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if pred():
            return
        time.sleep(0.02)  # polling other processes' files; not a synchronisation
    raise AssertionError(f'{what} within {timeout} s')


def test_a_sigkilled_recorder_leaves_a_bag_that_reindex_recovers(tmp_path):
    # The plant stops by itself at 3 s; the recorder is killed as soon as it has the last
    # /clock, before the bag is closed, so the counts of every publisher are the exact number
    # of messages published before the kill.
    out = tmp_path / 'run'
    proc = _start(['short_weld', '--mode', 'live', '--duration', '3', '--no-report'], out)
    meta = out / 'bag' / 'metadata.yaml'
    _wait_for(meta.exists, 120, 'the recorder never opened its bag')
    rec = []
    _wait_for(lambda: rec.extend(node_processes(proc.pid, 'bag_recorder')) or rec, 30,
              'no recorder process')

    _wait_for(lambda: _sim_end(out) >= 2.99, 120, 'the run never reached 3 s')
    os.kill(rec[0], signal.SIGKILL)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 1, stderr
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['status'] == 'failed'
    assert any('bag_recorder' in r or 'reindex' in r for r in summary['reasons']), summary
    published = summary['messages_published']
    with pytest.raises(ValueError, match='fsw-cell reindex'):
        bag_info(out / 'bag')
    result = reindex(out / 'bag')
    recovered = sum(t.count for t in bag_info(out / 'bag').topics)
    print(f'\nrecorder SIGKILLed at 3 s: {recovered} of {published} messages recovered '
          f'({100 * recovered / published:.2f} %); {result}')
    assert recovered >= 0.99 * published
    msgs = read_decoded(out / 'bag', ['/clock'])
    assert len(msgs['/clock']) > 0.99 * 3.0 / 0.004


def _sim_end(out):
    """End [s] of the recorded messages by the bag's metadata.yaml (kept current by the
    recorder at every chunk it flushes)."""
    try:
        info = yaml.safe_load((out / 'bag' / 'metadata.yaml').read_text())
        info = info['rosbag2_bagfile_information']
        if not info['message_count']:
            return 0.0
        return (info['starting_time']['nanoseconds_since_epoch']
                + info['duration']['nanoseconds']) * 1e-9
    except (OSError, KeyError, TypeError, yaml.YAMLError):
        return 0.0


def _burn(seconds):
    return subprocess.Popen([sys.executable, '-c', 'import time\nend = time.time() + '
                             f'{seconds}\nwhile time.time() < end: pass'])


def test_a_loaded_machine_gives_a_stable_live_run_or_says_it_failed(tmp_path):
    # 8 s: the plunge and force control switched on (the unstable runs seen under load went
    # unstable at 6.5 s).
    direct = run_scenario('short_weld', mode='direct', duration=8.0, out=tmp_path / 'direct',
                          report=False, progress=False)

    burners = [_burn(40.0), _burn(40.0)]
    try:
        live = run_scenario('short_weld', mode='live', duration=8.0, out=tmp_path / 'live',
                            report=False, progress=False)
    finally:
        for b in burners:
            b.kill()
    s = live.summary
    late = s.get('late_plant_steps')
    print(f"\nlive under two CPU burners: status {s['status']}, {late} late plant steps "
          f"({100 * s.get('late_plant_step_share', 0):.3f} %), reasons {s['reasons']}")
    assert s['status'] in ('ok', 'failed')
    if s['status'] == 'failed':
        assert s['reasons'], 'a failed run names why'
        return
    # Stable: the axial force stays in the envelope of the direct run.

    def peak(bag):
        w = read_decoded(bag, ['/fsw/wrench'])['/fsw/wrench']
        return float(np.max([-m.wrench.force.z for _, m in w]))
    assert peak(live.bag) <= 1.05 * peak(direct.bag) + 200.0
    assert Path(live.bag).exists()


@pytest.mark.parametrize('node,text', [
    ('force_controller', 'force_controller: stalled, no output for '),
    ('robot_plant', 'robot_plant: stalled, a step '),
])
def test_a_node_that_stalls_half_a_second_fails_the_live_run_naming_it(tmp_path, node, text):
    # SIGSTOP for 0.5 s (a stuck callback, a swapped-out process): every message still
    # arrives afterwards, and the run said ok before the stall rule.
    out = tmp_path / 'run'
    proc = _start(['short_weld', '--mode', 'live', '--duration', '4', '--no-report'], out)
    _wait_for(lambda: _sim_end(out) >= 2.0, 120, 'the run never reached 2 s')
    pids = [p for p in node_processes(proc.pid, node) if alive(p)]
    assert len(pids) == 1, pids
    os.kill(pids[0], signal.SIGSTOP)
    time.sleep(0.5)
    os.kill(pids[0], signal.SIGCONT)
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 1, stderr
    summary = json.loads((out / 'summary.json').read_text())
    hit = [r for r in summary['reasons'] if r.startswith(text)]
    assert hit, summary['reasons']
    ms = float(hit[0].split(' ms')[0].split()[-1])
    print(f'\n{node} stopped 0.5 s: {hit[0]}')
    assert 400 <= ms <= 1500
