"""Interval bounds of the symbolic terms over a domain of joint states (thesis §3.2, §3.4).

Every element ``e`` of ``M``, ``h = C(q, qd) qd`` and ``G`` is a sum of terms ``t_i``
(:mod:`fsw_robot_sim.symbolic`). Over a domain ``D`` (:class:`Domain`: a box of joint
positions, velocities and accelerations — the whole workspace, joint limits × velocity limits ×
acceleration limits, or the box swept by a trajectory):

* ``b_i = max_{x in D} |t_i(x)|`` is bounded from above by interval analysis
  (:func:`term_intervals`): the term factors into independent groups (the trig symbols of each
  group of joints linked by compound angles — here ``{q2, q3}`` through ``S23``/``C23``,
  :func:`joint_groups` — and each velocity); each group's factor is enclosed on ``n_sub``
  equal sub-intervals per joint (``n_sub**2`` sub-boxes for ``{q2, q3}``) and the hull taken;
  the product of the group enclosures is then exact because the groups share no variable.
  Subdivision is the overestimation-reduction strategy (thesis §3.2.2); it only matters inside
  a group.
* ``B_e = mag(sum_i [t_i])``, the magnitude of the natural interval extension of the element
  (:func:`interval_sum`; an upper bound of ``max_D |e|``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np
from numpy.typing import NDArray

from fsw_robot_sim import symbolic
from fsw_robot_sim.interval import icos, Interval, ipow, isin, subdivide
from fsw_robot_sim.symbolic import Mono, NDOF, SymbolicModel

Array = NDArray[np.float64]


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


def interval_sum(x: Interval) -> Interval:
    """Enclosure of the sum of the intervals ``x`` (outward rounded), a scalar interval."""
    n = max(x.lo.size, 1)
    # Outward rounding of a float sum: n ulps of the sum of magnitudes covers the error.
    slack = n * np.finfo(np.float64).eps * float(np.sum(np.abs(x.lo)) + np.sum(np.abs(x.hi)))
    return Interval(np.asarray(np.sum(x.lo) - slack), np.asarray(np.sum(x.hi) + slack))
