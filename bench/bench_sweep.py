"""Sweep layer on Dask: speed-up of 2 workers over 1, and the per-run overhead, as JSON.

The same 8-run sweep (``short_weld``, direct mode, ``--duration`` 8 s, eight values of the
process damping) runs on a LocalCluster of 1 worker and then of 2 workers; the ratio of the
two run phases is the speed-up (target >= 1.7x on 2 cores). The per-run overhead compares the
1-worker run phase with the same 8 runs done bare, ``run_scenario`` called in this process
(after a warm-up run that pays the imports and first-use costs, as every sweep worker does
before its first run), measured before and after the sweeps (target < 5 %). Cluster start-up
and the workers' warm-up are reported apart: they are paid once per sweep, not per run.

Usage: ``.venv/bin/python bench/bench_sweep.py [--duration S]``. The numbers are wall-clock
times on a shared machine: compare them within one run only.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import shutil
import tempfile
import time
from typing import Any

from launch_scripts.app import sweep
from launch_scripts.app.run import run_scenario
from launch_scripts.app.sweep_dask import run_sweep, start_client, warm_up
from launch_scripts.ros.env import apply_defaults

DAMPING = [5.0e4 + 2.0e4 * i for i in range(8)]


def _spec(duration: float) -> sweep.SweepSpec:
    return sweep.spec_from_mapping({
        'name': 'bench_sweep', 'scenario': 'short_weld', 'duration': duration,
        'grid': {'fsw_process.nl_damping': DAMPING},
        'metrics': ['force_error_rms_filtered', 'plunge_depth_mean']}, source='bench_sweep')


def _bare(tasks: list[sweep.RunTask], tmp: Path, tag: str) -> list[float]:
    walls = []
    for t in tasks:
        out = tmp / f'bare_{tag}_{t.index}'
        t0 = time.perf_counter()
        run_scenario(t.scenario, mode=t.mode, duration=t.duration, overrides=t.overrides,
                     out=out, report=True, progress=False, topics=t.topics)
        walls.append(time.perf_counter() - t0)
        shutil.rmtree(out)
    return walls


def _cluster(spec: sweep.SweepSpec, tasks: list[sweep.RunTask], n: int, tmp: Path
             ) -> dict[str, Any]:
    t0 = time.perf_counter()
    client, cluster = start_client(workers=n)
    t1 = time.perf_counter()
    client.run(warm_up, tasks[0].scenario)
    t2 = time.perf_counter()
    out = tmp / f'sweep_{n}'
    out.mkdir()
    try:
        outcome = run_sweep(spec, tasks, client=client, out=out, progress=False)
    finally:
        t3 = time.perf_counter()
        client.close()
        cluster.close()
    failed = [r['run'] for r in outcome.rows if r['status'] == 'failed']
    return {'workers': n, 'cluster_start_s': round(t1 - t0, 3), 'warm_up_s': round(t2 - t1, 3),
            'runs_s': round(t3 - t2, 3),
            'in_worker_run_s': [round(float(r['wall_time']), 3) for r in outcome.rows],
            'failed': failed, 'rows': outcome.rows}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--duration', type=float, default=8.0, help='sim time of each run [s]')
    args = ap.parse_args()
    apply_defaults()
    spec = _spec(args.duration)
    tasks = sweep.expand(spec)
    tmp = Path(tempfile.mkdtemp(prefix='bench_sweep_'))
    load = {'before': os.getloadavg()}
    try:
        warm = tasks[0]
        run_scenario(warm.scenario, mode='direct', duration=1.0, out=tmp / 'warm',
                     progress=False)
        bare_before = _bare(tasks, tmp, 'before')
        one = _cluster(spec, tasks, 1, tmp)
        two = _cluster(spec, tasks, 2, tmp)
        bare_after = _bare(tasks, tmp, 'after')
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    load['after'] = os.getloadavg()
    same = ([{k: v for k, v in r.items() if k not in sweep.TIMING_COLUMNS} for r in one['rows']]
            == [{k: v for k, v in r.items() if k not in sweep.TIMING_COLUMNS}
                for r in two['rows']])
    bare = (sum(bare_before) + sum(bare_after)) / 2.0
    out = {
        'scenario': 'short_weld', 'mode': 'direct', 'duration_s': args.duration,
        'runs': len(tasks), 'cores': os.cpu_count(), 'load_average': load,
        'bare_runs_s': {'before': round(sum(bare_before), 3), 'after': round(sum(bare_after), 3)},
        'one_worker': {k: v for k, v in one.items() if k != 'rows'},
        'two_workers': {k: v for k, v in two.items() if k != 'rows'},
        'speedup_2_over_1': round(one['runs_s'] / two['runs_s'], 3),
        'speedup_2_over_1_incl_start': round(
            (one['cluster_start_s'] + one['warm_up_s'] + one['runs_s'])
            / (two['cluster_start_s'] + two['warm_up_s'] + two['runs_s']), 3),
        'overhead_per_run': round(one['runs_s'] / bare - 1.0, 4),
        'overhead_per_run_s': round((one['runs_s'] - bare) / len(tasks), 4),
        'same_table_1_and_2_workers': same,
        'goals': {'speedup_2_over_1': '>= 1.7', 'overhead_per_run': '< 0.05'},
    }
    print(json.dumps(out, indent=1))


if __name__ == '__main__':
    main()
