"""The built-in 3-D cell: a KUKA KR210 L150 on a linear track, milling with a spindle (the spec's
``kr210``), and its variant with an XYZ stage at the flange (the paper's hexapod in 3-D).

The arm is the URDF shipped in the PyPI package ``rtb-data`` (MIT), read from the installed
package: kinematics, ranges, speeds and link inertias as shipped (its link masses sum to 4.9 t,
solid-CAD estimates heavier than the real robot's 1.1 t; a scenario may override any link's).
The arm is mounted facing +y (yaw 90 deg) on the carriage of a track along world x; in its zero
pose the upper arm is vertical, the forearm and the tool point along +y.  The URDF's ``tool0``
has its x axis out of the flange; the cell's flange frame is it turned by 90 deg about y, so
that its z axis is the flange normal and the tool axis.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from importlib import resources
from pathlib import Path

import numpy as np

from poseopt.model.meshes import RobotMeshes
from poseopt.model.robot import Robot
from poseopt.model.spatial import spatial_robot
from poseopt.model.urdf import Body, Cell, Limits, Stage, Tool, Track, compose_urdf, moving_joints
from poseopt.path.tool_path import Frame

KR210_URDF = "xacro/kuka_description/kuka_kr210/urdf/kr210l150.urdf"
KR210_JOINTS = tuple(f"joint_a{i}" for i in range(1, 7))
TRACK = Track(Limits(-0.5, 4.0, 1.0, 30000.0), Body(1000.0))  # carriage 1000 kg, 1 m/s, 30 kN
# the spindle: 50 kg, a cylinder of radius 0.1 m and length 0.3 m (its centre 0.15 m out), the TCP
# 0.35 m along the flange's z
SPINDLE = Tool(Body(50.0, (0.0, 0.0, 0.15), (0.5, 0.5, 0.25)), (0.0, 0.0, 0.35))
# The test plane: the ISO cube's vertical diagonal plane, parallel to the track and facing the
# robot, its centre 2.2 m in front of the track and 1.5 m up; the frame's x along the track, y up,
# z towards the robot, so the tool axis (the frame's -z) points away from it, into the wall.
TEST_FRAME = Frame((1.8, 2.2, 1.5), (math.pi / 2, 0.0, 0.0))


def kr210_urdf() -> str:
    return resources.files("rtbdata").joinpath(KR210_URDF).read_text()


def kr210_cell(efforts: dict[str, float], stage: bool = False) -> Cell:
    """The cell with the arm joints' effort limits ``efforts`` [N m] (the URDF gives none)."""
    return Cell(
        kr210_urdf(),
        "tool0",
        efforts,
        SPINDLE,
        TRACK,
        Stage() if stage else None,
        mount_rpy=(0.0, 0.0, math.pi / 2),
        flange_rpy=(0.0, math.pi / 2, 0.0),
        source=f"rtbdata/{KR210_URDF}",
        folder=str(resources.files("rtbdata").joinpath(KR210_URDF).parent),
    )


EFFORT_MARGIN = 1.5  # effort limit = this x the largest torque the task needs of the joint
UNLOADED = 0.01  # a joint whose largest static torque is below this share of the largest joint's


def effort_rule(robot: Robot, q: np.ndarray, tau: np.ndarray) -> dict[str, float]:
    """The effort limits [N m] of an arm whose URDF gives none (the spec's rule for ``kr210``):
    EFFORT_MARGIN x the largest static gravity torque |g_j(q)| of each joint over the task's poses
    ``q`` with the tool; a joint gravity does not load in them (below UNLOADED of the largest: a1,
    whose axis is vertical, and a6, the spindle's centre of mass on its axis) gets EFFORT_MARGIN x
    the largest torque |tau_j| of the motion ``tau`` instead (method A's along the path).  Revolute
    joints only (the track's force is the cell's)."""
    static = np.abs(robot.gravity.map(len(q))(np.asarray(q, float).T).full().T).max(axis=0)
    motion = np.abs(np.asarray(tau, float)).max(axis=0)
    revolute = np.array([j.kind == "revolute" for j in robot.joints])
    loaded = static > UNLOADED * static[revolute].max()
    need = np.where(loaded, static, motion)
    return {j.name: float(EFFORT_MARGIN * v) for j, v, r in zip(robot.joints, need, revolute) if r}


@dataclass(frozen=True)
class CellSpec:
    """A 3-D cell as a scenario gives it (``[robot] cell`` or ``urdf``): the composed robot, and
    the stage joints the methods on the robot without additional kinematics (A, B) hold at 0."""

    cell: Cell
    gravity: float = 9.81  # [m/s^2] along -z
    name: str = ""  # the built-in cell's name ("kr210"); "" for an arm from the scenario's URDF file
    orientation: str = "axis"  # [task] orientation: "axis" (the rotation about the tool axis free) or "full"

    @cached_property
    def urdf(self) -> str:
        """The composed robot as URDF text (``robot.urdf`` in every 3-D result)."""
        return compose_urdf(self.cell)

    @property
    def additional_joints(self) -> tuple[str, ...]:
        return self.cell.stage.names if self.cell.stage is not None else ()

    @cached_property
    def names(self) -> list[str]:
        return [name for name, _, _ in moving_joints(self.urdf)]

    def robot(self) -> Robot:
        return spatial_robot(self.urdf, self.gravity, orientation=self.orientation)

    @cached_property
    def meshes(self) -> RobotMeshes:
        """The shapes of the composed robot's links (its URDF's meshes) for the figures."""
        return RobotMeshes(self.urdf, Path(self.cell.folder) if self.cell.folder else None, self.gravity)

    def reduced_robot(self) -> Robot:
        return spatial_robot(self.urdf, self.gravity, locked=self.additional_joints, orientation=self.orientation)

    def seed_pose(self, robot: Robot, p0: np.ndarray) -> np.ndarray:
        """Where the start pose's search begins: every arm joint at 0 (clipped into its range; the
        URDF's zero is its home), the track under the path's start."""
        q = np.clip(np.zeros(robot.n), robot.lower, robot.upper)
        track = self.cell.track
        if track is not None and track.name in robot.names:
            i = robot.names.index(track.name)
            axis = np.asarray(track.axis, float)
            reach = float(robot.tcp(q)[0, :3] @ axis) - q[i]  # the TCP along the track with the track at 0
            q[i] = np.clip(float(np.asarray(p0) @ axis) - reach, robot.lower[i], robot.upper[i])
        return q


__all__ = [
    "EFFORT_MARGIN",
    "KR210_JOINTS",
    "effort_rule",
    "SPINDLE",
    "TEST_FRAME",
    "TRACK",
    "CellSpec",
    "kr210_cell",
    "kr210_urdf",
]
