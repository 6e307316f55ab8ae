"""Flexible-joint dynamics of the KR500-2MT (thesis §2.4.1–2.4.3).

Spong's model with link-side coordinates ``q`` and motor-side coordinates ``theta`` (motor angle
divided by the gear ratio, so both are joint units)::

    M(q) q'' + C(q, q') q' + G(q) = tau_s + J_T(q)^T F_T_T
    B theta''                     = tau_m - tau_s - tau_f(theta')
    tau_s = K (theta - q) + D (theta' - q')                  joint (gearbox) torque
    tau_f = f_c tanh(theta' / v_eps) + f_v theta'            smoothed Coulomb + viscous

``B = N² J_m`` is the reflected rotor inertia, ``F_T_T`` the wrench the process exerts on the
tool (tool frame, about the TCP). The link side is solved with Pinocchio's ``aba`` (the wrench
enters as an external force on joint 6, moved from the tool frame to the joint frame), so no
Jacobian is formed.

Between process messages the axial force is extrapolated with the contact linearisation the
process publishes with each wrench::

    F_axial(t) = max(0, F_axial0 + k_d n_W·(p_WT(t) - p0) + c_d n_W·(v_WT(t) - v0))
    F_T_T[2]   = -F_axial                                     (other components held)

State vector ``x = [q, v, theta, theta_dot]`` (24,). Integrators: ``rk4`` (classical
Runge–Kutta), ``heun`` (2nd order), ``euler`` (semi-implicit/symplectic Euler: velocities from
the accelerations at the start of the step, then positions with the new velocities; one
acceleration evaluation per step); one step of length ``h`` with the motor torque held
(zero-order hold from the servo).

This module is a pure core (numpy, pinocchio).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Callable, Protocol

import numpy as np
from numpy.typing import NDArray
import pinocchio as pin

from fsw_robot_sim.description import build_pinocchio_model, reflected_inertia, RobotParams

Array = NDArray[np.float64]
SCHEMES = ('rk4', 'heun', 'euler')


class LinkDynamics(Protocol):
    """Closed-form rigid dynamics (``fsw_robot_sim.simplify.Dynamics`` has this shape)."""

    def M(self, q: Array) -> Array:
        """Inertia matrix incl. the reflected rotor inertia on the diagonal [kg·m²] (6, 6)."""

    def h(self, q: Array, v: Array) -> Array:
        """Coriolis/centrifugal torques [N·m] (6,)."""

    def G(self, q: Array) -> Array:
        """Gravity torques [N·m] (6,)."""


@dataclass(frozen=True)
class Contact:
    """Process wrench on the tool and its linearisation along the plunge direction.

    Attributes
    ----------
    F_T_T : ndarray (6,)
        Wrench on the tool in the tool frame at the linearisation point [N, N·m].
    k_d, c_d : float
        ∂F_axial/∂δ [N/m] and ∂F_axial/∂δ' [N·s/m]; 0 for a held wrench.
    n_W : ndarray (3,)
        Unit world direction along which the plunge depth δ grows.
    p0, v0 : ndarray (3,)
        Tool position [m] and linear velocity [m/s] (world) the wrench was computed for.
    """

    F_T_T: Array
    k_d: float = 0.0
    c_d: float = 0.0
    n_W: Array | None = None
    p0: Array | None = None
    v0: Array | None = None

    @property
    def linearised(self) -> bool:
        """True when the axial force depends on the tool motion."""
        return (self.k_d != 0.0 or self.c_d != 0.0) and self.n_W is not None


def contact_wrench(contact: Contact, p_WT: Array, v_WT: Array) -> Array:
    """Wrench of ``contact`` with the tool at ``p_WT`` [m] moving at ``v_WT`` [m/s] (world).

    ``F_axial = max(0, F_axial0 + k_d n·(p − p0) + c_d n·(v − v0))``, ``F_T_T[2] = −F_axial``;
    the other components are held.
    """
    if not contact.linearised:
        return contact.F_T_T
    assert contact.n_W is not None and contact.p0 is not None and contact.v0 is not None
    n = contact.n_W
    f_axial = (-contact.F_T_T[2] + contact.k_d * float(n @ (p_WT - contact.p0))
               + contact.c_d * float(n @ (v_WT - contact.v0)))
    F = contact.F_T_T.copy()
    F[2] = -max(0.0, f_axial)
    return F


def _split_xyzquat(xyzq: Array) -> tuple[Array, Array]:
    """``(p, quat)`` views of Pinocchio's ``[x, y, z, qx, qy, qz, qw]``, the sign of the
    quaternion chosen so that ``qw >= 0``."""
    quat = xyzq[3:]
    if quat[3] < 0.0:
        quat = -quat
    return xyzq[:3], quat


class FlexibleJointModel:
    """Pinocchio model + data workspace and the drive arrays of one description.

    Build once per description (:func:`flexible_model` caches it); ``data`` is scratch space.

    Parameters
    ----------
    robot : RobotParams
        Description.
    friction_vel : float
        Velocity scale of the tanh-smoothed Coulomb friction [rad/s], > 0.
    friction : bool
        False switches Coulomb and viscous friction off (energy tests).
    damping : bool
        False switches the joint damping D off.
    link_dynamics : LinkDynamics, optional
        Closed-form model used for the link side and :meth:`gravity` instead of Pinocchio's
        (kinematics, the tool Jacobian and :meth:`energy` stay Pinocchio's).
    """

    def __init__(self, robot: RobotParams, *, friction_vel: float = 0.02,
                 friction: bool = True, damping: bool = True,
                 link_dynamics: LinkDynamics | None = None) -> None:
        if not friction_vel > 0.0:
            raise ValueError(f'friction_vel = {friction_vel!r} must be > 0 [rad/s]')
        self.robot = robot
        self.model, self.frame_ids = build_pinocchio_model(robot)
        self.data = self.model.createData()
        self.tool_id = self.frame_ids['tool']
        self.K = np.array(robot.joint_stiffness, dtype=np.float64)
        self.D = np.array(robot.joint_damping, dtype=np.float64) * (1.0 if damping else 0.0)
        self.B = reflected_inertia(robot)
        if np.any(self.B <= 0.0):
            raise ValueError(f'reflected rotor inertia {self.B.tolist()} must be > 0 on every '
                             'joint for the flexible-joint model')
        self.Binv = 1.0 / self.B
        self.fc = np.array(robot.coulomb) * (1.0 if friction else 0.0)
        self.fv = np.array(robot.viscous) * (1.0 if friction else 0.0)
        self.v_eps = float(friction_vel)
        self.tau_max = np.array(robot.tau_motor_max, dtype=np.float64)
        # Tool frame -> joint 6 frame for forces: f_J = X*_JT f_T (dual action matrix).
        self.X_JT_dual = np.array(self.model.frames[self.tool_id].placement.toDualActionMatrix())
        # Linear parts as matrices on x (one matvec each, cheaper than elementwise numpy ops):
        # tau_s = S x, motor acceleration = B⁻¹ tau_m + A x − (f_c/B) tanh(theta' / v_eps).
        eye = np.eye(6)
        self.S = np.hstack((-np.diag(self.K), -np.diag(self.D), np.diag(self.K), np.diag(self.D)))
        self.A = -(self.Binv[:, None] * (self.S + np.hstack((np.zeros((6, 18)),
                                                             eye * self.fv[None, :]))))
        self.fcB = self.fc * self.Binv
        self.inv_eps = 1.0 / self.v_eps
        self.has_coulomb = bool(np.any(self.fc != 0.0))
        # tau_s and the motor acceleration without tau_m from one matvec: SA @ x = [tau_s, A x].
        self.SA = np.vstack((self.S, self.A))
        self.fext = pin.StdVec_Force()
        for _ in range(self.model.njoints):
            self.fext.append(pin.Force.Zero())
        # Writable view of the joint-6 external force (updated in place, never re-created).
        self.f6 = self.fext[6].vector
        self.link_dynamics = link_dynamics

    # --- kinematics -------------------------------------------------------------------------

    def tool_pose(self, q: Array) -> tuple[Array, Array]:
        """Rigid FK of the tool: ``(p_WT (3,), R_WT (3, 3))``."""
        pin.forwardKinematics(self.model, self.data, q)
        X = pin.updateFramePlacement(self.model, self.data, self.tool_id)
        return np.array(X.translation), np.array(X.rotation)

    def tool_motion(self, q: Array, v: Array) -> tuple[Array, Array, Array]:
        """Tool pose and twist: ``(p_WT, R_WT, V_WT (6,) [v, w] in world at the TCP)``."""
        pin.forwardKinematics(self.model, self.data, q, v)
        X = pin.updateFramePlacement(self.model, self.data, self.tool_id)
        V = pin.getFrameVelocity(self.model, self.data, self.tool_id,
                                 pin.LOCAL_WORLD_ALIGNED).vector
        return np.array(X.translation), np.array(X.rotation), np.array(V)

    def tool_pose_quat(self, q: Array) -> tuple[Array, Array]:
        """Rigid FK of the tool as ``(p_WT (3,), quat_WT (4,) [x, y, z, w], w >= 0)``.

        One ``SE3ToXYZQUAT`` conversion instead of copying the rotation out and converting it
        back (the same Eigen quaternion, bit for bit; a test checks it against ``tool_pose``).
        """
        pin.forwardKinematics(self.model, self.data, q)
        X = pin.updateFramePlacement(self.model, self.data, self.tool_id)
        return _split_xyzquat(pin.SE3ToXYZQUAT(X))

    def tool_motion_quat(self, q: Array, v: Array) -> tuple[Array, Array, Array]:
        """Tool pose and twist as ``(p_WT, quat_WT, V_WT)`` (``tool_motion`` with the rotation
        as in ``tool_pose_quat``; ``tool_rotation()`` gives the matrix of this FK)."""
        pin.forwardKinematics(self.model, self.data, q, v)
        X = pin.updateFramePlacement(self.model, self.data, self.tool_id)
        V = pin.getFrameVelocity(self.model, self.data, self.tool_id,
                                 pin.LOCAL_WORLD_ALIGNED).vector
        p, quat = _split_xyzquat(pin.SE3ToXYZQUAT(X))
        return p, quat, np.array(V)

    def tool_rotation(self) -> Array:
        """``R_WT`` (3, 3) of the last forward kinematics (``tool_pose*``, ``tool_motion*``)."""
        return np.array(pin.updateFramePlacement(self.model, self.data, self.tool_id).rotation)

    def gravity(self, q: Array) -> Array:
        """Generalised gravity torque G(q) [N·m] (of ``link_dynamics`` when given)."""
        if self.link_dynamics is not None:
            return np.asarray(self.link_dynamics.G(q), dtype=np.float64)
        return np.array(pin.computeGeneralizedGravity(self.model, self.data, q))

    # --- dynamics ---------------------------------------------------------------------------

    def axial_wrench(self, contact: Contact, q: Array, v: Array) -> Array:
        """Tool wrench at ``(q, v)``: the held wrench with the extrapolated axial force."""
        if not contact.linearised:
            return contact.F_T_T
        pin.forwardKinematics(self.model, self.data, q, v)
        X = pin.updateFramePlacement(self.model, self.data, self.tool_id)
        vel = pin.getFrameVelocity(self.model, self.data, self.tool_id,
                                   pin.LOCAL_WORLD_ALIGNED).linear
        return contact_wrench(contact, X.translation, vel)

    def link_acceleration(self, q: Array, v: Array, tau_s: Array,
                          F_T_T: Array | None) -> Array:
        """Link acceleration q'' [rad/s²] under joint torque ``tau_s`` and tool wrench F_T_T."""
        ld = self.link_dynamics
        if ld is None:
            if F_T_T is None:
                return np.asarray(pin.aba(self.model, self.data, q, v, tau_s))
            np.dot(self.X_JT_dual, F_T_T, out=self.f6)
            return np.asarray(pin.aba(self.model, self.data, q, v, tau_s, self.fext))
        rhs = tau_s - ld.h(q, v) - ld.G(q)
        if F_T_T is not None:
            J = pin.computeFrameJacobian(self.model, self.data, q, self.tool_id, pin.LOCAL)
            rhs = rhs + J.T @ F_T_T
        M = ld.M(q) - np.diag(self.B)
        return np.asarray(np.linalg.solve(M, rhs))

    def derivative(self, x: Array, tau_m: Array, contact: Contact | None) -> Array:
        """Time derivative of ``x = [q, v, theta, theta_dot]`` with motor torque ``tau_m``."""
        F = None if contact is None else self.axial_wrench(contact, x[0:6], x[6:12])
        return self.derivative_wrench(x, tau_m, F)

    def derivative_wrench(self, x: Array, tau_m: Array, F_T_T: Array | None) -> Array:
        """Time derivative of ``x`` with motor torque ``tau_m`` and tool wrench ``F_T_T``."""
        q, v, thd = x[0:6], x[6:12], x[18:24]
        tau_s = self.S @ x
        a = self.link_acceleration(q, v, tau_s, F_T_T)
        thdd = self.A @ x + tau_m * self.Binv
        if self.has_coulomb:
            thdd -= self.fcB * np.tanh(thd * self.inv_eps)
        return np.concatenate((v, a, thd, thdd))

    def step(self, x: Array, tau_m: Array, contact: Contact | None, h: float,
             scheme: str = 'rk4') -> Array:
        """Advance ``x`` by ``h`` [s] with ``tau_m`` held, using ``scheme``; the contact wrench
        with exact kinematics at every stage (:func:`contact_wrench`)."""
        def wrench(xs: Array) -> Array | None:
            return None if contact is None else self.axial_wrench(contact, xs[0:6], xs[6:12])
        return self.integrate(x, tau_m, wrench, h, scheme)

    def integrate(self, x: Array, tau_m: Array, wrench: Callable[[Array], Array | None],
                  h: float, scheme: str = 'rk4') -> Array:
        """Advance ``x`` by ``h`` [s] with ``tau_m`` held and the tool wrench ``wrench(x)`` of
        each stage, using ``scheme``."""
        def f(xs: Array) -> Array:
            return self.derivative_wrench(xs, tau_m, wrench(xs))
        if scheme == 'rk4':
            k1 = f(x)
            k2 = f(x + (0.5 * h) * k1)
            k3 = f(x + (0.5 * h) * k2)
            k4 = f(x + h * k3)
            return np.asarray(x + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4))
        if scheme == 'heun':
            k1 = f(x)
            k2 = f(x + h * k1)
            return np.asarray(x + (0.5 * h) * (k1 + k2))
        if scheme == 'euler':
            # Semi-implicit Euler: velocities first, positions with the new velocities.
            k = f(x)
            out = x.copy()
            out[6:12] += h * k[6:12]
            out[18:24] += h * k[18:24]
            out[0:6] += h * out[6:12]
            out[12:18] += h * out[18:24]
            return out
        raise ValueError(f"scheme = {scheme!r} is not one of {', '.join(SCHEMES)}")

    def energy(self, x: Array, tau_m: Array | None = None) -> float:
        """Total energy [J]: kinetic (links + rotors) + gravity + springs − ``tau_m``·theta.

        With ``tau_m`` held constant, friction and damping off and no external wrench this is
        a first integral of the motion.
        """
        q, v, th, thd = x[0:6], x[6:12], x[12:18], x[18:24]
        M = pin.crba(self.model, self.data, q)
        M = np.triu(M) + np.triu(M, 1).T
        e_kin = 0.5 * float(v @ M @ v) + 0.5 * float(thd @ (self.B * thd))
        e_pot = float(pin.computePotentialEnergy(self.model, self.data, q))
        e_spring = 0.5 * float((th - q) @ (self.K * (th - q)))
        e_work = 0.0 if tau_m is None else -float(tau_m @ th)
        return e_kin + e_pot + e_spring + e_work

    def static_equilibrium(self, theta: Array, *, F_T_T: Array | None = None,
                           tol: float = 1e-12, max_iter: int = 100) -> Array:
        """Link position ``q`` with ``K (theta − q) = G(q) − J_T(q)^T F_T_T`` (motor held).

        Fixed-point iteration ``q ← theta − K⁻¹ (G(q) − J^T F)``; it contracts because the
        gravity stiffness is far below K.
        """
        q = np.array(theta, dtype=np.float64)
        for _ in range(max_iter):
            rhs = self.gravity(q)
            if F_T_T is not None:
                J = pin.computeFrameJacobian(self.model, self.data, q, self.tool_id, pin.LOCAL)
                rhs = rhs - J.T @ F_T_T
            q_new = theta - rhs / self.K
            if float(np.max(np.abs(q_new - q))) < tol:
                return np.asarray(q_new)
            q = q_new
        raise RuntimeError(f'static equilibrium did not converge in {max_iter} iterations')


@lru_cache(maxsize=16)
def flexible_model(robot: RobotParams, friction_vel: float = 0.02, friction: bool = True,
                   damping: bool = True) -> FlexibleJointModel:
    """Cached :class:`FlexibleJointModel` of a description (its data is a shared workspace)."""
    return FlexibleJointModel(robot, friction_vel=friction_vel, friction=friction,
                              damping=damping)


def simulate(fm: FlexibleJointModel, x0: Array, *, t_end: float, h: float, scheme: str,
             tau_m: Callable[[float, Array], Array] | Array,
             contact: Contact | None = None) -> Array:
    """Fixed-step run with a sampled torque; returns the final state (reference helper)."""
    n = int(round(t_end / h))
    x = np.array(x0, dtype=np.float64)
    for k in range(n):
        tau = tau_m(k * h, x) if callable(tau_m) else tau_m
        x = fm.step(x, np.asarray(tau), contact, h, scheme)
    return x
