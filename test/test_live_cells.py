"""Two cells in one ROS domain, and what a killed cell leaves behind.

A second run in the domain of a run that is still starting is refused (whichever of the two
is second); a graph that joins the domain during a live run (from where this host's claim on
the domain cannot see it, as another host would) fails that run; a SIGKILLed run's counts
folder and Fast DDS shared-memory files are removed by the next start, and its node processes
die with it.
"""

from __future__ import annotations

import fcntl
import json
import os
from pathlib import Path
import subprocess
import sys
import time

from live_helpers import alive, lost_real_time, node_processes
import pytest

from launch_scripts.ros.leftovers import clean_leftovers, COUNTS_PREFIX, SHM_MIN_AGE

pytestmark = [pytest.mark.slow, pytest.mark.live]
ROOT = Path(__file__).resolve().parents[1]


def _start(out, *args, env=None):
    return subprocess.Popen([sys.executable, '-m', 'launch_scripts.app.cli', 'run', 'short_weld',
                             *args, '--out', str(out), '-q', '--no-report'], cwd=ROOT,
                            env=dict(os.environ, **(env or {})), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def _wait_for(pred, timeout, what):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if pred():
            return
        time.sleep(0.02)  # polling another process's files; not a synchronisation
    raise AssertionError(f'{what} within {timeout} s')


@pytest.mark.parametrize('second', ['live', 'lockstep'])
def test_a_second_cell_in_the_domain_of_a_starting_one_is_refused(tmp_path, second):
    first = _start(tmp_path / 'a', '--mode', 'live', '--duration', '3')
    # Refused while the first is still starting (before any of its nodes exists) ...
    _wait_for((tmp_path / 'a' / 'parameters.yaml').exists, 60, 'the first run never began')
    refused = _start(tmp_path / 'b', '--mode', second, '--duration', '3')
    _, err = refused.communicate(timeout=120)
    domain = os.environ['ROS_DOMAIN_ID']
    assert refused.returncode == 2, err
    line = err.strip().splitlines()[-1]
    assert f'ROS_DOMAIN_ID={domain} is in use on this host by fsw-cell pid {first.pid}' in line
    assert 'short_weld, live' in line and 'another domain' in line
    assert not (tmp_path / 'b' / 'bag').exists()
    # ... and the first runs undisturbed to its end.
    # (A shared machine may cost it real time; nothing else may fail it.)
    _, err = first.communicate(timeout=180)
    summary = json.loads((tmp_path / 'a' / 'summary.json').read_text())
    others = [r for r in summary['reasons'] if not lost_real_time([r])]
    assert first.returncode == 0 or not others, err
    assert summary['sim_time'] == pytest.approx(3.0, abs=0.01)


INTRUDER = '''
import time, rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
ctx = Context()
rclpy.init(context=ctx)
node = rclpy.create_node('fsw_process', context=ctx)
ex = SingleThreadedExecutor(context=ctx)
ex.add_node(node)
end = time.monotonic() + 4.0
while time.monotonic() < end:
    ex.spin_once(timeout_sec=0.1)
'''


def test_a_graph_joining_the_domain_during_a_live_run_fails_it(tmp_path):
    # A participant that never asks (another tool, another host: this host's claim on the
    # domain does not reach it) starts a node of the cell's names mid-run.
    first = _start(tmp_path / 'a', '--mode', 'live', '--duration', '12')
    _wait_for(lambda: _sim_end(tmp_path / 'a') > 1.0, 120, 'the first run never ran')
    intruder = subprocess.Popen([sys.executable, '-c', INTRUDER], env=dict(os.environ))
    _, err = first.communicate(timeout=180)
    intruder.wait(timeout=30)
    assert first.returncode == 1, err
    summary = json.loads((tmp_path / 'a' / 'summary.json').read_text())
    assert summary['status'] == 'failed'
    domain = os.environ['ROS_DOMAIN_ID']
    joined = [r for r in summary['reasons'] if f'another graph joined ROS_DOMAIN_ID={domain}' in r]
    assert joined and "['fsw_process'] twice" in joined[0], summary['reasons']
    assert summary['sim_time'] < 11.0   # stopped when seen, not at the end


def _sim_end(out):
    try:
        import yaml
        info = yaml.safe_load((out / 'bag' / 'metadata.yaml').read_text())
        b = info['rosbag2_bagfile_information']
        return b['duration']['nanoseconds'] * 1e-9
    except (OSError, KeyError, TypeError, ValueError):
        return 0.0


def _zombies(shm=Path('/dev/shm')):
    """Fast DDS lock files in ``shm`` that no process holds (older than the grace period)."""
    out = []
    for p in shm.glob('fastrtps_*_[es]l'):
        try:
            if time.time() - p.stat().st_mtime < SHM_MIN_AGE:
                continue
            with open(p, 'rb') as f:
                fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
            out.append(p.name)
        except OSError:
            pass
    return out


def test_a_sigkilled_cell_takes_its_nodes_along_and_the_next_start_removes_its_files(
        tmp_path):
    out = tmp_path / 'run'
    proc = _start(out, '--mode', 'live', '--duration', '20')
    _wait_for(lambda: _sim_end(out) > 1.0, 120, 'the run never ran')
    nodes = node_processes(proc.pid)
    assert len(nodes) >= 5, nodes   # the four nodes of short_weld and the recorder
    proc.kill()
    proc.wait(timeout=10)
    deadline = time.monotonic() + 5.0
    left_alive = nodes
    while left_alive and time.monotonic() < deadline:
        time.sleep(0.1)  # polling the process table
        left_alive = [p for p in nodes if alive(p)]
    assert not left_alive, f'{len(left_alive)} node processes outlived fsw-cell by 5 s'
    tmp = Path(os.environ.get('TMPDIR', '/tmp'))
    left = list(tmp.glob(f'{COUNTS_PREFIX}{proc.pid}_*'))
    assert left, 'the killed runner left no counts folder (nothing to test)'
    time.sleep(SHM_MIN_AGE + 1.0)   # the node processes die with it, then the grace period
    removed = clean_leftovers()
    print(f'\nleft by a SIGKILLed live run and removed: {removed}')
    assert not any(p.exists() for p in left)
    assert removed['counts_dirs'] >= 1
    assert _zombies() == []
