"""A small 3D view of the cell with matplotlib: the robot drawn from its URDF, the plate, the
programmed seam and the actual tool path.

The URDF is read here on its own (links' visual primitives, joints' origins and axes), not
through the generator, so the picture is what any URDF consumer sees. Link poses follow the
URDF joint chain from the root: ``X_W,child = X_W,parent · X_origin · Rot(axis, q)``.

Used by the run report (:func:`draw_cell` as one panel) and for the documentation picture
(:func:`render_png`, ``docs/kr500_2mt_weld_posture.png``). Pure module (numpy, matplotlib).
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from pathlib import Path
from typing import Any, Mapping, Sequence
import xml.etree.ElementTree as ET

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Visual:
    """One visual primitive of a link: pose in the link frame, kind and size, colour."""

    X: Array
    kind: str  # 'cylinder' (radius, length) or 'box' (x, y, z)
    size: tuple[float, ...]
    rgba: tuple[float, float, float, float]


@dataclass(frozen=True)
class Joint:
    """One URDF joint: parent → child at ``origin`` (4×4), turning about ``axis`` (revolute)."""

    name: str
    kind: str
    parent: str
    child: str
    origin: Array
    axis: Array


@dataclass(frozen=True)
class UrdfModel:
    """The parts of a URDF this view needs."""

    name: str
    root: str
    visuals: dict[str, tuple[Visual, ...]]
    joints: tuple[Joint, ...]  # parents before children

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Names of the movable joints, in chain order."""
        return tuple(j.name for j in self.joints if j.kind in ('revolute', 'continuous'))


def _floats(text: str | None, n: int, default: float = 0.0) -> list[float]:
    vals = [float(v) for v in text.split()] if text else [default] * n
    if len(vals) != n:
        raise ValueError(f'URDF: expected {n} numbers, got {text!r}')
    return vals


def _rot_rpy(r: float, p: float, y: float) -> Array:
    cr, sr, cp, sp, cy, sy = (math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y),
                              math.sin(y))
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def _origin(elem: ET.Element | None) -> Array:
    X = np.eye(4)
    if elem is not None:
        X[:3, :3] = _rot_rpy(*_floats(elem.get('rpy'), 3))
        X[:3, 3] = _floats(elem.get('xyz'), 3)
    return X


def _axis_rotation(axis: Array, angle: float) -> Array:
    """Rodrigues: rotation by ``angle`` about the unit ``axis``."""
    k = axis / np.linalg.norm(axis)
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    out: Array = np.eye(3) + math.sin(angle) * K + (1.0 - math.cos(angle)) * (K @ K)
    return out


def parse_urdf(text: str) -> UrdfModel:
    """Read links' visuals (cylinders, boxes; named materials) and the joint tree of a URDF.

    Raises
    ------
    ValueError
        When the text is not a URDF with one root link, or a joint names an unknown link.
    """
    try:
        robot = ET.fromstring(text)
    except ET.ParseError as exc:
        raise ValueError(f'URDF: not valid XML ({exc})') from None
    if robot.tag != 'robot':
        raise ValueError(f'URDF: root element is <{robot.tag}>, expected <robot>')
    materials: dict[str, tuple[float, float, float, float]] = {}
    for mat in robot.findall('material'):
        colour = mat.find('color')
        if colour is not None:
            r, g, b, a = _floats(colour.get('rgba'), 4, 1.0)
            materials[mat.get('name', '')] = (r, g, b, a)
    visuals: dict[str, tuple[Visual, ...]] = {}
    for link in robot.findall('link'):
        out = []
        for vis in link.findall('visual'):
            geom = vis.find('geometry')
            if geom is None or len(geom) == 0:
                continue
            shape = geom[0]
            if shape.tag == 'cylinder':
                size: tuple[float, ...] = (float(shape.get('radius', 0)),
                                           float(shape.get('length', 0)))
            elif shape.tag == 'box':
                size = tuple(_floats(shape.get('size'), 3))
            else:
                continue  # meshes and spheres are not drawn here
            used = vis.find('material')
            rgba = (0.6, 0.6, 0.6, 1.0)
            if used is not None:
                own = used.find('color')
                if own is not None:
                    r, g, b, a = _floats(own.get('rgba'), 4, 1.0)
                    rgba = (r, g, b, a)
                else:
                    rgba = materials.get(used.get('name', ''), rgba)
            out.append(Visual(_origin(vis.find('origin')), shape.tag, size, rgba))
        visuals[link.get('name', '')] = tuple(out)
    joints = []
    for elem in robot.findall('joint'):
        parent, child = elem.find('parent'), elem.find('child')
        if parent is None or child is None:
            raise ValueError(f"URDF: joint {elem.get('name')!r} needs a parent and a child")
        axis_elem = elem.find('axis')
        # URDF's default axis is x.
        axis = (np.array(_floats(axis_elem.get('xyz'), 3)) if axis_elem is not None
                else np.array([1.0, 0.0, 0.0]))
        joints.append(Joint(elem.get('name', ''), elem.get('type', 'fixed'),
                            parent.get('link', ''), child.get('link', ''),
                            _origin(elem.find('origin')), axis))
    children = {j.child for j in joints}
    roots = [name for name in visuals if name not in children]
    if len(roots) != 1:
        raise ValueError(f'URDF: expected one root link, found {roots}')
    for j in joints:
        for end in (j.parent, j.child):
            if end not in visuals:
                raise ValueError(f'URDF: joint {j.name!r} names unknown link {end!r}')
    ordered: list[Joint] = []
    known = {roots[0]}
    pending = list(joints)
    while pending:
        ready = [j for j in pending if j.parent in known]
        if not ready:
            raise ValueError('URDF: the joints do not form a tree')
        for j in ready:
            ordered.append(j)
            known.add(j.child)
            pending.remove(j)
    return UrdfModel(robot.get('name', ''), roots[0], visuals, tuple(ordered))


def link_poses(model: UrdfModel, q: Sequence[float] | Mapping[str, float],
               X_W_root: Array | None = None) -> dict[str, Array]:
    """Pose in world of every link (4×4) at joint values ``q`` (chain order or by name)."""
    values = dict(q) if isinstance(q, Mapping) else dict(zip(model.joint_names, q))
    poses = {model.root: np.eye(4) if X_W_root is None else np.asarray(X_W_root, float)}
    for j in model.joints:
        X = poses[j.parent] @ j.origin
        if j.kind in ('revolute', 'continuous'):
            R = np.eye(4)
            R[:3, :3] = _axis_rotation(j.axis, float(values.get(j.name, 0.0)))
            X = X @ R
        elif j.kind == 'prismatic':
            T = np.eye(4)
            T[:3, 3] = j.axis * float(values.get(j.name, 0.0))
            X = X @ T
        poses[j.child] = X
    return poses


def _cylinder_faces(X: Array, radius: float, length: float, n: int = 18) -> list[Array]:
    a = np.linspace(0.0, 2.0 * math.pi, n + 1)
    ring = np.column_stack((radius * np.cos(a), radius * np.sin(a)))
    lo = np.column_stack((ring, np.full(n + 1, -0.5 * length)))
    hi = np.column_stack((ring, np.full(n + 1, 0.5 * length)))
    R, p = X[:3, :3], X[:3, 3]
    lo, hi = lo @ R.T + p, hi @ R.T + p
    faces = [np.array([lo[k], lo[k + 1], hi[k + 1], hi[k]]) for k in range(n)]
    return faces + [lo[:-1], hi[:-1]]


def _box_faces(X: Array, size: Sequence[float]) -> list[Array]:
    hx, hy, hz = (0.5 * s for s in size)
    c = np.array([[sx * hx, sy * hy, sz * hz] for sx in (-1, 1) for sy in (-1, 1)
                  for sz in (-1, 1)]) @ X[:3, :3].T + X[:3, 3]
    idx = ((0, 1, 3, 2), (4, 5, 7, 6), (0, 1, 5, 4), (2, 3, 7, 6), (0, 2, 6, 4), (1, 3, 7, 5))
    return [c[list(f)] for f in idx]


def robot_faces(model: UrdfModel, poses: Mapping[str, Array]
                ) -> tuple[list[Array], list[tuple[float, float, float, float]]]:
    """Polygons (world) and their colours of every link visual at ``poses``."""
    faces: list[Array] = []
    colours: list[tuple[float, float, float, float]] = []
    for link, visuals in model.visuals.items():
        for v in visuals:
            X = poses[link] @ v.X
            fs = (_cylinder_faces(X, v.size[0], v.size[1]) if v.kind == 'cylinder'
                  else _box_faces(X, v.size))
            faces += fs
            colours += [v.rgba] * len(fs)
    return faces, colours


def draw_cell(ax: Any, model: UrdfModel, q: Sequence[float], *, X_WB: Array | None = None,
              plate: tuple[Sequence[float], Sequence[float], float, float] | None = None,
              seam_W: Array | None = None, path_W: Array | None = None,
              view: tuple[float, float] = (22.0, -58.0)) -> None:
    """Draw the robot at ``q``, the plate, the seam and the tool path on a 3D axes.

    Parameters
    ----------
    ax : mpl_toolkits.mplot3d.Axes3D
    model : UrdfModel
    q : sequence of 6 float
        Joint values [rad] (URDF chain order).
    X_WB : ndarray (4, 4), optional
        Pose of the URDF root (base_link) in world.
    plate : ((x0, x1), (y0, y1), top_z, thickness), optional
        The plate box [m].
    seam_W, path_W : ndarray (n, 3), optional
        Programmed seam and actual tool path in world [m].
    view : (elevation, azimuth)
        Camera angles [deg].
    """
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    poses = link_poses(model, q, X_WB)
    faces, colours = robot_faces(model, poses)
    ax.add_collection3d(Poly3DCollection(faces, facecolors=colours, edgecolors=colours,
                                         linewidths=0.2, shade=True), autolim=False)
    pts = [np.vstack(faces)]
    if plate is not None:
        (x0, x1), (y0, y1), top, thick = plate
        X = np.eye(4)
        X[:3, 3] = [0.5 * (x0 + x1), 0.5 * (y0 + y1), top - 0.5 * thick]
        box = _box_faces(X, (x1 - x0, y1 - y0, thick))
        plate_faces = Poly3DCollection(box, facecolors=(0.72, 0.74, 0.78, 0.8),
                                       edgecolors=(0.4, 0.4, 0.45, 1.0), linewidths=0.4)
        ax.add_collection3d(plate_faces, autolim=False)
        pts.append(np.vstack(box))
    if seam_W is not None and len(seam_W) >= 2:
        s = np.asarray(seam_W)
        ax.plot(s[:, 0], s[:, 1], s[:, 2] + 0.002, color=(1.0, 0.75, 0.0), lw=1.6,
                label='programmed seam')
    if path_W is not None and len(path_W) >= 2:
        p = np.asarray(path_W)
        ax.plot(p[:, 0], p[:, 1], p[:, 2], color=(0.0, 0.45, 0.9), lw=1.0,
                label='tool path')
    # Equal scale on the three axes over the drawn scene, floor at z = 0.
    allp = np.vstack(pts)
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    lo[2] = min(lo[2], 0.0)
    centre, half = 0.5 * (lo + hi), 0.5 * float(np.max(hi - lo)) * 1.05
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(max(0.0, centre[2] - half), max(0.0, centre[2] - half) + 2.0 * half)
    ax.set_box_aspect((1.0, 1.0, 1.0))
    ax.set_xlabel('x [m]', fontsize=7)
    ax.set_ylabel('y [m]', fontsize=7)
    ax.set_zlabel('z [m]', fontsize=7)
    ax.tick_params(labelsize=6)
    ax.view_init(elev=view[0], azim=view[1])


def render_png(path: Path | str, urdf_text: str, q: Sequence[float], *,
               X_WB: Array | None = None,
               plate: tuple[Sequence[float], Sequence[float], float, float] | None = None,
               seam_W: Array | None = None, title: str = '', dpi: int = 110) -> Path:
    """Write a PNG of the robot at ``q`` (with the plate and seam when given)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(7.0, 6.2))
    ax = fig.add_subplot(projection='3d')
    draw_cell(ax, parse_urdf(urdf_text), q, X_WB=X_WB, plate=plate, seam_W=seam_W)
    if title:
        ax.set_title(title, fontsize=10)
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out, dpi=dpi)
    plt.close(fig)
    return out
