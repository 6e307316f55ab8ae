"""Robust force-controller design from specifications (thesis §5.5, App. C).

Structure: a discrete **RST controller** computed in one stage by pole placement (Landau's
formulation, the single-stage computation of App. C)::

    S(q⁻¹) u(t) = T(q⁻¹) y*(t + d + 1) − R(q⁻¹) y(t)

with ``u`` the correction [m] and ``y`` the measured axial force [N], and

- fixed parts ``S = H_S S'`` with ``H_S = (1 − q⁻¹)²`` (double integrator: zero steady-state error
  to a step *and* to a ramp disturbance) and ``R = H_R R'`` with ``H_R = 1 + q⁻¹`` (the loop is
  opened at the Nyquist frequency: noise attenuation);
- closed-loop poles ``P = P_D · A · (1 − α q⁻¹)^k``: a dominant pair (``ω_reg``, ``ζ_reg``)
  computed from the disturbance-rejection settling time, the plant's own (well damped) poles
  kept, and ``k`` auxiliary real poles ``α`` (robustness; Landau's rule);
- ``A·S + q^-d B·R = P`` (Bezout) solved by the Sylvester matrix;
- tracking independent of regulation: ``T = P / B(1)`` and the reference model
  ``y* = B_m/A_m r`` (second order from the settling time and overshoot of a reference step).

The design is verified on the nominal model (every specification), at every corner of the
uncertainty box (gain and phase margins, modulus margin, closed-loop stability) and in a
seeded Monte Carlo over the box.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field
import functools
import json
import math
from pathlib import Path
from typing import Any, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import signal

from fsw_force_controller.loop_model import (
    corners, delay_cycles, DiscretePlant, discretize, draws, LinearLoopSim, LoopParams, nominal,
    Plant, polyval_q)
from launch_scripts.common.paramspec import build, config_file, load_params_file, param, specs

Array = NDArray[np.float64]


@dataclass(frozen=True)
class DesignSpec:
    """Performance and robustness specifications of the force loop (config: force_controller)."""

    rsi_period: float = param(0.004, unit='s', lo=0.001, hi=0.05, desc='controller (RSI) period',
                              source='[thesis §5.6: IPO_FAST 4 ms; 12 ms standard]')
    settling_time: float = param(0.6, unit='s', lo=0.05, hi=20.0, desc='2 % settling time of a '
                                 'reference step', source='[est: 0.5-1.5 s realistic for FSW]')
    overshoot: float = param(0.05, unit='1', lo=0.0, hi=1.0, desc='max overshoot of a reference '
                             'step', source='[est: no plunge-through on a 7 kN step]')
    disturbance_settling_time: float = param(1.5, unit='s', lo=0.05, hi=20.0, desc='time for the '
                                             'force error after a surface step to stay within 5 % '
                                             'of its uncontrolled value',
                                             source='[est: 1 mm step gone within 12.5 mm of '
                                             'travel at 500 mm/min]')
    regulation_poles: str = param('fastest_robust', unit='', choices=('spec', 'fastest_robust'),
                                  desc='dominant regulation pair: just meet '
                                  'disturbance_settling_time, or the fastest pair that keeps '
                                  'every margin at every corner of the box and the noise '
                                  'specification', source='[est: robust performance: the '
                                  'fastest regulation the uncertainty box allows]')
    regulation_damping: float = param(0.9, unit='1', lo=0.3, hi=2.0, desc='damping of the '
                                      'dominant regulation poles', source='[est: little '
                                      'overshoot of the disturbance response]')
    aux_pole: float = param(0.5, unit='1', lo=0.0, hi=0.95, desc='auxiliary real closed-loop '
                            'pole (z-plane)', source='[lit: Landau 2006, 0.05-0.5 for '
                            'robustness]')
    ramp_test_rate: float = param(1.667e-4, unit='m/s', lo=1.0e-6, hi=1.0e-2, desc='surface ramp '
                                  'of the ramp-disturbance test',
                                  source='[est: 2 mm over 100 mm at 500 mm/min]')
    ramp_error_tol: float = param(0.005, unit='1', lo=0.0, hi=1.0, desc='allowed steady error '
                                  'to the ramp, relative to k_s * rate * 1 s',
                                  source='[est: numerically zero]')
    noise_frequency: float = param(20.0, unit='Hz', lo=0.1, hi=500.0, desc='frequency above which '
                                   'sensor noise must be attenuated', source='[est: spindle '
                                   'rotation 1500 rpm = 25 Hz]')
    noise_gain_max_db: float = param(-6.0, unit='dB', lo=-80.0, hi=40.0, desc='max of |U/N| * k_s '
                                     'above noise_frequency (noise -> correction)',
                                     source='[est: noise enters the correction attenuated x2]')
    gain_margin_min_db: float = param(6.0, unit='dB', lo=0.0, hi=40.0, desc='gain margin at '
                                      'every corner', source='[thesis §5.5; issue 6]')
    phase_margin_min_deg: float = param(45.0, unit='deg', lo=0.0, hi=90.0, desc='phase margin at'
                                        ' every corner', source='[thesis §5.5; issue 6]')
    modulus_margin_min: float = param(0.5, unit='1', lo=0.0, hi=1.0, desc='modulus margin min '
                                      '|1 + L| at every corner', source='[lit: Landau 2006]')
    monte_carlo_draws: int = param(200, unit='1', lo=0, hi=100000, desc='Monte Carlo draws over '
                                   'the uncertainty box', source='[est: issue 6 asks >= 200]')
    monte_carlo_seed: int = param(6, unit='1', lo=0, hi=2**31 - 1, desc='Monte Carlo seed',
                                  source='[est: reproducible]')


# ----------------------------------------------------------------------------- polynomials

def polymul_q(*ps: ArrayLike) -> Array:
    """Product of polynomials in q⁻¹ (coefficients lag 0 first)."""
    out = np.array([1.0])
    for p in ps:
        out = np.convolve(out, np.asarray(p, dtype=np.float64))
    return out


def solve_bezout(A: Array, B: Array, P: Array) -> tuple[Array, Array]:
    """Solve ``A S + B R = P`` for the minimal-degree ``S`` (deg nB − 1), ``R`` (deg nA − 1).

    ``B`` may start with zeros (dead time). Raises ``ValueError`` if ``P`` has too high a
    degree or ``A`` and ``B`` share a root (singular Sylvester matrix).
    """
    nA, nB = len(A) - 1, len(B) - 1
    n = nA + nB
    if len(P) - 1 > n - 1:
        raise ValueError(f'P has degree {len(P) - 1}; at most {n - 1} for deg A = {nA}, '
                         f'deg B = {nB}')
    M = np.zeros((n, n))
    for j in range(nB):
        M[j:j + nA + 1, j] = A
    for j in range(nA):
        M[j:j + nB + 1, nB + j] = B
    rhs = np.zeros(n)
    rhs[:len(P)] = P
    if np.linalg.cond(M) > 1e14:
        raise ValueError('A and q^-d B have a common factor: the Bezout equation has no solution')
    x = np.linalg.solve(M, rhs)
    return x[:nB], x[nB:]


def second_order_poles(w: float, zeta: float, Ts: float) -> Array:
    """Denominator in q⁻¹ of a sampled continuous 2nd-order pair (ω [rad/s], ζ)."""
    s = np.roots([1.0, 2.0 * zeta * w, w * w])
    z = np.exp(s * Ts)
    return np.real(np.poly(z)).astype(np.float64)


def overshoot_damping(overshoot: float) -> float:
    """Damping ratio of a 2nd-order step response with the given overshoot (0 → 1)."""
    if overshoot <= 0.0:
        return 1.0
    lg = math.log(overshoot)
    return float(-lg / math.sqrt(math.pi ** 2 + lg * lg))


# ----------------------------------------------------------------------------- margins

@dataclass(frozen=True)
class Margins:
    """Stability margins of one open loop L(e^{jω})."""

    gain_margin_db: float
    phase_margin_deg: float
    modulus_margin: float
    crossover_hz: float
    stable: bool
    max_pole: float

    def to_dict(self) -> dict[str, Any]:
        return {k: (v if not isinstance(v, float) or math.isfinite(v) else str(v))
                for k, v in self.__dict__.items()}


def freq_grid(Ts: float, n: int = 3000) -> Array:
    """Log-spaced frequencies [rad/s] from 0.01 rad/s to just below Nyquist."""
    return np.asarray(np.logspace(-2, math.log10(math.pi / Ts * 0.9999), n), dtype=np.float64)


def margins_of(L: NDArray[np.complex128], w: Array, char_poly: Array) -> Margins:
    """Margins of the open-loop frequency response ``L`` on grid ``w``, stability from roots."""
    mag = np.abs(L)
    ph = np.unwrap(np.angle(L))
    # Phase crossings of -180 deg + k 360 deg where the loop gain is below one.
    k = np.floor((ph + math.pi) / (2 * math.pi))
    ic = np.nonzero(k[:-1] != k[1:])[0]
    mc = 0.5 * (mag[ic] + mag[ic + 1])
    mc = mc[mc < 1.0]
    gm = float(-20.0 * np.log10(np.max(np.maximum(mc, 1e-300)))) if len(mc) else math.inf
    # Gain crossings: interpolate the phase, take the smallest margin.
    ig = np.nonzero(((mag[:-1] - 1.0) * (mag[1:] - 1.0) <= 0.0) & (mag[:-1] != mag[1:]))[0]
    pm, wc = math.inf, 0.0
    if len(ig):
        f = (1.0 - mag[ig]) / (mag[ig + 1] - mag[ig])
        phc = ph[ig] + f * (ph[ig + 1] - ph[ig])
        marg = np.degrees(np.mod(phc + math.pi, 2 * math.pi))
        marg = np.where(marg <= 180.0, marg, marg - 360.0)
        j = int(np.argmin(marg))
        pm = float(marg[j])
        wc = float(w[ig[j]] + f[j] * (w[ig[j] + 1] - w[ig[j]]))
    poles = np.roots(char_poly) if len(char_poly) > 1 else np.array([0.0])
    max_pole = float(np.max(np.abs(poles)))
    return Margins(gain_margin_db=gm, phase_margin_deg=pm,
                   modulus_margin=float(np.min(np.abs(1.0 + L))),
                   crossover_hz=wc / (2 * math.pi), stable=max_pole < 1.0, max_pole=max_pole)


# ----------------------------------------------------------------------------- controller

@dataclass(frozen=True)
class RST:
    """A discrete two-degree-of-freedom controller ``S u = T y_m − R y`` at period ``Ts``.

    ``Am, Bm``: reference model ``y_m = Bm/Am r`` (``Bm`` without delay, ``y_m`` stands for
    ``y*(t + d + 1)``); ``Ao``: anti-windup observer polynomial (monic, stable, a factor of the
    closed-loop poles).
    """

    R: Array
    S: Array
    T: Array
    Am: Array
    Bm: Array
    Ao: Array
    Ts: float

    def to_dict(self) -> dict[str, Any]:
        return {k: (v.tolist() if isinstance(v, np.ndarray) else v)
                for k, v in self.__dict__.items()}

    @staticmethod
    def from_dict(d: dict[str, Any]) -> 'RST':
        def a(k: str) -> Array:
            return np.asarray(d[k], dtype=np.float64)
        return RST(R=a('R'), S=a('S'), T=a('T'), Am=a('Am'), Bm=a('Bm'), Ao=a('Ao'),
                   Ts=float(d['Ts']))


def open_loop(ctrl: RST, plant: DiscretePlant, w: Array) -> NDArray[np.complex128]:
    """``L = q^-d B R / (A S)`` on ``w`` [rad/s]."""
    z1 = np.exp(-1j * w * plant.Ts)
    return np.asarray(polyval_q(plant.Bd, z1) * polyval_q(ctrl.R, z1)
                      / (polyval_q(plant.A, z1) * polyval_q(ctrl.S, z1)))


def char_poly(ctrl: RST, plant: DiscretePlant) -> Array:
    """Closed-loop characteristic polynomial ``A S + q^-d B R``."""
    a = np.convolve(plant.A, ctrl.S)
    b = np.convolve(plant.Bd, ctrl.R)
    n = max(len(a), len(b))
    return np.asarray(np.pad(a, (0, n - len(a))) + np.pad(b, (0, n - len(b))), dtype=np.float64)


def plant_margins(ctrl: RST, plant: DiscretePlant) -> Margins:
    """Margins of ``ctrl`` on ``plant``."""
    w = freq_grid(plant.Ts)
    return margins_of(open_loop(ctrl, plant, w), w, char_poly(ctrl, plant))


def spec_regulation_frequency(spec: DesignSpec) -> float:
    """``ω_reg`` [rad/s] of the dominant regulation pair that just meets the disturbance
    settling time: the 5 % settling time of the disturbance response of a double-integrator
    loop with this pair dominant is ~ 4 / (ζ ω); 4.5 keeps a margin."""
    return 4.5 / (spec.regulation_damping * spec.disturbance_settling_time)


def robust_violations(spec: DesignSpec, loop: LoopParams, w_reg: float, *,
                      corner_plants: Sequence[tuple[str, DiscretePlant]] | None = None
                      ) -> list[str]:
    """What the RST designed with regulation frequency ``w_reg`` misses: the margins at each
    corner of the box (:func:`corner_fails`) and the noise specification on the nominal model.
    Empty when it meets all of them. ``corner_plants``: the corners already discretised at
    ``spec.rsi_period`` with their labels (saves the discretisation in a search)."""
    nom = nominal(loop)
    rst, _ = rst_design(spec, nom, w_reg=w_reg)
    if corner_plants is None:
        corner_plants = discretized_corners(loop, spec.rsi_period)
    out = []
    for label, dp in corner_plants:
        why = corner_fails(plant_margins(rst, dp), spec)
        if why:
            out.append(f'{label}: ' + '; '.join(why))
    noise = noise_gain_db(rst, nom, spec.noise_frequency)
    if not noise <= spec.noise_gain_max_db:
        out.append(f'nominal noise gain {noise:.1f} dB > {spec.noise_gain_max_db} dB')
    return out


def discretized_corners(loop: LoopParams, Ts: float) -> list[tuple[str, DiscretePlant]]:
    """The corners of ``loop``'s box, labelled and discretised at ``Ts``."""
    return [(c.label(), discretize(c, Ts)) for c in corners(loop)]


def regulation_frequency(spec: DesignSpec, loop: LoopParams, *, rel_tol: float = 0.005
                         ) -> tuple[float, dict[str, Any]]:
    """Regulation frequency ``ω_reg`` [rad/s] of the dominant pair (``spec.regulation_poles``).

    ``'spec'``: :func:`spec_regulation_frequency`. ``'fastest_robust'``: the largest
    ``ω_reg >= spec_regulation_frequency(spec)`` for which :func:`robust_violations` is empty,
    by bracketing (doubling) and bisection to ``rel_tol``; the value returned is always one that
    was verified, the lower end of the final bracket. If even the spec's frequency violates a
    requirement it is returned unchanged (the design then reports its failing corners).

    Returns
    -------
    w_reg : float
    info : dict
        ``w_reg_spec``, and for ``'fastest_robust'`` the violations just above ``w_reg`` (what
        limits the design) and the number of trial designs.
    """
    w_lo = spec_regulation_frequency(spec)
    info: dict[str, Any] = {'w_reg_spec': w_lo}
    if spec.regulation_poles == 'spec':
        return w_lo, info
    cps = discretized_corners(loop, spec.rsi_period)

    def violations(w: float) -> list[str]:
        try:
            return robust_violations(spec, loop, w, corner_plants=cps)
        except ValueError as exc:   # no Bezout solution at this w: not a usable design
            return [f'w_reg = {w:.4g} rad/s: {exc}']

    trials = 1
    limit = violations(w_lo)
    if limit:
        info.update(trials=trials, limited_by=limit)
        return w_lo, info
    # Bracket: the regulation pair cannot usefully go beyond a tenth of the Nyquist frequency.
    w_cap = 0.1 * math.pi / spec.rsi_period
    if w_lo >= w_cap:
        info.update(trials=trials, limited_by=[f'w_reg cap 0.1 Nyquist = {w_cap:.4g} rad/s'])
        return w_lo, info
    w_hi = w_lo
    while True:
        w_try = min(2.0 * w_hi, w_cap)
        trials += 1
        why = violations(w_try)
        if why:
            w_hi, limit = w_try, why
            break
        w_lo = w_hi = w_try
        if w_try >= w_cap:
            info.update(trials=trials, limited_by=[f'w_reg cap 0.1 Nyquist = {w_cap:.4g} rad/s'])
            return w_lo, info
    while w_hi - w_lo > rel_tol * w_lo:
        w_mid = 0.5 * (w_lo + w_hi)
        trials += 1
        why = violations(w_mid)
        if why:
            w_hi, limit = w_mid, why
        else:
            w_lo = w_mid
    info.update(trials=trials, limited_by=limit)
    return w_lo, info


def rst_design(spec: DesignSpec, plant: Plant, *, w_reg: float | None = None
               ) -> tuple[RST, dict[str, float]]:
    """Compute the RST controller for ``plant`` (the nominal point) from ``spec``, with the
    dominant regulation pair at ``w_reg`` [rad/s] (default: :func:`spec_regulation_frequency`;
    :func:`robust_rst` applies ``spec.regulation_poles``)."""
    Ts = spec.rsi_period
    dp = discretize(plant, Ts)
    HS = polymul_q([1.0, -1.0], [1.0, -1.0])
    HR = np.array([1.0, 1.0])
    A1 = polymul_q(dp.A, HS)
    B1 = polymul_q(dp.Bd, HR)
    n_p = len(A1) - 1 + len(B1) - 1 - 1
    zeta_r = spec.regulation_damping
    if w_reg is None:
        w_reg = spec_regulation_frequency(spec)
    PD = second_order_poles(w_reg, zeta_r, Ts)
    base = polymul_q(PD, dp.A)
    n_aux = n_p - (len(base) - 1)
    P = polymul_q(base, *([[1.0, -spec.aux_pole]] * max(n_aux, 0)))
    Sp, Rp = solve_bezout(A1, B1, P)
    S = polymul_q(HS, Sp)
    R = polymul_q(HR, Rp)
    # Reference model: overshoot margin x0.5, settling 2 % ~ 4 / (ζ ω0), 80 % of the spec.
    zeta_m = max(overshoot_damping(0.5 * spec.overshoot), 0.7)
    w0 = 4.0 / (zeta_m * 0.8 * spec.settling_time)
    Am = second_order_poles(w0, zeta_m, Ts)
    Bm = np.array([float(np.sum(Am))])
    T = P / float(np.sum(dp.B))
    Ao = polymul_q(*([[1.0, -spec.aux_pole]] * max(n_aux, 0)))
    info = {'w_reg': w_reg, 'zeta_reg': zeta_r, 'w_model': w0, 'zeta_model': zeta_m,
            'n_aux_poles': float(n_aux), 'delay_cycles': float(dp.d)}
    return RST(R=R, S=S, T=T, Am=Am, Bm=Bm, Ao=Ao, Ts=Ts), info


def robust_rst(spec: DesignSpec, loop: LoopParams) -> tuple[RST, dict[str, Any]]:
    """The RST of :func:`rst_design` on the nominal plant of ``loop`` with the regulation pair
    of :func:`regulation_frequency` (``spec.regulation_poles``). Deterministic: the node at
    start-up and ``fsw-cell design`` compute the same controller (the search, ~0.5 s, is done
    once per (spec, loop) in a process)."""
    rst, info = _robust_rst(spec, loop)
    return rst, dict(info)


@functools.lru_cache(maxsize=32)
def _robust_rst(spec: DesignSpec, loop: LoopParams) -> tuple[RST, dict[str, Any]]:
    w_reg, search = regulation_frequency(spec, loop)
    rst, info = rst_design(spec, nominal(loop), w_reg=w_reg)
    return rst, {**info, **search}


def pi_as_rst(kp: float, ki: float, Ts: float) -> RST:
    """A discrete PI ``u = (kp + ki Ts / (1 − q⁻¹)) (r − y)`` written as an RST controller."""
    R = np.array([kp + ki * Ts, -kp])
    return RST(R=R, S=np.array([1.0, -1.0]), T=R.copy(), Am=np.array([1.0]),
               Bm=np.array([1.0]), Ao=np.array([1.0]), Ts=Ts)


def ziegler_nichols_pi(plant: Plant, Ts: float) -> tuple[float, float, dict[str, float]]:
    """Naive PI by the Ziegler–Nichols ultimate-gain rule on the sampled ``plant``.

    ``Kp = 0.45 K_u``, ``Ti = P_u / 1.2`` where ``K_u``, ``P_u`` are the gain and period at
    which a proportional loop oscillates (thesis §5.2: the basic approach).
    """
    dp = discretize(plant, Ts)
    w = freq_grid(Ts, 20000)
    G = dp.freq(w)
    ph = np.unwrap(np.angle(G))
    i = int(np.argmax(ph <= -math.pi))
    Ku = 1.0 / float(np.abs(G[i]))
    Pu = 2.0 * math.pi / float(w[i])
    kp = 0.45 * Ku
    ki = kp / (Pu / 1.2)
    return kp, ki, {'Ku': Ku, 'Pu': Pu}


# ----------------------------------------------------------------------------- verification

@dataclass
class Response:
    """Sampled closed-loop signals of one linear simulation."""

    t: Array
    y: Array
    u: Array
    r: Array


def simulate_rst(ctrl: RST, plant: Plant, *, r: Array | None = None, w: Array | None = None,
                 noise: Array | None = None, extra_delay_cycles: int = 0) -> Response:
    """Simulate the unconstrained linear loop (deviations from the operating point).

    ``r`` reference [N], ``w`` surface disturbance [m], ``noise`` measurement noise [N], all
    sampled at ``ctrl.Ts`` with equal length.
    """
    n = len(next(a for a in (r, w, noise) if a is not None))
    r = np.zeros(n) if r is None else r
    w = np.zeros(n) if w is None else w
    noise = np.zeros(n) if noise is None else noise
    dp = discretize(plant, ctrl.Ts, extra_delay_cycles=extra_delay_cycles)
    sim = LinearLoopSim(dp, discretize(plant, ctrl.Ts, disturbance=True))
    ym = signal.lfilter(ctrl.Bm, ctrl.Am, r)
    uh = np.zeros(len(ctrl.S))
    yh = np.zeros(len(ctrl.R))
    mh = np.zeros(len(ctrl.T))
    ys, us = np.zeros(n), np.zeros(n)
    y = 0.0
    for k in range(n):
        yh = np.roll(yh, 1)
        yh[0] = y + noise[k]
        mh = np.roll(mh, 1)
        mh[0] = ym[k]
        uh = np.roll(uh, 1)
        uh[0] = 0.0
        u = (ctrl.T @ mh - ctrl.R @ yh - ctrl.S @ uh) / ctrl.S[0]
        uh[0] = u
        ys[k], us[k] = y, u
        y = sim.step(u, float(w[k]))
    return Response(t=ctrl.Ts * np.arange(n, dtype=np.float64), y=ys, u=us, r=r)


def settling_time(t: Array, y: Array, target: float, band: float) -> float:
    """Last time ``|y − target| > band`` (0 if never)."""
    out = np.nonzero(np.abs(y - target) > band)[0]
    return 0.0 if len(out) == 0 else float(t[min(out[-1] + 1, len(t) - 1)])


def closed_loop_tfs(ctrl: RST, plant: Plant, *, extra_delay_cycles: int = 0
                    ) -> dict[str, tuple[Array, Array]]:
    """Closed-loop transfers in q⁻¹ as ``(num, den)``.

    Keys: ``ry`` reference → force, ``wy`` surface → force, ``nu`` sensor noise → correction.
    """
    dp = discretize(plant, ctrl.Ts, extra_delay_cycles=extra_delay_cycles)
    dw = discretize(plant, ctrl.Ts, disturbance=True)
    P = char_poly(ctrl, dp)
    return {
        'ry': (polymul_q(ctrl.Bm, dp.Bd, ctrl.T), polymul_q(ctrl.Am, P)),
        'wy': (polymul_q(dw.B, dp.A, ctrl.S), polymul_q(dw.A, P)),
        'nu': (-polymul_q(dp.A, ctrl.R), P),
    }


def noise_gain_db(ctrl: RST, plant: Plant, noise_frequency: float, *,
                  tf: dict[str, tuple[Array, Array]] | None = None) -> float:
    """Largest ``|U/N| k_s`` [dB] (sensor noise → correction, relative to the series
    stiffness) at or above ``noise_frequency`` [Hz]."""
    tf = tf or closed_loop_tfs(ctrl, plant)
    wn = freq_grid(ctrl.Ts)
    z1 = np.exp(-1j * wn * ctrl.Ts)
    KS = polyval_q(tf['nu'][0], z1) / polyval_q(tf['nu'][1], z1)
    hi = wn >= 2 * math.pi * noise_frequency
    return 20.0 * math.log10(float(np.max(np.abs(KS[hi]))) * plant.k_series)


def step_metrics(ctrl: RST, plant: Plant, spec: DesignSpec, *,
                 extra_delay_cycles: int = 0) -> dict[str, float]:
    """Reference step, surface step, surface ramp and noise metrics of the unconstrained linear
    loop (an unstable loop gives ``inf`` everywhere)."""
    Ts = ctrl.Ts
    n = int(round(6.0 / Ts))
    tf = closed_loop_tfs(ctrl, plant, extra_delay_cycles=extra_delay_cycles)
    if np.max(np.abs(np.roots(tf['wy'][1]))) >= 1.0:
        return {k: math.inf for k in ('settling_time', 'overshoot', 'disturbance_peak',
                                      'disturbance_settling_time', 'disturbance_iae',
                                      'ramp_error_final', 'noise_gain_db', 'divergence')}
    t = Ts * np.arange(n, dtype=np.float64)
    dr, w0, ks = 1000.0, 1.0e-3, plant.k_series
    yr = signal.lfilter(*tf['ry'], np.full(n, dr))
    yd = signal.lfilter(*tf['wy'], np.full(n, w0))
    yramp = signal.lfilter(*tf['wy'], spec.ramp_test_rate * t)
    return {
        'settling_time': settling_time(t, yr, dr, 0.02 * dr),
        'overshoot': max(0.0, float(np.max(yr) - dr) / dr),
        'disturbance_peak': float(np.max(np.abs(yd))) / (ks * w0),
        'disturbance_settling_time': settling_time(t, yd, 0.0, 0.05 * ks * w0),
        'disturbance_iae': float(np.sum(np.abs(yd)) * Ts) / (ks * w0),
        'ramp_error_final': abs(float(yramp[-1])) / (ks * spec.ramp_test_rate),
        'noise_gain_db': noise_gain_db(ctrl, plant, spec.noise_frequency, tf=tf),
        'divergence': float(np.max(np.abs(yd[-int(1.0 / Ts):]))) / (ks * w0),
    }


def check_spec(metrics: dict[str, float], spec: DesignSpec) -> dict[str, bool]:
    """Which specifications ``metrics`` meets."""
    return {
        'settling_time': metrics['settling_time'] <= spec.settling_time,
        'overshoot': metrics['overshoot'] <= spec.overshoot,
        'disturbance_settling_time':
            metrics['disturbance_settling_time'] <= spec.disturbance_settling_time,
        'ramp_error_final': metrics['ramp_error_final'] <= spec.ramp_error_tol,
        'noise_gain_db': metrics['noise_gain_db'] <= spec.noise_gain_max_db,
    }


@dataclass
class DesignResult:
    """What :func:`design` computed and verified."""

    spec: DesignSpec
    loop: LoopParams
    rst: RST
    info: dict[str, Any]
    nominal_margins: Margins
    nominal_metrics: dict[str, float]
    spec_met: dict[str, bool]
    corner_labels: list[str]
    corner_margins: list[Margins]
    failing_corners: list[str]
    monte_carlo: dict[str, float]
    pi_gains: dict[str, float]
    notes: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        """Every specification met and no failing corner and no unstable Monte Carlo draw."""
        return (all(self.spec_met.values()) and not self.failing_corners
                and self.monte_carlo.get('unstable', 0) == 0)

    def to_dict(self) -> dict[str, Any]:
        return {
            'structure': "RST by pole placement, S=(1-q^-1)^2 S', R=(1+q^-1) R', "
                         'P = P_D A (1 - a q^-1)^k, T = P/B(1), reference model Bm/Am',
            'ok': self.ok,
            'rsi_period': self.spec.rsi_period,
            'rst': self.rst.to_dict(),
            'info': self.info,
            'nominal_margins': self.nominal_margins.to_dict(),
            'nominal_metrics': self.nominal_metrics,
            'spec_met': self.spec_met,
            'corners': [{'plant': lab, **m.to_dict()}
                        for lab, m in zip(self.corner_labels, self.corner_margins)],
            'failing_corners': self.failing_corners,
            'monte_carlo': self.monte_carlo,
            'pi_gains': self.pi_gains,
            'notes': self.notes,
        }

    def to_json(self) -> str:
        """JSON text of :meth:`to_dict`."""
        return json.dumps(self.to_dict(), indent=1)


def corner_fails(m: Margins, spec: DesignSpec) -> list[str]:
    """Margin requirements a corner misses (empty when it passes)."""
    out = []
    if not m.stable:
        out.append(f'unstable (max |pole| {m.max_pole:.4f})')
    if m.gain_margin_db < spec.gain_margin_min_db:
        out.append(f'gain margin {m.gain_margin_db:.2f} dB < {spec.gain_margin_min_db} dB')
    if m.phase_margin_deg < spec.phase_margin_min_deg:
        out.append(f'phase margin {m.phase_margin_deg:.1f} deg < {spec.phase_margin_min_deg} deg')
    if m.modulus_margin < spec.modulus_margin_min:
        out.append(f'modulus margin {m.modulus_margin:.3f} < {spec.modulus_margin_min}')
    return out


def design(spec: DesignSpec, loop: LoopParams) -> DesignResult:
    """Compute the RST controller from ``spec`` for the nominal ``loop`` and verify it.

    Returns
    -------
    DesignResult
        Controller, nominal metrics against the spec, margins at each of the 32 corners (failing
        ones listed), Monte Carlo statistics (``spec.monte_carlo_draws`` seeded draws) and the
        naive Ziegler–Nichols PI of the same plant for comparison.
    """
    nom = nominal(loop)
    rst, info = robust_rst(spec, loop)
    Ts = spec.rsi_period
    nom_m = plant_margins(rst, discretize(nom, Ts))
    metrics = step_metrics(rst, nom, spec)
    labels, cms, failing = [], [], []
    for c in corners(loop):
        m = plant_margins(rst, discretize(c, Ts))
        labels.append(c.label())
        cms.append(m)
        why = corner_fails(m, spec)
        if why:
            failing.append(f'{c.label()}: ' + '; '.join(why))
    gms, pms, mms, unstable, fail_mc = [], [], [], 0, 0
    for p in draws(loop, spec.monte_carlo_draws, spec.monte_carlo_seed):
        m = plant_margins(rst, discretize(p, Ts))
        unstable += 0 if m.stable else 1
        fail_mc += 1 if corner_fails(m, spec) else 0
        gms.append(m.gain_margin_db)
        pms.append(m.phase_margin_deg)
        mms.append(m.modulus_margin)
    mc: dict[str, float] = {'draws': spec.monte_carlo_draws, 'seed': spec.monte_carlo_seed,
                            'unstable': unstable, 'below_margin_spec': fail_mc}
    if gms:
        mc.update({'gain_margin_db_min': float(np.min(gms)),
                   'gain_margin_db_p5': float(np.percentile(gms, 5)),
                   'phase_margin_deg_min': float(np.min(pms)),
                   'phase_margin_deg_p5': float(np.percentile(pms, 5)),
                   'modulus_margin_min': float(np.min(mms))})
    kp, ki, zn = ziegler_nichols_pi(nom, Ts)
    return DesignResult(spec=spec, loop=loop, rst=rst, info=info, nominal_margins=nom_m,
                        nominal_metrics=metrics, spec_met=check_spec(metrics, spec),
                        corner_labels=labels, corner_margins=cms, failing_corners=failing,
                        monte_carlo=mc, pi_gains={'kp': kp, 'ki': ki, **zn})


def plot_design(result: DesignResult, out_dir: str | Path) -> list[Path]:
    """Write ``design_bode.png`` and ``design_step.png`` into ``out_dir`` (matplotlib Agg)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    Ts = result.rst.Ts
    w = freq_grid(Ts, 600)
    f = w / (2 * math.pi)
    fig, ax = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
    for i, c in enumerate(corners(result.loop)):
        L = open_loop(result.rst, discretize(c, Ts), w)
        kw: dict[str, Any] = {'color': '0.7', 'lw': 0.6, 'label': 'corners' if i == 0 else None}
        ax[0].semilogx(f, 20 * np.log10(np.abs(L)), **kw)
        ax[1].semilogx(f, np.degrees(np.unwrap(np.angle(L))), **kw)
    L = open_loop(result.rst, discretize(nominal(result.loop), Ts), w)
    ax[0].semilogx(f, 20 * np.log10(np.abs(L)), 'b', label='nominal')
    ax[1].semilogx(f, np.degrees(np.unwrap(np.angle(L))), 'b')
    ax[0].axhline(0.0, color='k', lw=0.5)
    ax[1].axhline(-180.0, color='k', lw=0.5)
    ax[0].set_ylabel('|L| [dB]')
    ax[1].set_ylabel('arg L [deg]')
    ax[1].set_xlabel('f [Hz]')
    ax[0].legend()
    ax[0].set_title(f'open loop, RST at {Ts * 1e3:.0f} ms')
    fig.tight_layout()
    p1 = out / 'design_bode.png'
    fig.savefig(p1, dpi=90)
    plt.close(fig)
    n = int(round(3.0 / Ts))
    fig, ax = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for i, c in enumerate([nominal(result.loop)] + corners(result.loop)):
        tf = closed_loop_tfs(result.rst, c)
        t = np.arange(n) * Ts
        kw = {'color': 'b', 'lw': 1.2} if i == 0 else {'color': '0.7', 'lw': 0.6}
        ax[0].plot(t, signal.lfilter(*tf['ry'], np.full(n, 1000.0)), **kw)
        ax[1].plot(t, signal.lfilter(*tf['wy'], np.full(n, 1.0)) / c.k_series, **kw)
    ax[0].set_ylabel('force [N], 1 kN ref step')
    ax[1].set_ylabel('force error / (k_s w0), 1 mm surface step')
    ax[1].set_xlabel('t [s]')
    fig.tight_layout()
    p2 = out / 'design_step.png'
    fig.savefig(p2, dpi=90)
    plt.close(fig)
    return [p1, p2]


def spec_from_dir(config_dir: str | Path, overrides: dict[str, Any] | None = None
                  ) -> DesignSpec:
    """The DesignSpec of ``force_controller.yaml`` in ``config_dir``."""
    values = load_params_file(Path(config_dir) / 'force_controller.yaml', 'force_controller')
    names = set(specs(DesignSpec))
    values = {k: v for k, v in values.items() if k in names}
    values.update(overrides or {})
    return build(DesignSpec, values, where=str(config_dir))


def default_config_dir() -> Path:
    """``config/`` of the source tree, else ``share/fsw_cell/config`` of the install."""
    return config_file('force_controller.yaml').parent


def main_design(argv: Sequence[str] | None = None) -> int:
    """``fsw-cell design``: compute, verify, print JSON, write plots. Returns 0 if all holds."""
    ap = argparse.ArgumentParser(prog='fsw-cell design', description=__doc__.split('\n')[0])
    ap.add_argument('--config-dir', default=None, help='folder with force_controller.yaml')
    ap.add_argument('--period', type=float, default=None, help='RSI period [s] (0.004, 0.012)')
    ap.add_argument('--out-dir', default=None, help='write design_bode.png, design_step.png, '
                    'design.json here')
    ap.add_argument('--params-file', action='append', default=[],
                    help='extra params file(s) overriding force_controller.yaml, e.g. '
                    'force_controller_12ms.yaml')
    args = ap.parse_args(argv)
    cfg = Path(args.config_dir) if args.config_dir else default_config_dir()
    from fsw_force_controller.loop_model import loop_params_from_dir
    over: dict[str, Any] = {}
    for f in args.params_file:
        over.update(load_params_file(f, 'force_controller'))
    if args.period:
        over['rsi_period'] = args.period
    loop, notes = loop_params_from_dir(
        cfg, {k: v for k, v in over.items() if k in specs(LoopParams)})
    spec = spec_from_dir(cfg, {k: v for k, v in over.items() if k in specs(DesignSpec)})
    res = design(spec, loop)
    res.notes.extend(notes)
    text = res.to_json()
    print(text)
    if args.out_dir:
        plot_design(res, args.out_dir)
        (Path(args.out_dir) / 'design.json').write_text(text)
    return 0 if res.ok else 1


__all__ = ['DesignSpec', 'DesignResult', 'RST', 'Margins', 'design', 'plot_design',
           'main_design', 'rst_design', 'robust_rst', 'regulation_frequency',
           'robust_violations', 'spec_regulation_frequency', 'ziegler_nichols_pi', 'pi_as_rst',
           'simulate_rst', 'step_metrics', 'noise_gain_db', 'plant_margins', 'delay_cycles',
           'closed_loop_tfs']
