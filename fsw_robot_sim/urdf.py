"""URDF of the KR500-2MT with its F/T sensor and FSW spindle, generated from a RobotParams.

Frames (monogram letters of :mod:`fsw_robot_sim.description`): the URDF link frames **are**
the description's frames, so the MDH link inertias transfer without any change of frame and the
joint values are the MDH link-side angles ``q`` (the values of ``/joint_states``)::

    URDF link      frame                        joint into it (parent -> child, at q = 0)
    base_link      B  robot base, floor level   (root; world -> base_link is X_WB, on /tf_static)
    link1          MDH frame 1                  a1  revolute: X_B0 · X_01(0)
    link2..link6   MDH frames 2..6              aj  revolute: X_{j-1,j}(0)
    flange         F                            fixed: X_6F = TransZ(flange_offset)
    ft_sensor      S                            fixed: X_FS = pose(sensor_xyz, sensor_abc)
    tool           T  (pin tip, +z into work)   fixed: X_ST = pose(tool_xyz, tool_abc)

with ``X_B0 = TransZ(shoulder_height)`` (MDH frame 0 is not a body of its own) and the
Khalil–Kleinfinger ``X_{j-1,j}(q) = RotX(α_j) TransX(d_j) RotZ(q_j + θoff_j) TransZ(r_j)``.
Since ``RotZ`` and ``TransZ`` commute this is ``[RotX(α_j) TransX(d_j) RotZ(θoff_j)
TransZ(r_j)] · RotZ(q_j)``: the bracket is the URDF joint origin, the axis is +z of the child
and the URDF joint value is ``q_j``. KUKA's axis values are ``A_j = kuka_sign_j q_j +
kuka_offset_j``; the limits (position, velocity, effort = motor torque limit, link side) are the
description's, in MDH ``q``. Only the link side is modelled: the motors, gears and joint
elasticity of the flexible-joint plant are internal state and do not appear.

Inertias: link ``j`` carries ``link_mass[j]``, its COM and inertia in MDH frame ``j`` as given;
``flange`` carries the F/T sensor body (a point mass at half of ``sensor_xyz``, as in
:func:`fsw_robot_sim.description.build_pinocchio_model`); ``ft_sensor`` carries the spindle head
and tool (``payload_*``, COM and inertia axes given in the flange frame, rewritten in the sensor
frame), the side of the sensor it weighs on. ``base_link`` has no inertial (it is fixed; the
``base_mass`` counts in the robot's total mass only).

Visuals are primitives sized from the description, no meshes: every link is drawn as its
kinematic skeleton (cylinders from its frame origin to the next joint's: along x by ``d``, then
along the next joint axis by ``r``, the distal 60 % of such an along-axis leg on the next link,
which turns about it), a joint housing along each joint axis, a thickness growing with the
cube root of the link mass; the F/T sensor is a disc, the spindle head the box of the payload's
own inertia (the box of uniform density with the same principal moments, at its COM), the tool
a holder, shoulder and pin of the given diameters ending at the TCP.

This module is a pure core (numpy).
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from pathlib import Path
import sys
from xml.sax.saxutils import quoteattr

import numpy as np
from numpy.typing import NDArray

from fsw_robot_sim import frames
from fsw_robot_sim.description import _sym_inertia, JOINT_NAMES, mdh_transform, RobotParams
from launch_scripts.common.paramspec import param

Array = NDArray[np.float64]

ROBOT_NAME = 'kr500_2mt_fsw'
URDF_NAME = 'kr500_2mt_fsw.urdf'
LINK_NAMES = ('base_link', 'link1', 'link2', 'link3', 'link4', 'link5', 'link6', 'flange',
              'ft_sensor', 'tool')

#: Share of an along-axis leg (an MDH ``r`` offset) drawn on the distal link.
_DISTAL_SHARE = 0.6
_COLOURS = {
    'kuka_orange': (1.0, 0.42, 0.0, 1.0),
    'base_grey': (0.25, 0.25, 0.27, 1.0),
    'sensor_black': (0.1, 0.1, 0.1, 1.0),
    'spindle_grey': (0.62, 0.64, 0.67, 1.0),
    'tool_steel': (0.8, 0.8, 0.82, 1.0),
}


@dataclass(frozen=True)
class ToolShape:
    """Dimensions of the drawn FSW tool (visual only; the process model owns the real ones)."""

    shoulder_diameter: float = param(0.020, unit='m', lo=1.0e-3, hi=0.2,
                                     desc='tool shoulder diameter (drawing)',
                                     source='[thesis §4.4]')
    pin_diameter: float = param(0.006, unit='m', lo=1.0e-4, hi=0.1,
                                desc='tool pin diameter (drawing)', source='[thesis §4.4]')
    pin_length: float = param(0.0057, unit='m', lo=0.0, hi=0.1,
                              desc='tool pin length (drawing)', source='[thesis §4.4]')
    shoulder_length: float = param(0.03, unit='m', lo=0.0, hi=0.5,
                                   desc='length of the shoulder cylinder above the pin (drawing)',
                                   source='[est: typical FSW tool body]')
    holder_diameter: float = param(0.08, unit='m', lo=1.0e-3, hi=0.5,
                                   desc='tool holder diameter (drawing)',
                                   source='[est: heavy FSW spindle collet]')


def urdf_path() -> Path:
    """The shipped URDF of the default description: the source tree's ``config/urdf/``, else
    the install's ``share/fsw_cell/urdf/``."""
    here = Path(__file__).resolve().parents[1] / 'config' / 'urdf' / URDF_NAME
    if here.is_file():
        return here
    installed = Path(sys.prefix) / 'share' / 'fsw_cell' / 'urdf' / URDF_NAME
    if installed.is_file():
        return installed
    raise FileNotFoundError(f'no {URDF_NAME} at {here} or {installed}')


def _num(x: float, digits: int | None = None) -> str:
    """A float for the XML: 15 significant digits (``digits`` decimals for drawing sizes),
    rounding noise below 1e-13 shown as 0."""
    v = float(x)
    if digits is not None:
        v = round(v, digits)
    if abs(v) < 1e-13:
        v = 0.0
    return f'{v:.15g}'


def _vec(v: Array | tuple[float, ...] | list[float], digits: int | None = None) -> str:
    return ' '.join(_num(x, digits) for x in v)


def rpy_from_rot(R: Array) -> Array:
    """URDF roll-pitch-yaw ``(r, p, y)`` of a rotation, ``R = Rz(y) Ry(p) Rx(r)`` [rad].

    URDF's fixed-axis convention is KUKA's A-B-C read backwards: ``(r, p, y) = (C, B, A)``.
    """
    a, b, c = frames.abc_from_rot(R)
    return np.array([c, b, a])


def _origin(X: Array, digits: int | None = None) -> str:
    return (f'<origin xyz="{_vec(X[:3, 3], digits)}" '
            f'rpy="{_vec(rpy_from_rot(X[:3, :3]), digits)}"/>')


_DRAW = 6  # decimals of drawing sizes and poses [m, rad]: visual only


def _frame_along(u: Array) -> Array:
    """The smallest rotation taking +z to the direction of ``u`` (a cylinder drawn along it)."""
    z = u / np.linalg.norm(u)
    c = float(z[2])
    if c > 1.0 - 1e-12:
        return np.eye(3)
    if c < -1.0 + 1e-12:
        return frames.rot_x(math.pi)
    axis = np.array([-z[1], z[0], 0.0]) / math.hypot(z[0], z[1])  # z × u, normalised
    K = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]],
                  [-axis[1], axis[0], 0.0]])
    s = math.sqrt(max(0.0, 1.0 - c * c))
    out: Array = np.eye(3) + s * K + (1.0 - c) * (K @ K)
    return out


@dataclass(frozen=True)
class _Visual:
    X: Array  # pose of the primitive in the link frame (its own z = cylinder axis)
    geometry: str
    material: str


def _cylinder(a: Array, b: Array, radius: float, material: str) -> _Visual:
    """Cylinder from point ``a`` to ``b`` (link frame) of ``radius`` [m]."""
    d = b - a
    length = float(np.linalg.norm(d))
    X = frames.transform(_frame_along(d), 0.5 * (a + b))
    return _Visual(X, f'<cylinder radius="{_num(radius, _DRAW)}" '
                   f'length="{_num(length, _DRAW)}"/>', material)


def _housing(radius: float, material: str, centre: Array | None = None) -> _Visual:
    """Joint housing: a cylinder along the link's z axis through ``centre`` (default origin)."""
    c = np.zeros(3) if centre is None else centre
    X = frames.transform(np.eye(3), c)
    return _Visual(X, f'<cylinder radius="{_num(radius, _DRAW)}" '
                   f'length="{_num(2.0 * radius, _DRAW)}"/>', material)


def link_thickness(mass: float) -> float:
    """Drawn radius of a link [m]: 0.12 m at 100 kg, growing with the cube root of the mass."""
    return 0.12 * math.pow(max(float(mass), 1.0) / 100.0, 1.0 / 3.0)


def _inertia_box(mass: float, I_diag: Array) -> Array:
    """Edge lengths of the uniform box with principal moments ``I_diag`` (kg·m²) [m]."""
    ixx, iyy, izz = (float(x) for x in I_diag)
    k = 6.0 / max(mass, 1e-9)  # I_xx = m (b² + c²) / 12, so b² + c² = 12 I_xx / m
    a2 = k * (iyy + izz - ixx)
    b2 = k * (ixx + izz - iyy)
    c2 = k * (ixx + iyy - izz)
    out: Array = np.sqrt(np.maximum(np.array([a2, b2, c2]), 1e-6))
    return out


def _mdh_origin(p: RobotParams, j: int) -> Array:
    """URDF origin of joint ``j`` (0-based): the MDH transform at ``q_j = 0``."""
    return mdh_transform(p.mdh_alpha[j], p.mdh_d[j], p.mdh_theta_offset[j], p.mdh_r[j])


def joint_origins(p: RobotParams) -> list[Array]:
    """Parent → child poses at zero joint values of the nine URDF joints (a1..a6, flange,
    ft_sensor, tool), in the order of :data:`LINK_NAMES` (4×4 each)."""
    X_B0 = frames.transform(np.eye(3), np.array([0.0, 0.0, float(p.shoulder_height)]))
    out = [X_B0 @ _mdh_origin(p, 0)] + [_mdh_origin(p, j) for j in range(1, 6)]
    out.append(frames.transform(np.eye(3), np.array([0.0, 0.0, float(p.flange_offset)])))
    out.append(frames.transform_from_xyz_abc(np.array(p.sensor_xyz), np.array(p.sensor_abc)))
    out.append(frames.transform_from_xyz_abc(np.array(p.tool_xyz), np.array(p.tool_abc)))
    return out


def _skeleton(p: RobotParams) -> dict[str, list[_Visual]]:
    """Visual primitives of base_link and link1..link6 (see the module docstring)."""
    radius = [link_thickness(m) for m in p.link_mass]
    vis: dict[str, list[_Visual]] = {name: [] for name in LINK_NAMES[:7]}
    # Base: the pedestal, the proximal part of the column from the floor to MDH frame 0 (the
    # distal part turns with a1 and belongs to link1).
    h = float(p.shoulder_height)
    base_r = 1.3 * radius[0]
    vis['base_link'].append(_cylinder(np.zeros(3), np.array([0.0, 0.0, (1 - _DISTAL_SHARE) * h]),
                                      base_r, 'base_grey'))
    vis['link1'].append(_cylinder(np.array([0.0, 0.0, -_DISTAL_SHARE * h]), np.zeros(3),
                                  radius[0], 'kuka_orange'))
    for j in range(6):
        name = f'link{j + 1}'
        rj = radius[j]
        if j > 0:
            vis[name].append(_housing(1.15 * rj, 'kuka_orange'))
        if j < 5:
            d = float(p.mdh_d[j + 1])
            r = float(p.mdh_r[j + 1])
            a = float(p.mdh_alpha[j + 1])
            corner = np.array([d, 0.0, 0.0])
            if abs(d) > 1e-9:
                vis[name].append(_cylinder(np.zeros(3), corner, rj, 'kuka_orange'))
            if abs(r) > 1e-9:
                # Along the next joint axis z_{j+1} = RotX(alpha) z, seen from frame j.
                u = np.array([0.0, -math.sin(a), math.cos(a)])
                split = corner + (1.0 - _DISTAL_SHARE) * r * u
                vis[name].append(_cylinder(corner, split, rj, 'kuka_orange'))
                nxt = f'link{j + 2}'
                vis[nxt].append(_cylinder(np.array([0.0, 0.0, -_DISTAL_SHARE * r]),
                                          np.zeros(3), 0.9 * rj, 'kuka_orange'))
        else:
            vis[name].append(_cylinder(np.zeros(3), np.array([0.0, 0.0, float(p.flange_offset)]),
                                       rj, 'kuka_orange'))
    return vis


def _tooling(p: RobotParams, tool: ToolShape) -> dict[str, list[_Visual]]:
    """Visuals of the flange disc, the F/T sensor, the spindle head and the tool."""
    X_FS = frames.transform_from_xyz_abc(np.array(p.sensor_xyz), np.array(p.sensor_abc))
    X_SF = frames.inverse(X_FS)
    X_ST = frames.transform_from_xyz_abc(np.array(p.tool_xyz), np.array(p.tool_abc))
    r6 = link_thickness(p.link_mass[5])
    out: dict[str, list[_Visual]] = {'flange': [], 'ft_sensor': [], 'tool': []}
    p_FS = X_FS[:3, 3]
    if float(np.linalg.norm(p_FS)) > 1e-6:
        out['flange'].append(_cylinder(np.zeros(3), p_FS, 1.4 * r6, 'sensor_black'))
    # Spindle head: the uniform box of the payload's principal moments, at its COM.
    I_F = _sym_inertia(p.payload_inertia)
    if np.count_nonzero(I_F - np.diag(np.diag(I_F))) == 0:
        moments, axes = np.diag(I_F).copy(), np.eye(3)  # flange axes are principal
    else:
        moments, axes = np.linalg.eigh(I_F)
        if np.linalg.det(axes) < 0.0:
            axes[:, 2] = -axes[:, 2]
    edges = _inertia_box(p.payload_mass, moments)
    X_F_head = frames.transform(axes, np.array(p.payload_com, dtype=np.float64))
    out['ft_sensor'].append(_Visual(X_SF @ X_F_head, f'<box size="{_vec(edges, _DRAW)}"/>',
                                    'spindle_grey'))
    # Tool, in the tool frame (+z out of the tool): pin [-pin_length, 0], shoulder above it,
    # then the holder up to the head's face nearest the tool when that face is above it.
    z_pin = -tool.pin_length
    z_sh = z_pin - tool.shoulder_length
    X_TF = frames.inverse(X_FS @ X_ST)
    X_T_head = X_TF @ X_F_head
    # Lowest point of the head box along -z_T (corners of the box in the tool frame).
    corners = np.array([[sx, sy, sz] for sx in (-0.5, 0.5) for sy in (-0.5, 0.5)
                        for sz in (-0.5, 0.5)]) * edges
    z_head = float(np.max((X_T_head[:3, :3] @ corners.T)[2] + X_T_head[2, 3]))
    if tool.pin_length > 0.0:
        out['tool'].append(_cylinder(np.array([0.0, 0.0, z_pin]), np.zeros(3),
                                     0.5 * tool.pin_diameter, 'tool_steel'))
    if tool.shoulder_length > 0.0:
        out['tool'].append(_cylinder(np.array([0.0, 0.0, z_sh]), np.array([0.0, 0.0, z_pin]),
                                     0.5 * tool.shoulder_diameter, 'tool_steel'))
    if z_head < z_sh - 1e-6:
        out['tool'].append(_cylinder(np.array([0.0, 0.0, z_head]), np.array([0.0, 0.0, z_sh]),
                                     0.5 * tool.holder_diameter, 'spindle_grey'))
    return out


def _inertial(mass: float, X: Array, inertia: tuple[float, ...] | Array) -> list[str]:
    ixx, iyy, izz, ixy, ixz, iyz = (float(x) for x in inertia)
    return ['    <inertial>',
            f'      {_origin(X)}',
            f'      <mass value="{_num(mass)}"/>',
            f'      <inertia ixx="{_num(ixx)}" ixy="{_num(ixy)}" ixz="{_num(ixz)}" '
            f'iyy="{_num(iyy)}" iyz="{_num(iyz)}" izz="{_num(izz)}"/>',
            '    </inertial>']


def _inertials(p: RobotParams) -> dict[str, list[str]]:
    out: dict[str, list[str]] = {}
    for j in range(6):
        X = frames.transform(np.eye(3), np.array(p.link_com[3 * j:3 * j + 3], dtype=np.float64))
        out[f'link{j + 1}'] = _inertial(p.link_mass[j], X, p.link_inertia[6 * j:6 * j + 6])
    if p.sensor_mass > 0.0:
        X = frames.transform(np.eye(3), 0.5 * np.array(p.sensor_xyz, dtype=np.float64))
        out['flange'] = _inertial(p.sensor_mass, X, (0.0,) * 6)
    if p.payload_mass > 0.0:
        X_FS = frames.transform_from_xyz_abc(np.array(p.sensor_xyz), np.array(p.sensor_abc))
        # COM and inertia axes given in the flange frame F: the inertial frame is F's axes at
        # the COM, written in the sensor frame S.
        X_F_com = frames.transform(np.eye(3), np.array(p.payload_com, dtype=np.float64))
        out['ft_sensor'] = _inertial(p.payload_mass, frames.inverse(X_FS) @ X_F_com,
                                     p.payload_inertia)
    return out


def urdf_xml(robot: RobotParams, *, tool: ToolShape | None = None,
             name: str = ROBOT_NAME) -> str:
    """URDF text of the robot with its F/T sensor, spindle head and tool.

    Parameters
    ----------
    robot : RobotParams
        Description (geometry, inertia, limits, tool chain).
    tool : ToolShape, optional
        Drawn tool dimensions (default :class:`ToolShape`'s).
    name : str
        ``<robot name>``.

    Returns
    -------
    str
        The URDF document (deterministic: the same parameters give the same bytes).
    """
    robot.check()
    tool = ToolShape() if tool is None else tool
    visuals = {**_skeleton(robot), **_tooling(robot, tool)}
    inertials = _inertials(robot)
    origins = joint_origins(robot)
    lines = ['<?xml version="1.0"?>',
             '<!-- Generated by `fsw-cell urdf` (fsw_robot_sim.urdf) from the robot',
             '     description; regenerate with `make urdf`, do not edit. Link frames = the',
             '     description frames (link1..link6 = MDH frames 1..6, Khalil-Kleinfinger);',
             '     joint values a1..a6 = MDH link-side angles q [rad] (KUKA axis values',
             '     A_j = kuka_sign_j q_j + kuka_offset_j). world -> base_link: /tf_static. -->',
             f'<robot name={quoteattr(name)}>']
    for mat, rgba in _COLOURS.items():
        lines += [f'  <material name="{mat}">', f'    <color rgba="{_vec(rgba)}"/>',
                  '  </material>']
    for link in LINK_NAMES:
        lines.append(f'  <link name="{link}">')
        for v in visuals.get(link, []):
            lines += ['    <visual>', f'      {_origin(v.X, _DRAW)}',
                      f'      <geometry>{v.geometry}</geometry>',
                      f'      <material name="{v.material}"/>', '    </visual>']
        lines += inertials.get(link, [])
        lines.append('  </link>')
    for j in range(6):
        lines += [f'  <joint name="{JOINT_NAMES[j]}" type="revolute">',
                  f'    <parent link="{LINK_NAMES[j]}"/>',
                  f'    <child link="{LINK_NAMES[j + 1]}"/>',
                  f'    {_origin(origins[j])}',
                  '    <axis xyz="0 0 1"/>',
                  f'    <limit lower="{_num(robot.q_min[j])}" upper="{_num(robot.q_max[j])}" '
                  f'velocity="{_num(robot.v_max[j])}" effort="{_num(robot.tau_motor_max[j])}"/>',
                  '  </joint>']
    for k, child in enumerate(LINK_NAMES[7:]):
        parent = LINK_NAMES[6 + k]
        lines += [f'  <joint name="{parent}_to_{child}" type="fixed">',
                  f'    <parent link="{parent}"/>', f'    <child link="{child}"/>',
                  f'    {_origin(origins[6 + k])}', '  </joint>']
    lines.append('</robot>')
    return '\n'.join(lines) + '\n'
