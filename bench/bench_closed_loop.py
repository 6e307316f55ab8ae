"""Closed-loop acceptance figures of the force controller, designed RST vs naive PI, as JSON on
stdout.

Cases: ``nominal``, process stiffness ``x0.5`` and ``x2`` (nonlinear model, operating force
kept, ``test_closed_loop.scaled_stiffness``), ``+1 cycle`` (one extra RSI cycle of correction
dead time), each on ``short_weld``: tracking metrics with vibration on, stability metrics with
vibration and noise off; ``disturbance`` on ``short_disturbance`` (vibration on, force_limit
raised to 15 kN: the contact bounce at the sharp step edge trips the 12 kN limit otherwise).
The metric definitions are those of ``test/test_closed_loop.py`` (imported from there).
``--full`` adds the same figures on the full ``linear_weld`` and ``disturbance`` scenarios
(68 s each).

Usage: ``.venv/bin/python bench/bench_closed_loop.py [--full] [--jobs N]``.
"""

from __future__ import annotations

import argparse
from concurrent.futures import ProcessPoolExecutor
import json
import math
from pathlib import Path
import sys
import time
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / 'test')]

import test_closed_loop as acc  # noqa: E402  (the metric definitions live with the tests)

CASES = {'nominal': ([], 1.0), 'x0.5': ([], 0.5), 'x2': ([], 2.0),
         '+1 cycle': (['trajectory_generator.correction_delay_cycles:=1'], 1.0)}


def _clean(d: dict[str, float]) -> dict[str, Any]:
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
            for k, v in d.items()}


def _job(kind: str, law: str, case: str) -> tuple[str, str, str, dict[str, Any], float]:
    t0 = time.perf_counter()
    law_o = [f'force_controller.law:={law}']
    if kind == 'tracking':
        over, scale = CASES[case]
        tr = acc.simulate('short_weld', law_o + over, stiffness_scale=scale)
        m = acc.tracking_metrics(tr)
    elif kind == 'stability':
        over, scale = CASES[case]
        tr = acc.simulate('short_weld', law_o + over + [acc.NO_VIBRATION],
                          stiffness_scale=scale, after_enable=4.0)
        m = acc.stability_metrics(tr)
        m['stable'] = acc.is_stable(m, tr.reference)
    elif kind == 'disturbance':
        tr = acc.simulate('short_disturbance', law_o + [acc.RAISED_LIMIT])
        m = acc.disturbance_metrics(tr)
        edge = (tr.t >= m['t_step']) & (tr.t < m['t_step'] + 0.1)
        m['edge_force_max'] = float(tr.force[edge].max())
        m['edge_force_min'] = float(tr.force[edge].min())
    else:  # full scenarios
        tr = acc.simulate(case, law_o + ([acc.RAISED_LIMIT] if case == 'disturbance' else []))
        m = _full_disturbance(tr) if case == 'disturbance' else acc.tracking_metrics(tr)
    m['faults'] = tr.faults
    m['saturated_cycles'] = tr.saturated_cycles
    return kind, law, case, _clean(m), time.perf_counter() - t0


def _full_disturbance(tr: Any) -> dict[str, float]:
    """The disturbance scenario's step is 100 mm into the weld (config/scenarios)."""
    old = acc.STEP_S
    try:
        acc.STEP_S = 0.100
        return acc.disturbance_metrics(tr)
    finally:
        acc.STEP_S = old


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--full', action='store_true', help='also the 68 s scenarios')
    ap.add_argument('--jobs', type=int, default=1, help='parallel runs (2-core machine: 1-2)')
    args = ap.parse_args()
    jobs = [(k, law, c) for law in ('robust', 'pi') for k in ('tracking', 'stability')
            for c in CASES]
    jobs += [('disturbance', law, 'short_disturbance') for law in ('robust', 'pi')]
    if args.full:
        jobs += [('full', law, c) for law in ('robust', 'pi')
                 for c in ('linear_weld', 'disturbance')]
    out: dict[str, Any] = {'spec': {'settling_time': acc.SPEC.settling_time,
                                    'overshoot': acc.SPEC.overshoot,
                                    'disturbance_settling_time':
                                        acc.SPEC.disturbance_settling_time,
                                    'ss_error_rms': 0.01,
                                    'lowpass': f'zero-phase Butterworth 4th order '
                                               f'{acc.LOWPASS_HZ} Hz'},
                           'results': {}, 'wall_time': {}}
    with ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        for kind, law, case, m, wall in pool.map(_job, *zip(*jobs)):
            out['results'].setdefault(law, {}).setdefault(kind, {})[case] = m
            out['wall_time'][f'{kind}/{law}/{case}'] = round(wall, 2)
    print(json.dumps(out, indent=1))


if __name__ == '__main__':
    main()
