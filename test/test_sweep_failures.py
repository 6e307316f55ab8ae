"""A sweep survives its failing runs and Ctrl-C.

- Failure isolation: one run of a 4-run sweep has a combination that only fails when the cell
  is built (the loop model's nominal process stiffness above its own upper corner); its row
  carries that error and the other rows are complete.
- Ctrl-C: SIGINT to the process group of a ``fsw-cell sweep`` in the middle of a sweep (what
  a terminal does) leaves a readable results.csv holding every run the sweep reported
  finished, one line on stderr, exit status 130, and no worker process of its local cluster
  behind (whose every socket listened on 127.0.0.1 only).
- Lost workers: on a cluster given by address, a worker killed in the middle of a run has that
  run started again on the other worker (its row says ``retries`` 1); once the last worker is
  killed too, the sweep stops after ``--worker-timeout`` with one line saying so, exit status
  1, the finished rows and summary.json kept, and no temporary run folder left behind.
- A temporary run folder is deleted once its process is gone, and only then.
"""

from __future__ import annotations

import os
from pathlib import Path
import signal
import subprocess
import sys
import tempfile
import time

import psutil
import pytest
import yaml

from launch_scripts.app import sweep_expand, sweep_folders, sweep_results, sweep_spec
from launch_scripts.app.sweep_dask import run_sweep, start_client


BIN = Path(sys.executable).parent
METRICS = ['sim_time', 'messages_published', 'duration']


def _write(tmp_path: Path, doc: dict) -> Path:
    path = tmp_path / 'spec.yaml'
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


@pytest.mark.slow
def test_a_failing_run_is_a_row_with_its_error_and_the_others_are_complete(tmp_path):
    # k_d = 8 MN/m is inside the parameter's own range [1e5, 1e8] but above k_d_hi = 7 MN/m:
    # valid alone, refused by the loop model's box check when the controller is built.
    spec = sweep_spec.load_spec(_write(tmp_path, {
        'scenario': 'short_weld', 'duration': 1.0, 'record': 'summary',
        'grid': {'force_controller.k_d': [3.0e6, 8.0e6, 5.0e6, 2.0e6]}, 'metrics': METRICS}))
    tasks = sweep_expand.expand(spec)
    client, cluster = start_client(workers=2)
    try:
        outcome = run_sweep(spec, tasks, client=client, out=tmp_path, progress=False)
    finally:
        client.close()
        cluster.close()
    assert not outcome.interrupted and outcome.workers == 2
    rows = sweep_results.read_results(tmp_path / 'results.csv')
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
    return sweep_results.read_results(path) if path.exists() else []


@pytest.mark.slow
def test_sigint_keeps_every_finished_run_and_stops_the_cluster(tmp_path):
    total = 16
    spec = _write(tmp_path, {
        'name': 'interrupt', 'scenario': 'short_weld', 'duration': 2.0, 'record': 'summary',
        'random': {'fsw_process.nl_damping': {'dist': 'uniform', 'lo': 5.0e4, 'hi': 2.0e5}},
        'draws': total, 'metrics': METRICS})
    out = tmp_path / 'out'
    env = {**os.environ, 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}
    # A session of its own: the SIGINT goes to the whole process group, as Ctrl-C in a terminal
    # sends it (the local cluster's workers get it too). SIGINT in its default disposition, as
    # in a terminal's foreground: a test run started in the background of a non-interactive
    # shell passes SIGINT on ignored, and the sweep rightly keeps ignoring it then (it ran all
    # its runs and exited 0 so, three times).
    proc = subprocess.Popen([str(BIN / 'fsw-cell'), 'sweep', str(spec), '--workers', '2',
                             '--out', str(out), '-q'], env=env, cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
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
        os.killpg(proc.pid, signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130, stderr[-2000:]
    rows = _rows(out / 'results.csv')
    assert 2 <= len(rows) < total
    assert f'sweep interrupt: {len(rows)} of {total} runs (interrupted)' in stdout
    # One line, no worker's traceback.
    assert stderr.strip().splitlines() == [
        f'fsw-cell sweep: interrupted: {len(rows)} of {total} runs finished (in '
        f'{out / "results.csv"})'], stderr[-3000:]
    assert [int(r['run']) for r in rows] == sorted(int(r['run']) for r in rows)
    for row in rows:
        assert row['status'] != 'failed' and row['error'] == '', row
        assert float(row['sim_time']) == pytest.approx(2.0)
        assert row['wall_time'] != ''
    _, alive = psutil.wait_procs(children, timeout=20)
    assert not alive, alive


def _dask_cluster(tmp_path: Path, n: int, env: dict[str, str] | None = None
                  ) -> tuple[str, subprocess.Popen, list]:
    """``dask scheduler`` and ``n`` ``dask worker`` processes (each in a session of its own)."""
    sched_file = tmp_path / 'scheduler.json'
    sched = subprocess.Popen(
        [str(BIN / 'dask'), 'scheduler', '--host', '127.0.0.1', '--port', '0', '--no-dashboard',
         '--dashboard-address', '127.0.0.1:0', '--scheduler-file', str(sched_file)],
        stdout=subprocess.DEVNULL, stderr=open(tmp_path / 'scheduler.log', 'w'),
        start_new_session=True)
    deadline = time.monotonic() + 60.0
    while not sched_file.exists() and time.monotonic() < deadline:
        time.sleep(0.1)
    time.sleep(0.2)
    import json
    address = json.loads(sched_file.read_text())['address']
    workers = [subprocess.Popen(
        [str(BIN / 'dask'), 'worker', address, '--host', '127.0.0.1', '--nthreads', '1',
         '--nworkers', '1', '--no-dashboard', '--dashboard-address', '127.0.0.1:0', '--name',
         f'w{i}'], stdout=subprocess.DEVNULL, stderr=open(tmp_path / f'worker{i}.log', 'w'),
        start_new_session=True, env=env) for i in range(n)]
    return address, sched, workers


def _kill_tree(proc: subprocess.Popen) -> None:
    try:
        procs = [psutil.Process(proc.pid)] + psutil.Process(proc.pid).children(recursive=True)
    except psutil.NoSuchProcess:
        return
    for p in procs:
        try:
            p.kill()
        except psutil.NoSuchProcess:
            pass
    proc.wait(timeout=20)


def _running_on(worker: subprocess.Popen, tmp: Path | None = None) -> int | None:
    """The index of a run in progress in ``worker``'s process, seen by its temporary folder
    (in ``tmp``, default the system's)."""
    try:
        kids = {c.pid for c in psutil.Process(worker.pid).children(recursive=True)}
    except psutil.NoSuchProcess:
        return None
    for path in Path(tmp or tempfile.gettempdir()).glob(f'{sweep_folders.RUN_FOLDER_PREFIX}*'):
        pid, tag = (path.name[len(sweep_folders.RUN_FOLDER_PREFIX):].split('_') + [''])[:2]
        if pid.isdigit() and int(pid) in kids and tag.isdigit():
            return int(tag)
    return None


def _wait(what, timeout: float = 120.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        got = what()
        if got is not None and got is not False:
            return got
        time.sleep(0.02)
    raise AssertionError(f'timed out waiting for {what}')


@pytest.mark.slow
def test_lost_workers_retry_a_run_then_stop_the_sweep_with_one_line(tmp_path):
    total = 8
    spec = _write(tmp_path, {
        'name': 'lost', 'scenario': 'short_weld', 'duration': 3.0, 'record': 'summary',
        'random': {'fsw_process.nl_damping': {'dist': 'uniform', 'lo': 5.0e4, 'hi': 2.0e5}},
        'draws': total, 'metrics': METRICS})
    out = tmp_path / 'out'
    # A temporary folder of their own: the other tests (and pytest workers) make run folders too.
    tmp = tmp_path / 'tmp'
    tmp.mkdir()
    env = {**os.environ, 'TMPDIR': str(tmp)}
    before = set(tmp.glob(f'{sweep_folders.RUN_FOLDER_PREFIX}*'))
    address, sched, workers = _dask_cluster(tmp_path, 2, env)
    proc = None
    try:
        proc = subprocess.Popen([str(BIN / 'fsw-cell'), 'sweep', str(spec), '--scheduler',
                                 address, '--out', str(out), '-q', '--worker-timeout', '5'],
                                cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                text=True, env=env)
        # Worker 0 dies in the middle of a run: the run goes to worker 1.
        first = _wait(lambda: _running_on(workers[0], tmp))
        _kill_tree(workers[0])
        _wait(lambda: any(r['run'] == str(first) for r in _rows(out / 'results.csv')))
        # Then worker 1, in the middle of another run: no worker is left.
        last = _wait(lambda: _running_on(workers[1], tmp))
        _kill_tree(workers[1])
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        if proc is not None and proc.poll() is None:
            proc.kill()
            proc.wait()
        for p in [sched] + workers:
            _kill_tree(p)
    rows = {int(r['run']): r for r in _rows(out / 'results.csv')}
    assert proc.returncode == 1, stderr[-3000:]
    assert stderr.strip().splitlines() == [
        f'fsw-cell sweep: error: no Dask worker left in the cluster for 5 s ({address}); '
        f'{len(rows)} of {total} runs finished (in {out / "results.csv"}); start workers and '
        'sweep the missing runs again']
    assert first in rows and last not in rows and len(rows) < total
    assert rows[first]['retries'] == '1' and rows[first]['status'] == 'ok'
    assert all(r['retries'] == '0' for i, r in rows.items() if i != first)
    for r in rows.values():
        assert float(r['sim_time']) == pytest.approx(3.0)
    summary = yaml.safe_load((out / 'summary.json').read_text())
    assert summary['runs_finished'] == len(rows) and 'no Dask worker left' in summary['stopped']
    assert set(tmp.glob(f'{sweep_folders.RUN_FOLDER_PREFIX}*')) <= before


def test_a_run_folder_is_deleted_once_its_process_is_gone(tmp_path):
    gone = subprocess.Popen([sys.executable, '-c', 'pass'])
    gone.wait()
    dead = tmp_path / f'{sweep_folders.RUN_FOLDER_PREFIX}{gone.pid}_00003_abc'
    alive = tmp_path / f'{sweep_folders.RUN_FOLDER_PREFIX}{os.getpid()}_00004_def'
    other = tmp_path / f'{sweep_folders.RUN_FOLDER_PREFIX}report_{gone.pid}'
    for d in (dead, alive, other):
        (d / 'run').mkdir(parents=True)
    assert sweep_folders.remove_stale_run_folders(tmp_path) == [dead]
    assert not dead.exists() and alive.exists() and other.exists()
    made = sweep_folders.run_folder('00005')
    try:
        assert made.name.startswith(f'{sweep_folders.RUN_FOLDER_PREFIX}{os.getpid()}_00005_')
    finally:
        made.rmdir()
