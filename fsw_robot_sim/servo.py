"""KUKA-like joint servo on the motor side, with fine interpolation (thesis §5.6.2–5.6.3).

Cascade per joint, sampled at the servo rate (the integration step)::

    theta_d, w_d  = fine interpolation of the IPO setpoints (cubic Hermite over one IPO cycle)
    w_ref = w_d + k_p (theta_d - theta)                           position loop (P)
    tau   = k_v (w_ref - theta') + k_i ∫(w_ref - theta') dt + G(theta_d)   velocity PI + gravity ff
    tau_m = clip(tau, ±tau_motor_max)                             (integrator frozen while clipped)

``theta`` is the motor angle in joint units (motor encoder / gear ratio), as on a real KUKA
controller: the servo never sees the link-side deflection.

Fine interpolation: when a new IPO setpoint ``(q_k, v_k)`` arrives at servo time ``t_a``, the
interpolator runs a cubic Hermite segment from its current setpoint (position and velocity) to
``(q_k, v_k)`` over ``ipo_period``; after the segment it holds ``q_k`` with zero velocity until
the next setpoint. With no setpoint ever received it holds the initial position.

This module is a pure core (numpy).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


@dataclass(frozen=True)
class InterpolatorState:
    """Current Hermite segment: from ``(q_a, v_a)`` at ``t_a`` to ``(q_b, v_b)`` at ``t_b``.

    ``W`` (derived, 4 × 12) holds the segment in monomial form: ``[1, u, u², u³] @ W`` is
    ``[q_d, v_d]`` at ``u = (t − t_a) / T`` (one small matmul per servo sample).
    """

    t_a: float
    t_b: float
    q_a: Array
    v_a: Array
    q_b: Array
    v_b: Array
    W: Array = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        T = self.t_b - self.t_a
        if T > 0.0:
            # Per joint in plain floats (the same IEEE operations, in the same order, as the
            # array expressions c2 = 3 dq - T (2 v_a + v_b), c3 = -2 dq + T (v_a + v_b);
            # a third of their cost at one segment per exchange).
            qa, va = self.q_a.tolist(), self.v_a.tolist()
            qb, vb = self.q_b.tolist(), self.v_b.tolist()
            if not len(qa) == len(va) == len(qb) == len(vb) == 6:
                raise ValueError(f'interpolator segment needs 6 joint values, got q_a '
                                 f'{len(qa)}, v_a {len(va)}, q_b {len(qb)}, v_b {len(vb)}')
            r0, r1, r2, r3 = [0.0] * 12, [0.0] * 12, [0.0] * 12, [0.0] * 12
            s2, s3 = 2.0 / T, 3.0 / T
            for j in range(len(qa)):
                dq = qb[j] - qa[j]
                c2 = 3.0 * dq - T * (2.0 * va[j] + vb[j])
                c3 = -2.0 * dq + T * (va[j] + vb[j])
                r0[j], r1[j], r2[j], r3[j] = qa[j], T * va[j], c2, c3
                r0[j + 6], r1[j + 6], r2[j + 6] = va[j], s2 * c2, s3 * c3
            W = np.array(r0 + r1 + r2 + r3).reshape(4, 12)  # faster than from nested rows
        else:
            W = np.zeros((4, 12))
        object.__setattr__(self, 'W', W)

    @property
    def holding(self) -> bool:
        """True when the segment is degenerate (a hold from its start)."""
        return not self.t_b - self.t_a > 0.0


def interpolator_hold(t: float, q: Array) -> InterpolatorState:
    """Interpolator holding ``q`` from time ``t``."""
    z = np.zeros_like(q)
    return InterpolatorState(t_a=t, t_b=t, q_a=q.copy(), v_a=z, q_b=q.copy(), v_b=z.copy())


def interpolator_segment(t_a: float, t_b: float, q_a: Array, v_a: Array, q_b: Array,
                         v_b: Array, W: Array) -> InterpolatorState:
    """Segment whose monomial coefficients ``W`` (4 × 12) were computed elsewhere (the compiled
    plant computes them with the same operations as ``InterpolatorState.__post_init__``); the
    arrays are taken as they are, not copied."""
    s: InterpolatorState = object.__new__(InterpolatorState)
    s.__dict__.update({'t_a': t_a, 't_b': t_b, 'q_a': q_a, 'v_a': v_a, 'q_b': q_b, 'v_b': v_b,
                       'W': W})
    return s


def interpolate(s: InterpolatorState, t: float) -> tuple[Array, Array]:
    """Setpoint ``(q_d, v_d)`` at time ``t`` (Hermite on ``[t_a, t_b]``, then hold)."""
    T = s.t_b - s.t_a
    if t > s.t_b + 1e-9 or T <= 0.0:
        return s.q_b, np.zeros_like(s.q_b)
    u = max(0.0, (t - s.t_a) / T)
    qv = np.array((1.0, u, u * u, u * u * u)) @ s.W
    return qv[:6], qv[6:]


def interpolator_new_setpoint(s: InterpolatorState, t: float, q: Array, v: Array,
                              ipo_period: float) -> InterpolatorState:
    """Start a segment at ``t`` from the current setpoint to ``(q, v)``, ``ipo_period`` long."""
    if not ipo_period > 0.0:
        raise ValueError(f'ipo_period = {ipo_period!r} must be > 0 [s]')
    q_a, v_a = interpolate(s, t)
    return InterpolatorState(t_a=t, t_b=t + ipo_period, q_a=q_a.copy(), v_a=v_a.copy(),
                             q_b=np.array(q, dtype=np.float64), v_b=np.array(v, dtype=np.float64))


@dataclass(frozen=True)
class ServoGains:
    """Per-joint gains of the cascade (link-side units)."""

    kp: Array  # position loop [1/s]
    kv: Array  # velocity loop proportional [N·m·s/rad]
    ki: Array  # velocity loop integral [N·m/rad]
    tau_max: Array  # motor torque limit [N·m]


@dataclass(frozen=True)
class ServoState:
    """Velocity-loop integrator [rad] (∫ velocity error dt)."""

    integral: Array


def servo_init() -> ServoState:
    """Servo with an empty integrator."""
    return ServoState(integral=np.zeros(6))


def servo_step(g: ServoGains, state: ServoState, *, q_d: Array, v_d: Array, theta: Array,
               theta_dot: Array, tau_ff: Array, dt: float) -> tuple[Array, ServoState]:
    """One servo sample: motor torque and new integrator state.

    Parameters
    ----------
    g : ServoGains
        Gains and torque limits.
    state : ServoState
        Integrator.
    q_d, v_d : ndarray (6,)
        Interpolated setpoint [rad, rad/s].
    theta, theta_dot : ndarray (6,)
        Measured motor position and velocity, joint units [rad, rad/s].
    tau_ff : ndarray (6,)
        Torque feedforward (gravity at the setpoint) [N·m].
    dt : float
        Servo period [s].

    Returns
    -------
    tau_m : ndarray (6,)
        Motor torque, link side, clipped to ±tau_max [N·m].
    state : ServoState
        Updated integrator (not integrated on saturated joints: anti-windup).
    """
    tau, integral = servo_law(g, state.integral, q_d=q_d, v_d=v_d, theta=theta,
                              theta_dot=theta_dot, tau_ff=tau_ff, dt=dt)
    return tau, ServoState(integral=integral)


def servo_law(g: ServoGains, integral: Array, *, q_d: Array, v_d: Array, theta: Array,
              theta_dot: Array, tau_ff: Array, dt: float) -> tuple[Array, Array]:
    """Array form of :func:`servo_step` (no state object): ``(tau_m, new integral)``.

    The plant's integration loop calls this once per servo sample; ``integral`` is not
    modified.
    """
    e_v = v_d - theta_dot
    e_v += g.kp * (q_d - theta)
    new = integral + dt * e_v
    tau = g.kv * e_v
    tau += g.ki * new
    tau += tau_ff
    if (np.abs(tau) > g.tau_max).any():
        # Anti-windup: saturated joints keep their integral.
        sat = np.abs(tau) > g.tau_max
        new = np.where(sat, integral, new)
        tau = np.clip(g.kv * e_v + g.ki * new + tau_ff, -g.tau_max, g.tau_max)
    return tau, new
