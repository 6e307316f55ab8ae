"""Workpiece surface and plunge depth (thesis §4.4-4.5).

The plate is axis-aligned in world W, its nominal top surface at ``plate_top_z``. The surface
height above that plane is a profile ``h(s)`` of the coordinate ``s = (p_xy - o) · u`` along the
unit direction ``u`` (``profile_direction_xy``) from the origin ``o``: a sum of ramps (a step is
a ramp of length 0) plus a sinusoidal waviness. The plate bottom is flat at
``plate_top_z - plate_thickness``.

The surface the tool sees is not the profile at its axis but the mean over the shoulder
diameter ``D = 2 R`` along ``s`` (``shoulder_averaged_surface``, default on)::

    h̄(s) = (1/D) ∫_{s-R}^{s+R} h(σ) dσ,        h̄'(s) = (h(s+R) - h(s-R)) / D,

evaluated exactly: a ramp of height H from s0 over L contributes ``H (G(s+R) - G(s-R)) / D``
with ``G(σ) = ∫ clip((σ - s0)/L, 0, 1) dσ`` (a step, L = 0: ``G(σ) = max(σ - s0, 0)``), so a
step becomes a ramp of length D in h̄ and h̄ is continuous with a bounded gradient; the
waviness ``A sin(k s)`` is scaled by ``sinc = sin(k R) / (k R)``. Away from features (further
than R) h̄ = h, and on a ramp longer than D h̄ = h once the shoulder is wholly on it.

Plunge depth δ is the height of that surface above the tool tip (pin tip, the origin of T):
``δ = z_top + h̄(s(p)) - p_z``, positive inside the material. Its gradient with respect to the
tip position is ``∇δ = (h̄'(s) u, -1)``: δ grows as the tip moves down into the plate.

Three ways to obtain δ (thesis §4.5):

- ``true``: from the link-side tool pose ``/tcp_pose`` (what the plate really sees);
- ``nominal``: from the motor-side pose ``/tcp_pose_nominal`` (rigid kinematics of the motor
  angles: what the controller believes);
- ``compensated``: nominal corrected by the robot compliance along the tool axis. The process
  pushes the tool back along -z_T, so the link side lags the nominal by ``C F_axial`` along
  z_T and ``δ_comp = δ_nom - C F_axial (z_T · ∇δ)``; for a vertical tool ``z_T · ∇δ = 1``.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from fsw_process_model.params import ProcessParams

Array = NDArray[np.float64]


def surface_height(params: ProcessParams, x: float, y: float) -> tuple[float, float, float]:
    """Surface profile height at a point above the nominal top plane and its world-xy gradient.

    Parameters
    ----------
    params : ProcessParams
    x, y : float
        World position [m].

    Returns
    -------
    h : float
        Height of the surface above ``plate_top_z`` [m].
    dh_dx, dh_dy : float
        Gradient [1] (steps contribute no gradient: they are discontinuities).
    """
    s, ux, uy = _profile_coordinate(params, x, y)
    h = 0.0
    dh = 0.0
    for s0, length, height in zip(params.profile_feature_start, params.profile_feature_length,
                                  params.profile_feature_height):
        if height == 0.0:
            continue
        if length <= 0.0:
            h += height if s >= s0 else 0.0
        elif s >= s0 + length:
            h += height
        elif s > s0:
            h += height * (s - s0) / length
            dh += height / length
    amp = params.waviness_amplitude
    if amp > 0.0:
        k = 2.0 * math.pi / params.waviness_wavelength
        h += amp * math.sin(k * s)
        dh += amp * k * math.cos(k * s)
    return h, dh * ux, dh * uy


def _profile_coordinate(params: ProcessParams, x: float, y: float) -> tuple[float, float, float]:
    ux, uy = params.profile_direction_xy
    norm = math.hypot(ux, uy)
    ux, uy = ux / norm, uy / norm
    ox, oy = params.profile_origin_xy
    return (x - ox) * ux + (y - oy) * uy, ux, uy


def shoulder_surface_height(params: ProcessParams, x: float,
                            y: float) -> tuple[float, float, float]:
    """Mean surface height over the shoulder diameter along s, and its exact world-xy gradient.

    Parameters
    ----------
    params : ProcessParams
        ``shoulder_diameter`` D is the averaging length.
    x, y : float
        World position of the tool axis [m].

    Returns
    -------
    h : float
        ``h̄(s) = (1/D) ∫_{s-D/2}^{s+D/2} h dσ`` above ``plate_top_z`` [m].
    dh_dx, dh_dy : float
        ``h̄'(s) u`` [1], with ``h̄'(s) = (h(s + D/2) - h(s - D/2)) / D`` (steps included).
    """
    s, ux, uy = _profile_coordinate(params, x, y)
    D = params.shoulder_diameter
    R = 0.5 * D
    a, b = s - R, s + R
    h = 0.0
    dh = 0.0
    for s0, length, height in zip(params.profile_feature_start, params.profile_feature_length,
                                  params.profile_feature_height):
        if height == 0.0 or b <= s0:
            continue
        end = s0 + length
        if a >= end:
            h += height
            continue
        # ∫_a^b clip((σ - s0)/L, 0, 1) dσ = G(b) - G(a); G = 0 left of s0, quadratic on the
        # ramp, linear (slope 1) right of it. The integrand's values at b and a give h̄'.
        g = 0.0
        for sign, e in ((1.0, b), (-1.0, a)):
            if e >= end:
                g += sign * (e - s0 - 0.5 * length)
                dh += sign * height / D
            elif e > s0:
                g += sign * (e - s0) ** 2 / (2.0 * length)
                dh += sign * height * (e - s0) / (length * D)
        h += height * g / D
    amp = params.waviness_amplitude
    if amp > 0.0:
        k = 2.0 * math.pi / params.waviness_wavelength
        kR = k * R
        gain = math.sin(kR) / kR
        h += amp * gain * math.sin(k * s)
        dh += amp * gain * k * math.cos(k * s)
    return h, dh * ux, dh * uy


def contact_surface_height(params: ProcessParams, x: float,
                           y: float) -> tuple[float, float, float]:
    """Surface height (and world-xy gradient) that sets the plunge depth at tool axis x, y [m].

    ``shoulder_surface_height`` when ``params.shoulder_averaged_surface`` (default), else
    ``surface_height`` at the axis.
    """
    if params.shoulder_averaged_surface:
        return shoulder_surface_height(params, x, y)
    return surface_height(params, x, y)


def X_WP(params: ProcessParams) -> Array:
    """Pose of the workpiece frame P in world (4×4).

    P sits at the centre of the plate footprint on the nominal top surface (z = ``plate_top_z``),
    axes parallel to world's (the plate is axis-aligned in world): +z up, out of the plate.
    """
    X = np.eye(4)
    X[0, 3] = 0.5 * (params.plate_x_range[0] + params.plate_x_range[1])
    X[1, 3] = 0.5 * (params.plate_y_range[0] + params.plate_y_range[1])
    X[2, 3] = params.plate_top_z
    return X


def on_plate(params: ProcessParams, x: float, y: float) -> bool:
    """Whether world xy lies over the plate footprint."""
    x0, x1 = params.plate_x_range
    y0, y1 = params.plate_y_range
    return x0 <= x <= x1 and y0 <= y <= y1


def plunge_depth(params: ProcessParams, p_WT: Array) -> tuple[float, Array]:
    """Plunge depth of the tool tip and its gradient (against ``contact_surface_height``).

    Parameters
    ----------
    params : ProcessParams
    p_WT : (3,) array
        Tool tip position in world [m].

    Returns
    -------
    depth : float
        δ [m], > 0 inside the material (computed against the surface plane also off the plate).
    grad : (3,) array
        ∂δ/∂p_WT [1]: the world direction (not normalised) along which δ grows.
    """
    x, y, z = float(p_WT[0]), float(p_WT[1]), float(p_WT[2])
    h, hx, hy = contact_surface_height(params, x, y)
    return params.plate_top_z + h - z, np.array([hx, hy, -1.0])


def compensated_depth(params: ProcessParams, depth_nominal: float, grad: Array,
                      z_T_W: Array, force_axial: float) -> float:
    """Nominal plunge depth corrected by the robot compliance along the tool axis.

    Parameters
    ----------
    params : ProcessParams
        ``compliance`` [m/N] is used.
    depth_nominal : float
        δ from the nominal (motor-side) pose [m].
    grad : (3,) array
        ∂δ/∂p at the nominal pose.
    z_T_W : (3,) array
        Tool axis z_T expressed in world (unit).
    force_axial : float
        Axial force on the tool [N] (> 0 pushes the tool back along -z_T).

    Returns
    -------
    float
        ``δ_nom - C F_axial (z_T · ∇δ)`` [m].
    """
    return depth_nominal - params.compliance * force_axial * float(np.dot(z_T_W, grad))
