"""Benchmark of the model simplification (prints JSON; never run as a test).

Measured in one run, as ratios: (1) one M, h, G evaluation of the full symbolic model vs the
simplified models (workspace and the three scenario-trajectory domains, torque-level pass on
and off) vs Pinocchio crba + rnea; (2) bounding every term of the model with the vectorised
numpy intervals vs mpmath.iv on the same terms and sub-boxes (a subset, extrapolated per
term); (3) the cost of sampling the scenario trajectories through the trajectory generator
core (per 4 ms command cycle).

Usage: python bench/bench_simplify.py
"""

from __future__ import annotations

import json
import time

import numpy as np
import pinocchio as pin

from fsw_robot_sim import description, simplify, symbolic
from fsw_robot_sim.interval import subdivide
from launch_scripts.app import simplify_cli


def _mp_term_bound(model, mono, coef, dom, n_sub):
    from mpmath import iv
    var = model.var
    out = iv.mpf(coef)
    for j in range(6):
        e = mono[var.n_trig + j]
        if e:
            out = out * iv.mpf([dom.v_lo[j], dom.v_hi[j]]) ** e
    for group in simplify.joint_groups(var):
        pids = [k for k, p in enumerate(var.pairs) if set(p) <= set(group)]
        if not any(mono[2 * k] or mono[2 * k + 1] for k in pids):
            continue
        pieces = [subdivide(float(dom.q_lo[j]), float(dom.q_hi[j]), n_sub) for j in group]
        lo = hi = None
        for idx in np.ndindex(*[n_sub] * len(group)):
            f = iv.mpf(1)
            for k in pids:
                ang = iv.mpf(0)
                for j in var.pairs[k]:
                    g = group.index(j)
                    ang = ang + iv.mpf([pieces[g].lo[idx[g]], pieces[g].hi[idx[g]]]) \
                        + model.theta_offset[j]
                if mono[2 * k]:
                    f = f * iv.sin(ang) ** mono[2 * k]
                if mono[2 * k + 1]:
                    f = f * iv.cos(ang) ** mono[2 * k + 1]
            lo = f.a if lo is None else min(lo, f.a)
            hi = f.b if hi is None else max(hi, f.b)
        out = out * iv.mpf([lo, hi])
    return max(abs(float(out.a)), abs(float(out.b)))


def main():
    robot = description.load_robot_params()
    model = symbolic.load_terms()
    full = simplify.Dynamics(model)
    t0 = time.perf_counter()
    trs = simplify_cli.scenario_trajectories(robot)
    t_traj = time.perf_counter() - t0
    n_cycles = sum(tr.t.size for tr in trs)
    t_full = simplify.call_time(full, 2000)
    evals = {}
    terms = {}
    doms = [simplify.workspace_domain(robot)] + [
        simplify.trajectory_domain(tr.name, tr.q, tr.v, tr.a) for tr in trs]
    for dom in doms:
        for further in (True, False):
            key = dom.name + ('' if further else '_no_further')
            s = simplify.simplify(model, dom, simplify.SimplifyParams(further=further))
            terms[key] = s.totals()['terms_after']
            t_s = simplify.call_time(simplify.Dynamics(model, s.keep(), label=key), 2000)
            evals[key] = {'us': t_s * 1e6, 'ratio_over_full': t_s / t_full}
    pm, _ = description.build_pinocchio_model(robot, armature=True)
    data = pm.createData()
    q, v = np.zeros(6), np.ones(6)
    t0 = time.perf_counter()
    for _ in range(2000):
        pin.crba(pm, data, q)
        pin.rnea(pm, data, q, v, np.zeros(6))
    t_pin = (time.perf_counter() - t0) / 2000
    # Interval bounding: numpy (all terms) vs mpmath.iv (first 20 terms of h2, n_sub = 4).
    dom = simplify.workspace_domain(robot)
    t0 = time.perf_counter()
    for _, t in model.elements():
        simplify.term_intervals(model, t, dom, 4)
    t_np_all = time.perf_counter() - t0
    n_terms = sum(len(t) for _, t in model.elements())
    h2 = list(dict(model.elements())['h2'].items())[:20]
    t0 = time.perf_counter()
    mp_b = [_mp_term_bound(model, m, c, dom, 4) for m, c in h2]
    t_mp = (time.perf_counter() - t0) / len(h2)
    np_b = simplify.term_intervals(model, dict(h2), dom, 4).mag()
    print(json.dumps({
        'eval_full_us': t_full * 1e6, 'eval_pinocchio_crba_rnea_us': t_pin * 1e6,
        'ratio_pinocchio_over_full': t_pin / t_full, 'eval_simplified': evals,
        'terms': {'full': n_terms, **terms},
        'trajectory_sampling_us_per_cycle': t_traj / n_cycles * 1e6,
        'trajectory_cycles': n_cycles,
        'interval_numpy_per_term_us': t_np_all / n_terms * 1e6,
        'interval_mpmath_per_term_us': t_mp * 1e6,
        'ratio_mpmath_over_numpy': t_mp / (t_np_all / n_terms),
        'numpy_vs_mpmath_bound_max_rel_diff': float(np.max(np.abs(np_b - mp_b)
                                                           / np.maximum(mp_b, 1e-300))),
    }))


if __name__ == '__main__':
    main()
