"""Tool paths in 3-D: the TCP position p(s) and the tool axis a(s), in the world frame, read in a
workpiece frame.

- The workpiece frame: ``origin`` [m] and ``rpy`` [rad] in the world, R = Rz(yaw) Ry(pitch) Rx(roll).
- A waypoint CSV for a 3-D robot: header ``x,y,z`` (the tool axis is the frame's -z everywhere)
  or ``x,y,z,i,j,k`` (the tool axis at each point, normalised here), metres, in that frame.
- p(s) is the cubic arc-length spline of the planar paths (``path/spline.py``) through the world
  points; a(s) is the cubic spline of the waypoints' axes over the same arc length, normalised
  where it is evaluated.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import casadi as ca
import numpy as np
from scipy.interpolate import BSpline, make_interp_spline

from poseopt.errors import ScenarioError
from poseopt.path.spline import ReferencePath
from poseopt.path.waypoints import read_table

MAX_TURN = math.radians(90.0)  # largest change of the tool axis between neighbouring waypoints
MAX_ALONG_HELPER = math.cos(math.radians(8.0))  # the tool axis's largest cosine with the path's helper axis


@dataclass(frozen=True)
class Frame:
    """A frame in the world: origin [m] and roll, pitch, yaw [rad] (R = Rz Ry Rx)."""

    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @property
    def rotation(self) -> np.ndarray:
        roll, pitch, yaw = self.rpy
        cr, sr, cp, sp, cy, sy = (f(a) for a in (roll, pitch, yaw) for f in (math.cos, math.sin))
        rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
        ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
        rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
        return rz @ ry @ rx

    def points(self, local: np.ndarray) -> np.ndarray:
        """World coordinates of points given in this frame, (N, 3)."""
        return np.asarray(self.origin, float) + np.asarray(local, float) @ self.rotation.T

    def directions(self, local: np.ndarray) -> np.ndarray:
        return np.asarray(local, float) @ self.rotation.T

    def local(self, world: np.ndarray) -> np.ndarray:
        """Coordinates in this frame of points given in the world, (N, 3)."""
        return (np.asarray(world, float) - np.asarray(self.origin, float)) @ self.rotation


@dataclass(frozen=True)
class ToolPath:
    """p(s) and a(s) in the world frame, s the TCP's arc length [m]; where a method needs a path
    it is one (``position``, ``tangent``, ... are p(s)'s), and its servo reference r(s) is
    (p, b1, b2) (``model/tool_axis.py``)."""

    path: ReferencePath  # p(s), 3-D
    axes: np.ndarray  # (N, 3) unit tool axis at each waypoint
    frame: Frame = Frame()  # the workpiece frame it was given in (figures draw the path in its x-y plane)

    @classmethod
    def in_frame(cls, planar: ReferencePath, frame: Frame, axis=(0.0, 0.0, -1.0)) -> ToolPath:
        """A planar path (x, y in metres) laid into the frame's x-y plane, the tool axis ``axis`` in
        the frame (its -z: normal to the plane, into the work).  A B-spline's image under a rigid
        motion is the B-spline of its moved coefficients, so s stays the arc length exactly."""
        spline = planar.spline
        coeffs = np.asarray(spline.c, float)
        lifted = frame.points(np.column_stack([coeffs, np.zeros(len(coeffs))]))
        waypoints = frame.points(np.column_stack([planar.waypoints, np.zeros(len(planar.waypoints))]))
        position = ReferencePath(
            waypoints=waypoints,
            spline=BSpline(spline.t, lifted, spline.k),
            waypoint_s=planar.waypoint_s,
            source=planar.source,
            layout=planar.layout,
        )
        world_axis = frame.directions(np.asarray(axis, float)[None, :])
        return cls(position, np.repeat(world_axis / np.linalg.norm(world_axis), len(waypoints), axis=0), frame)

    # ------------------------------------------------------- p(s): what a ReferencePath gives
    @property
    def length(self) -> float:
        return self.path.length

    @property
    def waypoints(self) -> np.ndarray:
        return self.path.waypoints

    @property
    def waypoint_s(self) -> np.ndarray:
        return self.path.waypoint_s

    @property
    def source(self) -> str:
        return self.path.source

    @property
    def layout(self):
        return self.path.layout

    @property
    def spline(self) -> BSpline:
        """p(s)'s B-spline (the planar one's knots; the feed law's zone limits read them)."""
        return self.path.spline

    def position(self, s: np.ndarray | float) -> np.ndarray:
        return self.path.position(s)

    def tangent(self, s: np.ndarray | float) -> np.ndarray:
        return self.path.tangent(s)

    def curvature_vector(self, s: np.ndarray | float) -> np.ndarray:
        return self.path.curvature_vector(s)

    # ------------------------------------------------------- a(s) and the servo reference
    @cached_property
    def helper(self) -> np.ndarray:
        """The world axis least parallel to every tool axis of the path: b1(s) is it made
        orthogonal to a(s), one choice for the whole path, so the basis turns smoothly with a."""
        worst = np.max(np.abs(self.axes), axis=0)
        return np.eye(3)[int(np.argmin(worst))]

    @cached_property
    def casadi(self) -> ca.Function:
        """r(s) = (p, b1, b2) as a CasADi function (method D's servo constraint, eq. 6.3): p(s) from
        the path's B-spline function (``ReferencePath.casadi``, never inlined), a(s) the axis spline
        (going on along its end tangents outside [0, L], as p does), normalised, and b1, b2 from
        it and :attr:`helper` as :meth:`reference` makes them."""
        s = ca.MX.sym("s")
        p = self.path.casadi(s)
        if self._axis_spline is None:
            a = ca.DM(self.axes[0])
        else:
            spline, length = self._axis_spline, self.length
            coeffs = np.asarray(spline.c, float).reshape(-1).tolist()
            f = ca.Function.bspline("a_bspline", [list(spline.t)], coeffs, [int(spline.k)], 3)
            a0, a1 = ca.DM(spline(0.0)), ca.DM(spline(length))
            d0, d1 = ca.DM(spline(0.0, 1)), ca.DM(spline(length, 1))
            inside = f(ca.fmin(ca.fmax(s, 0.0), length))
            raw = ca.if_else(s >= length, a1 + d1 * (s - length), ca.if_else(s <= 0.0, a0 + d0 * s, inside))
            a = raw / ca.norm_2(raw)
        e = ca.DM(self.helper)
        b1 = e - ca.dot(a, e) * a
        b1 = b1 / ca.norm_2(b1)
        return ca.Function("r", [s], [ca.vertcat(p, b1, ca.cross(a, b1))], {"never_inline": True})

    def reference(self, s: np.ndarray | float) -> np.ndarray:
        """r(s) = (p, b1, b2), (N, 9): the TCP position and two unit vectors orthogonal to the
        tool axis a(s), whose products with the TCP's z axis the servo constraint holds at zero."""
        a = self.axis(s)
        b1 = self.helper - (a @ self.helper)[:, None] * a
        b1 /= np.linalg.norm(b1, axis=1, keepdims=True)
        r = np.column_stack([np.atleast_2d(self.position(s)), b1, np.cross(a, b1)])
        return r if np.ndim(s) else r[0]

    @cached_property
    def _axis_spline(self):
        """The cubic spline of the waypoints' axes over arc length (None: one axis throughout)."""
        if np.all(self.axes == self.axes[0]):
            return None
        return make_interp_spline(self.path.waypoint_s, self.axes, k=min(3, len(self.axes) - 1))

    def axis(self, s: np.ndarray) -> np.ndarray:
        """The unit tool axis at s, (N, 3)."""
        s = np.clip(np.atleast_1d(np.asarray(s, float)), 0.0, self.length)
        if self._axis_spline is None:
            return np.repeat(self.axes[:1], len(s), axis=0)
        raw = self._axis_spline(s)
        return raw / np.linalg.norm(raw, axis=1, keepdims=True)


def read_tool_path(path: Path, frame: Frame = Frame()) -> ToolPath:
    """A 3-D waypoint CSV in ``frame``; every problem a one-line :class:`ScenarioError` (the
    reader's, and a zero tool axis, or one turning by more than MAX_TURN from a waypoint to the
    next, with its line)."""
    header, rows = read_table(path, (("x", "y", "z"), ("x", "y", "z", "i", "j", "k")))
    local_axes = rows[:, 3:6] if len(header) == 6 else np.tile([0.0, 0.0, -1.0], (len(rows), 1))
    norms = np.linalg.norm(local_axes, axis=1)
    for i, norm in enumerate(norms):
        if norm < 1e-9:
            raise ScenarioError(str(path), f"waypoint {i + 1}", "the tool axis (i, j, k) must not be zero")
    axes = frame.directions(local_axes / norms[:, None])
    turns = np.arccos(np.clip(np.sum(axes[1:] * axes[:-1], axis=1), -1.0, 1.0))
    if len(turns) and turns.max() > MAX_TURN:
        i = int(np.argmax(turns)) + 1
        raise ScenarioError(
            str(path),
            f"waypoint {i + 1}",
            f"the tool axis turns by {math.degrees(turns[i - 1]):.1f} deg from the waypoint before "
            f"(at most {math.degrees(MAX_TURN):g} deg)",
        )
    position = ReferencePath.from_waypoints(frame.points(rows[:, :3]), source=str(path))
    tool_path = ToolPath(position, axes, frame)
    along = np.abs(axes @ tool_path.helper)
    if along.max() > MAX_ALONG_HELPER:  # (b1 = the helper made normal to a would vanish there)
        i = int(np.argmax(along))
        raise ScenarioError(
            str(path),
            f"waypoint {i + 1}",
            "the tool axes point along every world axis somewhere (within 8 deg of x, y and z): "
            "one path's axes must keep away from one world axis",
        )
    return tool_path


__all__ = ["Frame", "ToolPath", "read_tool_path"]
