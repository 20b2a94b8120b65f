"""Figures of a robot in 3-D (a cell from URDF): the robot as a stick figure at several instants,
its links' shapes from the URDF's meshes at some of them (``model/meshes.py``), with the TCP and
flange paths, and the workpiece-plane view the planar figures draw.

The planar figures (``figures.py``, ``path_figure.py``) draw a 3-D tool path in the x-y plane of
its workpiece frame (:func:`in_plane`): where the path lies in that plane, as the built-in
``kr210`` path does, the picture is the planar reference's.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from matplotlib import colormaps
from matplotlib.figure import Figure

if TYPE_CHECKING:
    from poseopt.api import Result
    from poseopt.model.meshes import RobotMeshes


def in_plane(path, points: np.ndarray) -> np.ndarray:
    """World points (N, 2 or 3) as the planar figures draw them: a 3-D tool path's in the x-y plane
    of its workpiece frame, a planar path's as they are."""
    frame = getattr(path, "frame", None)
    points = np.asarray(points, float)
    if frame is None or points.shape[-1] < 3:
        return points
    return frame.local(points[..., :3])[..., :2]


def plane_labels(path) -> tuple[str, str]:
    """The axis labels of :func:`in_plane`'s coordinates."""
    if getattr(path, "frame", None) is None:
        return "x [m]", "y [m]"
    return "workpiece x [m]", "workpiece y [m]"


def bounding_cube(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """(lowest corner, centre, half edge) of the cube that holds ``points`` (N, 3) with a margin
    (equal axes: a 3-D view that does not distort the robot)."""
    low, high = points.min(axis=0), points.max(axis=0)
    return low, 0.5 * (low + high), 0.55 * float(np.max(high - low))


def robot_meshes(result: Result) -> RobotMeshes | None:
    """The shapes of a 3-D result's robot (its URDF's meshes), None for a planar one."""
    cell = getattr(result.scenario, "cell", None)
    return cell.meshes if cell is not None else None


def draw_shapes(ax, meshes: RobotMeshes, names: Sequence[str], q: np.ndarray, color, alpha: float = 0.28) -> np.ndarray:
    """The robot's link shapes at the pose ``q`` on a 3-D axes, shaded, in ``color``; their
    vertices (N, 3), for the axes' limits."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    triangles = [v[f] for v, f in meshes.world(tuple(names), q)]
    if triangles:
        solid = Poly3DCollection(np.concatenate(triangles), facecolors=color, linewidths=0.0, alpha=alpha, shade=True)
        solid.set_rasterized(True)  # (a bitmap inside the SVG: thousands of triangles as vectors made it 4.5 MB)
        ax.add_collection3d(solid)
        return np.concatenate(triangles).reshape(-1, 3)
    return np.zeros((0, 3))


def fig3_poses_3d(results: Sequence[Result], instants: int = 7, shaped: int = 3) -> Figure:
    """The robot as a stick figure (base, each joint, flange, TCP) at ``instants`` equally spaced
    times, at ``shaped`` of them (the first, the last and equally between) also with its links'
    shapes from the URDF's meshes where it has them, with the reference path, the TCP's and the
    flange's paths, one 3-D panel per method."""
    fig = Figure(figsize=(7.5, 6.0 * len(results)), layout="constrained")
    cmap = colormaps["viridis"]
    for row, result in enumerate(results):
        ax = fig.add_subplot(len(results), 1, row + 1, projection="3d")
        tr, robot = result.trajectory, result.robot
        idx = np.linspace(0, len(tr.t) - 1, instants).round().astype(int)
        pts = robot.points(tr.q[idx])  # (instants, points, 3)
        meshes = robot_meshes(result)
        with_shapes = meshes is not None and len(meshes.shapes) > 0
        solids = [np.zeros((0, 3))]
        if with_shapes:
            for j in np.linspace(0, len(idx) - 1, min(shaped, len(idx))).round().astype(int):
                solids.append(draw_shapes(ax, meshes, robot.names, tr.q[idx[j]], cmap(j / max(1, len(idx) - 1))))
        ref = result.evaluation.p_ref
        ax.plot(*ref.T, color="0.5", lw=1.5, label="reference path")
        flange = robot.point("flange", tr.q)
        ax.plot(*flange.T, color="tab:orange", lw=0.8, label="flange")
        names = list(robot.key_point_names)
        chain = [i for i, n in enumerate(names) if n != "base"]
        for j, p in enumerate(pts):
            c = cmap(j / max(1, len(idx) - 1))
            ax.plot(*p[chain].T, "-o", color=c, lw=1.6, ms=2.5)
        if robot.joints[0].kind == "prismatic":  # the track's stroke
            first = robot.joints[0]
            ends = np.array([np.r_[first.lower, tr.q[0, 1:]], np.r_[first.upper, tr.q[0, 1:]]])
            stroke = robot.points(ends)[:, names.index(first.name), :]
            ax.plot(*stroke.T, color="0.3", lw=4, solid_capstyle="butt", label=first.name)
        everything = np.vstack([pts.reshape(-1, 3), ref, *solids])
        low, centre, half = bounding_cube(everything)
        ax.set(xlim=(centre[0] - half, centre[0] + half), ylim=(centre[1] - half, centre[1] + half))
        ax.set(zlim=(low[2] - 0.05 * half, low[2] + 1.95 * half))  # (from the lowest point: the base)
        ax.set_box_aspect((1, 1, 1))
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_zlabel("z [m]")
        ax.view_init(elev=20, azim=-120)
        shapes = ""
        if with_shapes:
            drawn = len(meshes.shapes)
            shapes = f"; links' shapes at {min(shaped, len(idx))} ({drawn} of {drawn + len(meshes.missing)} links)"
        ax.set_title(
            f"{result.method}: robot at {instants} instants (dark: t = 0, light: t = {tr.t[-1]:.0f} s){shapes}",
            fontsize=9,
        )
        ax.legend(loc="upper left", fontsize=7)
    return fig


__all__ = ["bounding_cube", "draw_shapes", "fig3_poses_3d", "in_plane", "plane_labels", "robot_meshes"]
