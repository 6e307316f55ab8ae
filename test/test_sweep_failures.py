"""A sweep survives its failing runs and Ctrl-C.

- Failure isolation: one run of a 4-run sweep has a combination that only fails when the cell
  is built (the loop model's nominal process stiffness above its own upper corner); its row
  carries that error and the other rows are complete.
- Ctrl-C: SIGINT to a ``fsw-cell sweep`` process in the middle of a sweep leaves a readable
  results.csv holding every run the sweep reported finished, exit status 130, and no worker
  process of its local cluster behind (whose every socket listened on 127.0.0.1 only).
"""

from __future__ import annotations

import os
from pathlib import Path
import signal
import subprocess
import sys
import time

import psutil
import pytest
import yaml

from launch_scripts.app import sweep
from launch_scripts.app.sweep_dask import run_sweep, start_client

pytestmark = pytest.mark.slow

BIN = Path(sys.executable).parent
METRICS = ['sim_time', 'messages_published', 'duration']


def _write(tmp_path: Path, doc: dict) -> Path:
    path = tmp_path / 'spec.yaml'
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def test_a_failing_run_is_a_row_with_its_error_and_the_others_are_complete(tmp_path):
    # k_d = 8 MN/m is inside the parameter's own range [1e5, 1e8] but above k_d_hi = 7 MN/m:
    # valid alone, refused by the loop model's box check when the controller is built.
    spec = sweep.load_spec(_write(tmp_path, {
        'scenario': 'short_weld', 'duration': 1.0, 'record': 'summary',
        'grid': {'force_controller.k_d': [3.0e6, 8.0e6, 5.0e6, 2.0e6]}, 'metrics': METRICS}))
    tasks = sweep.expand(spec)
    client, cluster = start_client(workers=2)
    try:
        outcome = run_sweep(spec, tasks, client=client, out=tmp_path, progress=False)
    finally:
        client.close()
        cluster.close()
    assert not outcome.interrupted and outcome.workers == 2
    rows = sweep.read_results(tmp_path / 'results.csv')
    assert [r['run'] for r in rows] == ['0', '1', '2', '3']
    bad = rows[1]
    assert bad['status'] == 'failed'
    assert 'k_d_lo <= k_d <= k_d_hi must hold' in bad['error'] and '8000000.0' in bad['error']
    assert all(bad[m] == '' for m in METRICS)
    for row in rows[:1] + rows[2:]:
        assert row['status'] != 'failed' and row['error'] == '', row
        assert float(row['sim_time']) == pytest.approx(1.0)
        assert int(row['messages_published']) > 1000
        assert float(row['wall_time']) > 0.0


def _rows(path: Path) -> list[dict[str, str]]:
    return sweep.read_results(path) if path.exists() else []


def test_sigint_keeps_every_finished_run_and_stops_the_cluster(tmp_path):
    total = 16
    spec = _write(tmp_path, {
        'name': 'interrupt', 'scenario': 'short_weld', 'duration': 2.0, 'record': 'summary',
        'random': {'fsw_process.nl_damping': {'dist': 'uniform', 'lo': 5.0e4, 'hi': 2.0e5}},
        'draws': total, 'metrics': METRICS})
    out = tmp_path / 'out'
    env = {**os.environ, 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}
    proc = subprocess.Popen([str(BIN / 'fsw-cell'), 'sweep', str(spec), '--workers', '2',
                             '--out', str(out), '-q'], env=env, cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120.0
        while len(_rows(out / 'results.csv')) < 2 and time.monotonic() < deadline:
            assert proc.poll() is None, proc.communicate()
            time.sleep(0.05)
        children = psutil.Process(proc.pid).children(recursive=True)
        assert len(children) >= 2      # the workers (and their nannies' processes)
        listening = {c.laddr.ip for p in [psutil.Process(proc.pid)] + children
                     for c in p.net_connections(kind='inet') if c.status == psutil.CONN_LISTEN}
        assert listening == {'127.0.0.1'}
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130, stderr[-2000:]
    rows = _rows(out / 'results.csv')
    assert 2 <= len(rows) < total
    assert f'sweep interrupt: {len(rows)} of {total} runs (interrupted)' in stdout
    assert [int(r['run']) for r in rows] == sorted(int(r['run']) for r in rows)
    for row in rows:
        assert row['status'] != 'failed' and row['error'] == '', row
        assert float(row['sim_time']) == pytest.approx(2.0)
        assert row['wall_time'] != ''
    _, alive = psutil.wait_procs(children, timeout=20)
    assert not alive, alive
