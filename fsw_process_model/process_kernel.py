"""Compiled process step: the arithmetic of :func:`fsw_process_model.process.process_step` as one
numba call (the ``engine: compiled`` option of the process).

Everything numeric of one step runs here: the contact surface under the tool (the shoulder mean
of the profile or the profile at the axis, ``workpiece.py``), plunge depth and its rate, the
mean-travel filter, heat input and temperature (``thermal.py``), the axial force of the three
models with its derivatives (``forces.py``), the vibration and noise factor (``vibration.py``)
and the in-plane forces and moments. What is text stays in Python: the phase machine
(``phases.py``), the fault message, the argument checks.

The Python modules are the reference and stay selectable (``engine: python``). The kernel is
their arithmetic, operation for operation, on the same libm functions, so both engines give the
same bits (a test compares them on random states of every model; the bags did not change).
Where CPython is not the C library, the kernel carries CPython's: ``x ** y`` is libm's ``pow``
with the exponent read at run time (LLVM would fold a constant ``** 2`` into ``x * x``, which
differs from ``pow`` for ~0.1 % of inputs), ``sum()`` of floats is Neumaier's compensated sum,
``min``/``max`` return their first argument on ties.

Rules, as for the plant's kernel (:mod:`fsw_robot_sim.plant_kernel`): no ``fastmath``,
``cache=True`` (``make install`` compiles once; ``python -m fsw_process_model.process_kernel``
by hand), everything the kernel calls is in this file, ``NUMBA_DISABLE_JIT=1`` runs it as plain
Python with the same results (a test).

Arrays: ``pf`` (:data:`NPF`,) the parameters (the ``P_*`` offsets; :func:`pack` builds it),
``feats`` (n, 3) the surface features (start, length, height), ``comps`` (N, 2) the noise
components (angular frequency, phase), ``harm`` (H, 2) the harmonics (amplitude, phase);
``inp`` (:data:`NIN`,) one step's inputs, ``out`` (:data:`NOUT`,) its results (the ``I_*`` and
``O_*`` offsets). This module is a pure core (numpy, numba).
"""

from __future__ import annotations

import math
import sys
import time
from typing import Any, Callable, cast, TypeVar

import numba
import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]
_F = TypeVar('_F', bound=Callable[..., Any])

MODEL_STATIC, MODEL_LINEAR, MODEL_NONLINEAR = 0, 1, 2
_MODELS = {'static': MODEL_STATIC, 'linear': MODEL_LINEAR, 'nonlinear': MODEL_NONLINEAR}

# Parameters pf.
(P_TWO, P_MODEL, P_AVERAGED, P_UX, P_UY, P_OX, P_OY, P_D, P_R, P_WAVE_AMP, P_WAVE_K,
 P_WAVE_GAIN, P_TOP, P_THICK, P_X0, P_X1, P_Y0, P_Y1, P_MOTION_TC, P_PIN_L, P_SH_HEAT_DEPTH,
 P_PIN_SHARE, P_SPINDLE_REF, P_HEAT_TC, P_COOL_TC, P_COLD, P_PIN_F, P_PIN_EXP, P_LIN_FL,
 P_LIN_K, P_NL_FL, P_NL_K, P_NL_SR, P_NL_N, P_ST_FREF, P_ST_SR, P_ST_A, P_KC, P_ST_FLOOR,
 P_TRAVEL_REF, P_ST_B, P_ST_G, P_RATE_C, P_MIN_FRAC, P_VIB_ON, P_NOISE_RMS, P_NOISE_NORM,
 P_SPEED_SMOOTH, P_TRAVERSE, P_LATERAL, P_SPIN_SCALE, P_TORQUE_ARM) = range(52)
NPF = 52

# Inputs inp: t, p_WT, quat_WT [x y z w], V_WT [v w], spindle speed, dt, state theta, spindle
# angle, filtered velocity.
I_T, I_P, I_Q, I_V, I_OMEGA, I_DT, I_THETA, I_ANGLE, I_VF = 0, 1, 4, 8, 14, 15, 16, 17, 18
NIN = 21

# Outputs out: wrench F_T_T, k_d, c_d, n_W, depth, rate, filtered rate, travel, theta, angle,
# filtered velocity, in contact (0/1), through the plate (0/1), the axial force.
(O_F, O_KD, O_CD, O_N, O_DEPTH, O_RATE, O_RATE_F, O_TRAVEL, O_THETA, O_ANGLE, O_VF, O_CONTACT,
 O_THROUGH, O_FAX) = 0, 6, 7, 8, 11, 12, 13, 14, 15, 16, 17, 20, 21, 22
NOUT = 23


def _jit(f: _F) -> _F:
    return cast(_F, numba.njit(cache=True, error_model='numpy')(f))


@_jit
def _min(a: float, b: float) -> float:
    """Python's ``min(a, b)`` (the first on a tie)."""
    return b if b < a else a


@_jit
def _max(a: float, b: float) -> float:
    """Python's ``max(a, b)`` (the first on a tie)."""
    return b if b > a else a


@_jit
def surface(pf: Array, feats: Array, x: float, y: float) -> tuple[float, float, float]:
    """``workpiece.contact_surface_height``: height above the top plane and its world-xy
    gradient at the tool axis ``x, y`` [m]."""
    ux, uy = pf[P_UX], pf[P_UY]
    s = (x - pf[P_OX]) * ux + (y - pf[P_OY]) * uy
    two = pf[P_TWO]
    h = 0.0
    dh = 0.0
    amp = pf[P_WAVE_AMP]
    k = pf[P_WAVE_K]
    if pf[P_AVERAGED] != 0.0:
        D = pf[P_D]
        R = pf[P_R]
        a, b = s - R, s + R
        for i in range(feats.shape[0]):
            s0, length, height = feats[i, 0], feats[i, 1], feats[i, 2]
            if height == 0.0 or b <= s0:
                continue
            end = s0 + length
            if a >= end:
                h += height
                continue
            g = 0.0
            for side in range(2):
                sign, e = (1.0, b) if side == 0 else (-1.0, a)
                if e >= end:
                    g += sign * (e - s0 - 0.5 * length)
                    dh += sign * height / D
                elif e > s0:
                    g += sign * (e - s0) ** two / (2.0 * length)
                    dh += sign * height * (e - s0) / (length * D)
            h += height * g / D
        if amp > 0.0:
            gain = pf[P_WAVE_GAIN]
            h += amp * gain * math.sin(k * s)
            dh += amp * gain * k * math.cos(k * s)
    else:
        for i in range(feats.shape[0]):
            s0, length, height = feats[i, 0], feats[i, 1], feats[i, 2]
            if height == 0.0:
                continue
            if length <= 0.0:
                h += height if s >= s0 else 0.0
            elif s >= s0 + length:
                h += height
            elif s > s0:
                h += height * (s - s0) / length
                dh += height / length
        if amp > 0.0:
            h += amp * math.sin(k * s)
            dh += amp * k * math.cos(k * s)
    return h, dh * ux, dh * uy


@_jit
def _static_part(pf: Array, depth: float, omega: float, travel: float) -> tuple[float, float]:
    """``forces.static_part``."""
    if depth <= 0.0:
        return 0.0, 0.0
    L = pf[P_PIN_L]
    model = int(pf[P_MODEL])
    n_pin = 1.0 if model == MODEL_LINEAR else pf[P_PIN_EXP]
    if depth <= L:
        f = pf[P_PIN_F] * (depth / L) ** n_pin
        f_s, df_s = f, n_pin * f / depth
    else:
        s = depth - L
        if model == MODEL_LINEAR:
            branch = pf[P_LIN_FL] - pf[P_PIN_F] + pf[P_LIN_K] * s
            dbranch = pf[P_LIN_K]
        elif model == MODEL_NONLINEAR:
            sr = pf[P_NL_SR]
            n = pf[P_NL_N]
            K = pf[P_NL_K]
            branch = pf[P_NL_FL] - pf[P_PIN_F] + K * (s / sr) ** n
            dbranch = n * K * (s / sr) ** (n - 1.0) / sr
        else:
            sr = pf[P_ST_SR]
            a = pf[P_ST_A]
            branch = (pf[P_ST_FREF] - pf[P_PIN_F]) * (s / sr) ** a
            dbranch = a * branch / s
        kc = pf[P_KC]
        if kc * s < branch:
            branch, dbranch = kc * s, kc
        f_s, df_s = pf[P_PIN_F] + branch, dbranch
    if model == MODEL_STATIC:
        two = pf[P_TWO]
        ref = pf[P_SPINDLE_REF]
        w = _max(abs(omega), 0.1 * ref) / ref
        v0sq = pf[P_ST_FLOOR] * pf[P_ST_FLOOR]
        sv = (travel ** two + v0sq) / (pf[P_TRAVEL_REF] ** two + v0sq)
        g = w ** pf[P_ST_B] * sv ** (0.5 * pf[P_ST_G])
        return g * f_s, g * df_s
    return f_s, df_s


@_jit
def _axial_force(pf: Array, depth: float, rate: float, omega: float, travel: float,
                 hardness: float) -> tuple[float, float, float]:
    """``forces.axial_force``: the force and its derivatives in depth and rate."""
    fs, dfs = _static_part(pf, depth, omega, travel)
    if fs <= 0.0:
        return 0.0, 0.0, 0.0
    c = pf[P_RATE_C]
    L = pf[P_PIN_L]
    if depth < L:
        dc = c / L
        c = c * depth / L
    else:
        dc = 0.0
    f = fs + c * rate
    floor = pf[P_MIN_FRAC] * fs
    if f < floor:
        return hardness * floor, hardness * pf[P_MIN_FRAC] * dfs, 0.0
    return hardness * f, hardness * (dfs + dc * rate), hardness * c


@_jit
def _modulation(pf: Array, comps: Array, harm: Array, t: float, angle: float) -> float:
    """``vibration.modulation``: the relative force modulation."""
    if pf[P_VIB_ON] == 0.0:
        return 0.0
    m = 0.0
    for k in range(harm.shape[0]):
        m += harm[k, 0] * math.sin((k + 1) * angle + harm[k, 1])
    if pf[P_NOISE_RMS] > 0.0:
        # sum() of CPython: 0 + the first term, then Neumaier's compensated sum.
        f = 0.0 + math.sin(comps[0, 0] * t + comps[0, 1])
        comp = 0.0
        for i in range(1, comps.shape[0]):
            v = math.sin(comps[i, 0] * t + comps[i, 1])
            s = f + v
            if abs(f) >= abs(v):
                comp += (f - s) + v
            else:
                comp += (v - s) + f
            f = s
        if comp != 0.0 and math.isfinite(comp):
            f += comp
        m += pf[P_NOISE_RMS] * (pf[P_NOISE_NORM] * f)
    return m


@_jit
def step(pf: Array, feats: Array, comps: Array, harm: Array, inp: Array, out: Array) -> None:
    """One process step (``process_step`` after its argument checks): ``out`` from ``inp``."""
    t = inp[I_T]
    px, py, pz = inp[I_P], inp[I_P + 1], inp[I_P + 2]
    x, y, z, w = inp[I_Q], inp[I_Q + 1], inp[I_Q + 2], inp[I_Q + 3]
    vx, vy, vz = inp[I_V], inp[I_V + 1], inp[I_V + 2]
    omega, dt = inp[I_OMEGA], inp[I_DT]
    zx, zy, zz = 2 * (x * z + y * w), 2 * (y * z - x * w), 1 - 2 * (x * x + y * y)

    h, hx, hy = surface(pf, feats, px, py)
    depth = pf[P_TOP] + h - pz
    on = pf[P_X0] <= px <= pf[P_X1] and pf[P_Y0] <= py <= pf[P_Y1]
    in_contact = on and depth > 0.0
    bottom = pf[P_TOP] - pf[P_THICK]
    through = on and pz < bottom
    depth_f = _min(depth, pf[P_THICK] + h) if in_contact else 0.0
    rate = hx * vx + hy * vy - vz
    a = math.exp(-dt / pf[P_MOTION_TC])
    fx0, fy0, fz0 = inp[I_VF], inp[I_VF + 1], inp[I_VF + 2]
    wx, wy, wz = vx + (fx0 - vx) * a, vy + (fy0 - vy) * a, vz + (fz0 - vz) * a
    wa = wx * zx + wy * zy + wz * zz
    travel = math.sqrt(_max(wx * wx + wy * wy + wz * wz - wa * wa, 0.0))
    rate_f = hx * wx + hy * wy - wz

    # thermal.heat_input, thermal_step, hardness
    theta0 = inp[I_THETA]
    if not in_contact or depth_f <= 0.0:
        u = 0.0
    else:
        L = pf[P_PIN_L]
        pin = _min(depth_f / L, 1.0)
        shoulder = _min(_max((depth_f - L) / pf[P_SH_HEAT_DEPTH], 0.0), 1.0)
        share = pf[P_PIN_SHARE]
        u = (share * pin + (1.0 - share) * shoulder) * abs(omega) / pf[P_SPINDLE_REF]
    tau = pf[P_HEAT_TC] if u >= theta0 else pf[P_COOL_TC]
    theta = u + (theta0 - u) * math.exp(-dt / tau)
    H = _max(0.2, 1.0 + pf[P_COLD] * (1.0 - theta))
    angle = inp[I_ANGLE] + omega * dt

    F_ax, dF, dFr = _axial_force(pf, depth_f, rate, omega, travel, H)
    if through:
        dF = 0.0
    scale = 1.0 + _modulation(pf, comps, harm, t, angle)
    F_ax *= scale
    gnorm = math.sqrt(hx * hx + hy * hy + 1.0)
    out[O_KD] = dF * scale * gnorm
    out[O_CD] = dFr * scale * gnorm

    if F_ax > 0.0:
        # process._to_tool: x and y in T of the mean velocity
        c0x, c0y, c0z = 1 - 2 * (y * y + z * z), 2 * (x * y + z * w), 2 * (x * z - y * w)
        c1x, c1y, c1z = 2 * (x * y - z * w), 1 - 2 * (x * x + z * z), 2 * (y * z + x * w)
        vtx = c0x * wx + c0y * wy + c0z * wz
        vty = c1x * wx + c1y * wy + c1z * wz
        vxy = _hypot2(vtx, vty)
        on_speed = math.tanh(travel / pf[P_SPEED_SMOOTH])
        if vxy > 0.0:
            ux, uy = vtx / vxy, vty / vxy
        else:
            ux, uy = 0.0, 0.0
        f_tr = -pf[P_TRAVERSE] * F_ax * on_speed
        spin = math.tanh(omega / pf[P_SPIN_SCALE])
        f_lat = pf[P_LATERAL] * F_ax * on_speed * spin
        fx = f_tr * ux - f_lat * uy
        fy = f_tr * uy + f_lat * ux
        d_c = 0.5 * _min(depth_f, pf[P_PIN_L])
        out[O_F], out[O_F + 1], out[O_F + 2] = fx, fy, -F_ax
        out[O_F + 3], out[O_F + 4] = d_c * fy, -d_c * fx
        out[O_F + 5] = -pf[P_TORQUE_ARM] * F_ax * spin
    else:
        for i in range(6):
            out[O_F + i] = 0.0
    out[O_N], out[O_N + 1], out[O_N + 2] = hx / gnorm, hy / gnorm, -1.0 / gnorm
    out[O_DEPTH], out[O_RATE], out[O_RATE_F], out[O_TRAVEL] = depth, rate, rate_f, travel
    out[O_THETA], out[O_ANGLE] = theta, angle
    out[O_VF], out[O_VF + 1], out[O_VF + 2] = wx, wy, wz
    out[O_CONTACT] = 1.0 if in_contact else 0.0
    out[O_THROUGH] = 1.0 if through else 0.0
    out[O_FAX] = F_ax


_SPLIT = 134217729.0   # 2**27 + 1, Veltkamp's splitting constant for float64
_DBL_MIN = 2.2250738585072014e-308


@_jit
def _product_error(a: float, b: float, p: float) -> float:
    """``a * b - p`` exactly for ``p = fl(a * b)`` (Dekker's TwoProduct)."""
    t = _SPLIT * a
    ah = t - (t - a)
    al = a - ah
    t = _SPLIT * b
    bh = t - (t - b)
    bl = b - bh
    return ((ah * bh - p) + ah * bl + al * bh) + al * bl


@_jit
def _norm2(x: float, y: float, mx: float) -> float:
    _, max_e = math.frexp(mx)
    scale = math.ldexp(1.0, -max_e)
    csum, frac1, frac2 = 1.0, 0.0, 0.0
    for v in (x, y):
        v *= scale
        hi = v * v
        lo = _product_error(v, v, hi)
        s = csum + hi
        frac2 += (csum - s) + hi
        csum = s
        frac1 += lo
    h = math.sqrt(csum - 1.0 + (frac1 + frac2))
    hi = -h * h
    lo = _product_error(-h, h, hi)
    s = csum + hi
    frac2 += (csum - s) + hi
    csum = s
    frac1 += lo
    v = csum - 1.0 + (frac1 + frac2)
    h += v / (2.0 * h)
    return h / scale


@_jit
def _hypot2(x: float, y: float) -> float:
    """CPython 3.12's ``math.hypot(x, y)`` (as ``fsw_robot_sim.kinematics_kernel.hypot2``: each
    kernel file holds what it calls, numba's cache is per file)."""
    ax, ay = abs(x), abs(y)
    mx = 0.0
    if ax > mx:
        mx = ax
    if ay > mx:
        mx = ay
    if math.isinf(mx):
        return mx
    if math.isnan(ax) or math.isnan(ay):
        return math.nan
    if mx == 0.0:
        return mx
    _, max_e = math.frexp(mx)
    if max_e < -1023:
        return _DBL_MIN * _norm2(ax / _DBL_MIN, ay / _DBL_MIN, mx / _DBL_MIN)
    return _norm2(ax, ay, mx)


def pack(params: Any) -> tuple[Array, Array, Array, Array]:
    """``(pf, feats, comps, harm)`` of a ``ProcessParams``: the constants each computed by the
    same expression the Python modules evaluate."""
    from fsw_process_model import forces, vibration
    p = params
    pf = np.zeros(NPF)
    pf[P_TWO] = 2.0
    pf[P_MODEL] = _MODELS[p.model]
    pf[P_AVERAGED] = 1.0 if p.shoulder_averaged_surface else 0.0
    ux, uy = p.profile_direction_xy
    norm = math.hypot(ux, uy)
    pf[P_UX], pf[P_UY] = ux / norm, uy / norm
    pf[P_OX], pf[P_OY] = p.profile_origin_xy
    D = p.shoulder_diameter
    pf[P_D], pf[P_R] = D, 0.5 * D
    pf[P_WAVE_AMP] = p.waviness_amplitude
    k = 2.0 * math.pi / p.waviness_wavelength
    kR = k * (0.5 * D)
    pf[P_WAVE_K], pf[P_WAVE_GAIN] = k, math.sin(kR) / kR
    pf[P_TOP], pf[P_THICK] = p.plate_top_z, p.plate_thickness
    pf[P_X0], pf[P_X1] = p.plate_x_range
    pf[P_Y0], pf[P_Y1] = p.plate_y_range
    pf[P_MOTION_TC] = p.motion_filter_time_constant
    pf[P_PIN_L] = p.pin_length
    pf[P_SH_HEAT_DEPTH] = p.shoulder_heating_depth
    pf[P_PIN_SHARE] = p.pin_heat_share
    pf[P_SPINDLE_REF] = p.spindle_speed_ref
    pf[P_HEAT_TC], pf[P_COOL_TC] = p.heating_time_constant, p.cooling_time_constant
    pf[P_COLD] = p.cold_hardening
    pf[P_PIN_F], pf[P_PIN_EXP] = p.pin_force, p.pin_force_exponent
    pf[P_LIN_FL], pf[P_LIN_K] = p.lin_force_shoulder_contact, p.lin_stiffness
    pf[P_NL_FL], pf[P_NL_K] = p.nl_force_shoulder_contact, p.nl_shoulder_force_ref
    pf[P_NL_SR], pf[P_NL_N] = p.nl_shoulder_depth_ref, p.nl_shoulder_exponent
    pf[P_ST_FREF], pf[P_ST_SR] = p.static_force_ref, p.static_shoulder_depth_ref
    pf[P_ST_A], pf[P_KC] = p.static_shoulder_exponent, p.shoulder_contact_stiffness
    pf[P_ST_FLOOR], pf[P_TRAVEL_REF] = p.static_travel_floor, p.travel_speed_ref
    pf[P_ST_B], pf[P_ST_G] = p.static_speed_exponent, p.static_travel_exponent
    pf[P_RATE_C] = forces.rate_coefficient(p)
    pf[P_MIN_FRAC] = p.min_force_fraction
    pf[P_VIB_ON] = 1.0 if p.vibration_enabled else 0.0
    pf[P_NOISE_RMS] = p.noise_rms
    comps_t, psi = vibration._components(p.seed, p.noise_components, p.noise_band[0],
                                         p.noise_band[1], len(p.vibration_harmonics))
    pf[P_NOISE_NORM] = math.sqrt(2.0 / len(comps_t))
    pf[P_SPEED_SMOOTH] = p.speed_smoothing
    pf[P_TRAVERSE], pf[P_LATERAL] = p.traverse_force_ratio, p.lateral_force_ratio
    pf[P_SPIN_SCALE] = 0.01 * p.spindle_speed_ref
    pf[P_TORQUE_ARM] = forces.torque_arm(p)
    feats = np.array([[s0, length, height] for s0, length, height in zip(
        p.profile_feature_start, p.profile_feature_length, p.profile_feature_height)],
        dtype=np.float64).reshape(-1, 3)
    comps = np.array(comps_t, dtype=np.float64).reshape(-1, 2)
    harm = np.array([[a, psi[k]] for k, a in enumerate(p.vibration_harmonics)],
                    dtype=np.float64).reshape(-1, 2)
    return pf, feats, comps, harm


def warm() -> float:
    """Compile (or load from the cache) the kernel with the argument types of the process
    step; seconds taken."""
    t0 = time.perf_counter()
    from fsw_process_model.params import ProcessParams
    from fsw_process_model.process import load_kernel
    load_kernel(ProcessParams())   # what a process node runs when it is built
    return time.perf_counter() - t0


if __name__ == '__main__':
    print(f'process kernel ready in {warm():.1f} s', file=sys.stderr)
