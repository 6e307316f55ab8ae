"""Simplification of the symbolic dynamic model by interval analysis (thesis §3.4–3.5, App. B).

Every element ``e`` of ``M``, ``h = C(q, qd) qd`` and ``G`` is a sum of terms ``t_i``
(:mod:`fsw_robot_sim.symbolic`). Over a domain ``D`` (a box of joint positions, velocities and
accelerations: the whole workspace — joint limits × velocity limits × acceleration limits — or
the box swept by a trajectory):

* ``b_i = max_{x in D} |t_i(x)|`` is bounded from above by interval analysis
  (:func:`term_intervals`): the term factors into independent groups (the trig symbols of each
  group of joints linked by compound angles — here ``{q2, q3}`` through ``S23``/``C23`` — and
  each velocity); each group's factor is enclosed on ``n_sub`` equal sub-intervals per joint
  (``n_sub**2`` sub-boxes for ``{q2, q3}``) and the hull taken; the product of the group
  enclosures is then exact because the groups share no variable. Subdivision is the
  overestimation-reduction strategy (thesis §3.2.2); it only matters inside a group.
* ``B_e = mag(sum_i [t_i])``, the magnitude of the natural interval extension of the element
  (an upper bound of ``max_D |e|``).

**Simplification algorithm** (thesis §3.4.1), per element: sort the terms by ``b_i``
ascending and drop them while both hold

1. ``b_i < k_t * B_e``  (each dropped term is individually small: threshold ``k_t``);
2. ``sum_{dropped} b_i <= k_p * B_e``  (the dropped terms together stay below a fraction
   ``k_p`` of the element: the *predicted error bound* of the element is
   ``E_e = sum_{dropped} b_i``, so ``|e(x) - e_s(x)| <= E_e <= k_p B_e`` for every ``x`` in D).

**Further simplification** (thesis §3.4.5; ``further=True``): what matters in the end is the
joint torque ``tau_i = sum_j M_ij qdd_j + h_i + G_i``. Its bound over D is
``T_i = mag(sum_j [M_ij][qdd_j] + [h_i] + [G_i])``. A remaining term of ``M_ij`` costs
``b * A_j`` in torque ``i`` and ``b * A_i`` in torque ``j`` (``A`` the acceleration bound), a term
of ``h_i``/``G_i`` costs ``b`` in torque ``i``. The terms are visited by ascending relative cost
and dropped when, in every torque row ``r`` they affect, ``cost_r < k_t T_r`` and the row's
accumulated predicted torque error (first-pass drops included) stays ``<= k_p T_r``. Whole
elements that are negligible at the torque level (small off-diagonal inertias, say) disappear.
The predicted bound of each element stays ``E_e = sum_{dropped} b_i`` and of each torque
``E_tau_i = sum_j E_Mij A_j + E_hi + E_Gi``; :func:`check_bounds` verifies both on samples.

Evaluation indexes (thesis §3.5.1), per joint along a trajectory, error ``e = tau_s - tau``:
``max|e|``, ``rms(e)``, and relative ``max|e| / max|tau|``, ``rms(e) / rms(tau)``. The three
case-study trajectories (thesis §3.5.2-3.5.4) are those the scenario programs produce
(:func:`scenario_trajectory`: ``identification``, ``linear_weld``, ``circular_weld`` stepped
through the trajectory generator core at its 4 ms command cycle from the scenarios' start
posture).

Positive definiteness: the flexible-joint plant needs the link-side inertia ``M - diag(B)``
positive definite. The torque-level pass weighs an inertia term by the acceleration bound of
its column, so on a domain where a joint does not accelerate (a4 on the weld paths) whole
inertia elements go and ``M_s - diag(B)`` becomes indefinite; :func:`link_inertia_check`
measures it and the report says so.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field
from functools import lru_cache
import json
import math
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from fsw_robot_sim import frames, symbolic
from fsw_robot_sim.interval import icos, Interval, ipow, isin, subdivide
from fsw_robot_sim.symbolic import Mono, NDOF, SymbolicModel
from launch_scripts.common.paramspec import config_file as paramspec_config_file, param

Array = NDArray[np.float64]
FORMAT = 'fsw_cell.simplified_dynamics/1'


@dataclass(frozen=True)
class SimplifyParams:
    """Thresholds and options of the simplification (``config/simplification.yaml``)."""

    k_t: float = param(0.01, unit='1', lo=0.0, hi=1.0, source='[thesis §3.4.1; App. B]',
                       desc='term threshold: drop a term only if its bound < k_t * element bound')
    k_p: float = param(0.05, unit='1', lo=0.0, hi=1.0, source='[thesis §3.4.1; App. B]',
                       desc='precision: total dropped bound <= k_p * element bound')
    n_sub: int = param(16, unit='1', lo=1, hi=256, source='[est: bounds within ~1 % of the '
                       'sampled max; n_sub**2 sub-boxes for the q2-q3 group]',
                       desc='sub-intervals per joint for the interval enclosures')
    further: bool = param(True, unit='', source='[thesis §3.4.5]',
                          desc='second pass at the joint-torque level')


@dataclass(frozen=True)
class Domain:
    """Box of joint positions [rad], velocities [rad/s] and accelerations [rad/s²], shape (6,)."""

    name: str
    q_lo: Array
    q_hi: Array
    v_lo: Array
    v_hi: Array
    a_lo: Array
    a_hi: Array

    def __post_init__(self) -> None:
        for k in ('q', 'v', 'a'):
            lo, hi = getattr(self, f'{k}_lo'), getattr(self, f'{k}_hi')
            if np.shape(lo) != (NDOF,) or np.shape(hi) != (NDOF,):
                raise ValueError(f'domain {k}_lo/{k}_hi shapes {np.shape(lo)}/{np.shape(hi)}; '
                                 'allowed: (6,)')
            if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(lo <= hi)):
                raise ValueError(f'domain {k}_lo = {list(lo)} / {k}_hi = {list(hi)}; allowed: '
                                 'finite with lo <= hi')

    def a_mag(self) -> Array:
        return np.maximum(np.abs(self.a_lo), np.abs(self.a_hi))

    def sample(self, n: int, seed: int = 0) -> tuple[Array, Array, Array]:
        """``n`` uniform samples ``(q, v, a)``, each shape (6, n)."""
        rng = np.random.default_rng(seed)

        def u(lo: Array, hi: Array) -> Array:
            return np.asarray(rng.uniform(lo[:, None], hi[:, None], (NDOF, n)))
        return u(self.q_lo, self.q_hi), u(self.v_lo, self.v_hi), u(self.a_lo, self.a_hi)

    def to_json(self) -> dict[str, Any]:
        return {'name': self.name, **{k: [float(x) for x in getattr(self, k)]
                                      for k in ('q_lo', 'q_hi', 'v_lo', 'v_hi', 'a_lo', 'a_hi')}}

    @classmethod
    def from_json(cls, d: Mapping[str, Any]) -> Domain:
        return cls(name=str(d['name']), **{k: np.asarray(d[k], dtype=np.float64)
                                           for k in ('q_lo', 'q_hi', 'v_lo', 'v_hi', 'a_lo',
                                                     'a_hi')})


def workspace_domain(robot: Any) -> Domain:
    """Whole workspace: joint-limit box × velocity limits × acceleration limits of RobotParams."""
    v, a = np.asarray(robot.v_max, dtype=np.float64), np.asarray(robot.a_max, dtype=np.float64)
    return Domain('workspace', np.asarray(robot.q_min, dtype=np.float64),
                  np.asarray(robot.q_max, dtype=np.float64), -v, v, -a, a)


def trajectory_domain(name: str, q: Array, v: Array, a: Array) -> Domain:
    """Box swept by a trajectory; ``q, v, a`` of shape (6, N)."""
    return Domain(name, q.min(axis=1), q.max(axis=1), v.min(axis=1), v.max(axis=1),
                  a.min(axis=1), a.max(axis=1))


# ----------------------------------------------------------------------------------------------
# Interval bounds of the terms


def joint_groups(var: symbolic.Variables) -> list[tuple[int, ...]]:
    """Groups of joints linked by a compound symbol (connected components), sorted."""
    parent = list(range(NDOF))

    def find(x: int) -> int:
        while parent[x] != x:
            x = parent[x]
        return x
    for p in var.pairs:
        for j in p[1:]:
            parent[find(j)] = find(p[0])
    groups: dict[int, list[int]] = {}
    for j in range(NDOF):
        groups.setdefault(find(j), []).append(j)
    return sorted(tuple(g) for g in groups.values())


def term_intervals(model: SymbolicModel, terms: Mapping[Mono, float], domain: Domain,
                   n_sub: int) -> Interval:
    """Enclosure of every term over the domain, shape ``(n_terms,)`` (dict order).

    Raises
    ------
    ValueError
        If ``n_sub`` is not in [1, 256].
    """
    if not 1 <= int(n_sub) <= 256:
        raise ValueError(f'n_sub = {n_sub!r}; allowed: 1..256')
    var = model.var
    n = len(terms)
    if n == 0:
        return Interval(np.zeros(0), np.zeros(0))
    E = np.array(list(terms.keys()), dtype=np.int64)
    c = np.array(list(terms.values()), dtype=np.float64)
    out = Interval(c.copy(), c.copy())
    off = np.asarray(model.theta_offset, dtype=np.float64)
    for group in joint_groups(var):
        pids = [k for k, p in enumerate(var.pairs) if set(p) <= set(group)]
        cols = [x for k in pids for x in (2 * k, 2 * k + 1)]
        sub = E[:, cols]
        if not sub.any():
            continue
        pieces = [subdivide(float(domain.q_lo[j]), float(domain.q_hi[j]), n_sub) for j in group]
        grids_lo = np.meshgrid(*[p.lo for p in pieces], indexing='ij')
        grids_hi = np.meshgrid(*[p.hi for p in pieces], indexing='ij')
        sym: list[Interval] = []
        for k in pids:
            lo = np.zeros(grids_lo[0].size)
            hi = np.zeros(grids_lo[0].size)
            for j in var.pairs[k]:
                g = group.index(j)
                lo = lo + grids_lo[g].ravel() + off[j]
                hi = hi + grids_hi[g].ravel() + off[j]
            ang = Interval(np.nextafter(lo, -np.inf), np.nextafter(hi, np.inf))
            sym += [isin(ang), icos(ang)]
        uniq, inv = np.unique(sub, axis=0, return_inverse=True)
        nb = sym[0].lo.size
        f = Interval(np.ones((len(uniq), nb)), np.ones((len(uniq), nb)))
        for col in range(len(cols)):
            for e in np.unique(uniq[:, col]):
                if e == 0:
                    continue
                rows = uniq[:, col] == e
                p = ipow(sym[col], int(e))
                part = f[rows] * Interval(np.broadcast_to(p.lo, (int(rows.sum()), nb)),
                                          np.broadcast_to(p.hi, (int(rows.sum()), nb)))
                f.lo[rows], f.hi[rows] = part.lo, part.hi
        g_lo, g_hi = f.lo.min(axis=1), f.hi.max(axis=1)
        out = out * Interval(g_lo[inv.ravel()], g_hi[inv.ravel()])
    for j in range(NDOF):
        e = E[:, var.n_trig + j]
        if not e.any():
            continue
        lo, hi = np.ones(n), np.ones(n)
        for p_ in np.unique(e[e > 0]):
            r = ipow(Interval.of(domain.v_lo[j], domain.v_hi[j]), int(p_))
            lo[e == p_], hi[e == p_] = r.lo, r.hi
        out = out * Interval(lo, hi)
    return out


def _sum(x: Interval) -> Interval:
    n = max(x.lo.size, 1)
    # Outward rounding of a float sum: n ulps of the sum of magnitudes covers the error.
    slack = n * np.finfo(np.float64).eps * float(np.sum(np.abs(x.lo)) + np.sum(np.abs(x.hi)))
    return Interval(np.asarray(np.sum(x.lo) - slack), np.asarray(np.sum(x.hi) + slack))


# ----------------------------------------------------------------------------------------------
# The algorithm


@dataclass
class ElementReport:
    """Simplification outcome of one element (bounds in the element's SI unit)."""

    name: str
    n_before: int
    n_after: int
    ops_before: tuple[int, int]
    ops_after: tuple[int, int]
    bound: float          # B_e
    error_bound: float    # E_e = sum of dropped term bounds
    kept: list[Mono] = field(default_factory=list)


@dataclass
class Simplified:
    """A simplified model: kept terms per element, predicted bounds, the domain and thresholds."""

    model: SymbolicModel
    domain: Domain
    params: SimplifyParams
    elements: dict[str, ElementReport]
    torque_bound: Array          # T_i [N·m]
    torque_error_bound: Array    # E_tau_i [N·m]

    def keep(self) -> dict[str, list[Mono]]:
        return {n: r.kept for n, r in self.elements.items()}

    def totals(self) -> dict[str, int]:
        r = self.elements.values()
        return {'terms_before': sum(e.n_before for e in r),
                'terms_after': sum(e.n_after for e in r),
                'mults_before': sum(e.ops_before[0] for e in r),
                'mults_after': sum(e.ops_after[0] for e in r),
                'adds_before': sum(e.ops_before[1] for e in r),
                'adds_after': sum(e.ops_after[1] for e in r)}

    def to_json(self) -> dict[str, Any]:
        return {'format': FORMAT, 'digest': self.model.digest, 'domain': self.domain.to_json(),
                'params': {'k_t': self.params.k_t, 'k_p': self.params.k_p,
                           'n_sub': self.params.n_sub, 'further': self.params.further},
                'totals': self.totals(),
                'torque_bound': [float(x) for x in self.torque_bound],
                'torque_error_bound': [float(x) for x in self.torque_error_bound],
                'elements': {n: {'n_before': r.n_before, 'n_after': r.n_after,
                                 'ops_before': list(r.ops_before),
                                 'ops_after': list(r.ops_after), 'bound': r.bound,
                                 'error_bound': r.error_bound,
                                 'kept': [list(m) for m in r.kept]}
                             for n, r in self.elements.items()},
                'model': symbolic.model_to_json(self.model)}


def _row_of(name: str) -> list[tuple[int, int]]:
    """Torque rows of an element and the joint whose acceleration multiplies it (-1: none)."""
    if name[0] == 'M':
        i, j = int(name[1]) - 1, int(name[2]) - 1
        return [(i, j)] if i == j else [(i, j), (j, i)]
    return [(int(name[1]) - 1, -1)]


def simplify(model: SymbolicModel, domain: Domain, params: SimplifyParams) -> Simplified:
    """Run the simplification (module docstring) on every element of ``model`` over ``domain``."""
    if not (0.0 <= params.k_t <= 1.0 and 0.0 <= params.k_p <= 1.0):
        raise ValueError(f'k_t = {params.k_t!r}, k_p = {params.k_p!r}; allowed: [0, 1]')
    A = domain.a_mag()
    els = model.elements()
    names = [n for n, _ in els]
    monos: dict[str, list[Mono]] = {n: list(t) for n, t in els}
    b: dict[str, Array] = {}
    iv: dict[str, Interval] = {}
    for n, t in els:
        iv[n] = term_intervals(model, t, domain, params.n_sub)
        b[n] = iv[n].mag()
    B = {n: float(_sum(iv[n]).mag()) for n in names}
    dropped: dict[str, NDArray[np.bool_]] = {n: np.zeros(len(monos[n]), dtype=bool)
                                             for n in names}
    for n in names:
        acc = 0.0
        for k in np.argsort(b[n], kind='stable'):
            bk = float(b[n][k])
            if bk < params.k_t * B[n] and acc + bk <= params.k_p * B[n]:
                dropped[n][k] = True
                acc += bk
            else:
                break
    # Torque bound T_i from the element enclosures.
    T_lo, T_hi = np.zeros(NDOF), np.zeros(NDOF)
    for n in names:
        s = _sum(iv[n])
        for row, acc_j in _row_of(n):
            x = s if acc_j < 0 else s * Interval.of(domain.a_lo[acc_j], domain.a_hi[acc_j])
            T_lo[row] += float(x.lo)
            T_hi[row] += float(x.hi)
    T = np.maximum(np.abs(T_lo), np.abs(T_hi)) * (1.0 + 1e-12)

    def tau_err() -> Array:
        out = np.zeros(NDOF)
        for n in names:
            e = float(b[n][dropped[n]].sum())
            for row, acc_j in _row_of(n):
                out[row] += e * (1.0 if acc_j < 0 else A[acc_j])
        return out
    if params.further:
        Et = tau_err()
        cand = []
        for n in names:
            for k in np.nonzero(~dropped[n])[0]:
                costs = [(row, float(b[n][k]) * (1.0 if j < 0 else A[j]))
                         for row, j in _row_of(n)]
                rel = max(c / T[row] if T[row] > 0 else math.inf for row, c in costs)
                cand.append((rel, n, int(k), costs))
        cand.sort(key=lambda x: x[0])
        for rel, n, k, costs in cand:
            if all(c < params.k_t * T[row] and Et[row] + c <= params.k_p * T[row]
                   for row, c in costs):
                dropped[n][k] = True
                for row, c in costs:
                    Et[row] += c
    reports: dict[str, ElementReport] = {}
    full = dict(els)
    for n in names:
        kept = [m for m, d in zip(monos[n], dropped[n]) if not d]
        reports[n] = ElementReport(
            name=n, n_before=len(monos[n]), n_after=len(kept),
            ops_before=symbolic.op_count(full[n]),
            ops_after=symbolic.op_count({m: full[n][m] for m in kept}), bound=B[n],
            error_bound=float(b[n][dropped[n]].sum()), kept=kept)
    return Simplified(model=model, domain=domain, params=params, elements=reports,
                      torque_bound=T, torque_error_bound=tau_err())


# ----------------------------------------------------------------------------------------------
# Evaluation: loadable dynamics objects


class Dynamics:
    """Closed-form dynamics compiled from term dictionaries: ``M(q)``, ``h(q, v)``, ``G(q)``.

    ``q``, ``v`` of shape (6,) (or (6, N) for a batch: results gain a trailing N axis).
    """

    def __init__(self, model: SymbolicModel, keep: Mapping[str, Sequence[Mono]] | None = None,
                 *, label: str = 'full') -> None:
        self.model = model
        self.label = label
        src = symbolic.module_code(model, header=f'# compiled {label} model', keep=keep)
        ns: dict[str, Any] = {}
        exec(compile(src, f'<{label} dynamics>', 'exec'), ns)
        self._M: Callable[[Array], Array] = ns['mass_matrix']
        self._h: Callable[[Array, Array], Array] = ns['coriolis']
        self._G: Callable[[Array], Array] = ns['gravity']

    def M(self, q: Array) -> Array:
        """Inertia matrix [kg·m²], (6, 6)."""
        return self._M(q)

    def h(self, q: Array, v: Array) -> Array:
        """Coriolis/centrifugal torques C(q, v) v [N·m], (6,)."""
        return self._h(q, v)

    def G(self, q: Array) -> Array:
        """Gravity torques [N·m], (6,)."""
        return self._G(q)

    def tau(self, q: Array, v: Array, a: Array) -> Array:
        """Inverse dynamics ``M a + h + G`` (no friction) [N·m]."""
        M = self.M(q)
        a = np.asarray(a, dtype=np.float64)
        Ma = np.einsum('ij...,j...->i...', M, a)
        return np.asarray(Ma + self.h(q, v) + self.G(q))


def full_dynamics() -> Dynamics:
    """The full symbolic model from the committed term file."""
    return Dynamics(symbolic.load_terms(), label='full')


def save(simp: Simplified, path: str | Path) -> Path:
    """Write the simplified model as JSON (kept terms, bounds, the full model it came from)."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(json.dumps(simp.to_json()) + '\n')
    return p


def simplified_dynamics(path: str | Path) -> Dynamics:
    """Load a simplified model written by :func:`save` / ``fsw-cell simplify``.

    Returns
    -------
    Dynamics
        With ``M(q)``, ``h(q, v)``, ``G(q)`` and ``tau(q, v, a)``; ``.error_bound`` holds the
        predicted torque error bound per joint [N·m] and ``.domain`` the domain it holds on.

    Raises
    ------
    ValueError
        If the file is not a simplified-model file.
    """
    p = Path(path)
    doc = json.loads(p.read_text())
    model, keep = _simplified_terms(p, doc)
    dyn = Dynamics(model, keep, label='simplified')
    dyn.error_bound = np.asarray(doc['torque_error_bound'])  # type: ignore[attr-defined]
    dyn.domain = Domain.from_json(doc['domain'])  # type: ignore[attr-defined]
    return dyn


def simplified_terms(path: str | Path) -> tuple[SymbolicModel, dict[str, list[Mono]]]:
    """The full model of a simplified-model file and the monomials kept of each element."""
    p = Path(path)
    return _simplified_terms(p, json.loads(p.read_text()))


def _simplified_terms(p: Path, doc: Mapping[str, Any]
                      ) -> tuple[SymbolicModel, dict[str, list[Mono]]]:
    if doc.get('format') != FORMAT:
        raise ValueError(f'{p}: format {doc.get("format")!r}; allowed: {FORMAT!r}')
    model = symbolic.model_from_json(doc['model'])
    keep = {n: [tuple(int(x) for x in m) for m in e['kept']] for n, e in doc['elements'].items()}
    return model, keep


def element_values(model: SymbolicModel, keep: Mapping[str, Sequence[Mono]] | None,
                   q: Array, v: Array) -> dict[str, Array]:
    """Value of every element at samples (shape (N,) each), full or restricted to ``keep``."""
    vals = symbolic.symbol_values(model.var, model.theta_offset, q, v)
    out: dict[str, Array] = {}
    for n, t in model.elements():
        sel = t if keep is None else {m: t[m] for m in keep[n]}
        tv = symbolic.term_values(sel, vals)
        out[n] = tv.sum(axis=0) if tv.size else np.zeros(vals.shape[1])
    return out


def check_bounds(simp: Simplified, n: int = 10000, seed: int = 1) -> dict[str, Any]:
    """Largest ratio (observed error / predicted bound) over ``n`` samples of the domain.

    Returns a dict with ``element_ratio`` (max over elements), ``torque_ratio`` (max over
    joints whose bound exceeds the 1e-9 N·m rounding allowance), ``violations`` (count of
    samples×elements beyond the bound, rounding allowance ``1e-12 * sum|terms|``, plus joints
    beyond the torque bound), ``max_element_error`` per element name and
    ``max_torque_error``.
    """
    q, v, a = simp.domain.sample(n, seed)
    model = simp.model
    vals = symbolic.symbol_values(model.var, model.theta_offset, q, v)
    viol = 0
    ratio = 0.0
    max_err: dict[str, float] = {}
    full_e: dict[str, Array] = {}
    simp_e: dict[str, Array] = {}
    for name, t in model.elements():
        tv = symbolic.term_values(t, vals)
        keep = set(simp.elements[name].kept)
        mask = np.array([m in keep for m in t], dtype=bool)
        full_e[name] = tv.sum(axis=0) if tv.size else np.zeros(n)
        simp_e[name] = tv[mask].sum(axis=0) if tv.size else np.zeros(n)
        err = np.abs(full_e[name] - simp_e[name])
        allow = 1e-12 * (np.abs(tv).sum(axis=0) if tv.size else np.zeros(n))
        eb = simp.elements[name].error_bound
        viol += int(np.sum(err > eb + allow))
        max_err[name] = float(err.max())
        if eb > 0:
            ratio = max(ratio, float(err.max() / eb))
    tau_f, tau_s = np.zeros((NDOF, n)), np.zeros((NDOF, n))
    for name in full_e:
        for row, j in _row_of(name):
            w = 1.0 if j < 0 else a[j]
            tau_f[row] += full_e[name] * w
            tau_s[row] += simp_e[name] * w
    terr = np.abs(tau_f - tau_s).max(axis=1)
    eb_t = simp.torque_error_bound
    t_viol = int(np.sum(terr > eb_t * (1 + 1e-9) + 1e-9))
    # Joints whose bound is below the absolute allowance hold rounding only (a6: ~1e-14 N m).
    big = eb_t > 1e-9
    t_ratio = float(np.max(np.where(big, terr / np.where(big, eb_t, 1.0), 0.0)))
    return {'element_ratio': ratio, 'torque_ratio': t_ratio, 'violations': viol + t_viol,
            'max_element_error': max_err, 'max_torque_error': [float(x) for x in terr],
            'n': n}


def indexes(tau_full: Array, tau_simp: Array) -> dict[str, list[float]]:
    """Evaluation indexes per joint (thesis §3.5.1); arrays of shape (6, N) [N·m]."""
    e = tau_simp - tau_full
    mx = np.abs(tau_full).max(axis=1)
    rms_f = np.sqrt(np.mean(tau_full ** 2, axis=1))
    emax = np.abs(e).max(axis=1)
    erms = np.sqrt(np.mean(e ** 2, axis=1))
    return {'max_abs': emax.tolist(), 'rms_abs': erms.tolist(),
            'max_rel': (emax / np.where(mx > 0, mx, 1.0)).tolist(),
            'rms_rel': (erms / np.where(rms_f > 0, rms_f, 1.0)).tolist()}


def mass_matrices(model: SymbolicModel, keep: Mapping[str, Sequence[Mono]] | None,
                  q: Array) -> Array:
    """Inertia matrices ``M(q)`` [kg·m²], shape (N, 6, 6), full or restricted to ``keep``."""
    vals = symbolic.symbol_values(model.var, model.theta_offset, q)
    out = np.zeros((q.shape[1], NDOF, NDOF))
    for name, t in model.elements():
        if name[0] != 'M':
            continue
        sel = t if keep is None else {m: t[m] for m in keep[name]}
        tv = symbolic.term_values(sel, vals)
        e = tv.sum(axis=0) if tv.size else 0.0
        i, j = int(name[1]) - 1, int(name[2]) - 1
        out[:, i, j] = e
        out[:, j, i] = e
    return out


def link_inertia_check(simp: Simplified, B: Array, *, n: int = 10000, seed: int = 2,
                       q_extra: Array | None = None) -> dict[str, Any]:
    """Positive definiteness of the simplified link-side inertia ``M_s(q) - diag(B)``.

    The flexible-joint plant integrates the link side with ``M(q) - diag(B)`` (``M`` holds the
    reflected rotor inertia ``B`` on its diagonal) and refuses a model for which it is not
    positive definite. The torque-level pass can drop inertia terms that are small in torque
    but not in that matrix. Checked on ``n`` samples of the domain's joint box and on the
    columns of ``q_extra`` (trajectory samples).

    A sufficient condition is also given: with ``E`` the matrix of the predicted element
    error bounds, ``|M_s - M| <= E`` elementwise, so ``||M_s - M||_2 <= ||E||_2`` and (Weyl)
    ``lambda_min(M_s - B) >= lambda_min(M - B) - ||E||_2`` at every sample.

    Parameters
    ----------
    simp : Simplified
        The simplified model.
    B : ndarray (6,)
        Reflected rotor inertia [kg·m²] (``description.reflected_inertia``).
    n : int
        Domain samples, in [1, 1e6].
    seed : int
        Seed of the samples.
    q_extra : ndarray (6, K) or None
        Further joint positions [rad] to check.

    Returns
    -------
    dict
        ``positive_definite`` (every sample), ``n_indefinite`` (samples with an eigenvalue
        <= 0), ``min_eig`` [kg·m²] and ``q_at_min`` [rad] of the simplified model,
        ``min_eig_full`` of the full model, ``perturbation_bound`` ``||E||_2`` and
        ``weyl_lower_bound`` ``min_eig_full - ||E||_2`` (> 0: definite on every sample by
        the bounds alone), ``dropped_inertia_elements`` (names of the ``M`` elements with no
        term left), ``n`` samples checked.

    Raises
    ------
    ValueError
        On ``n`` out of range or ``B`` / ``q_extra`` of the wrong shape.
    """
    if not 1 <= int(n) <= 1_000_000:
        raise ValueError(f'n = {n!r}; allowed: 1..1000000')
    Bv = np.asarray(B, dtype=np.float64)
    if Bv.shape != (NDOF,) or not np.all(np.isfinite(Bv)):
        raise ValueError(f'B = {np.asarray(B).tolist()}; allowed: 6 finite values [kg m^2]')
    q = simp.domain.sample(int(n), seed)[0]
    if q_extra is not None:
        qx = np.asarray(q_extra, dtype=np.float64)
        if qx.ndim != 2 or qx.shape[0] != NDOF:
            raise ValueError(f'q_extra shape {qx.shape}; allowed: (6, K)')
        q = np.concatenate([q, qx], axis=1)
    keep = simp.keep()
    eig_s = np.empty(q.shape[1])
    eig_f = np.empty(q.shape[1])
    for k0 in range(0, q.shape[1], 10000):
        qc = q[:, k0:k0 + 10000]
        Bd = np.diag(Bv)
        eig_s[k0:k0 + qc.shape[1]] = np.linalg.eigvalsh(mass_matrices(simp.model, keep, qc)
                                                        - Bd)[:, 0]
        eig_f[k0:k0 + qc.shape[1]] = np.linalg.eigvalsh(mass_matrices(simp.model, None, qc)
                                                        - Bd)[:, 0]
    E = np.zeros((NDOF, NDOF))
    for name, r in simp.elements.items():
        if name[0] == 'M':
            i, j = int(name[1]) - 1, int(name[2]) - 1
            E[i, j] = E[j, i] = r.error_bound
    pert = float(np.linalg.norm(E, 2))
    k = int(np.argmin(eig_s))
    return {'positive_definite': bool(np.all(eig_s > 0.0)),
            'n_indefinite': int(np.sum(eig_s <= 0.0)), 'min_eig': float(eig_s[k]),
            'q_at_min': [float(x) for x in q[:, k]], 'min_eig_full': float(eig_f.min()),
            'perturbation_bound': pert, 'weyl_lower_bound': float(eig_f.min()) - pert,
            'dropped_inertia_elements': [n_ for n_, r in simp.elements.items()
                                         if n_[0] == 'M' and r.n_before and not r.n_after],
            'n': int(q.shape[1])}


# ----------------------------------------------------------------------------------------------
# The three evaluation trajectories (thesis §3.5): what the scenario programs produce

SCENARIOS = ('identification', 'linear_weld', 'circular_weld')


@dataclass(frozen=True)
class Trajectory:
    """Sampled joint trajectory at the command cycle.

    Attributes
    ----------
    name : str
        Scenario name.
    t : ndarray (N,)
        Program time [s], multiples of the command cycle ``dt``.
    q, v, a : ndarray (6, N)
        Joint setpoint [rad], its velocity feedforward [rad/s] and acceleration [rad/s²].
    F_W : ndarray (3, N)
        Process force on the tool, in world [N] (zero off the weld).
    weld : ndarray (N,) of bool
        Samples with force control on (the weld motions).
    dt : float
        Command cycle [s].
    """

    name: str
    t: Array
    q: Array
    v: Array
    a: Array
    F_W: Array
    weld: NDArray[np.bool_]
    dt: float


def program_trajectory(robot: Any, program: Any, params: Any, q_start: Array, *,
                       name: str, axial_force: float = 7000.0, traverse: float = 0.15
                       ) -> Trajectory:
    """Sample a program as the trajectory generator runs it: one call per command cycle.

    The generator core (:func:`fsw_robot_sim.trajectory.trajectory_step`, no RSI correction)
    is stepped from ``q_start`` at ``t_k = k · dt``, ``dt`` = its command cycle (4 ms with
    IPO_FAST), until the program is done (the first held sample included). ``q = q_cmd``,
    ``v = v_cmd`` (the analytic velocity feedforward ``J⁻¹ V_WT`` or the joint profile rate)
    and ``a`` is the central difference of ``v``, ``a_k = (v_{k+1} - v_{k-1}) / (2 dt)``
    (``numpy.gradient``: second order inside, one-sided at both ends), which averages the
    profile's acceleration jumps over one cycle.

    Process force (assumed, thesis §3.5.5 torque analysis): while force control is on (the
    program's ``SET force_control`` events bracket the weld motions) the plate pushes the tool
    back along its axis with ``axial_force``, ``F = -axial_force · z_T`` (``z_T`` the programmed
    tool axis in world, pointing into the workpiece), and the material resists the travel with
    ``traverse · axial_force`` opposite to the programmed TCP travel (its displacement between
    neighbouring weld samples). No force during
    approach, plunge, dwell and retract (the plunge ramp-up is left out).

    Parameters
    ----------
    robot : RobotParams
        Robot description.
    program : Program
        Loaded program (:func:`fsw_robot_sim.program.load_program`).
    params : TrajectoryParams
        Generator parameters.
    q_start : ndarray (6,)
        Start configuration [rad].
    name : str
        Name of the trajectory.
    axial_force : float
        Axial force during the weld [N], in [0, 1e5].
    traverse : float
        Traverse force over axial force [1], in [0, 1].

    Raises
    ------
    ValueError
        On ``axial_force`` or ``traverse`` out of range; the program check's errors (naming
        the segment) when the program cannot run from ``q_start``.
    """
    from fsw_robot_sim import trajectory as tg
    if not 0.0 <= axial_force <= 1e5:
        raise ValueError(f'axial_force = {axial_force!r}; allowed: [0, 1e5] N')
    if not 0.0 <= traverse <= 1.0:
        raise ValueError(f'traverse = {traverse!r}; allowed: [0, 1]')
    q0 = np.asarray(q_start, dtype=np.float64)
    planned = tg.check_program(robot, program, params, q0)
    state = tg.trajectory_init(robot, params, planned, q0)
    cyc_ns = int(round(tg.command_period(params) * 1e9))
    qs: list[Array] = []
    vs: list[Array] = []
    ps: list[Array] = []
    zs: list[Array] = []
    weld: list[bool] = []
    force_on = False
    k = 0
    while True:
        out, state = tg.trajectory_step(robot, params, state, t=k * cyc_ns * 1e-9,
                                        correction_T=None, q_motor=None)
        assert out.q_cmd is not None and out.v_cmd is not None and out.p_WT_prog is not None
        assert out.quat_WT_prog is not None
        if out.force_control is not None:
            force_on = out.force_control
        qs.append(out.q_cmd)
        vs.append(out.v_cmd)
        ps.append(out.p_WT_prog)
        zs.append(frames.rot_from_quat(out.quat_WT_prog)[:, 2])
        weld.append(force_on)
        k += 1
        if out.done:
            break
    dt = cyc_ns * 1e-9
    t = np.arange(k, dtype=np.float64) * dt
    q, v = np.array(qs).T, np.array(vs).T
    a = np.asarray(np.gradient(v, dt, axis=1), dtype=np.float64)
    on = np.array(weld, dtype=bool)
    p = np.array(ps).T
    # Travel direction: TCP displacement to the neighbouring weld samples only (one-sided at
    # the ends of a weld, so the plunge and retract motions do not leak in).
    d = np.diff(p, axis=1)
    both = on[1:] & on[:-1]
    u = np.zeros_like(p)
    u[:, 1:] += np.where(both, d, 0.0)
    u[:, :-1] += np.where(both, d, 0.0)
    nu = np.linalg.norm(u, axis=0)
    u = np.where(nu > 1e-12, u / np.where(nu > 1e-12, nu, 1.0), 0.0)
    F_W = np.where(on, -axial_force * np.array(zs).T - traverse * axial_force * u, 0.0)
    return Trajectory(name, t, q, v, a, np.asarray(F_W, dtype=np.float64), on, dt)


def scenario_trajectory(robot: Any, name: str, *, axial_force: float = 7000.0,
                        traverse: float = 0.15) -> Trajectory:
    """The trajectory of scenario ``name`` (``config/scenarios/<name>.yaml``).

    Its program, its resolved ``trajectory_generator`` parameters and its start posture
    (``robot_plant.initial_q``) as a scenario run uses them; see :func:`program_trajectory`.
    The result is deterministic and cached per process (its arrays are read-only).
    """
    return _scenario_trajectory(robot, str(name), float(axial_force), float(traverse))


@lru_cache(maxsize=8)
def _scenario_trajectory(robot: Any, name: str, axial_force: float, traverse: float
                         ) -> Trajectory:
    from fsw_robot_sim.program import load_program
    from fsw_robot_sim.trajectory import TrajectoryNodeParams, TrajectoryParams
    from launch_scripts.common.paramspec import build_many
    from launch_scripts.graph.scenario import load_scenario
    sc = load_scenario(name)
    tp, _ = build_many((TrajectoryParams, TrajectoryNodeParams),
                       sc.params['trajectory_generator'], where=f'scenario {name}')
    q0 = np.asarray(sc.params['robot_plant']['initial_q'], dtype=np.float64)
    tr = program_trajectory(robot, load_program(sc.program), tp, q0, name=sc.name,
                            axial_force=axial_force, traverse=traverse)
    for x in (tr.t, tr.q, tr.v, tr.a, tr.F_W, tr.weld):
        x.flags.writeable = False
    return tr


def scenario_trajectories(robot: Any, names: Sequence[str] = SCENARIOS) -> list[Trajectory]:
    """:func:`scenario_trajectory` of each name (default: the thesis' three case studies)."""
    return [scenario_trajectory(robot, n) for n in names]

# ----------------------------------------------------------------------------------------------
# Torque analysis (thesis §3.5.5), timing, report and CLI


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


def _pd_sentence(dname: str, pd: Mapping[str, Any]) -> str:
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
           k_ts: Sequence[float] = (0.005, 0.01, 0.02, 0.05, 0.1),
           k_ps: Sequence[float] = (0.01, 0.02, 0.05, 0.1, 0.2),
           n_check: int = 10000, trajectories: Sequence[Trajectory] | None = None
           ) -> dict[str, Any]:
    """Simplify over ``domain_name``, evaluate on the three trajectories, write the report.

    ``trajectories`` defaults to :func:`scenario_trajectories` (identification, linear_weld,
    circular_weld as the scenario programs run them). Writes ``simplified.json`` (loadable by
    :func:`simplified_dynamics`), ``report.json``, ``report.md`` and ``torque_analysis.png``
    into ``out``; returns the report dictionary. ``report['domains'][d]['link_inertia']`` says
    whether the model of domain ``d`` keeps ``M - diag(B)`` positive definite.
    """
    from fsw_robot_sim.description import reflected_inertia
    trs = list(scenario_trajectories(robot) if trajectories is None else trajectories)
    trajs = {tr.name: tr for tr in trs}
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
        'trajectory_source': 'scenario programs (config/scenarios/<name>.yaml) stepped through '
        'fsw_robot_sim.trajectory from robot_plant.initial_q at the command cycle; q = q_cmd, '
        'qd = v_cmd, qdd = central difference of v_cmd',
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
               f'{chk["violations"]}.', '', _pd_sentence(dname, pd), '',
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


def config_file() -> Path:
    """``config/simplification.yaml``: source tree first, then the install."""
    return paramspec_config_file('simplification.yaml')


def _floats(text: str) -> tuple[float, ...]:
    try:
        vals = tuple(float(x) for x in text.split(',') if x.strip())
    except ValueError:
        vals = ()
    if not vals or not all(0.0 <= v <= 1.0 for v in vals):
        raise argparse.ArgumentTypeError(f'{text!r}; allowed: comma-separated numbers in '
                                         '[0, 1]')
    return vals


def simplify_main(argv: Sequence[str] | None = None) -> int:
    """``fsw-cell simplify [--domain workspace|TRAJECTORY] [--kt X] [--kp Y] [--out DIR]``.

    Prints a JSON summary; when the chosen model's link-side inertia is not positive definite
    it says so in the summary (``link_inertia_positive_definite: false``) and on stderr.
    """
    from datetime import datetime, timezone
    import sys

    from fsw_robot_sim.description import load_robot_params
    from launch_scripts.common.paramspec import build, load_params_file
    ap = argparse.ArgumentParser(prog='fsw-cell simplify', description=simplify_main.__doc__)
    ap.add_argument('--domain', default='workspace', choices=['workspace', *SCENARIOS])
    ap.add_argument('--kt', type=float, default=None, help='term threshold k_t')
    ap.add_argument('--kp', type=float, default=None, help='precision k_p')
    ap.add_argument('--n-sub', type=int, default=None, help='sub-intervals per joint')
    ap.add_argument('--no-further', action='store_true', help='skip the torque-level pass')
    ap.add_argument('--out', type=Path, default=None, help='output directory')
    ap.add_argument('--kt-grid', type=_floats, default=(0.005, 0.01, 0.02, 0.05, 0.1),
                    help='k_t values of the App. B tables (comma separated)')
    ap.add_argument('--kp-grid', type=_floats, default=(0.01, 0.02, 0.05, 0.1, 0.2),
                    help='k_p values of the App. B tables (comma separated)')
    ap.add_argument('--n-check', type=int, default=10000,
                    help='domain samples of the bound and definiteness checks')
    args = ap.parse_args(argv)
    values = load_params_file(config_file(), 'simplify')
    for key, val in (('k_t', args.kt), ('k_p', args.kp), ('n_sub', args.n_sub)):
        if val is not None:
            values[key] = val
    if args.no_further:
        values['further'] = False
    params = build(SimplifyParams, values, where='fsw-cell simplify')
    out = args.out or Path('bags/runs') / (
        datetime.now(timezone.utc).strftime('%Y%m%dT%H%M%SZ') + '_simplify')
    if not 1 <= args.n_check <= 1_000_000:
        ap.error(f'--n-check = {args.n_check}; allowed: 1..1000000')
    rep = report(load_robot_params(), params, args.domain, out, k_ts=args.kt_grid,
                 k_ps=args.kp_grid, n_check=args.n_check)
    d = rep['domains'][args.domain]
    pd = d['link_inertia']
    print(json.dumps({'out': str(out), 'domain': args.domain, **d['totals'],
                      'time_ratio': d['time_ratio'], 'check': d['check'],
                      'link_inertia_positive_definite': pd['positive_definite'],
                      'link_inertia_min_eig': pd['min_eig']}))
    if not pd['positive_definite']:
        print(f'fsw-cell simplify: {_pd_sentence(args.domain, pd)}'.replace('**', ''),
              file=sys.stderr)
    return 0
