"""Baselines (thesis §5.2) and the comparison of the runtime laws on the linear loop model.

The baselines themselves live in :mod:`fsw_force_controller.law` (``law='pi'``: a PI tuned
naively by the Ziegler–Nichols ultimate-gain rule on the nominal model; ``law='admittance'``:
``M c̈ + D ċ = F_ref − F``). This module runs the *runtime* law — limits, ramps and all — in
closed loop with the linear loop model of :mod:`fsw_force_controller.loop_model` around the
operating point (7 kN, correction 0) and measures the same metrics for each law.
"""

from __future__ import annotations

from dataclasses import replace
import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fsw_force_controller.design import DesignResult, pi_as_rst, RST
from fsw_force_controller.law import (
    controller_init, controller_step, ControllerParams, ControllerState)
from fsw_force_controller.loop_model import (
    corners, discretize, LinearLoopSim, nominal, Plant)
from fsw_force_controller.verify import plant_margins, settling_time, step_metrics

Array = NDArray[np.float64]


def run_law(params: ControllerParams, design: DesignResult, plant: Plant, *, n: int,
            force0: float = 7000.0, reference: Array | None = None, w: Array | None = None,
            noise: Array | None = None, extra_delay_cycles: int = 0
            ) -> dict[str, Array]:
    """Closed loop of :func:`controller_step` and the linear loop model, enabled at t = 0.

    Returns time ``t``, absolute measured force ``y`` [N], correction ``c`` [m] and the
    ``saturated`` flags, sampled at the design period.
    """
    Ts = design.rst.Ts
    dp = discretize(plant, Ts, extra_delay_cycles=extra_delay_cycles)
    sim = LinearLoopSim(dp, discretize(plant, Ts, disturbance=True))
    state: ControllerState = controller_init(params, design)
    ref = np.full(n, force0) if reference is None else reference
    w = np.zeros(n) if w is None else w
    noise = np.zeros(n) if noise is None else noise
    y = np.zeros(n)
    c = np.zeros(n)
    sat = np.zeros(n, dtype=bool)
    dev = 0.0
    for k in range(n):
        y[k] = force0 + dev + noise[k]
        out, state = controller_step(params, state, t=k * Ts,
                                     F_S_S=np.array([0.0, 0.0, -y[k], 0.0, 0.0, 0.0]),
                                     force_reference=float(ref[k]), enabled=True,
                                     process_fault=None, dt=Ts)
        c[k] = out.correction_T[2]
        sat[k] = out.saturated
        dev = sim.step(c[k], float(w[k]))
    return {'t': np.arange(n) * Ts, 'y': y, 'c': c, 'saturated': sat}


def law_metrics(params: ControllerParams, design: DesignResult, plant: Plant,
                *, ramp_rate: float = 1.667e-4, noise_std: float = 50.0, seed: int = 1
                ) -> dict[str, float]:
    """Metrics of the runtime law on ``plant`` (lower is better for each).

    - ``settling_time`` [s] (2 %) and ``overshoot`` [1] of a 7 → 8 kN reference step (ramped at
      ``params.reference_rate``);
    - ``disturbance_iae`` [N·s] after a 1 mm surface step (its peak is set by the plant);
    - ``ramp_error`` [N]: force error at the end of a 4 s surface ramp (``ramp_rate`` [m/s]);
    - ``noise_correction_rms`` [m]: correction std under white force noise (``noise_std`` N).
    """
    Ts = design.rst.Ts
    p = params  # the configured reference ramp, limits and all
    n = int(round(4.0 / Ts))
    ref = np.full(n, 7000.0)
    ref[int(0.2 / Ts):] = 8000.0
    a = run_law(p, design, plant, n=n, reference=ref)
    k0 = int(0.2 / Ts)
    ts = settling_time(a['t'][k0:] - a['t'][k0], a['y'][k0:], 8000.0, 20.0)
    os_ = max(0.0, float(np.max(a['y'][k0:]) - 8000.0) / 1000.0)
    w = np.zeros(n)
    w[k0:] = 1.0e-3
    b = run_law(p, design, plant, n=n, w=w)
    e = b['y'] - 7000.0
    ramp = run_law(p, design, plant, n=n, w=ramp_rate * Ts * np.arange(n, dtype=np.float64))
    rng = np.random.default_rng(seed)
    nz = run_law(p, design, plant, n=n, noise=rng.normal(0.0, noise_std, n))
    return {
        'settling_time': ts,
        'overshoot': os_,
        'disturbance_iae': float(np.sum(np.abs(e)) * Ts),
        'ramp_error': abs(float(ramp['y'][-1] - 7000.0)),
        'noise_correction_rms': float(np.std(nz['c'][int(1.0 / Ts):])),
    }


def box_worst_metrics(rst: RST, design: DesignResult) -> dict[str, float]:
    """Worst value over the nominal point and the 32 box corners of each linear metric
    (unconstrained loop), plus the worst margins and the number of unstable corners."""
    spec = design.spec
    plants = [nominal(design.loop)] + corners(design.loop)
    worst: dict[str, float] = {}
    for p in plants:
        m = step_metrics(rst, p, spec)
        for k in ('settling_time', 'overshoot', 'disturbance_iae', 'ramp_error_final',
                  'noise_gain_db'):
            worst[k] = max(worst.get(k, -math.inf), m[k])
    ms = [plant_margins(rst, discretize(p, rst.Ts)) for p in plants]
    worst['unstable_corners'] = float(sum(not m.stable for m in ms))
    worst['min_gain_margin_db_inv'] = -min(m.gain_margin_db if m.stable else -math.inf
                                           for m in ms)
    worst['min_phase_margin_deg_inv'] = -min(m.phase_margin_deg if m.stable else -math.inf
                                             for m in ms)
    return worst


def compare_laws(params: ControllerParams, design: DesignResult) -> dict[str, dict[str, Any]]:
    """``robust`` vs naive ``pi``: runtime-law metrics on the nominal linear loop and linear
    worst-case metrics over the uncertainty box; ``robust_better_box`` says which law wins
    each worst-case metric (lower is better for all)."""
    plant = nominal(design.loop)
    out: dict[str, dict[str, Any]] = {}
    pi = pi_as_rst(design.pi_gains['kp'], design.pi_gains['ki'], design.rst.Ts)
    for law, rst in (('robust', design.rst), ('pi', pi)):
        out[law + '_nominal'] = law_metrics(replace(params, law=law), design, plant)
        out[law + '_box'] = box_worst_metrics(rst, design)
    out['robust_better_box'] = {k: bool(out['robust_box'][k] < out['pi_box'][k])
                                for k in out['robust_box']}
    out['robust_better_nominal'] = {k: bool(out['robust_nominal'][k] < out['pi_nominal'][k])
                                    for k in out['robust_nominal']}
    return out


def is_settled_and_quiet(y: Array, target: float, Ts: float, *, tail: float = 1.0,
                         tol: float = 1.0) -> bool:
    """True when the last ``tail`` seconds of ``y`` stay within ``tol`` [N] of ``target``:
    neither divergence nor a limit cycle."""
    last = y[-int(round(tail / Ts)):]
    return bool(np.all(np.isfinite(last)) and np.max(np.abs(last - target)) <= tol)
