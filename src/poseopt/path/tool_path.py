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

import numpy as np
from scipy.interpolate import make_interp_spline

from poseopt.errors import ScenarioError
from poseopt.path.spline import ReferencePath
from poseopt.path.waypoints import read_table

MAX_TURN = math.radians(90.0)  # largest change of the tool axis between neighbouring waypoints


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


@dataclass(frozen=True)
class ToolPath:
    """p(s) and a(s) in the world frame, s the TCP's arc length [m]."""

    position: ReferencePath  # 3-D
    axes: np.ndarray  # (N, 3) unit tool axis at each waypoint

    @property
    def length(self) -> float:
        return self.position.length

    @cached_property
    def _axis_spline(self):
        """The cubic spline of the waypoints' axes over arc length (None: one axis throughout)."""
        if np.all(self.axes == self.axes[0]):
            return None
        return make_interp_spline(self.position.waypoint_s, self.axes, k=min(3, len(self.axes) - 1))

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
    return ToolPath(position, axes)


__all__ = ["Frame", "ToolPath", "read_tool_path"]
