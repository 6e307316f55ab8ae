"""The FSW process step: pose and twist of the tool in, wrench on the tool and more out.

Frames (CONTRIBUTING.md): W world, T tool (pin tip; +z_T along the spindle axis into the
workpiece). ``F_T_T`` is the wrench the process exerts on the tool, expressed in T about the pin
tip, ``[fx, fy, fz, tx, ty, tz]``; the axial force is ``-F_T_T[2] > 0`` in contact.

Wrench composition (``forces.py`` for the axial models):

- axial: ``fz = -F_axial``;
- traverse: ``-r_tr F_axial tanh(v/v_s) û`` with ``û`` the travel direction (mean tool
  velocity perpendicular to z_T, in T): the material resists the advance. "Mean" is a
  first-order low-pass of the velocity (``motion_filter_time_constant``): the material flow
  follows the travel, not the robot's vibration, and a force that turned with the vibration
  velocity would feed the vibration (a follower force);
- lateral: ``r_lat F_axial tanh(v/v_s) sgn(ω) (z_T × û)``;
- moments of the in-plane forces about the pin tip, applied at mid-immersion of the pin
  (``d_c = min(δ, L)/2`` above the tip, i.e. at ``-d_c z_T``);
- spindle torque about z_T: ``-2/3 μ R_sh F_axial tanh(ω/ω_s)`` (opposes the rotation).

The whole wrench is multiplied by the vibration factor ``1 + m(t)`` (``vibration.py``) and the
thermal hardness ``H`` (``thermal.py``).

Discretisation: the step covers ``(t - dt, t]`` with the inputs given at ``t`` held over it. The
states (normalised temperature ``θ``, spindle angle ``φ``, filtered velocity, phase, latched
fault) are updated exactly for held inputs and the noise is a function of absolute time, so a
4 ms step equals four 1 ms steps with the same inputs (chunked == whole). The plunge rate is
the exact one, ``δ̇ = ∇δ · v``, from the twist: no numerical differentiation online
(``plunge.py`` has the causal and zero-phase estimators for when only depth samples exist).
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple


import numpy as np
from numpy.typing import ArrayLike, NDArray

from fsw_process_model import forces, thermal, vibration
from fsw_process_model.params import ProcessParams
from fsw_process_model.phases import next_phase
from fsw_process_model.workpiece import compensated_depth, on_plate, plunge_depth
from fsw_process_model.workpiece import contact_surface_height

Array = NDArray[np.float64]
QUAT_TOL = 1.0e-6
# dt of the very first step (no previous one): the default exchange period. The node and the
# direct runner both use it, so their first outputs agree bit for bit.
FIRST_STEP_DT = 0.004

__all__ = ['ProcessParams', 'ProcessState', 'ProcessOutputs', 'process_init', 'process_step',
           'load_kernel', 'simulate', 'rot_from_unit_quat', 'QUAT_TOL', 'FIRST_STEP_DT']


class ProcessState(NamedTuple):
    """State of the process between steps (immutable; a NamedTuple for speed).

    Attributes
    ----------
    t : float
        Time of the last step [s] (``-inf`` before the first).
    theta : float
        Normalised stir-zone temperature [1].
    spindle_angle : float
        Spindle rotation angle φ [rad] (unwrapped).
    phase : str
        Current phase.
    fault : str or None
        Latched fault text.
    v_filt : tuple of 3 float
        Low-passed tool velocity in W [m/s]: the mean travel that sets the in-plane forces,
        the static model's travel speed and the phases (robot vibration does not).
    """

    t: float
    theta: float
    spindle_angle: float
    phase: str
    fault: str | None
    v_filt: tuple[float, float, float] = (0.0, 0.0, 0.0)


class ProcessOutputs(NamedTuple):
    """Outputs of one process step (see the module docstring for frames and signs; immutable).

    Attributes
    ----------
    t : float
        [s].
    F_T_T : (6,) array
        Wrench on the tool in T about the pin tip [N, N·m].
    k_d : float
        ∂F_axial/∂s [N/m], s the tool displacement along ``n_W`` (= ∂F_axial/∂δ on a flat
        plate: the contact Jacobian of ``/fsw/contact_jacobian``).
    c_d : float
        ∂F_axial/∂ṡ [N·s/m].
    n_W : (3,) array
        Unit world direction along which the plunge depth grows (``-z_W`` on a flat plate).
    plunge_depth, plunge_depth_nominal, plunge_depth_compensated : float
        True (link side), nominal (motor side) and compliance-compensated δ [m] (NaN without
        a nominal pose).
    plunge_rate : float
        δ̇ [m/s] (exact, from the twist).
    phase : str
    temperature : float
        Stir-zone temperature [K].
    fault : str or None
        Latched process fault.
    """

    t: float
    F_T_T: Array
    k_d: float
    c_d: float
    n_W: Array
    plunge_depth: float
    plunge_depth_nominal: float
    plunge_depth_compensated: float
    plunge_rate: float
    phase: str
    temperature: float
    fault: str | None

    @property
    def force_axial(self) -> float:
        """Axial force on the tool ``-F_T_T[2]`` [N]."""
        return float(-self.F_T_T[2])


def process_init(params: ProcessParams) -> ProcessState:
    """Initial state: cold, spindle angle 0, phase ``approach``, no fault."""
    if not isinstance(params, ProcessParams):
        raise TypeError(f'params must be ProcessParams, got {type(params).__name__}')
    return ProcessState(t=-math.inf, theta=0.0, spindle_angle=0.0, phase='approach', fault=None)


def _vector(value: ArrayLike, name: str, n: int) -> list[float]:
    try:
        if isinstance(value, np.ndarray) and value.dtype == np.float64 and value.ndim == 1:
            out: list[float] = value.tolist()
        else:
            out = [float(x) for x in value]  # type: ignore[union-attr, arg-type]
    except (TypeError, ValueError):
        raise ValueError(f'{name} = {value!r} must be {n} numbers') from None
    if len(out) != n:
        raise ValueError(f'{name} = {value!r} must have {n} elements, got {len(out)}')
    if not math.isfinite(sum(out)):  # NaN, inf and inf - inf all give a non-finite sum
        raise ValueError(f'{name} = {out} must be finite')
    return out


def _unit_quat(q: ArrayLike, name: str) -> tuple[float, float, float, float]:
    x, y, z, w = _vector(q, name, 4)
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    if abs(norm - 1.0) > QUAT_TOL:
        raise ValueError(f'{name} = {[x, y, z, w]} has norm {norm:.9g}; allowed: a unit '
                         f'quaternion [x, y, z, w], norm 1 +- {QUAT_TOL:g}')
    return x, y, z, w


def rot_from_unit_quat(q: ArrayLike, name: str = 'quat_WT') -> Array:
    """Rotation matrix of a unit quaternion ``[x, y, z, w]``, refusing non-unit ones.

    Raises
    ------
    ValueError
        When ``q`` is not 4 finite values of norm 1 +- ``QUAT_TOL``.
    """
    x, y, z, w = _unit_quat(q, name)
    # A flat tuple reshaped: the same C-ordered (3, 3) array as from nested lists, 1.4 us less.
    return np.array((
        1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w),
        2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w),
        2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y))).reshape(3, 3)


def _z_axis(x: float, y: float, z: float, w: float) -> tuple[float, float, float]:
    """Third column of the rotation matrix of a unit quaternion (z_T in W)."""
    return 2 * (x * z + y * w), 2 * (y * z - x * w), 1 - 2 * (x * x + y * y)


def _to_tool(q: tuple[float, float, float, float], v: list[float]) -> tuple[float, float]:
    """x and y components in T of a world vector (``R_WT^T v``)."""
    x, y, z, w = q
    c0 = (1 - 2 * (y * y + z * z), 2 * (x * y + z * w), 2 * (x * z - y * w))
    c1 = (2 * (x * y - z * w), 1 - 2 * (x * x + z * z), 2 * (y * z + x * w))
    return (c0[0] * v[0] + c0[1] * v[1] + c0[2] * v[2],
            c1[0] * v[0] + c1[1] * v[1] + c1[2] * v[2])


def _finite(value: float, name: str, *, positive: bool = False) -> float:
    v = float(value)
    if not math.isfinite(v) or (positive and v <= 0.0):
        allowed = '(0, inf)' if positive else 'a finite number'
        raise ValueError(f'{name} = {value!r} is out of range; allowed: {allowed}')
    return v


def process_step(params: ProcessParams, state: ProcessState, *, t: float, p_WT: ArrayLike,
                 quat_WT: ArrayLike, V_WT: ArrayLike, spindle_speed: float, dt: float,
                 p_WT_nominal: ArrayLike | None = None,
                 quat_WT_nominal: ArrayLike | None = None
                 ) -> tuple[ProcessOutputs, ProcessState]:
    """Advance the process to time ``t`` and return the wrench on the tool.

    Parameters
    ----------
    params : ProcessParams
    state : ProcessState
    t : float
        Time of this step [s].
    p_WT : (3,) array
        Tool tip position in W [m] (link side, ``/tcp_pose``).
    quat_WT : (4,) array
        Tool orientation in W, unit ``[x, y, z, w]``.
    V_WT : (6,) array
        Tool twist ``[v, w]`` in W [m/s, rad/s].
    spindle_speed : float
        omega [rad/s], positive about +z_T.
    dt : float
        Time since the previous step [s], > 0.
    p_WT_nominal, quat_WT_nominal : array, optional
        Nominal (motor-side) pose, for the nominal and compensated plunge depths.

    Returns
    -------
    outputs : ProcessOutputs
    state : ProcessState

    Raises
    ------
    ValueError
        On a non-finite or wrongly shaped input, a non-unit quaternion or ``dt <= 0``.
    """
    t, dt, omega = float(t), float(dt), float(spindle_speed)
    if not math.isfinite(t + omega) or not dt > 0.0 or dt == math.inf:
        _finite(t, 't')
        _finite(dt, 'dt', positive=True)
        _finite(omega, 'spindle_speed')
    px, py, pz = _vector(p_WT, 'p_WT', 3)
    q = _unit_quat(quat_WT, 'quat_WT')
    V = _vector(V_WT, 'V_WT', 6)
    arith = _step_compiled if params.engine == 'compiled' else _step_python
    (wrench, k_d, c_d, n_W, depth, rate, rate_f, travel, theta, angle, v_filt, in_contact,
     through, F_ax) = arith(params, state, t, px, py, pz, q, V, omega, dt)
    fault = state.fault
    bottom = params.plate_top_z - params.plate_thickness
    if through and fault is None:
        fault = (f'plunge through: tool tip z = {pz:.5f} m is below the plate bottom '
                 f'z = {bottom:.5f} m (plunge depth {depth * 1e3:.3f} mm > plate thickness '
                 f'{params.plate_thickness * 1e3:.3f} mm)')
    depth_nom = math.nan
    depth_comp = math.nan
    if p_WT_nominal is not None or quat_WT_nominal is not None:
        if p_WT_nominal is None or quat_WT_nominal is None:
            raise ValueError('p_WT_nominal and quat_WT_nominal must be given together')
        p_nom = np.array(_vector(p_WT_nominal, 'p_WT_nominal', 3))
        z_nom = np.array(_z_axis(*_unit_quat(quat_WT_nominal, 'quat_WT_nominal')))
        depth_nom, grad_nom = plunge_depth(params, p_nom)
        depth_comp = compensated_depth(params, depth_nom, grad_nom, z_nom, F_ax)

    phase = next_phase(params, state.phase, in_contact=in_contact, depth=depth, rate=rate_f,
                       travel_speed=travel)
    out = ProcessOutputs(t=t, F_T_T=wrench, k_d=k_d, c_d=c_d, n_W=n_W,
                         plunge_depth=depth, plunge_depth_nominal=depth_nom,
                         plunge_depth_compensated=depth_comp, plunge_rate=rate, phase=phase,
                         temperature=thermal.temperature(params, theta), fault=fault)
    return out, ProcessState(t=t, theta=theta, spindle_angle=angle, phase=phase, fault=fault,
                             v_filt=v_filt)


#: What the arithmetic of a step gives: wrench, k_d, c_d, n_W, depth, rate, filtered rate,
#: travel, theta, spindle angle, filtered velocity, in contact, through the plate, F_axial.
_Arith = tuple[Array, float, float, Array, float, float, float, float, float, float,
               tuple[float, float, float], bool, bool, float]
_KERNEL: Any = None


def load_kernel(params: ProcessParams) -> None:
    """Load the compiled step now when ``params`` select it (numba's import and its cache,
    ~0.5 s), e.g. when a node is built: a live process's first step must not wait for it."""
    if params.engine == 'compiled':
        process_step(params, process_init(params), t=0.0, p_WT=np.zeros(3),
                     quat_WT=np.array([0.0, 0.0, 0.0, 1.0]), V_WT=np.zeros(6),
                     spindle_speed=0.0, dt=FIRST_STEP_DT)


def _step_compiled(params: ProcessParams, state: ProcessState, t: float, px: float, py: float,
                   pz: float, q: tuple[float, float, float, float], V: list[float],
                   omega: float, dt: float) -> _Arith:
    """The arithmetic of one step in the compiled kernel (``process_kernel``, imported at the
    first compiled step: numba's import takes ~0.4 s)."""
    global _KERNEL
    if _KERNEL is None:
        from fsw_process_model import process_kernel
        _KERNEL = process_kernel
    kern = _KERNEL
    packed = params.__dict__.get('_kernel_arrays')   # the parameters as arrays, once
    if packed is None:
        packed = kern.pack(params)
        object.__setattr__(params, '_kernel_arrays', packed)
    pf, feats, comps, harm = packed
    inp = np.array([t, px, py, pz, *q, *V, omega, dt, state.theta, state.spindle_angle,
                    *state.v_filt])
    res = np.empty(kern.NOUT)
    kern.step(pf, feats, comps, harm, inp, res)
    o = res.tolist()
    return (res[kern.O_F:kern.O_F + 6].copy(), o[kern.O_KD], o[kern.O_CD],
            res[kern.O_N:kern.O_N + 3].copy(), o[kern.O_DEPTH], o[kern.O_RATE],
            o[kern.O_RATE_F], o[kern.O_TRAVEL], o[kern.O_THETA], o[kern.O_ANGLE],
            (o[kern.O_VF], o[kern.O_VF + 1], o[kern.O_VF + 2]), o[kern.O_CONTACT] != 0.0,
            o[kern.O_THROUGH] != 0.0, o[kern.O_FAX])


def _step_python(params: ProcessParams, state: ProcessState, t: float, px: float, py: float,
                 pz: float, q: tuple[float, float, float, float], V: list[float],
                 omega: float, dt: float) -> _Arith:
    """The arithmetic of one step with the model modules (the reference engine)."""
    zx, zy, zz = _z_axis(*q)
    vx, vy, vz = V[0], V[1], V[2]

    h, hx, hy = contact_surface_height(params, px, py)
    depth = params.plate_top_z + h - pz
    on = on_plate(params, px, py)
    in_contact = on and depth > 0.0
    bottom = params.plate_top_z - params.plate_thickness
    through = on and pz < bottom
    # Past the bottom the depth is held at the local thickness: bounded force, latched fault.
    depth_f = min(depth, params.plate_thickness + h) if in_contact else 0.0
    rate = hx * vx + hy * vy - vz
    # Mean travel: first-order low-pass of the velocity, exact for the input held over dt.
    a = math.exp(-dt / params.motion_filter_time_constant)
    fx0, fy0, fz0 = state.v_filt
    wx, wy, wz = vx + (fx0 - vx) * a, vy + (fy0 - vy) * a, vz + (fz0 - vz) * a
    wa = wx * zx + wy * zy + wz * zz
    travel = math.sqrt(max(wx * wx + wy * wy + wz * wz - wa * wa, 0.0))
    rate_f = hx * wx + hy * wy - wz

    u = thermal.heat_input(params, depth_f, omega, in_contact)
    theta = thermal.thermal_step(params, state.theta, u, dt)
    H = thermal.hardness(params, theta)
    angle = state.spindle_angle + omega * dt

    F_ax, dF, dFr = forces.axial_force(params, depth_f, rate, spindle_speed=omega,
                                       travel_speed=travel, hardness=H)
    if through:
        dF = 0.0
    scale = 1.0 + vibration.modulation(params, t, angle)
    F_ax *= scale
    gnorm = math.sqrt(hx * hx + hy * hy + 1.0)
    k_d = dF * scale * gnorm
    c_d = dFr * scale * gnorm

    if F_ax > 0.0:
        vtx, vty = _to_tool(q, [wx, wy, wz])
        vxy = math.hypot(vtx, vty)
        on_speed = forces.smooth_sign(travel, params.speed_smoothing)
        ux, uy = (vtx / vxy, vty / vxy) if vxy > 0.0 else (0.0, 0.0)
        f_tr = -params.traverse_force_ratio * F_ax * on_speed
        spin = forces.smooth_sign(omega, 0.01 * params.spindle_speed_ref)
        f_lat = params.lateral_force_ratio * F_ax * on_speed * spin
        fx = f_tr * ux - f_lat * uy
        fy = f_tr * uy + f_lat * ux
        d_c = 0.5 * min(depth_f, params.pin_length)
        wrench = np.array((fx, fy, -F_ax, d_c * fy, -d_c * fx,
                           -forces.torque_arm(params) * F_ax * spin))
    else:
        wrench = np.zeros(6)
    return (wrench, k_d, c_d, np.array((hx / gnorm, hy / gnorm, -1.0 / gnorm)), depth, rate,
            rate_f, travel, theta, angle, (wx, wy, wz), in_contact, through, F_ax)


def simulate(params: ProcessParams, t: ArrayLike, p_WT: ArrayLike, quat_WT: ArrayLike,
             V_WT: ArrayLike, spindle_speed: ArrayLike, *,
             state: ProcessState | None = None, p_WT_nominal: ArrayLike | None = None,
             quat_WT_nominal: ArrayLike | None = None
             ) -> tuple[dict[str, NDArray[np.generic]], ProcessState]:
    """Run :func:`process_step` over sampled inputs (the reference loop for tests and tools).

    Parameters
    ----------
    params : ProcessParams
    t : (N,) array
        Increasing sample times [s]; ``dt`` is computed from the times rounded to integer
        nanoseconds, as the node does; the first step uses ``dt = t[1] - t[0]`` unless a
        state with a time is given.
    p_WT : (N, 3) array
    quat_WT : (N, 4) or (4,) array
    V_WT : (N, 6) array
    spindle_speed : (N,) array or float
    state : ProcessState, optional
        Start state (default :func:`process_init`).
    p_WT_nominal, quat_WT_nominal : arrays, optional

    Returns
    -------
    series : dict
        ``t``, ``F_T_T`` (N, 6), ``force_axial``, ``k_d``, ``c_d``, ``n_W`` (N, 3),
        ``plunge_depth``, ``plunge_depth_nominal``, ``plunge_depth_compensated``,
        ``plunge_rate``, ``temperature`` (arrays) and ``phase``, ``fault`` (object arrays).
    state : ProcessState
    """
    tt = np.asarray(t, dtype=np.float64)
    n = tt.size
    P = np.asarray(p_WT, dtype=np.float64).reshape(n, 3)
    Q = np.broadcast_to(np.asarray(quat_WT, dtype=np.float64), (n, 4))
    V = np.asarray(V_WT, dtype=np.float64).reshape(n, 6)
    W = np.broadcast_to(np.asarray(spindle_speed, dtype=np.float64), (n,))
    Pn = None if p_WT_nominal is None else np.asarray(p_WT_nominal, np.float64).reshape(n, 3)
    Qn = (None if quat_WT_nominal is None
          else np.broadcast_to(np.asarray(quat_WT_nominal, np.float64), (n, 4)))
    st = process_init(params) if state is None else state
    rows: list[ProcessOutputs] = []
    # Steps from integer nanoseconds, as the node computes them (bit-identical runs).
    ns = np.round(tt * 1e9).astype(np.int64)
    for i in range(n):
        if i > 0:
            dt = int(ns[i] - ns[i - 1]) * 1e-9
        elif math.isfinite(st.t):
            dt = int(ns[0] - round(st.t * 1e9)) * 1e-9
        else:
            dt = int(ns[1] - ns[0]) * 1e-9 if n > 1 else 1e-3
        out, st = process_step(params, st, t=float(tt[i]), p_WT=P[i], quat_WT=Q[i],
                               V_WT=V[i], spindle_speed=float(W[i]), dt=float(dt),
                               p_WT_nominal=None if Pn is None else Pn[i],
                               quat_WT_nominal=None if Qn is None else Qn[i])
        rows.append(out)
    series: dict[str, NDArray[np.generic]] = {
        'F_T_T': np.array([r.F_T_T for r in rows]).reshape(n, 6),
        'n_W': np.array([r.n_W for r in rows]).reshape(n, 3),
        'phase': np.array([r.phase for r in rows], dtype=object),
        'fault': np.array([r.fault for r in rows], dtype=object),
    }
    for key in ('t', 'k_d', 'c_d', 'plunge_depth', 'plunge_depth_nominal',
                'plunge_depth_compensated', 'plunge_rate', 'temperature'):
        series[key] = np.array([getattr(r, key) for r in rows], dtype=np.float64)
    series['force_axial'] = -np.asarray(series['F_T_T'], dtype=np.float64)[:, 2]
    return series, st
