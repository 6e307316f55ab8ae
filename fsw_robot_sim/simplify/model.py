"""The simplified model: compiled dynamics, the model file, checks and evaluation indexes.

:class:`Dynamics` compiles term dictionaries (full, or the terms a simplification kept) into
``M(q)``, ``h(q, v)``, ``G(q)``; :func:`simplified_dynamics` loads a file written by
:func:`fsw_robot_sim.simplify.algorithm.save` (``robot_plant`` with ``model: simplified``).
:func:`check_bounds` verifies the predicted error bounds on samples of the domain.

Evaluation indexes (thesis §3.5.1, :func:`indexes`), per joint along a trajectory, error
``e = tau_s - tau``: ``max|e|``, ``rms(e)``, and relative ``max|e| / max|tau|``,
``rms(e) / rms(tau)``.

Positive definiteness (:func:`link_inertia_check`): the flexible-joint plant needs the
link-side inertia ``M - diag(B)`` positive definite. The torque-level pass weighs an inertia
term by the acceleration bound of its column, so on a domain where a joint does not accelerate
(a4 on the weld paths) whole inertia elements go and ``M_s - diag(B)`` becomes indefinite.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from fsw_robot_sim import symbolic
from fsw_robot_sim.simplify.algorithm import FORMAT, Simplified, torque_rows
from fsw_robot_sim.simplify.bounds import Domain
from fsw_robot_sim.symbolic import Mono, NDOF, SymbolicModel

Array = NDArray[np.float64]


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
        for row, j in torque_rows(name):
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
