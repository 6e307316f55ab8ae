"""The deflection compensator's cycle, compiled (numba): the joint-deflection estimate and the
filtered, rate-limited correction of ``fsw_robot_sim.deflection``.

Estimate, motors at θ and links at q (the ``joint_deflection`` estimator), in the tool frame of
the motor posture::

    ΔX_T = R_WT(θ)ᵀ (p_WT(q) − p_WT(θ)) + C_id f_T,   f_T = R_STᵀ f_S

(the second term only with an identified compliance ``C_id``: the part of the deflection that
identification found beyond the joints, ``compliance.identified_displacement``). Correction,
tool x-y::

    e = −gain (ΔX_T[:2] + o)              o: the pre-deformation the program applies
    e = (e · n) n                         with a travel: only across it (n ⟂ the in-plane travel)
    y ← y + α (e − y)                     first-order filter, α = 1 − exp(−dt / τ)
    c = limit_rate(y, c_last)             bounds and rate bounds

``K`` is the kinematic model's one-element ``kinematics_kernel.KIN`` array. Pure: numpy,
numba.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fsw_robot_sim.kinematics_kernel import tool_pose
from fsw_robot_sim.trajectory_kernel import limit_rate
from launch_scripts.common.jit import kernel

Array = NDArray[np.float64]
#: The in-plane travel gives the direction across it when above this [m/s] ...
TRAVEL_MIN = 1e-6
#: ... and above this share of the whole travel speed [1].
TRAVEL_SHARE = 0.1


@kernel
def joint_estimate(K: Any, q: Array, theta: Array, f_S: Array, R_ST: Array, C_id: Array,
                   identified: bool, d: Array) -> None:
    """``d`` (3,) [m]: the deflection estimate ``ΔX_T`` of links ``q`` and motors ``theta``
    [rad] (module docstring), plus ``C_id f_T`` of the sensor force ``f_S`` [N] when
    ``identified``."""
    Xl = np.empty((4, 4))
    Xm = np.empty((4, 4))
    tool_pose(K[0], q, Xl)
    tool_pose(K[0], theta, Xm)
    dx, dy, dz = Xl[0, 3] - Xm[0, 3], Xl[1, 3] - Xm[1, 3], Xl[2, 3] - Xm[2, 3]
    for a in range(3):
        d[a] = Xm[0, a] * dx + Xm[1, a] * dy + Xm[2, a] * dz
    if identified:
        f0 = R_ST[0, 0] * f_S[0] + R_ST[1, 0] * f_S[1] + R_ST[2, 0] * f_S[2]
        f1 = R_ST[0, 1] * f_S[0] + R_ST[1, 1] * f_S[1] + R_ST[2, 1] * f_S[2]
        f2 = R_ST[0, 2] * f_S[0] + R_ST[1, 2] * f_S[1] + R_ST[2, 2] * f_S[2]
        for a in range(3):
            d[a] += C_id[a, 0] * f0 + C_id[a, 1] * f1 + C_id[a, 2] * f2


@kernel
def correction(d: Array, o: Array, travel: Array, has_travel: bool, gain: float,
               alpha: float, y: Array, c: Array, c_max: Array, rate_max: Array, dt: float,
               y_out: Array, c_out: Array) -> bool:
    """The filtered target ``y_out`` (2,) and the applied correction ``c_out`` (2,) [m] of the
    estimate ``d`` [m], the program offset ``o`` (2,) [m] and (``has_travel``) the programmed
    tool-frame velocity ``travel`` (3,) [m/s], from the last ``y`` and ``c`` (module
    docstring); whether a bound acted."""
    e0 = -gain * (d[0] + o[0])
    e1 = -gain * (d[1] + o[1])
    if has_travel:
        # sqrt of the sum of squares, not hypot: CPython's and the C library's round
        # differently, and the interpreted kernel must give the compiled one's bits.
        xy = travel[0] * travel[0] + travel[1] * travel[1]
        v_xy = math.sqrt(xy)
        v = math.sqrt(xy + travel[2] * travel[2])
        if v_xy > TRAVEL_MIN and v_xy >= TRAVEL_SHARE * v:
            n0, n1 = -travel[1] / v_xy, travel[0] / v_xy
            s = e0 * n0 + e1 * n1
            e0, e1 = s * n0, s * n1
    y_out[0] = y[0] + alpha * (e0 - y[0])
    y_out[1] = y[1] + alpha * (e1 - y[1])
    return limit_rate(y_out, c, c_max, rate_max, dt, c_out)
