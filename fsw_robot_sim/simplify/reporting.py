"""Torque analysis along a trajectory (thesis §3.5.5) and the simplification report.

:func:`report` simplifies over every domain (the workspace and the box of each evaluation
trajectory), checks the predicted bounds, evaluates each model on the trajectories (thesis
§3.5.1 indexes), tabulates the choice of ``k_t``/``k_p`` (App. B, :func:`kt_kp_table`) and the
joint-torque contributions along the linear weld (:func:`torque_analysis`), and writes
``simplified.json``, ``report.json``, ``report.md`` and ``torque_analysis.png``. The
trajectories are the caller's (:mod:`.trajectories`).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from fsw_robot_sim import symbolic
from fsw_robot_sim.simplify.algorithm import save, Simplified, simplify, SimplifyParams
from fsw_robot_sim.simplify.bounds import Domain, trajectory_domain, workspace_domain
from fsw_robot_sim.simplify.model import check_bounds, Dynamics, indexes, link_inertia_check
from fsw_robot_sim.simplify.trajectories import SCENARIOS, Trajectory
from fsw_robot_sim.symbolic import NDOF, SymbolicModel

Array = NDArray[np.float64]


def torque_analysis(robot: Any, dyn: Dynamics, traj: Trajectory, *,
                    friction_vel: float = 0.02) -> dict[str, Array]:
    """Joint-torque contributions along a trajectory, each (6, N) [N·m].

    ``inertia = M qdd``, ``coriolis = C(q, qd) qd``, ``gravity = G``, ``friction = Fc
    tanh(qd / v_s) + Fv qd`` (RobotParams ``coulomb``, ``viscous``; ``v_s`` = ``friction_vel``
    [rad/s]), ``process = -J^T F_W`` (the torque the motors supply against the process force
    ``F_W`` on the tool, J the world-aligned tool Jacobian) and ``total``, their sum.
    """
    from fsw_robot_sim import kinematics
    km = kinematics.kinematic_model(robot)
    M = dyn.M(traj.q)
    out = {'inertia': np.einsum('ijn,jn->in', M, traj.a), 'coriolis': dyn.h(traj.q, traj.v),
           'gravity': dyn.G(traj.q),
           'friction': (np.asarray(robot.coulomb)[:, None] * np.tanh(traj.v / friction_vel)
                        + np.asarray(robot.viscous)[:, None] * traj.v)}
    proc = np.zeros_like(traj.q)
    for k in np.nonzero(np.any(traj.F_W != 0.0, axis=0))[0]:
        J = kinematics.jacobian(km, traj.q[:, k])
        proc[:, k] = -J[:3].T @ traj.F_W[:, k]
    out['process'] = proc
    out['total'] = sum(out.values(), np.zeros_like(traj.q))
    return out


def pinocchio_torques(robot: Any, traj: Trajectory) -> Array:
    """Inverse dynamics by Pinocchio's RNEA (reflected rotor inertia as armature), (6, N)."""
    import pinocchio as pin

    from fsw_robot_sim.description import build_pinocchio_model
    pm, _ = build_pinocchio_model(robot, armature=True)
    data = pm.createData()
    out = np.empty_like(traj.q)
    for k in range(traj.t.size):
        out[:, k] = pin.rnea(pm, data, traj.q[:, k], traj.v[:, k], traj.a[:, k])
    return out


def call_time(dyn: Dynamics, n: int = 300, seed: int = 0) -> float:
    """Mean wall time [s] of one ``M, h, G`` evaluation at one state (for ratios only)."""
    import time
    rng = np.random.default_rng(seed)
    qs, vs = rng.uniform(-2, 2, (n, NDOF)), rng.uniform(-1, 1, (n, NDOF))
    t0 = time.perf_counter()
    for k in range(n):
        dyn.M(qs[k])
        dyn.h(qs[k], vs[k])
        dyn.G(qs[k])
    return (time.perf_counter() - t0) / n


def _table(head: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    def f(x: Any) -> str:
        return f'{x:.4g}' if isinstance(x, float) else str(x)
    out = ['| ' + ' | '.join(head) + ' |', '|' + '---|' * len(head)]
    out += ['| ' + ' | '.join(f(x) for x in r) + ' |' for r in rows]
    return '\n'.join(out)


def kt_kp_table(model: SymbolicModel, domain: Domain, traj: Trajectory, full: Dynamics,
                k_ts: Sequence[float], k_ps: Sequence[float], n_sub: int, *,
                further: bool = True, B: Array | None = None) -> list[dict[str, Any]]:
    """App. B: for each (k_t, k_p), terms and multiplications kept and the torque errors.

    With ``B`` (reflected rotor inertia [kg·m²]) each row also gives the smallest eigenvalue
    of ``M_s - diag(B)`` over 2000 domain samples and every 5th trajectory sample
    (:func:`link_inertia_check`).
    """
    tau = full.tau(traj.q, traj.v, traj.a)
    total = sum(len(t) for _, t in model.elements())
    mults = sum(symbolic.op_count(t)[0] for _, t in model.elements())
    rows: list[dict[str, Any]] = []
    for kt in k_ts:
        for kp in k_ps:
            s = simplify(model, domain, SimplifyParams(k_t=kt, k_p=kp, n_sub=n_sub,
                                                       further=further))
            d = Dynamics(model, s.keep(), label='grid')
            ix = indexes(tau, d.tau(traj.q, traj.v, traj.a))
            tot = s.totals()
            row: dict[str, Any] = {
                'k_t': kt, 'k_p': kp, 'terms_kept': tot['terms_after'] / total,
                'mults_kept': tot['mults_after'] / mults,
                'max_rel_error': max(ix['max_rel']), 'rms_rel_error': max(ix['rms_rel']),
                'max_abs_error': max(ix['max_abs']),
                'predicted_bound': float(s.torque_error_bound.max())}
            if B is not None:
                pd = link_inertia_check(s, B, n=2000, q_extra=traj.q[:, ::5])
                row['min_eig_link_inertia'] = pd['min_eig']
                row['positive_definite'] = pd['positive_definite']
            rows.append(row)
    return rows


def link_inertia_sentence(dname: str, pd: Mapping[str, Any]) -> str:
    """One sentence on the definiteness of ``M_s - diag(B)`` (:func:`link_inertia_check`
    result ``pd`` of the model of domain ``dname``), markdown emphasis on a failure."""
    if pd['positive_definite']:
        return (f'Link-side inertia M_s(q) - diag(B): positive definite on all {pd["n"]} '
                f'samples (domain box + trajectories), smallest eigenvalue '
                f'{pd["min_eig"]:.4g} kg m² (full model {pd["min_eig_full"]:.4g}; bound-only '
                f'certificate lambda_min(M - B) - ||E||_2 = {pd["weyl_lower_bound"]:.4g}): '
                'usable by robot_plant (model: simplified).')
    return (f'**Link-side inertia M_s(q) - diag(B) is NOT positive definite** on domain '
            f'{dname}: {pd["n_indefinite"]} of {pd["n"]} samples, smallest eigenvalue '
            f'{pd["min_eig"]:.4g} kg m² at q = {[round(x, 4) for x in pd["q_at_min"]]} rad '
            f'(full model {pd["min_eig_full"]:.4g}; inertia elements dropped entirely: '
            f'{", ".join(pd["dropped_inertia_elements"]) or "none"}). robot_plant (model: '
            'simplified) refuses '
            'this model; it is valid for inverse-dynamics torques only. Simplify with '
            '--no-further (or smaller k_t/k_p) for the plant.')


def _stats(v: Array, mask: NDArray[np.bool_] | None = None) -> tuple[Array, Array]:
    x = v if mask is None else v[:, mask]
    return np.abs(x).max(axis=1), np.sqrt(np.mean(x ** 2, axis=1))


def report(robot: Any, params: SimplifyParams, domain_name: str, out: Path, *,
           trajectories: Sequence[Trajectory], trajectory_source: str = 'given by the caller',
           k_ts: Sequence[float] = (0.005, 0.01, 0.02, 0.05, 0.1),
           k_ps: Sequence[float] = (0.01, 0.02, 0.05, 0.1, 0.2),
           n_check: int = 10000) -> dict[str, Any]:
    """Simplify over ``domain_name``, evaluate on the three trajectories, write the report.

    Parameters
    ----------
    robot : RobotParams
        Robot description (workspace domain, reflected inertia, friction, kinematics).
    params : SimplifyParams
        Thresholds of the model written to ``simplified.json``.
    domain_name : str
        ``'workspace'`` or one of :data:`SCENARIOS`: the domain of that model.
    out : Path
        Output folder, created if missing.
    trajectories : sequence of Trajectory
        The evaluation trajectories; their names must include :data:`SCENARIOS`.
    trajectory_source : str
        How the trajectories were made, for the report.
    k_ts, k_ps : sequence of float
        Grids of the App. B tables.
    n_check : int
        Domain samples of the bound and definiteness checks.

    Returns
    -------
    dict
        The report (also written as ``report.json``, and as ``report.md``);
        ``report['domains'][d]['link_inertia']`` says whether the model of domain ``d`` keeps
        ``M - diag(B)`` positive definite. ``simplified.json`` is loadable by
        :func:`fsw_robot_sim.simplify.model.simplified_dynamics`; ``torque_analysis.png``
        plots the linear-weld torque contributions.

    Raises
    ------
    ValueError
        If a trajectory of :data:`SCENARIOS` is missing or ``domain_name`` is unknown.
    """
    from fsw_robot_sim.description import reflected_inertia
    trajs = {tr.name: tr for tr in trajectories}
    missing = sorted(set(SCENARIOS) - set(trajs))
    if missing:
        raise ValueError(f'trajectories {sorted(trajs)}; allowed: must include '
                         f'{", ".join(SCENARIOS)}')
    out.mkdir(parents=True, exist_ok=True)
    model = symbolic.load_terms()
    full = Dynamics(model, label='full')
    B = reflected_inertia(robot)
    domains = {'workspace': workspace_domain(robot)}
    domains.update({n: trajectory_domain(n, trajs[n].q, trajs[n].v, trajs[n].a)
                    for n in SCENARIOS})
    if domain_name not in domains:
        raise ValueError(f'domain {domain_name!r}; allowed: {", ".join(domains)}')
    tau_full = {n: full.tau(tr.q, tr.v, tr.a) for n, tr in trajs.items()}
    rep: dict[str, Any] = {
        'model_digest': model.digest, 'params': params.__dict__, 'chosen_domain': domain_name,
        'trajectory_source': trajectory_source,
        'trajectories': {}, 'domains': {}}
    md = [f'# Model simplification report (k_t = {params.k_t}, k_p = {params.k_p}, '
          f'n_sub = {params.n_sub}, further = {params.further})', '',
          'Trajectories: ' + rep['trajectory_source'] + '.', '']
    rows = []
    for n, tr in trajs.items():
        err = np.abs(pinocchio_torques(robot, tr) - tau_full[n]).max()
        scale = float(np.abs(tau_full[n]).max())
        rep['trajectories'][n] = {
            'samples': int(tr.t.size), 'dt': tr.dt, 'duration': float(tr.t[-1]),
            'weld_samples': int(tr.weld.sum()),
            'v_max_ratio': (np.abs(tr.v).max(axis=1) / np.asarray(robot.v_max)).tolist(),
            'a_max_ratio': (np.abs(tr.a).max(axis=1) / np.asarray(robot.a_max)).tolist(),
            'full_vs_pinocchio_max_abs': float(err), 'max_abs_torque': scale}
        rows.append([n, int(tr.t.size), float(tr.t[-1]), int(tr.weld.sum()),
                     float(np.max(np.abs(tr.v).max(axis=1) / np.asarray(robot.v_max))),
                     float(np.max(np.abs(tr.a).max(axis=1) / np.asarray(robot.a_max))),
                     float(err), scale])
    md += [_table(['trajectory', 'samples', 'duration [s]', 'weld samples', 'max v/v_max',
                   'max a/a_max', 'max abs(tau_sym - tau_rnea) [N m]', 'max abs(tau) [N m]'],
                  rows), '']
    t_full = call_time(full)
    chosen: Simplified | None = None
    for dname, dom in domains.items():
        s = simplify(model, dom, params)
        if dname == domain_name:
            chosen = s
        dyn = Dynamics(model, s.keep(), label=dname)
        chk = check_bounds(s, n_check)
        t_s = call_time(dyn)
        evals = {}
        on = [tn for tn in trajs if dname in ('workspace', tn)]
        for tname in on:
            tr = trajs[tname]
            evals[tname] = indexes(tau_full[tname], dyn.tau(tr.q, tr.v, tr.a))
        pd = link_inertia_check(s, B, n=n_check,
                                q_extra=np.concatenate([trajs[tn].q for tn in on], axis=1))
        rep['domains'][dname] = {
            'totals': s.totals(), 'torque_bound': s.torque_bound.tolist(),
            'torque_error_bound': s.torque_error_bound.tolist(),
            'check': {k: v for k, v in chk.items() if k != 'max_element_error'},
            'link_inertia': pd,
            'time_full_s': t_full, 'time_simplified_s': t_s, 'time_ratio': t_s / t_full,
            'elements': {n: {'n_before': r.n_before, 'n_after': r.n_after,
                             'ops_before': r.ops_before, 'ops_after': r.ops_after,
                             'bound': r.bound, 'error_bound': r.error_bound}
                         for n, r in s.elements.items()},
            'evaluation': evals}
        tot = s.totals()
        md += [f'## Domain: {dname}', '',
               f'terms {tot["terms_before"]} → {tot["terms_after"]}, multiplications '
               f'{tot["mults_before"]} → {tot["mults_after"]}, additions {tot["adds_before"]} → '
               f'{tot["adds_after"]}; time per M,h,G call full {t_full * 1e6:.1f} µs, '
               f'simplified {t_s * 1e6:.1f} µs (ratio {t_s / t_full:.3f}); sampled check on '
               f'{chk["n"]} states: max error / predicted bound = {chk["element_ratio"]:.3f} '
               f'(elements), {chk["torque_ratio"]:.3f} (torques), violations '
               f'{chk["violations"]}.', '', link_inertia_sentence(dname, pd), '',
               _table(['element', 'terms', 'kept', 'mults', 'mults kept', 'bound B_e',
                       'pred. error E_e'],
                      [[n, r.n_before, r.n_after, r.ops_before[0], r.ops_after[0], r.bound,
                        r.error_bound] for n, r in s.elements.items()]), '',
               _table(['joint', 'torque bound T_i [N m]', 'pred. error [N m]'],
                      [[f'a{i + 1}', float(s.torque_bound[i]), float(s.torque_error_bound[i])]
                       for i in range(NDOF)]), '']
        for tname, ix in evals.items():
            md += [f'### Evaluation on {tname} (model simplified over {dname})', '',
                   _table(['joint', 'max abs(e) [N m]', 'rms e [N m]', 'max rel', 'rms rel'],
                          [[f'a{i + 1}', ix['max_abs'][i], ix['rms_abs'][i], ix['max_rel'][i],
                            ix['rms_rel'][i]] for i in range(NDOF)]), '']
    rep['kt_kp'] = {}
    for tname in ('linear_weld', 'circular_weld'):
        rows_k = kt_kp_table(model, domains[tname], trajs[tname], full, k_ts, k_ps,
                             params.n_sub, further=params.further, B=B)
        rep['kt_kp'][tname] = rows_k
        md += [f'## Choosing k_t and k_p on {tname} (App. B; further = {params.further})', '',
               _table(['k_t', 'k_p', 'terms kept', 'mults kept', 'max rel err', 'rms rel err',
                       'max abs err [N m]', 'pred. bound [N m]', 'min eig M_s - B [kg m²]'],
                      [[r['k_t'], r['k_p'], r['terms_kept'], r['mults_kept'],
                        r['max_rel_error'], r['rms_rel_error'], r['max_abs_error'],
                        r['predicted_bound'], r['min_eig_link_inertia']] for r in rows_k]), '']
    lw = trajs['linear_weld']
    ta = torque_analysis(robot, full, lw)
    rep['torque_analysis'] = {
        'assumptions': 'axial force 7000 N along the tool axis and traverse force 15 % of it '
                       'against the travel direction while force control is on (weld motion); '
                       'no process force elsewhere; friction tanh-smoothed Coulomb + viscous',
        'weld': {k: dict(zip(('max_abs', 'rms'), (x.tolist() for x in _stats(v, lw.weld))))
                 for k, v in ta.items()},
        'program': {k: dict(zip(('max_abs', 'rms'), (x.tolist() for x in _stats(v))))
                    for k, v in ta.items()}}
    md += ['## Torque analysis along the linear weld (thesis §3.5.5)', '',
           'Process force assumed: 7 kN axial along the tool axis (the plate pushes the tool '
           'up) and a traverse force of 15 % of it against the travel direction, during the '
           f'weld motion only ({int(lw.weld.sum())} samples, '
           f'{float(lw.weld.sum()) * lw.dt:.1f} s); no force in approach, plunge, dwell, '
           'retract. Weld motion, max / rms:', '',
           _table(['contribution'] + [f'a{i + 1} [N m]' for i in range(NDOF)],
                  [[k] + [f'{m[i]:.4g} / {r[i]:.4g}' for i in range(NDOF)]
                   for k, (m, r) in ((k, _stats(v, lw.weld)) for k, v in ta.items())]), '',
           'Whole program (approach to retract), max / rms:', '',
           _table(['contribution'] + [f'a{i + 1} [N m]' for i in range(NDOF)],
                  [[k] + [f'{m[i]:.4g} / {r[i]:.4g}' for i in range(NDOF)]
                   for k, (m, r) in ((k, _stats(v)) for k, v in ta.items())]), '']
    _plot_torques(lw, ta, out / 'torque_analysis.png')
    assert chosen is not None
    save(chosen, out / 'simplified.json')
    (out / 'report.json').write_text(json.dumps(rep, indent=1, default=float) + '\n')
    (out / 'report.md').write_text('\n'.join(md) + '\n')
    return rep


def _plot_torques(traj: Trajectory, ta: Mapping[str, Array], path: Path) -> None:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(3, 2, figsize=(11, 8), sharex=True)
    t_w = traj.t[traj.weld]
    for i, ax in enumerate(axes.ravel()):
        for k, v in ta.items():
            ax.plot(traj.t, v[i], label=k, lw=1.6 if k == 'total' else 0.9)
        if t_w.size:
            ax.axvspan(float(t_w[0]), float(t_w[-1]), color='0.9', zorder=0)
        ax.set_title(f'a{i + 1}')
        ax.set_ylabel('N m')
        ax.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel('t [s]')
    axes[-1, 1].set_xlabel('t [s]')
    axes[0, 0].legend(fontsize=7)
    fig.suptitle('Joint torque contributions along the linear weld program (weld shaded)')
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
