"""Benchmark of the force controller: design tool and runtime law cost (JSON on stdout).

Usage: python bench/bench_controller.py
"""

from __future__ import annotations

import json
import time

import numpy as np

from fsw_force_controller.design import design, DesignSpec
from fsw_force_controller.law import controller_init, controller_step, ControllerParams
from fsw_force_controller.loop_model import LoopParams


def main() -> None:
    t0 = time.perf_counter()
    res = design(DesignSpec(), LoopParams())
    t_design = time.perf_counter() - t0
    p = ControllerParams()
    s = controller_init(p, res)
    F = np.array([0.0, 0.0, -6900.0, 0.0, 0.0, 0.0])
    n = 5000
    t0 = time.perf_counter()
    for k in range(n):
        _, s = controller_step(p, s, t=k * 0.004, F_S_S=F, force_reference=None, enabled=True,
                               process_fault=None, dt=0.004)
    t_step = (time.perf_counter() - t0) / n
    print(json.dumps({'design_s': t_design, 'monte_carlo_draws': res.spec.monte_carlo_draws,
                      'controller_step_us': t_step * 1e6,
                      'rsi_budget_fraction': t_step / 0.004}))


if __name__ == '__main__':
    main()
