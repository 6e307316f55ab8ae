"""This tree against another checkout of the project, runs alternated in one session: JSON.

    python bench/bench_compare.py --baseline OTHER_CHECKOUT [--repeats 2] [--scenario S]
        [--modes direct,lockstep,live | --modes ''] [--fresh-clone] [--make-test]

Both checkouts must have their venv (``make install``). For each repeat, in turn for the
baseline and this tree (B A B A ...: a drift of the machine's speed hits both):

- ``direct``: ``fsw-cell run SCENARIO --mode direct --no-report`` as a whole process: real-time
  factor of the whole command (interpreter start to exit) and of the run as the summary states
  it (``loop_real_time_factor`` where the tree reports the exchanges alone, else
  ``sim_time / wall_time``, which includes the cell's construction); then ``fsw-cell report``
  of the bag it wrote, as a whole process: its seconds and their share of the run's
  (``direct_report_over_run``);
- ``lockstep``: the same in lockstep mode;
- ``live`` (when listed in ``--modes``): the same in live mode, with the share of late plant
  steps and the paced real-time factor the summary states;
- ``plant``: each tree's ``bench/bench_plant.py``, its plant core under weld inputs;
- ``--fresh-clone``: each tree's committed HEAD cloned into a temporary folder and ``make run``
  timed there (the install with every build step, then the default run); with
  ``--make-test`` also ``make test`` in another fresh clone (its exit code and pytest's last
  line are kept: a tree may fail on this machine and still be timed).

Prints the median of each figure per tree and this tree's over the baseline's. Takes several
minutes (linear_weld: ~2 x 4 runs of 10-70 s).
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
from typing import Any

HERE = Path(__file__).resolve().parents[1]


# What this process's own venv put into its environment (its fsw_cell_env.pth) or a calling
# make: not passed on, so each tree's commands use their own venv's caches and ament index.
# OPENBLAS_CORETYPE is passed on: both trees then use the same BLAS kernels.
_NOT_PASSED = ('PYTHONPATH', 'NUMBA_CACHE_DIR', 'AMENT_PREFIX_PATH', 'VIRTUAL_ENV', 'MAKEFLAGS',
               'MAKELEVEL', 'MFLAGS')


def _env(tree: Path) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in _NOT_PASSED}
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    return env


def _run(tree: Path, scenario: str, mode: str) -> dict[str, float]:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / 'run'
        t0 = time.perf_counter()
        res = subprocess.run([str(tree / '.venv' / 'bin' / 'fsw-cell'), 'run', scenario,
                              '--mode', mode, '--no-report', '-q', '--out', str(out)], cwd=tree,
                             env=_env(tree), check=False, capture_output=True, text=True)
        whole = time.perf_counter() - t0
        report = None
        if mode == 'direct' and res.returncode == 0:
            t0 = time.perf_counter()
            rep = subprocess.run([str(tree / '.venv' / 'bin' / 'fsw-cell'), 'report',
                                  str(out / 'bag'), '--out', str(Path(tmp) / 'report')],
                                 cwd=tree, env=_env(tree), check=False, capture_output=True)
            report = time.perf_counter() - t0 if rep.returncode == 0 else None
    # The summary the command prints (older trees write no summary.json without the report).
    text = res.stdout
    s = json.loads(text[text.index('{'):text.rindex('}') + 1])
    sim = float(s['sim_time'])
    loop = s.get('loop_real_time_factor') or sim / float(s['wall_time'])
    row = {'whole_rtf': sim / whole, 'run_rtf': float(loop), 'whole_s': whole}
    if report is not None:
        row.update(report_s=report, report_over_run=report / whole)
    if mode == 'live':
        for key, name in (('late_step_share', 'late_plant_step_share'),
                          ('paced_rtf', 'paced_real_time_factor')):
            if s.get(name) is not None:   # an older tree may not report it
                row[key] = float(s[name])
    return row


def _head(tree: Path) -> str:
    """The commit ``tree`` has checked out (``ValueError`` if it is not a git checkout)."""
    res = subprocess.run(['git', '-C', str(tree), 'rev-parse', 'HEAD'], check=False,
                         capture_output=True, text=True)
    if res.returncode != 0:
        raise ValueError(f'{tree} is not a git checkout (needed by --fresh-clone): '
                         f'{res.stderr.strip()}')
    return res.stdout.strip()


def _fresh(tree: Path, target: str) -> dict[str, Any]:
    """``make TARGET`` in a fresh clone of ``tree``'s committed HEAD: seconds, exit code and
    the last line pytest printed (if any)."""
    head = _head(tree)
    with tempfile.TemporaryDirectory() as tmp:
        clone = Path(tmp) / 'clone'
        subprocess.run(['git', 'clone', '-q', '--no-checkout', str(tree), str(clone)],
                       check=True)
        subprocess.run(['git', '-C', str(clone), 'checkout', '-q', head], check=True)
        t0 = time.perf_counter()
        res = subprocess.run(['make', target], cwd=clone, env=_env(tree), check=False,
                             capture_output=True, text=True)
        seconds = time.perf_counter() - t0
    lines = [ln for ln in res.stdout.splitlines() if ' passed' in ln or ' failed' in ln]
    return {'s': seconds, 'rc': res.returncode, 'pytest': lines[-1].strip() if lines else ''}


def _plant(tree: Path) -> float:
    res = subprocess.run([str(tree / '.venv' / 'bin' / 'python'),
                          str(tree / 'bench' / 'bench_plant.py')], cwd=tree, env=_env(tree),
                         check=True, capture_output=True, text=True)
    doc = json.loads(res.stdout.strip().splitlines()[-1])
    weld = doc.get('weld')
    if isinstance(weld, dict) and 'real_time_factor' in weld:
        return float(weld['real_time_factor'])
    if isinstance(weld, dict):  # an engine per entry: the default (compiled) one
        return float(weld['compiled']['real_time_factor'])
    return float(doc['euler_weld_io']['real_time_factor'])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--baseline', type=Path, required=True, help='the other checkout')
    ap.add_argument('--repeats', type=int, default=2)
    ap.add_argument('--scenario', default='linear_weld')
    ap.add_argument('--modes', default='direct,lockstep',
                    help="comma-separated; '' for none (with --fresh-clone: only `make run`)")
    ap.add_argument('--fresh-clone', action='store_true',
                    help='also time `make run` in a fresh clone of each tree')
    ap.add_argument('--make-test', action='store_true',
                    help='with --fresh-clone: also time `make test` in a fresh clone')
    args = ap.parse_args(argv)
    trees = {'baseline': args.baseline.resolve(), 'this': HERE}
    if args.fresh_clone:
        for tree in trees.values():
            try:
                _head(tree)   # before any measurement: a tree that cannot be cloned fails now
            except ValueError as exc:
                print(f'bench_compare: {exc}', file=sys.stderr)
                return 2
    rows: dict[str, dict[str, list[float]]] = {k: {} for k in trees}
    modes = [m for m in args.modes.split(',') if m]
    for _ in range(args.repeats if modes else 0):
        for name, tree in trees.items():
            for mode in modes:
                for key, value in _run(tree, args.scenario, mode).items():
                    rows[name].setdefault(f'{mode}_{key}', []).append(value)
            rows[name].setdefault('plant_weld_rtf', []).append(_plant(tree))
    fresh: dict[str, dict[str, Any]] = {k: {} for k in trees}
    if args.fresh_clone:
        for _ in range(args.repeats):
            for name, tree in trees.items():
                rows[name].setdefault('make_run_fresh_s', []).append(_fresh(tree, 'run')['s'])
        if args.make_test:
            for name, tree in trees.items():
                fresh[name] = _fresh(tree, 'test')
                rows[name]['make_test_fresh_s'] = [fresh[name]['s']]
    out: dict[str, Any] = {'scenario': args.scenario, 'repeats': args.repeats}
    for name in trees:
        out[name] = {k: round(statistics.median(v), 3) for k, v in rows[name].items()}
        if fresh[name]:
            out[name]['make_test_rc'] = fresh[name]['rc']
            out[name]['make_test_pytest'] = fresh[name]['pytest']
    out['this_over_baseline'] = {
        k: round(out['this'][k] / out['baseline'][k], 3) for k in rows['this']
        if k in rows['baseline'] and out['baseline'][k]}
    out['targets'] = {'plant_weld_rtf': 100.0, 'direct_run_rtf': 20.0, 'direct_whole_rtf': 12.0,
                      'lockstep_run_rtf': 4.0, 'live_whole_rtf': 1.0,
                      'direct_report_over_run': 0.35,
                      'live_late_step_share': 0.001, 'make_run_fresh_s': 45.0,
                      'make_test_fresh_s': 'not above the baseline'}
    print(json.dumps(out, indent=2))
    return 0


if __name__ == '__main__':
    sys.exit(main())
