"""Online deflection compensator (pure core of the ``deflection_compensator`` node).

At every RSI cycle it estimates the TCP deflection ``ΔX_T`` in the tool frame and outputs the
tool x-y correction that cancels it, for the trajectory generator's ``compensation_T`` input
(added to the force controller's tool-z correction). Two estimators:

``compliance``
    From the measured F/T wrench and the compliance model of the posture
    (``fsw_robot_sim.compliance``): ``ΔX = C F + gravity sag``, with the sensor's wrench moved
    to the TCP and the sag of links and spindle head from the rigid model (the tared sensor does
    not see the weight). Exact for the model; an error of the joint stiffness scales it.
``joint_deflection``
    From the motor-vs-link difference (``/motor_states`` vs ``/joint_states``, as LCFC's
    observer estimates it): ``ΔX = p_WT(q) − p_WT(theta)`` by forward kinematics; needs no
    stiffness and sees what the compliance model leaves out (a stiffness error, dynamics).

What the program's pre-deformation already does (``offset_T``, when the offline compensation
runs too) is taken off the estimate, so only the residual is corrected; the residual is
multiplied by ``gain`` (0: the node corrects nothing and the offline program acts alone) and
low-passed (first order, ``filter_time_constant``: the spindle-rate force vibration and the
robot's modes stay out of the path). Given the programmed travel
(``travel_T``), only the part across it is corrected while the tool travels in the tool plane
(as the offline planner does): along the travel the deflection is a lag, up to 1.5 mm when the
traverse force builds up along the soft radial direction, that changes nothing on the seam and
would be chased at every weld start. The correction is clamped per
axis to ``correction_max`` and its change per cycle to ``correction_rate_max · dt``. A cycle
without a valid input holds the last target for ``hold_time``; after that the target is 0 and
the correction returns to 0 at the rate bound (the filter restarts from 0).

Stability. With the observer the loop through the robot is stable for filter time constants
of 0.03 s and more (measured on the short weld; 0.02 s and less excite the arm's 8-20 Hz modes
through the dynamic part of ``q − theta``). The compliance estimator closes a second loop
through the process: while the tool does not travel (plunge, dwell) the in-plane process force
opposes any in-plane motion with a steep gain (the traverse force's ``tanh(v / 1 mm/s)``), the
compensator's own motion raises it, its estimate follows, and the correction oscillates at the
rate bound (F/T in-plane force std 260-600 N during the plunge of the linear weld, against 2 N
without compensation); in the weld the travel dominates and it is well behaved. Hence the
observer is the default.

Why only x-y: along the tool axis the force controller holds the axial force; a second loop on
the same axis would fight it. In the weld posture the tool axis is vertical, so the vertical
deviation under force control is the force loop's (it stays within 0.03 mm on the linear weld);
outside force control the vertical sag is the offline planner's business (position-controlled
motions, known in advance). Bad input (NaN, wrong shape, a force above ``force_max``, joints
outside their limits, a joint deflection above ``joint_deflection_max``) raises ``ValueError``
before the state changes, so the node can drop and count it.

Frames: W world, S ft_sensor, T tool. This module is a pure core (numpy, pinocchio, the numba
kernels of ``fsw_robot_sim.deflection_kernel``).
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from fsw_robot_sim.compliance import (check_q, compliance_model, ComplianceModel,
                                      IdentifiedModel, tcp_deflection, tool_wrench_from_sensor)
from fsw_robot_sim.deflection_kernel import correction, joint_estimate
from fsw_robot_sim.description import RobotParams
from fsw_robot_sim.trajectory_kernel import limit_rate
from launch_scripts.common.paramspec import param

Array = NDArray[np.float64]
NODE_NAME = 'deflection_compensator'
CONFIG_NAME = 'deflection_compensator.yaml'
ESTIMATORS = ('compliance', 'joint_deflection')


@dataclass(frozen=True)
class CompensatorParams(IdentifiedModel):
    """Online compensator parameters (section ``deflection_compensator``); the identified
    model's two (:class:`fsw_robot_sim.compliance.IdentifiedModel`) come first."""

    estimator: str = param('joint_deflection', unit='', choices=ESTIMATORS,
                           desc='deflection from the motor-vs-link joint difference, or from the '
                           'F/T wrench and the compliance model',
                           source='[lit: Qin, Leonard, Abba 2016, state estimation of the '
                           'flexible-joint robot; est: stable at the plunge, see the module '
                           'docstring]')
    gravity: bool = param(True, unit='', desc='compliance estimator: add the gravity sag of '
                          'links, sensor and spindle head (the tared sensor does not see it)',
                          source='[est: the sag is about half of the in-plane deflection of '
                          'the weld posture]')
    filter_time_constant: float = param(0.05, unit='s', lo=0.0, hi=10.0,
                                        desc='first-order low-pass of the deflection estimate '
                                        '(0: none)',
                                        source='[est: short weld, observer: 0.03-0.1 s cut the '
                                        'lateral RMS by 94-96 %, 0.02 s excites the arm modes]')
    gain: float = param(1.0, unit='1', lo=0.0, hi=2.0,
                        desc='fraction of the residual deflection (what the program offset '
                        'leaves) compensated; 0: the offline program alone',
                        source='[est: full compensation]')
    correction_max: tuple[float, ...] = param(
        (0.004, 0.004), unit='m', lo=0.0, hi=0.05,
        desc='bound of the correction per tool axis [x, y]',
        source='[est: as the trajectory generator compensation_max]')
    correction_rate_max: tuple[float, ...] = param(
        (0.005, 0.005), unit='m/s', lo=0.0, hi=1.0,
        desc='bound of the correction rate per tool axis [x, y]',
        source='[est: as the trajectory generator compensation_rate_max]')
    hold_time: float = param(0.02, unit='s', lo=0.0, hi=10.0,
                             desc='a missing input holds the last target this long, then the '
                             'target is 0',
                             source='[est: 5 RSI cycles of a 4 ms stream]')
    force_max: float = param(20000.0, unit='N', lo=1.0, hi=1.0e6,
                             desc='largest F/T force accepted (a larger one is refused)',
                             source='[est: twice the 10 kN a heavy serial robot tops out at]')
    torque_max: float = param(2000.0, unit='N*m', lo=1.0, hi=1.0e6,
                              desc='largest F/T torque accepted (a larger one is refused)',
                              source='[est: 20x the 60 N*m spindle torque, lever arms of the '
                              '0.45 m spindle head included]')
    joint_deflection_max: float = param(0.02, unit='rad', lo=1.0e-5, hi=1.0,
                                        desc='largest |link - motor| joint difference accepted',
                                        source='[est: 15x the 1.3e-3 rad gravity deflection of '
                                        'A2 in the weld posture]')


class CompensatorState(NamedTuple):
    """State between cycles (immutable).

    Attributes
    ----------
    model : ComplianceModel
        Compliance model of the robot description (built once).
    y : ndarray (2,)
        Filtered correction target [m, tool x-y].
    c : ndarray (2,)
        Correction applied at the last cycle [m].
    t_valid : float or None
        Time of the last valid input [s].
    t_last : float or None
        Time of the last call [s].
    counters : dict
        ``steps``, ``missing``, ``stale``, ``saturated``.
    """

    model: ComplianceModel
    y: Array
    c: Array
    t_valid: float | None = None
    t_last: float | None = None
    counters: tuple[tuple[str, int], ...] = (('steps', 0), ('missing', 0), ('stale', 0),
                                             ('saturated', 0))


@dataclass(frozen=True, eq=False)
class CompensatorOutputs:
    """One cycle's result.

    Attributes
    ----------
    t : float
        [s].
    correction_T : ndarray (3,)
        Correction [m, tool frame], z = 0.
    deflection_T : ndarray (3,) or None
        This cycle's deflection estimate [m, tool frame] (None without a valid input).
    saturated : bool
        The correction was clamped in value or rate.
    stale : bool
        No valid input for longer than ``hold_time`` (target 0).
    """

    t: float
    correction_T: Array
    deflection_T: Array | None
    saturated: bool
    stale: bool


def compensator_init(robot: RobotParams, params: CompensatorParams) -> CompensatorState:
    """Initial state: no correction, no input yet (the compiled cycle loaded now: a live
    compensator's first cycle must not wait for it)."""
    if not isinstance(params, CompensatorParams):
        raise TypeError(f'params must be CompensatorParams, got {type(params).__name__}')
    cm = compliance_model(robot, identified_model(params))
    z2, q = np.zeros(2), 0.5 * (cm.q_min + cm.q_max)
    limit_rate(z2, z2, z2, z2, 0.004, np.empty(2))
    joint_estimate(cm.kin, q, q, np.zeros(3), cm.R_ST, cm.C_id, cm.identified, np.empty(3))
    correction(np.zeros(3), z2, np.zeros(3), False, 1.0, 1.0, z2, z2, z2, z2, 0.004,
               np.empty(2), np.empty(2))
    return CompensatorState(model=cm, y=z2, c=np.zeros(2))


def identified_model(params: IdentifiedModel) -> IdentifiedModel:
    """The :class:`IdentifiedModel` part of ``params`` (a subclass instance, e.g. the
    compensator's)."""
    return IdentifiedModel(identified_compliance_T=params.identified_compliance_T,
                           identified_sag_T=params.identified_sag_T)


# What the kernels get for an absent input (never written: a writable array, so that numba
# compiles one signature for present and absent inputs).
_NO_VECTOR3 = np.zeros(3)
_NO_VECTOR2 = np.zeros(2)


def _finite(value: Any, name: str, n: int, unit: str) -> Array:
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape != (n,) or not math.isfinite(float(arr.sum())):
        raise ValueError(f'{name} = {np.asarray(value).tolist()} must be {n} finite values '
                         f'[{unit}]')
    return arr


def _checked_wrench(params: CompensatorParams, F_S_S: Any) -> Array:
    """The F/T wrench as 6 finite values within ``force_max`` / ``torque_max``."""
    F = _finite(F_S_S, 'F_S_S', 6, 'N, N*m')
    f = math.sqrt(float(F[:3] @ F[:3]))
    m = math.sqrt(float(F[3:] @ F[3:]))
    if f > params.force_max:
        raise ValueError(f'F_S_S force {f:.6g} N exceeds force_max = {params.force_max:g} N')
    if m > params.torque_max:
        raise ValueError(f'F_S_S torque {m:.6g} N*m exceeds torque_max = '
                         f'{params.torque_max:g} N*m')
    return F


def estimate_deflection(params: CompensatorParams, cm: ComplianceModel, *,
                        F_S_S: Any | None, q: Any | None, q_motor: Any | None
                        ) -> Array | None:
    """Deflection estimate ``ΔX_T`` (3,) [m, tool frame of the motor posture], or None when the
    estimator's inputs are not all given.

    Raises
    ------
    ValueError
        On bad input (module docstring), naming the argument, the value and the limit.
    """
    if params.estimator == 'compliance':
        posture = q_motor if q_motor is not None else q
        if F_S_S is None or posture is None:
            return None
        F = _checked_wrench(params, F_S_S)
        theta = check_q(cm, posture, 'q_motor' if q_motor is not None else 'q')
        F_T = tool_wrench_from_sensor(cm, F)
        out: Array = tcp_deflection(cm, theta, F_T_T=F_T, gravity=params.gravity,
                                    frame='tool')[:3]
        return out
    if q is None or q_motor is None:
        return None
    if cm.identified and F_S_S is None:
        return None
    ql = check_q(cm, q, 'q')
    theta = check_q(cm, q_motor, 'q_motor')
    dq = float(np.abs(ql - theta).max())
    if dq > params.joint_deflection_max:
        raise ValueError(f'|q - q_motor| = {dq:.6g} rad exceeds joint_deflection_max = '
                         f'{params.joint_deflection_max:g} rad')
    # The joints are measured; what identification found beyond them comes from the wrench
    # (the unloaded offset is in the joint measurement already: no sag term).
    f_S = _checked_wrench(params, F_S_S)[:3] if cm.identified else _NO_VECTOR3
    out = np.empty(3)
    # Fresh arrays: inputs may be read-only views (a direct run hands the plant's outputs
    # over as they are), which numba types apart; one signature, the one compensator_init
    # loads.
    joint_estimate(cm.kin, np.array(ql), np.array(theta), np.array(f_S), cm.R_ST, cm.C_id,
                   cm.identified, out)
    return out


def compensator_step(params: CompensatorParams, state: CompensatorState, *, t: float,
                     F_S_S: Any | None = None, q: Any | None = None,
                     q_motor: Any | None = None, offset_T: Any | None = None,
                     travel_T: Any | None = None,
                     dt: float) -> tuple[CompensatorOutputs, CompensatorState]:
    """One compensator cycle.

    Parameters
    ----------
    params : CompensatorParams
    state : CompensatorState
    t : float
        Sim time of the cycle [s] (non-decreasing).
    F_S_S : (6,) array, optional
        Newest F/T wrench on the tool, sensor frame about its origin [N, N·m] (None: no new
        sample).
    q : (6,) array, optional
        Newest link-side joint positions [rad] (``/joint_states``).
    q_motor : (6,) array, optional
        Newest motor-side joint positions [rad, joint units] (``/motor_states``).
    offset_T : (2,) or (3,) array, optional
        Pre-deformation the program applies now [m, tool x-y] (offline compensation).
    travel_T : (3,) array, optional
        Programmed TCP velocity in the tool frame [m/s]: with an in-plane part above 10 % of
        it (and 1 µm/s) only the correction across it is made.
    dt : float
        Cycle [s], > 0.

    Returns
    -------
    (CompensatorOutputs, CompensatorState)

    Raises
    ------
    ValueError
        On bad input (module docstring); the state is unchanged.
    """
    if not (math.isfinite(t) and math.isfinite(dt) and dt > 0.0):
        raise ValueError(f't = {t!r}, dt = {dt!r}: t must be finite and dt a finite period '
                         '> 0 s')
    if state.t_last is not None and t < state.t_last:
        raise ValueError(f't = {t!r} s is before the previous cycle {state.t_last!r} s')
    o = _NO_VECTOR2
    if offset_T is not None:
        arr = np.asarray(offset_T, dtype=np.float64)
        if arr.shape not in ((2,), (3,)) or not math.isfinite(float(arr.sum())):
            raise ValueError(f'offset_T = {arr.tolist()} must be 2 finite values [m] '
                             '(tool x, y)')
        o = np.array(arr[:2])   # a fresh array (as for joint_estimate)
    vel = _NO_VECTOR3 if travel_T is None else np.array(_finite(travel_T, 'travel_T', 3, 'm/s'))
    d = estimate_deflection(params, state.model, F_S_S=F_S_S, q=q, q_motor=q_motor)
    cnt = dict(state.counters)
    cnt['steps'] += 1
    y, t_valid = state.y, state.t_valid
    stale = False
    c_max, rate_max = np.array(params.correction_max), np.array(params.correction_rate_max)
    c_new = np.empty(2)
    if d is not None:
        tau = params.filter_time_constant
        a = 1.0 if tau <= 0.0 or t_valid is None else 1.0 - math.exp(-dt / tau)
        y = np.empty(2)
        saturated = correction(d, o, vel, travel_T is not None, float(params.gain), a,
                               state.y, state.c, c_max, rate_max, float(dt), y, c_new)
        t_valid = t
    else:
        cnt['missing'] += 1
        if t_valid is None or t - t_valid > params.hold_time + 1e-12:
            stale = True
            cnt['stale'] += 1
            y = np.zeros(2)
        saturated = limit_rate(y, state.c, c_max, rate_max, dt, c_new)
    cnt['saturated'] += int(saturated)
    out = CompensatorOutputs(t=t, correction_T=np.array((c_new[0], c_new[1], 0.0)),
                             deflection_T=d, saturated=saturated, stale=stale)
    return out, CompensatorState(state.model, y, c_new, t_valid, t, tuple(cnt.items()))


__all__ = ['CompensatorParams', 'CompensatorState', 'CompensatorOutputs', 'compensator_init',
           'compensator_step', 'estimate_deflection', 'ESTIMATORS', 'NODE_NAME', 'CONFIG_NAME']
