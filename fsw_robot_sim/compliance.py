"""TCP compliance of the flexible-joint robot and its static deflection (thesis §2.4.2).

The joints are springs of stiffness ``K = diag(joint_stiffness)`` between motor and link; the
motors hold their angles ``theta`` (the servo integrates the position error away), the links
settle where the spring torque balances gravity and the process wrench::

    K (theta − q) = G(q) − J_Tᵀ(q) F          (static equilibrium, motors held)

To first order about ``q = theta`` (J: geometric Jacobian of the TCP, world-aligned, ``V_WT =
J q̇``; F: wrench on the tool about the TCP, world axes; ``K_g = ∂G/∂q`` the gravity stiffness,
symmetric: the Hessian of the potential energy)::

    Δq  = (K + K_g)⁻¹ (Jᵀ F − G)              joint deflection [rad]
    ΔX  = J Δq = C F − J (K + K_g)⁻¹ G        TCP displacement [m, rad] (world axes)
    C   = J K⁻¹ Jᵀ                            TCP compliance (6 × 6, symmetric, about the TCP);
                                              with K + K_g in place of K under gravity

``ΔX = [Δp, Δφ]``: TCP translation and small rotation vector. ``C`` maps ``[f, m]`` (N, N·m)
to ``[Δp, Δφ]``; the blocks are m/N, m/(N·m), rad/N, rad/(N·m). In the tool frame ``C_T =
Aᵀ C A`` with ``A = diag(R_WT, R_WT)`` (same point, rotated axes). The gravity term is the sag
of links, sensor and spindle head (their masses are in the rigid model). ``K_g`` is 0.1 % of
``K`` on A2 and A3 but halves the first-order error of the sag (0.5 % → 0.2 %). What the first
order leaves out — the change of J over Δq and the curvature of the forward kinematics — is
below 0.2 % of the deflection of the KR500-2MT in the weld posture and two others
(``test_compliance.py`` compares with the nonlinear equilibrium and the plant held at rest).

**What identification adds** (:class:`IdentifiedModel`, ``fsw-cell identify compliance``): the
real robot is softer than its joints (links, bearings) and its counterbalance sags it less than
``G`` says; an elastostatic identification at the weld posture measures both, and the
integrator's model adds them: ``Δp_T += C_id f_T + s_id`` (tool frame: the translational
compliance beyond the joints and the unloaded offset beyond the model's sag).

The wrench the F/T sensor measures (``F_S_S``: on the tool, sensor frame S, about the sensor
origin) moves to the TCP with the fixed sensor → tool transform of the description:
``f_T = R_STᵀ f_S``, ``m_T = R_STᵀ (m_S − p_ST × f_S)``.

Frames (monogram letters): W world, S ft_sensor, T tool. This module is a pure core (numpy,
pinocchio).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
import math
from typing import Any

import numpy as np
from numpy.typing import NDArray
import pinocchio as pin

from fsw_robot_sim import frames
from fsw_robot_sim.description import build_pinocchio_model, RobotParams
from fsw_robot_sim.kinematics import kin_record, kinematic_model
from launch_scripts.common.paramspec import param

Array = NDArray[np.float64]
FRAMES = ('world', 'tool')


@dataclass(frozen=True)
class IdentifiedModel:
    """What an elastostatic identification of the real robot adds to the integrator's joint
    model (``fsw-cell identify compliance`` writes them; zeros: the catalogue model alone)."""

    identified_compliance_T: tuple[float, ...] = param(
        (0.0,) * 9, unit='m/N', lo=-1.0e-5, hi=1.0e-5, size=9,
        desc='translational TCP compliance beyond the joints, tool frame, row by row (f_T -> '
        'dp_T)', source='[est: none identified]')
    identified_sag_T: tuple[float, ...] = param(
        (0.0,) * 3, unit='m', lo=-0.01, hi=0.01, size=3,
        desc='unloaded TCP offset beyond the model gravity sag, tool frame',
        source='[est: none identified]')


@dataclass(frozen=True, eq=False)
class ComplianceModel:
    """Rigid model, workspace and stiffness of one description (build with
    :func:`compliance_model`; ``data`` is scratch space, one thread at a time).

    Attributes
    ----------
    robot : RobotParams
        The description it was built from.
    K : ndarray (6,)
        Joint stiffness [N·m/rad].
    R_ST, p_ST : ndarray
        Tool pose in the sensor frame (rotation, origin [m]).
    q_min, q_max : ndarray (6,)
        Joint limits [rad] (inputs are checked against them).
    q_lo, q_hi : ndarray (6,)
        The limits with the 1e-6 rad slack of :func:`check_q` [rad].
    C_id : ndarray (3, 3)
        Identified compliance beyond the joints [m/N, tool frame] (:class:`IdentifiedModel`).
    s_id : ndarray (3,)
        Identified unloaded offset beyond the sag [m, tool frame].
    identified : bool
        ``C_id`` is not zero.
    kin : ndarray
        The rigid model as the compiled kernels read it (``kinematics.kin_record``).
    """

    robot: RobotParams
    model: Any
    data: Any
    tool_id: int
    K: Array
    R_ST: Array
    p_ST: Array
    q_min: Array
    q_max: Array
    C_id: Array
    s_id: Array
    q_lo: Array
    q_hi: Array
    identified: bool
    kin: Any


@lru_cache(maxsize=8)
def compliance_model(robot: RobotParams, identified: IdentifiedModel = IdentifiedModel()
                     ) -> ComplianceModel:
    """The :class:`ComplianceModel` of ``robot`` and what identification adds (cached by
    value).

    Raises
    ------
    ValueError
        When a joint stiffness is not finite and > 0.
    """
    K = np.array(robot.joint_stiffness, dtype=np.float64)
    if K.shape != (6,) or not np.all(np.isfinite(K)) or np.any(K <= 0.0):
        raise ValueError(f'joint_stiffness = {list(robot.joint_stiffness)} must be 6 finite '
                         'values > 0 [N*m/rad]')
    model, ids = build_pinocchio_model(robot)
    X_ST = frames.transform_from_xyz_abc(np.array(robot.tool_xyz), np.array(robot.tool_abc))
    C_id = np.array(identified.identified_compliance_T).reshape(3, 3)
    return ComplianceModel(robot=robot, model=model, data=model.createData(),
                           tool_id=ids['tool'], K=K, R_ST=X_ST[:3, :3].copy(),
                           p_ST=X_ST[:3, 3].copy(), q_min=np.array(robot.q_min),
                           q_max=np.array(robot.q_max),
                           C_id=C_id, s_id=np.array(identified.identified_sag_T),
                           q_lo=np.array(robot.q_min) - 1e-6,
                           q_hi=np.array(robot.q_max) + 1e-6, identified=bool(np.any(C_id)),
                           kin=kin_record(kinematic_model(robot, igm=False)))


def check_q(cm: ComplianceModel, q: Any, name: str = 'q') -> Array:
    """``q`` as 6 finite joint positions inside the limits (± 1e-6 rad) [rad].

    Raises
    ------
    ValueError
        Naming the argument, its value and the allowed range.
    """
    arr = np.asarray(q, dtype=np.float64)
    if arr.shape != (6,) or not math.isfinite(float(arr.sum())):
        raise ValueError(f'{name} = {np.asarray(q).tolist()} must be 6 finite joint positions '
                         '[rad]')
    if (arr < cm.q_lo).any() or (arr > cm.q_hi).any():
        raise ValueError(f'{name} = {arr.tolist()} is outside the joint limits '
                         f'[{cm.q_min.tolist()}, {cm.q_max.tolist()}] rad')
    return arr


def _wrench(F: Any, name: str) -> Array:
    arr = np.asarray(F, dtype=np.float64)
    if arr.shape != (6,) or not math.isfinite(float(arr.sum())):
        raise ValueError(f'{name} = {np.asarray(F).tolist()} must be 6 finite values '
                         '[N, N*m]')
    return arr


def tool_pose(cm: ComplianceModel, q: Array, *, checked: bool = False
              ) -> tuple[Array, Array]:
    """Rigid FK of the TCP: ``(p_WT (3,), R_WT (3, 3))`` of joint positions ``q`` [rad]
    (``checked``: ``q`` is what :func:`check_q` returned already)."""
    if not checked:
        q = check_q(cm, q)
    pin.forwardKinematics(cm.model, cm.data, q)
    X = pin.updateFramePlacement(cm.model, cm.data, cm.tool_id)
    return np.array(X.translation), np.array(X.rotation)


def _jacobian(cm: ComplianceModel, q: Array) -> tuple[Array, Array]:
    """World-aligned TCP Jacobian (6, 6) and ``R_WT`` of ``q`` (checked by the caller)."""
    J = pin.computeFrameJacobian(cm.model, cm.data, q, cm.tool_id, pin.LOCAL_WORLD_ALIGNED)
    R = cm.data.oMf[cm.tool_id].rotation
    return np.array(J), np.array(R)


def _rotate(R: Array, v: Array, *, inverse: bool = False) -> Array:
    """``[R a, R b]`` of ``v = [a, b]`` (or with ``Rᵀ``)."""
    M = R.T if inverse else R
    return np.concatenate((M @ v[:3], M @ v[3:]))


def tcp_compliance(cm: ComplianceModel, q: Any, *, frame: str = 'world',
                   gravity: bool = False) -> Array:
    """TCP compliance ``C = J K⁻¹ Jᵀ`` (6, 6) about the TCP, world or tool axes.

    Parameters
    ----------
    cm : ComplianceModel
    q : array (6,)
        Joint positions [rad] (the held motor angles; link-side ones give the same to first
        order).
    frame : {'world', 'tool'}
        Axes of the wrench and the displacement.
    gravity : bool
        Stiffness ``K + K_g`` (the robot under its own weight) instead of ``K``.

    Returns
    -------
    ndarray (6, 6)
        ``[Δp, Δφ] = C [f, m]``: blocks [m/N, m/(N·m); rad/N, rad/(N·m)].
    """
    if frame not in FRAMES:
        raise ValueError(f'frame = {frame!r} must be one of {FRAMES}')
    q = check_q(cm, q)
    J, R = _jacobian(cm, q)
    if gravity:
        C: Array = J @ np.linalg.solve(_stiffness(cm, q), J.T)
    else:
        C = (J / cm.K) @ J.T
    if frame == 'tool':
        A = np.zeros((6, 6))
        A[:3, :3] = A[3:, 3:] = R
        C = A.T @ C @ A
    return 0.5 * (C + C.T)


def _stiffness(cm: ComplianceModel, q: Array) -> Array:
    """``K + K_g(q)`` (6, 6) [N·m/rad], ``K_g = ∂G/∂q`` (symmetrised)."""
    Kg = np.asarray(pin.computeGeneralizedGravityDerivatives(cm.model, cm.data, q))
    out: Array = np.diag(cm.K) + 0.5 * (Kg + Kg.T)
    return out


def joint_deflection(cm: ComplianceModel, q: Any, *, F_T_T: Any | None = None,
                     gravity: bool = True) -> Array:
    """Link-side joint deflection ``Δq = (K + K_g)⁻¹ (Jᵀ F − G)`` [rad] (6,), motors held at
    ``q`` (``K_g = 0`` without gravity).

    Parameters
    ----------
    q : array (6,)
        Held motor angles [rad].
    F_T_T : array (6,), optional
        Wrench on the tool, tool frame, about the TCP [N, N·m].
    gravity : bool
        Include the gravity torque G(q) of links, sensor and spindle head.
    """
    q = check_q(cm, q)
    tau = np.zeros(6)
    if F_T_T is not None:
        F = _wrench(F_T_T, 'F_T_T')
        J = pin.computeFrameJacobian(cm.model, cm.data, q, cm.tool_id, pin.LOCAL)
        tau = tau + np.asarray(J).T @ F
    if not gravity:
        out: Array = tau / cm.K
        return out
    tau = tau - np.asarray(pin.computeGeneralizedGravity(cm.model, cm.data, q))
    out = np.linalg.solve(_stiffness(cm, q), tau)
    return out


def tcp_deflection(cm: ComplianceModel, q: Any, *, F_T_T: Any | None = None,
                   gravity: bool = True, frame: str = 'world') -> Array:
    """TCP displacement ``[Δp, Δφ]`` (6,) [m, rad] under gravity and a tool wrench.

    First order (module docstring): ``J (K + K_g)⁻¹ (Jᵀ F − G)``, the motors held at ``q``,
    plus what identification adds (``C_id f_T``, and ``s_id`` with gravity).

    Parameters
    ----------
    q : array (6,)
        Held motor angles [rad].
    F_T_T : array (6,), optional
        Wrench the process exerts on the tool, tool frame, about the TCP [N, N·m].
    gravity : bool
        Include the sag under the weight of links, sensor and spindle head.
    frame : {'world', 'tool'}
        Axes of the result (the tool frame of the rigid pose at ``q``).
    """
    if frame not in FRAMES:
        raise ValueError(f'frame = {frame!r} must be one of {FRAMES}')
    dq = joint_deflection(cm, q, F_T_T=F_T_T, gravity=gravity)
    J, R = _jacobian(cm, q)
    d: Array = J @ dq
    d[:3] += R @ identified_displacement(cm, F_T_T, gravity=gravity)
    return _rotate(R, d, inverse=True) if frame == 'tool' else d


def identified_displacement(cm: ComplianceModel, F_T_T: Any | None, *,
                            gravity: bool = True) -> Array:
    """``C_id f_T (+ s_id)`` (3,) [m, tool frame]: the identified part of the deflection."""
    out = cm.s_id.copy() if gravity else np.zeros(3)
    if F_T_T is not None:
        out += cm.C_id @ _wrench(F_T_T, 'F_T_T')[:3]
    return out


def nonlinear_deflection(cm: ComplianceModel, q: Any, *, F_T_T: Any | None = None,
                         gravity: bool = True, tol: float = 1e-13,
                         max_iter: int = 100) -> Array:
    """TCP translation Δp (3,) [m, world] from the nonlinear static equilibrium.

    Solves ``K (q − q_l) = G(q_l) − J_Tᵀ(q_l) F`` by fixed-point iteration (as
    ``FlexibleJointModel.static_equilibrium``) and returns ``p_WT(q_l) − p_WT(q)``: the
    reference the first-order model is tested against.
    """
    theta = check_q(cm, q)
    F = None if F_T_T is None else _wrench(F_T_T, 'F_T_T')
    ql = theta.copy()
    for _ in range(max_iter):
        rhs = np.asarray(pin.computeGeneralizedGravity(cm.model, cm.data, ql)) if gravity \
            else np.zeros(6)
        if F is not None:
            J = pin.computeFrameJacobian(cm.model, cm.data, ql, cm.tool_id, pin.LOCAL)
            rhs = rhs - np.asarray(J).T @ F
        q_new = theta - rhs / cm.K
        if float(np.max(np.abs(q_new - ql))) < tol:
            ql = q_new
            break
        ql = q_new
    else:
        raise RuntimeError(f'static equilibrium did not converge in {max_iter} iterations')
    p0, _ = tool_pose(cm, theta)
    p1, _ = tool_pose(cm, ql)
    out: Array = p1 - p0
    return out


def tool_wrench_from_sensor(cm: ComplianceModel, F_S_S: Any) -> Array:
    """Wrench on the tool about the TCP in the tool frame from the sensor's ``F_S_S``.

    ``f_T = R_STᵀ f_S``, ``m_T = R_STᵀ (m_S − p_ST × f_S)`` (inverse of the sensor model's
    ``W_ST``); bias and noise stay in.
    """
    F = _wrench(F_S_S, 'F_S_S')
    f = F[:3]
    p = cm.p_ST
    # m_S − p_ST × f_S, the cross product written out (numpy's cross costs more than the
    # rest of this function for one 3-vector; the same products and differences).
    m = np.array((F[3] - (p[1] * f[2] - p[2] * f[1]), F[4] - (p[2] * f[0] - p[0] * f[2]),
                  F[5] - (p[0] * f[1] - p[1] * f[0])))
    Rt = cm.R_ST.T
    out = np.empty(6)
    out[:3] = Rt @ f
    out[3:] = Rt @ m
    return out


def wrench_to_world(R_WT: Array, F_T_T: Array) -> Array:
    """A tool-frame wrench about the TCP with world axes: ``[R f, R m]``."""
    return _rotate(np.asarray(R_WT, dtype=np.float64), np.asarray(F_T_T, dtype=np.float64))


__all__ = ['ComplianceModel', 'compliance_model', 'IdentifiedModel', 'identified_displacement',
           'check_q', 'tool_pose', 'tcp_compliance',
           'joint_deflection', 'tcp_deflection', 'nonlinear_deflection',
           'tool_wrench_from_sensor', 'wrench_to_world', 'FRAMES']
