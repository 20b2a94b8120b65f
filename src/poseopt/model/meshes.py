"""The shapes of a URDF's links, for drawing the robot (the 3-D figures and report.html's view).

Each link's ``visual`` geometry is taken where it can be read, else its ``collision`` geometry:
meshes in the formats trimesh reads by itself (STL, OBJ, PLY, OFF, GLB; COLLADA ``.dae`` needs
pycollada, which poseopt does not install, so the KR210's visual meshes give way to its
collision STLs) and the primitives box, cylinder and sphere.  Mesh file names are resolved as ROS
tools resolve them without a ROS installation:

- ``package://NAME/REST``: REST (or NAME/REST) below the URDF's folder or the nearest of its
  parents that has it (the rtb-data KR210's ``package://kuka_kr210_support/meshes/...`` is its
  ``kuka_kr210/meshes/...``);
- ``file:///abs/path`` and absolute paths as they are; other relative paths from the URDF's folder.

A link whose geometry cannot be found or read is drawn as the stick figure only (:attr:`RobotMeshes.missing`
says which, and the figures say how many links have shapes).  Vertices are kept in the link's
frame (the geometry's ``origin`` and ``scale`` applied); :meth:`RobotMeshes.world` moves them with the
link frames' poses from the composed robot's forward kinematics.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import casadi as ca
import numpy as np

MAX_FACES = 20000  # a robot's shapes beyond this many triangles are thinned for drawing (every k-th)


@dataclass(frozen=True)
class LinkShape:
    link: str
    vertices: np.ndarray  # (V, 3) [m] in the link's frame
    faces: np.ndarray  # (F, 3) vertex indices


def _rpy_matrix(rpy) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll), URDF's convention."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def _numbers(text: str | None, default: tuple[float, ...]) -> np.ndarray:
    return np.array([float(v) for v in text.split()]) if text else np.array(default, float)


def resolve_mesh(filename: str, folder: Path | None) -> Path | None:
    """The file a URDF's mesh ``filename`` names (module doc), None if it is not found."""
    if filename.startswith("file://"):
        path = Path(filename[len("file://") :])
        return path if path.is_file() else None
    if filename.startswith("package://"):
        name, _, rest = filename[len("package://") :].partition("/")
        if folder is None:
            return None
        for base in (folder, *folder.parents):
            for candidate in (base / rest, base / name / rest):
                if candidate.is_file():
                    return candidate
        return None
    path = Path(filename)
    if not path.is_absolute():
        if folder is None:
            return None
        path = folder / path
    return path if path.is_file() else None


def _geometry(element: ET.Element, folder: Path | None) -> tuple[np.ndarray, np.ndarray] | None:
    """(vertices, faces) of a ``visual`` or ``collision`` element in its link's frame, or None."""
    import trimesh

    geometry = element.find("geometry")
    if geometry is None or len(geometry) == 0:
        return None
    shape = geometry[0]
    try:
        if shape.tag == "mesh":
            path = resolve_mesh(shape.get("filename", ""), folder)
            if path is None:
                return None
            mesh = trimesh.load(str(path), force="mesh")
            mesh.apply_scale(_numbers(shape.get("scale"), (1.0, 1.0, 1.0)))
        elif shape.tag == "box":
            mesh = trimesh.creation.box(extents=_numbers(shape.get("size"), (0.0, 0.0, 0.0)))
        elif shape.tag == "cylinder":
            mesh = trimesh.creation.cylinder(float(shape.get("radius")), float(shape.get("length")), sections=24)
        elif shape.tag == "sphere":
            mesh = trimesh.creation.icosphere(subdivisions=2, radius=float(shape.get("radius")))
        else:
            return None
    except Exception:  # noqa: BLE001 (a format trimesh cannot read here, a broken file: the other geometry, or none)
        return None
    vertices, faces = np.asarray(mesh.vertices, float), np.asarray(mesh.faces, int)
    if len(faces) == 0:
        return None
    origin = element.find("origin")
    xyz = _numbers(origin.get("xyz") if origin is not None else None, (0.0, 0.0, 0.0))
    rpy = _numbers(origin.get("rpy") if origin is not None else None, (0.0, 0.0, 0.0))
    return vertices @ _rpy_matrix(rpy).T + xyz, faces


def merge(parts: list[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    """Meshes (vertices, faces) as one: the vertices stacked, each part's faces renumbered."""
    offsets = np.cumsum([0] + [len(v) for v, _ in parts[:-1]])
    return np.vstack([v for v, _ in parts]), np.vstack([f + o for (_, f), o in zip(parts, offsets)])


def placed(shapes: tuple[LinkShape, ...], poses: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """(vertices in the world, faces) of each shape at its link's pose (links, 3 or 4, 4)."""
    return [(s.vertices @ T[:3, :3].T + T[:3, 3], s.faces) for s, T in zip(shapes, poses)]


def link_shapes(urdf: str, folder: Path | None) -> tuple[tuple[LinkShape, ...], tuple[str, ...]]:
    """Every link's shape (module doc), and the links that have geometry that could not be read."""
    shapes, missing = [], []
    for link in ET.fromstring(urdf).findall("link"):
        elements = link.findall("visual") + link.findall("collision")
        if not elements:
            continue
        parts = []
        for kind in ("visual", "collision"):  # all of the link's visuals, else all of its collisions
            found = [_geometry(e, folder) for e in link.findall(kind)]
            parts = [p for p in found if p is not None]
            if parts and len(parts) == len(found):
                break
        if not parts:
            missing.append(link.get("name"))
            continue
        shapes.append(LinkShape(link.get("name"), *merge(parts)))
    total = sum(len(s.faces) for s in shapes)
    if total > MAX_FACES:  # thinned: a drawing, not a model
        k = math.ceil(total / MAX_FACES)
        shapes = [LinkShape(s.link, s.vertices, s.faces[::k]) for s in shapes]
    return tuple(shapes), tuple(missing)


@dataclass(frozen=True)
class RobotMeshes:
    """The shapes of a composed robot's links and their poses as functions of the joints."""

    urdf: str  # the composed robot
    folder: Path | None  # where the arm's mesh files are resolved from
    gravity: float = 9.81
    _frames: dict = field(default_factory=dict, compare=False, repr=False)

    @cached_property
    def _shapes(self) -> tuple[tuple[LinkShape, ...], tuple[str, ...]]:
        return link_shapes(self.urdf, self.folder)

    @property
    def shapes(self) -> tuple[LinkShape, ...]:
        return self._shapes[0]

    @property
    def missing(self) -> tuple[str, ...]:
        """Links with a geometry that could not be found or read (drawn as the stick figure only)."""
        return self._shapes[1]

    def _poses(self, names: tuple[str, ...]) -> ca.Function:
        """q (of the joints ``names``; the others at 0) -> the shaped links' poses, (4, 4 k)."""
        if names not in self._frames:
            from adam.casadi import KinDynComputations

            from poseopt.model.spatial import _prismatic_motion_subspace

            _prismatic_motion_subspace()
            kd = KinDynComputations(self.urdf, list(names), gravity=np.array([0, 0, -self.gravity, 0, 0, 0]))
            q = ca.SX.sym("q", len(names))
            poses = [kd.forward_kinematics(s.link, ca.SX.eye(4), q) for s in self.shapes]
            self._frames[names] = ca.Function("link_poses", [q], [ca.horzcat(*poses)])
        return self._frames[names]

    def poses(self, names: tuple[str, ...], q: np.ndarray) -> np.ndarray:
        """The shaped links' world poses (samples, links, 4, 4) at the joint values ``q`` (samples, n)."""
        q = np.atleast_2d(np.asarray(q, float))
        fun = self._poses(tuple(names)).map(len(q))
        flat = np.asarray(fun(q.T)).reshape(4, len(q), len(self.shapes), 4)  # (row, sample, link, col)
        return flat.transpose(1, 2, 0, 3)

    def world(self, names: tuple[str, ...], q: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
        """(vertices in the world, faces) of every shaped link at one pose ``q`` (n,)."""
        return placed(self.shapes, self.poses(names, q)[0])


__all__ = ["MAX_FACES", "LinkShape", "RobotMeshes", "link_shapes", "merge", "placed", "resolve_mesh"]
