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
from importlib import resources

from poseopt.model.urdf import Body, Cell, Limits, Stage, Tool, Track
from poseopt.path.tool_path import Frame

KR210_URDF = "xacro/kuka_description/kuka_kr210/urdf/kr210l150.urdf"
KR210_JOINTS = tuple(f"joint_a{i}" for i in range(1, 7))
TRACK = Track(Limits(-0.5, 4.0, 1.0, 30000.0), Body(1000.0))  # carriage 1000 kg, 1 m/s, 30 kN
SPINDLE = Tool(Body(50.0, (0.0, 0.0, 0.15)), (0.0, 0.0, 0.35))  # 50 kg; the TCP 0.35 m along the flange's z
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
    )


__all__ = ["KR210_JOINTS", "SPINDLE", "TEST_FRAME", "TRACK", "kr210_cell", "kr210_urdf"]
