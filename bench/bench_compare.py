"""This tree against another checkout of the project, runs alternated in one session: JSON.

    python bench/bench_compare.py --baseline OTHER_CHECKOUT [--repeats 2] [--scenario S]

Both checkouts must have their venv (``make install``). For each repeat, in turn for the
baseline and this tree (B A B A ...: a drift of the machine's speed hits both):

- ``direct``: ``fsw-cell run SCENARIO --mode direct --no-report`` as a whole process: real-time
  factor of the whole command (interpreter start to exit) and of the run as the summary states
  it (``loop_real_time_factor`` where the tree reports the exchanges alone, else
  ``sim_time / wall_time``, which includes the cell's construction);
- ``lockstep``: the same in lockstep mode;
- ``plant``: each tree's ``bench/bench_plant.py``, its plant core under weld inputs.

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


def _env(tree: Path) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k != 'PYTHONPATH'}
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
    # The summary the command prints (older trees write no summary.json without the report).
    text = res.stdout
    s = json.loads(text[text.index('{'):text.rindex('}') + 1])
    sim = float(s['sim_time'])
    loop = s.get('loop_real_time_factor') or sim / float(s['wall_time'])
    return {'whole_rtf': sim / whole, 'run_rtf': float(loop), 'whole_s': whole}


def _plant(tree: Path) -> float:
    res = subprocess.run([str(tree / '.venv' / 'bin' / 'python'),
                          str(tree / 'bench' / 'bench_plant.py')], cwd=tree, env=_env(tree),
                         check=True, capture_output=True, text=True)
    doc = json.loads(res.stdout.strip().splitlines()[-1])
    weld = doc.get('weld')
    if isinstance(weld, dict):  # an engine per entry: the default (compiled) one
        return float(weld['compiled']['real_time_factor'])
    return float(doc['euler_weld_io']['real_time_factor'])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--baseline', type=Path, required=True, help='the other checkout')
    ap.add_argument('--repeats', type=int, default=2)
    ap.add_argument('--scenario', default='linear_weld')
    ap.add_argument('--modes', default='direct,lockstep')
    args = ap.parse_args(argv)
    trees = {'baseline': args.baseline.resolve(), 'this': HERE}
    rows: dict[str, dict[str, list[float]]] = {k: {} for k in trees}
    for _ in range(args.repeats):
        for name, tree in trees.items():
            for mode in args.modes.split(','):
                for key, value in _run(tree, args.scenario, mode).items():
                    rows[name].setdefault(f'{mode}_{key}', []).append(value)
            rows[name].setdefault('plant_weld_rtf', []).append(_plant(tree))
    out: dict[str, Any] = {'scenario': args.scenario, 'repeats': args.repeats}
    for name in trees:
        out[name] = {k: round(statistics.median(v), 3) for k, v in rows[name].items()}
    out['this_over_baseline'] = {k: round(out['this'][k] / out['baseline'][k], 3)
                                 for k in out['this'] if k in out['baseline']}
    out['targets'] = {'plant_weld_rtf': 100.0, 'direct_run_rtf': 20.0, 'direct_whole_rtf': 12.0,
                      'lockstep_run_rtf': 4.0}
    print(json.dumps(out, indent=2))
    return 0


if __name__ == '__main__':
    sys.exit(main())
