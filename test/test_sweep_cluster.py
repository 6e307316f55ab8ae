"""A sweep on a real Dask cluster given by address equals the same sweep on the local cluster.

A scheduler and two workers are started as separate processes (the ``dask scheduler`` and
``dask worker`` CLIs of the venv, bound to 127.0.0.1); ``fsw-cell sweep --scheduler`` runs a
4-run sweep (2 laws x 2 seeded draws of the process damping) on them; the same sweep runs again
on the default local cluster of two workers (``start_client`` and ``run_sweep``, what
``fsw-cell sweep --workers 2`` calls). The two results tables agree cell for cell except the
timing column, and their metrics differ from run to run (the table is not constant).
"""

from __future__ import annotations

import json
import os
from pathlib import Path
import subprocess
import sys
import time

from process_helpers import die_with_this_process
import psutil
import pytest
import yaml

from launch_scripts.app import sweep_expand, sweep_spec
from launch_scripts.app.sweep_dask import run_sweep, start_client
from launch_scripts.app.sweep_results import read_results, TIMING_COLUMNS


BIN = Path(sys.executable).parent
SPEC = {
    'name': 'cluster_test', 'scenario': 'short_weld', 'duration': 12.0, 'seed': 11,
    'record': 'summary',
    'grid': {'force_controller.law': ['robust', 'pi']},
    'random': {'fsw_process.nl_damping': {'dist': 'uniform', 'lo': 5.0e4, 'hi': 2.0e5}},
    'draws': 2,
    'metrics': ['force_error_rms_filtered', 'step_overshoot', 'plunge_depth_mean', 'sim_time'],
}
METRICS = ('force_error_rms_filtered', 'step_overshoot', 'plunge_depth_mean')


def listening_addresses(pids: list[int]) -> set[str]:
    """IP addresses the processes ``pids`` and their children listen on."""
    procs = [psutil.Process(p) for p in pids]
    procs += [c for p in list(procs) for c in p.children(recursive=True)]
    return {c.laddr.ip for p in procs for c in p.net_connections(kind='inet')
            if c.status == psutil.CONN_LISTEN}


def _env() -> dict[str, str]:
    return {**os.environ, 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}


@pytest.fixture
def cluster(tmp_path):
    """``dask scheduler`` + two ``dask worker`` processes on 127.0.0.1; yields the address."""
    sched_file = tmp_path / 'scheduler.json'
    procs = [subprocess.Popen(
        [str(BIN / 'dask'), 'scheduler', '--host', '127.0.0.1', '--port', '0',
         '--no-dashboard', '--dashboard-address', '127.0.0.1:0', '--scheduler-file',
         str(sched_file)],
        env=_env(), stdout=subprocess.DEVNULL, stderr=open(tmp_path / 'scheduler.log', 'w'),
        preexec_fn=die_with_this_process)]
    try:
        deadline = time.monotonic() + 60.0
        while not sched_file.exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        address = json.loads(sched_file.read_text())['address']
        assert address.startswith('tcp://127.0.0.1:')
        for i in range(2):
            procs.append(subprocess.Popen(
                [str(BIN / 'dask'), 'worker', address, '--host', '127.0.0.1', '--nthreads', '1',
                 '--nworkers', '1', '--no-dashboard', '--dashboard-address', '127.0.0.1:0',
                 '--name', f'w{i}'],
                env=_env(), stdout=subprocess.DEVNULL,
                stderr=open(tmp_path / f'worker{i}.log', 'w'), preexec_fn=die_with_this_process))
        from distributed import Client
        with Client(address, timeout='30s') as client:
            client.wait_for_workers(2, timeout=60)
            hosts = {w['host'] for w in client.scheduler_info()['workers'].values()}
            assert hosts == {'127.0.0.1'}
        assert listening_addresses([p.pid for p in procs]) == {'127.0.0.1'}
        yield address
    finally:
        if len(procs) == 3:
            # The scheduler closes its workers and itself (a terminated nanny first waits for
            # its scheduler, which is being terminated too: ~8 s).
            from distributed import Client
            try:
                with Client(address, timeout='10s') as client:
                    client.shutdown()
            except OSError:
                pass
        for p in reversed(procs):
            p.terminate()
        for p in reversed(procs):
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def _spec(tmp_path: Path) -> Path:
    spec = tmp_path / 'spec.yaml'
    spec.write_text(yaml.safe_dump(SPEC, sort_keys=False))
    return spec


def _sweep(tmp_path: Path, out: str, *args: str) -> list[dict[str, str]]:
    spec = _spec(tmp_path)
    done = subprocess.run([str(BIN / 'fsw-cell'), 'sweep', str(spec), '--out',
                           str(tmp_path / out), '-q', *args], env=_env(), cwd=tmp_path,
                          capture_output=True, text=True, timeout=240)
    assert done.returncode == 0, done.stderr[-2000:]
    assert (tmp_path / out / 'sweep.png').stat().st_size > 0
    resolved = yaml.safe_load((tmp_path / out / 'spec.yaml').read_text())
    assert len(resolved['runs']) == 4
    return read_results(tmp_path / out / 'results.csv')


@pytest.mark.slow
def test_sweep_on_a_cluster_by_address_equals_the_sweep_on_the_local_cluster(tmp_path,
                                                                             cluster):
    remote = _sweep(tmp_path, 'remote', '--scheduler', cluster)
    spec = sweep_spec.load_spec(_spec(tmp_path))
    client, local_cluster = start_client(workers=2)
    try:
        workers = client.scheduler_info()['workers'].values()
        assert {w['host'] for w in workers} == {'127.0.0.1'} and len(workers) == 2
        assert listening_addresses([os.getpid()]) == {'127.0.0.1'}
        (tmp_path / 'local').mkdir()
        run_sweep(spec, sweep_expand.expand(spec), client=client, out=tmp_path / 'local',
                  progress=False)
    finally:
        client.close()
        local_cluster.close()
    local = read_results(tmp_path / 'local' / 'results.csv')
    assert [r['run'] for r in remote] == ['0', '1', '2', '3']
    for row in remote:
        assert row['status'] != 'failed' and row['error'] == '', row
        assert float(row['sim_time']) == pytest.approx(SPEC['duration'])
        for m in METRICS:
            assert row[m] != '', (m, row)
    strip = [{k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in remote]
    assert strip == [{k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in local]
    # Different laws and draws give different numbers: the comparison is not of constants.
    assert len({r['force_error_rms_filtered'] for r in remote}) == 4
    assert remote[0]['fsw_process.nl_damping'] == remote[2]['fsw_process.nl_damping']
    assert remote[0]['fsw_process.nl_damping'] != remote[1]['fsw_process.nl_damping']
