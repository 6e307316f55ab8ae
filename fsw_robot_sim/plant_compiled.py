"""The plant's compiled engine (``engine: compiled``): model arrays, state packing, one kernel
call per :func:`fsw_robot_sim.plant.plant_step`.

:class:`CompiledPlant` turns a ``(robot, params)`` pair into the arrays of
:mod:`fsw_robot_sim.plant_kernel`: drive and servo constants, the MDH table, sensor geometry
and the closed-form rigid model as term arrays. The closed-form model is the committed one
(``fsw_robot_sim/generated/kr500_terms.json``) when its parameter digest is the description's;
otherwise it is derived from the description at start-up (:func:`closed_form_model`, a few
seconds once per process), so a changed description never runs with stale coefficients. The
reflected rotor inertia, a constant of each diagonal element of the model's ``M``, is taken
out of it once: the flexible-joint link side sees the links only.

The plant state's public fields are views of one array (``PlantState.packed``); a state whose
fields were replaced by hand is packed again from its fields, so the fields stay the truth.

This module is a pure core (numpy, numba through the kernel module).
"""

from __future__ import annotations

from functools import lru_cache
import math
from typing import Any, Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from fsw_robot_sim import plant_kernel as kern
from fsw_robot_sim import symbolic
from fsw_robot_sim.description import build_pinocchio_model, RobotParams, X_6T, X_W0
from fsw_robot_sim.dynamics import Contact, FlexibleJointModel
from fsw_robot_sim.ft_sensor import _noise_block, FtSensorModel, FtSensorState
from fsw_robot_sim.servo import interpolator_segment, InterpolatorState, ServoGains, ServoState
from fsw_robot_sim.symbolic import Mono, SymbolicModel
from launch_scripts.common.frozen import frozen_replace

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]
_HISTORY = 16
_NOISE_BLOCK = 4096
_ZERO_NOISE = np.zeros((_NOISE_BLOCK, 6))
_ZERO_NOISE.flags.writeable = False


def _sl(start: int, size: int) -> slice:
    return slice(start, start + size)


# Views of the kernel state and output arrays (plant_kernel's Z_* and O_* layouts).
_X, _I, _Y = _sl(kern.Z_X, 24), _sl(kern.Z_I, 6), _sl(kern.Z_Y, 6)
_QA, _VA, _QB, _VB = (_sl(kern.Z_QA + 6 * i, 6) for i in range(4))
_W, _ROW = _sl(kern.Z_W, 48), _sl(kern.Z_AX + 2, 12)
_CF, _CN, _CP0, _CV0 = (_sl(kern.Z_C + 2, 6), _sl(kern.Z_C + 10, 3), _sl(kern.Z_C + 13, 3),
                        _sl(kern.Z_C + 16, 3))
_OQ, _OV, _OTAU, _OTH, _OTHD, _OTAUM = (
    _sl(o, 6) for o in (kern.O_Q, kern.O_V, kern.O_TAU, kern.O_TH, kern.O_THD, kern.O_TAUM))
_P, _VW, _VWL, _OPN = _sl(kern.O_P, 3), _sl(kern.O_VW, 6), _sl(kern.O_VW, 3), _sl(kern.O_PN, 3)
_OQUAT, _OQUATN = _sl(kern.O_QUAT, 4), _sl(kern.O_QUATN, 4)
_OFS, _OFT = _sl(kern.O_FS, 6), _sl(kern.O_FT, 6)


@lru_cache(maxsize=8)
def closed_form_model(robot: RobotParams) -> SymbolicModel:
    """Closed-form rigid model (with rotor inertia) of ``robot``: the committed term file when
    its digest is the description's, else derived now."""
    table = symbolic.table_from_robot(robot, build_pinocchio_model(robot, armature=True)[0])
    committed = symbolic.load_terms()
    if committed.digest == table.digest():
        return committed
    return symbolic.derive(table)


def element_names() -> list[str]:
    """Kernel element order: M upper triangle row by row, then h1..h6, G1..G6."""
    names = [f'M{i + 1}{j + 1}' for i in range(6) for j in range(i, 6)]
    return names + [f'h{i + 1}' for i in range(6)] + [f'G{i + 1}' for i in range(6)]


def term_arrays(model: SymbolicModel, B: Array,
                keep: Mapping[str, Sequence[Mono]] | None = None
                ) -> tuple[Array, IntArray, IntArray, IntArray, IntArray, IntArray]:
    """``(tc, ti, te, mono, vel, pairs)`` of the kernel (:func:`plant_kernel.elements`) for
    ``model``, with ``B`` [kg·m²] taken out of the diagonal of ``M``.

    ``keep``: the monomials kept of each element (the simplified model); None keeps all. Each
    trigonometric monomial is built from a parent with one factor less, so every distinct one
    costs one product per evaluation.
    """
    var = model.var
    nt = var.n_trig
    if var.n != nt + 6 or var.n >= kern.W_SYM:
        raise ValueError(f'model with {var.n} symbols; the compiled engine takes sine/cosine '
                         f'pairs then 6 velocities, {kern.W_SYM - 1} symbols at most')
    els = dict(model.elements())
    mono_index: dict[tuple[int, ...], int] = {(0,) * nt: 0}
    mono_rows: list[tuple[int, int]] = [(-1, kern.W_SYM - 1)]
    vel_index: dict[tuple[int, ...], int] = {}
    vel_rows: list[tuple[int, int]] = []
    one = kern.W_SYM - 1

    def trig(m: tuple[int, ...]) -> int:
        i = mono_index.get(m)
        if i is None:
            k = max(a for a, e in enumerate(m) if e)
            parent = trig(tuple(e - (a == k) for a, e in enumerate(m)))
            i = mono_index[m] = len(mono_rows)
            mono_rows.append((parent, k))
        return i

    def velocity(m: tuple[int, ...]) -> int:
        i = vel_index.get(m)
        if i is None:
            f = [nt + j for j, e in enumerate(m) for _ in range(e)]
            if len(f) > 2:
                raise ValueError(f'a term of degree {len(f)} in the velocities; the compiled '
                                 'engine takes the quadratic h = C(q, v) v')
            f += [one] * (2 - len(f))
            i = vel_index[m] = len(vel_rows)
            vel_rows.append((f[0], f[1]))
        return i

    coef: list[float] = []
    idx: list[tuple[int, int]] = []
    starts = [0]
    const = (0,) * var.n
    for name in element_names():
        terms = dict(els[name])
        if keep is not None and name in keep:
            terms = {m: terms[m] for m in keep[name]}
        if name[0] == 'M' and name[1] == name[2]:
            j = int(name[1]) - 1
            terms[const] = terms.get(const, 0.0) - float(B[j])
        for m, c in terms.items():
            coef.append(float(c))
            idx.append((trig(m[:nt]), velocity(m[nt:])))
        starts.append(len(coef))
    pairs = np.zeros((len(var.pairs), 6), dtype=np.int64)
    for p, joints in enumerate(var.pairs):
        pairs[p, list(joints)] = 1
    return (np.array(coef), np.array(idx, dtype=np.int64).reshape(-1, 2),
            np.array(starts, dtype=np.int64), np.array(mono_rows, dtype=np.int64),
            np.array(vel_rows, dtype=np.int64).reshape(-1, 2), pairs)


class CompiledPlant:
    """Arrays of one ``(robot, params)`` pair and the engine's step, outputs and init pieces.

    Parameters
    ----------
    robot : RobotParams
        Description.
    fm : FlexibleJointModel
        Its drive arrays (stiffness, damping, rotor inertia, friction).
    gains : ServoGains
        Servo gains and torque limits.
    sensor : FtSensorModel
        F/T sensor.
    limits : tuple of ndarray
        ``(q_min, q_max, v_max)``.
    h, ipo_period, friction_vel : float
        Integration step [s], IPO period [s], Coulomb smoothing velocity [rad/s].
    gravity_ff : bool
        Gravity feedforward on.
    exchange_steps : int
        Integration steps per exchange (the contact is re-linearised at multiples of it).
    scheme : str
        ``euler``, ``heun`` or ``rk4``.
    coupling : str
        ``stiffness``, ``stiffness_damping`` or ``hold``.
    model : SymbolicModel
        Closed-form rigid model incl. rotor inertia.
    keep : mapping, optional
        Monomials kept per element (the simplified model); None: all.
    """

    def __init__(self, robot: RobotParams, fm: FlexibleJointModel, gains: ServoGains,
                 sensor: FtSensorModel, limits: tuple[Array, Array, Array], *, h: float,
                 ipo_period: float, gravity_ff: bool, exchange_steps: int, scheme: str,
                 coupling: str, model: SymbolicModel,
                 keep: Mapping[str, Sequence[Mono]] | None = None) -> None:
        off = np.array(robot.mdh_theta_offset, dtype=np.float64)
        if np.max(np.abs(np.array(model.theta_offset) - off)) > 1e-12:
            raise ValueError(f'closed-form model theta_offset = {list(model.theta_offset)} '
                             f'differs from the description mdh_theta_offset = {off.tolist()}')
        self.drive = np.zeros((10, 6))
        self.drive[0:9] = (fm.K, fm.D, fm.Binv, fm.fv, fm.fc, gains.tau_max, gains.kp,
                           gains.kv, gains.ki)
        self.drive[9, 0:4] = (h, fm.inv_eps, 1.0 if gravity_ff else 0.0, ipo_period)
        self.limits = np.array(limits, dtype=np.float64)
        self.kin = np.zeros((6, 6))
        self.kin[0] = [math.cos(a) for a in robot.mdh_alpha]
        self.kin[1] = [math.sin(a) for a in robot.mdh_alpha]
        self.kin[2], self.kin[3], self.kin[4] = robot.mdh_d, robot.mdh_r, off
        self.X = np.array([X_W0(robot), X_6T(robot)])
        self.tc, self.ti, self.te, self.mono, self.vel, self.pairs = term_arrays(model, fm.B,
                                                                                 keep)
        self.sensor = np.zeros(40)
        self.sensor[0:36] = sensor.W_ST.ravel()
        self.sensor[36:40] = (sensor.weighs_payload, sensor.biased, sensor.noisy,
                              sensor.cutoff_hz > 0.0)
        self.sensor3 = np.zeros((4, 3, 3))
        self.sensor3[0], self.sensor3[1] = sensor.R_ST.T, sensor.C_S
        self.sensor3[2, 0, 0] = sensor.payload_mass
        self.sensor3[2, 1] = robot.gravity
        self.sensor3[3, 0], self.sensor3[3, 1] = sensor.bias[:3], sensor.bias[3:]
        self.noise_std = np.array(sensor.noise_std, dtype=np.float64)
        self.cutoff_hz = sensor.cutoff_hz
        self.noisy = sensor.noisy
        self.K = fm.K
        self.h = h
        self.m = exchange_steps
        self.scheme = kern.SCHEMES.index(scheme)
        self.coupling = coupling
        self._ft_a: dict[float, float] = {}
        self._in = np.zeros((6, 6))        # inputs: q, v, F_T_T, n_W, p0, v0 (scratch)
        self.pf, self.pi = kern.pack_model(self.drive, self.limits, self.kin, self.X, self.tc,
                                           self.ti, self.te, self.mono, self.vel, self.pairs,
                                           self.sensor, self.sensor3, self.noise_std,
                                           self.m, self.scheme)
        # Load (from numba's cache, else compile) the exchange kernel now: a live plant's first
        # paced step must not wait for it.
        z = np.zeros(kern.NZ)
        kern.exchange(self.pf, self.pi, z, self._in, _ZERO_NOISE, 0, 0, 0, 0, np.zeros(kern.NZ),
                      np.zeros(kern.NOUT))

    # --- model pieces -----------------------------------------------------------------------

    def gravity(self, q: Array) -> Array:
        """``G(q)`` [N·m] of the closed-form model (6,)."""
        out = np.zeros(6)
        kern.gravity(self.kin, self.tc, self.ti, self.te, self.mono, self.vel, self.pairs,
                     np.array(q, dtype=np.float64), out)
        return out

    def link_dynamics(self, q: Array, v: Array, tau_s: Array, F_T_T: Array | None = None
                      ) -> tuple[Array, Array, Array]:
        """``(M(q), h(q, v) + G(q), q'')`` of the link side under joint torque ``tau_s`` [N·m]
        and tool wrench ``F_T_T`` (tool frame, about the TCP)."""
        M, hg, qdd = np.zeros((6, 6)), np.zeros(6), np.zeros(6)
        F = np.zeros(6) if F_T_T is None else np.array(F_T_T, dtype=np.float64)
        kern.link_dynamics(self.pf, self.pi, np.array(q, dtype=np.float64),
                           np.array(v, dtype=np.float64), np.array(tau_s, dtype=np.float64),
                           F, F_T_T is not None, M, hg, qdd)
        return M, hg, qdd

    def static_equilibrium(self, theta: Array, *, tol: float = 1e-12,
                           max_iter: int = 100) -> Array:
        """``q`` with ``K (theta − q) = G(q)`` (``FlexibleJointModel.static_equilibrium``)."""
        q = np.array(theta, dtype=np.float64)
        for _ in range(max_iter):
            q_new = theta - self.gravity(q) / self.K
            if float(np.max(np.abs(q_new - q))) < tol:
                return np.asarray(q_new)
            q = q_new
        raise RuntimeError(f'static equilibrium did not converge in {max_iter} iterations')

    def ft_coefficient(self, dt: float) -> float:
        """Low-pass coefficient ``1 − e^{−2π f_c dt}`` of a sensor sample ``dt`` apart."""
        a = self._ft_a.get(dt)
        if a is None:
            a = 1.0 - math.exp(-2.0 * math.pi * self.cutoff_hz * dt) if self.cutoff_hz else 1.0
            self._ft_a[dt] = a
        return a

    # --- state ------------------------------------------------------------------------------

    def pack(self, *, x: Array, integral: Array, interp: InterpolatorState,
             contact: Contact | None, axial: tuple[float, Array] | None, y: Array) -> Array:
        """The kernel state ``z`` of these fields (feedforward recomputed at the segment ends)."""
        z = np.zeros(kern.NZ)
        z[kern.Z_X:kern.Z_X + 24] = x
        z[kern.Z_I:kern.Z_I + 6] = integral
        z[kern.Z_TA], z[kern.Z_TB] = interp.t_a, interp.t_b
        o = kern.Z_QA
        z[o:o + 6], z[o + 6:o + 12] = interp.q_a, interp.v_a
        z[o + 12:o + 18], z[o + 18:o + 24] = interp.q_b, interp.v_b
        z[kern.Z_W:kern.Z_W + 48] = np.asarray(interp.W).ravel()
        if self.drive[9, 2] != 0.0:
            G_b = self.gravity(interp.q_b)
            G_a = self.gravity(interp.q_a) if interp.t_b - interp.t_a > 0.0 else G_b
            z[kern.Z_GA:kern.Z_GA + 6], z[kern.Z_GA + 6:kern.Z_GA + 12] = G_a, G_b
        if contact is not None:
            c = kern.Z_C
            z[c] = 1.0
            z[c + 2:c + 8] = contact.F_T_T
            if contact.linearised:
                assert contact.n_W is not None and contact.p0 is not None
                assert contact.v0 is not None
                z[c + 1], z[c + 8], z[c + 9] = 1.0, contact.k_d, contact.c_d
                z[c + 10:c + 13], z[c + 13:c + 16] = contact.n_W, contact.p0
                z[c + 16:c + 19] = contact.v0
        if axial is not None:
            z[kern.Z_AX], z[kern.Z_AX + 1] = 1.0, axial[0]
            z[kern.Z_AX + 2:kern.Z_AX + 14] = axial[1]
        z[kern.Z_Y:kern.Z_Y + 6] = y
        return z

    def state_z(self, state: Any) -> Array:
        """``state.packed`` when the fields are still its views, else the fields packed."""
        p = state.packed
        if (p is not None and state.x.base is p[0] and state.servo.integral.base is p[0]
                and state.ft.y.base is p[0] and state.interp is p[1]
                and state.contact is p[2] and state.axial is p[3]):
            z: Array = p[0]
            return z
        return self.pack(x=state.x, integral=state.servo.integral, interp=state.interp,
                         contact=state.contact, axial=state.axial, y=state.ft.y)

    def outputs(self, z: Array) -> tuple[Array, Array]:
        """Kernel output array of the state ``z`` (sensor slot: the filter output in ``z``) and
        the tool orientation ``R_WT``."""
        out = np.zeros(kern.NOUT)
        Rj = np.zeros((7, 3, 3))
        pj = np.zeros((7, 3))
        kern.outputs(self.drive, self.kin, self.X, z, Rj, pj, out)
        out[_OFS] = z[_Y]
        return out, Rj[6].copy()

    def initial_motion(self, *, x: Array, integral: Array,
                       interp: InterpolatorState) -> tuple[Array, Array, Array]:
        """``(p_WT, R_WT, V_WT)`` of a state without contact (for ``plant_init``)."""
        z = self.pack(x=x, integral=integral, interp=interp, contact=None, axial=None,
                      y=np.zeros(6))
        out, R = self.outputs(z)
        return out[_P].copy(), R, out[_VW].copy()

    def with_views(self, state: Any) -> Any:
        """``state`` with ``x``, the servo integral and the sensor output as views of its
        packed kernel state."""
        z = self.state_z(state)
        return frozen_replace(state, x=z[_X], servo=ServoState(integral=z[_I]),
                              ft=frozen_replace(state.ft, y=z[_Y]),
                              packed=(z, state.interp, state.contact, state.axial))

    def plant_outputs(self, state: Any, *, t: float, tau_m: Array | None, clamped: bool,
                      cls: type) -> Any:
        """``plant_outputs`` of the compiled engine: the outputs of ``state`` as ``cls``."""
        o, _ = self.outputs(self.state_z(state))
        tau = o[_OTAU]
        return cls(t=t, q=o[_OQ], v=o[_OV], tau=tau, theta=o[_OTH], theta_dot=o[_OTHD],
                   tau_m=tau.copy() if tau_m is None else tau_m, p_WT=o[_P],
                   quat_WT=o[_OQUAT], V_WT=o[_VW], p_WT_nominal=o[_OPN],
                   quat_WT_nominal=o[_OQUATN], F_S_S=state.ft.y.copy(), F_T_T=o[_OFT],
                   clamped=clamped)

    # --- one exchange -----------------------------------------------------------------------

    def step(self, state: Any, command: Any, wrench: Any, n: int, dt: float,
             classes: tuple[type, type]) -> tuple[Any, Any]:
        """``plant_step`` of the compiled engine (arguments checked as in the reference)."""
        z0 = self.state_z(state)
        k0 = state.k
        inp = self._in
        flags = 0
        new_cmd = command is not None and command.t > state.last_cmd_t
        if new_cmd:
            _copy6(inp[0], 'command.q', command.q)
            _copy6(inp[1], 'command.v', command.v)
            flags = kern.NEW_COMMAND
        linear = False
        if wrench is not None:
            flags |= kern.NEW_WRENCH
            _copy6(inp[2], 'wrench.F_T_T', wrench.F_T_T)
            coupling = self.coupling
            cd = float(wrench.c_d) if coupling == 'stiffness_damping' else 0.0
            kd = 0.0 if coupling == 'hold' else float(wrench.k_d)
            linear = wrench.n_W is not None and (kd != 0.0 or cd != 0.0)
            if linear:
                n_W = wrench.n_W
                if not (isinstance(n_W, np.ndarray) and n_W.shape == (3,)):
                    n_W = np.asarray(n_W, dtype=np.float64)
                    if n_W.shape != (3,):
                        raise ValueError(f'wrench.n_W = {n_W.tolist()} must be 3 finite '
                                         'values')
                inp[3, 0:3] = n_W
                inp[3, 3], inp[3, 4] = kd, cd
                # The pose the process answered: the published sample nearest to the wrench
                # stamp; samples are at least one step apart, so within half a step of the
                # newest it is the newest (in lockstep and direct runs, always).
                history = state.history
                last = history[-1]
                if abs(last[0] - wrench.t) < 0.5 * self.h:
                    _, p0, v0 = last
                else:
                    _, p0, v0 = min(history, key=lambda e: abs(e[0] - wrench.t))
                inp[4, 0:3], inp[5, 0:3] = p0, v0
            else:
                inp[3, 3], inp[3, 4] = 0.0, 0.0
        ft = state.ft
        sample = ft.sample
        if self.noisy:
            noise, row = _noise_block(ft.seed, sample // _NOISE_BLOCK), sample % _NOISE_BLOCK
        else:
            noise, row = _ZERO_NOISE, 0
        a = self._ft_a.get(dt)
        inp[5, 5] = self.ft_coefficient(dt) if a is None else a
        z = np.empty(kern.NZ)
        out = np.empty(kern.NOUT)
        status = kern.exchange(self.pf, self.pi, z0, inp, noise, k0, n, flags, row, z, out)
        if status > 1:
            _raise_bad(status, command, wrench)
        outputs_cls, state_cls = classes
        interp = state.interp
        if new_cmd:
            interp = interpolator_segment(float(z[kern.Z_TA]), float(z[kern.Z_TB]), z[_QA], z[_VA],
                                          z[_QB], z[_VB], z[_W].reshape(4, 12))
        contact, held = state.contact, state.wrench
        if wrench is not None:
            held = wrench
            contact = _new(Contact, {'F_T_T': z[_CF], 'k_d': kd, 'c_d': cd, 'n_W': z[_CN],
                                     'p0': z[_CP0], 'v0': z[_CV0]}
                           if linear else {'F_T_T': z[_CF], 'k_d': 0.0, 'c_d': 0.0,
                                           'n_W': None, 'p0': None, 'v0': None})
        axial = (float(z[kern.Z_AX + 1]), z[_ROW]) if z[kern.Z_C + 1] != 0.0 else None
        k = k0 + n
        t = k * self.h
        p, V = out[_P], out[_VW]
        history = (state.history + ((t, p, out[_VWL]),))[-_HISTORY:]
        x = z[_X]
        new = _new(state_cls, {
            'k': k, 'x': x, 'interp': interp,
            'servo': _new(ServoState, {'integral': z[_I]}),
            'ft': _new(FtSensorState, {'y': z[_Y], 'seed': ft.seed, 'sample': sample + 1}),
            'last_cmd_t': command.t if new_cmd else state.last_cmd_t,
            'wrench': held, 'contact': contact, 'history': history, 'axial': axial,
            'packed': (z, interp, contact, axial)})
        outputs = _new(outputs_cls, {
            't': t, 'q': out[_OQ], 'v': out[_OV], 'tau': out[_OTAU], 'theta': out[_OTH],
            'theta_dot': out[_OTHD], 'tau_m': out[_OTAUM], 'p_WT': p, 'quat_WT': out[_OQUAT],
            'V_WT': V, 'p_WT_nominal': out[_OPN], 'quat_WT_nominal': out[_OQUATN],
            'F_S_S': out[_OFS], 'F_T_T': out[_OFT], 'clamped': bool(status & kern.CLAMPED)})
        return outputs, new


def _new(cls: type, fields: dict[str, Any]) -> Any:
    """Instance of the frozen dataclass ``cls`` with every field in ``fields`` (no
    ``__post_init__``: ``launch_scripts.common.frozen.frozen_new`` without its checks; the
    field names are those of the class, a test compares the objects with init-built ones)."""
    obj: Any = object.__new__(cls)
    obj.__dict__.update(fields)
    return obj


def _copy6(dst: Array, name: str, value: Any) -> None:
    """``dst[:] = value`` for 6 values (finiteness is checked by the kernel)."""
    if isinstance(value, np.ndarray) and value.shape == (6,):
        dst[:] = value
        return
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape != (6,):
        raise ValueError(f'{name} = {np.asarray(value).tolist()} must be 6 finite values')
    dst[:] = arr


def _raise_bad(status: int, command: Any, wrench: Any) -> None:
    if status & kern.BAD_Q:
        name, value = 'command.q', command.q
    elif status & kern.BAD_V:
        name, value = 'command.v', command.v
    elif status & kern.BAD_F:
        name, value = 'wrench.F_T_T', wrench.F_T_T
    else:
        raise ValueError(f'wrench.n_W = {np.asarray(wrench.n_W).tolist()} must be 3 finite '
                         'values, not all zero')
    n = 6
    raise ValueError(f'{name} = {np.asarray(value).tolist()} must be {n} finite values')


__all__ = ['CompiledPlant', 'closed_form_model', 'term_arrays', 'element_names']
