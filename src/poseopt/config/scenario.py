"""A validated scenario: what the loader (``config/loader.py``) makes of a TOML file."""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from poseopt.config.settings import EnergyIKSettings, IKSettings, MPPOSettings, SMPPOSettings
from poseopt.model.cells import CellSpec
from poseopt.model.drives import DriveModel
from poseopt.model.planar import ChainSpec, build_robot, reduced_robot
from poseopt.model.robot import Robot
from poseopt.path.spline import ReferencePath
from poseopt.path.timing import TimingLaw


@dataclass(frozen=True)
class Scenario:
    """The robot, drives, path, timing law and method settings of one scenario."""

    name: str
    description: str
    source: str  # the file it was read from, or "NAME (built-in)"
    chain: ChainSpec | None  # the planar robot; None for a 3-D cell
    drives: DriveModel  # one entry per joint of the full chain
    path: ReferencePath
    timing: TimingLaw
    start: dict[str, float]  # joints fixed at the start pose
    path_spec: dict[str, Any]  # the validated [path] table: its source's key and value, and the source's options
    timing_spec: dict[str, Any]  # the validated [timing] table: the law and its options
    ik: IKSettings
    energy_ik: EnergyIKSettings
    mppo: MPPOSettings
    smppo: SMPPOSettings
    data: dict[str, Any] = field(repr=False, compare=False)  # the merged TOML, for reports
    cell: CellSpec | None = None  # the 3-D cell (model/cells.py); None for the planar robot

    @property
    def spatial(self) -> bool:
        """Whether the robot is a 3-D cell from URDF (the path then a ToolPath)."""
        return self.cell is not None

    @property
    def joint_names(self) -> list[str]:
        """Every joint of the full robot, in its order."""
        return self.cell.names if self.cell is not None else self.chain.names

    @property
    def additional_joints(self) -> tuple[str, ...]:
        """The joints the robot without additional kinematics holds at 0 (the hexapod, the stage)."""
        return self.cell.additional_joints if self.cell is not None else self.chain.additional_joints

    @cached_property
    def robot(self) -> Robot:
        """The full robot (5 joints on the reference scenario)."""
        return self.cell.robot() if self.cell is not None else build_robot(self.chain)

    @cached_property
    def reduced_robot(self) -> Robot:
        """The robot without its additional kinematics (3 joints on the reference scenario)."""
        return self.cell.reduced_robot() if self.cell is not None else reduced_robot(self.chain)

    def seed_pose(self, robot: Robot) -> np.ndarray:
        """Where the start pose's search begins: the middle of every joint range (a 3-D cell: its
        arm's home, the track under the path's start)."""
        if self.cell is not None:
            return self.cell.seed_pose(robot, self.path.position(0.0))
        return 0.5 * (robot.lower + robot.upper)

    def drives_for(self, robot: Robot) -> DriveModel:
        """The drive model of the joints ``robot`` has."""
        return self.drives.subset([self.joint_names.index(n) for n in robot.names])

    @property
    def digest(self) -> str:
        """A hash of the merged scenario data (the path's samples and file) and of the methods' settings as
        they apply, defaults included, stable across runs: a result computed with other defaults
        (another version's) is not the same result."""
        settings = repr((self.ik, self.energy_ik, self.mppo, self.smppo))
        text = json.dumps(self.data, sort_keys=True, default=str) + repr(self.path.waypoints.tobytes()) + settings
        if self.cell is not None:  # the composed robot itself (a URDF file's or the installed package's)
            text += hashlib.sha256(self.cell.urdf.encode()).hexdigest()
        for key in ("gcode", "dxf", "waypoints"):  # the file itself: an NC program's F changes no geometry
            if key in self.path_spec and Path(self.path_spec[key]).is_file():
                text += hashlib.sha256(Path(self.path_spec[key]).read_bytes()).hexdigest()
        return hashlib.sha256(text.encode()).hexdigest()[:16]


__all__ = ["Scenario"]
