"""The simplification algorithm (thesis §3.4.1, §3.4.5, App. B) and the simplified-model file.

With the term bounds ``b_i`` and element bounds ``B_e`` of :mod:`.bounds` over a domain ``D``:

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
``E_tau_i = sum_j E_Mij A_j + E_hi + E_Gi``; :func:`fsw_robot_sim.simplify.model.check_bounds`
verifies both on samples.

:func:`save` writes the result as a JSON file (format :data:`FORMAT`) that
:func:`fsw_robot_sim.simplify.model.simplified_dynamics` loads.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fsw_robot_sim import symbolic
from fsw_robot_sim.interval import Interval
from fsw_robot_sim.simplify.bounds import Domain, interval_sum, term_intervals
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


def torque_rows(name: str) -> list[tuple[int, int]]:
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
    B = {n: float(interval_sum(iv[n]).mag()) for n in names}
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
        s = interval_sum(iv[n])
        for row, acc_j in torque_rows(n):
            x = s if acc_j < 0 else s * Interval.of(domain.a_lo[acc_j], domain.a_hi[acc_j])
            T_lo[row] += float(x.lo)
            T_hi[row] += float(x.hi)
    T = np.maximum(np.abs(T_lo), np.abs(T_hi)) * (1.0 + 1e-12)

    def tau_err() -> Array:
        out = np.zeros(NDOF)
        for n in names:
            e = float(b[n][dropped[n]].sum())
            for row, acc_j in torque_rows(n):
                out[row] += e * (1.0 if acc_j < 0 else A[acc_j])
        return out
    if params.further:
        Et = tau_err()
        cand = []
        for n in names:
            for k in np.nonzero(~dropped[n])[0]:
                costs = [(row, float(b[n][k]) * (1.0 if j < 0 else A[j]))
                         for row, j in torque_rows(n)]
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


def save(simp: Simplified, path: str | Path) -> Path:
    """Write the simplified model as JSON (kept terms, bounds, the full model it came from)."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(json.dumps(simp.to_json()) + '\n')
    return p


def config_file() -> Path:
    """``config/simplification.yaml``: source tree first, then the install."""
    return paramspec_config_file('simplification.yaml')
