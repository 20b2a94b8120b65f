"""A validated scenario: what the loader (``config/loader.py``) makes of a TOML file."""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

from poseopt.config.settings import EnergyIKSettings, IKSettings, MPPOSettings, SMPPOSettings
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
    chain: ChainSpec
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

    @cached_property
    def robot(self) -> Robot:
        """The full robot (5 joints on the reference scenario)."""
        return build_robot(self.chain)

    @cached_property
    def reduced_robot(self) -> Robot:
        """The robot without its additional kinematics (3 joints on the reference scenario)."""
        return reduced_robot(self.chain)

    def drives_for(self, robot: Robot) -> DriveModel:
        """The drive model of the joints ``robot`` has."""
        return self.drives.subset([self.chain.names.index(n) for n in robot.names])

    @property
    def digest(self) -> str:
        """A hash of the merged scenario data (the path's samples and file) and of the methods' settings as
        they apply, defaults included, stable across runs: a result computed with other defaults
        (another version's) is not the same result."""
        settings = repr((self.ik, self.energy_ik, self.mppo, self.smppo))
        text = json.dumps(self.data, sort_keys=True, default=str) + repr(self.path.waypoints.tobytes()) + settings
        for key in ("gcode", "dxf", "waypoints"):  # the file itself: an NC program's F changes no geometry
            if key in self.path_spec and Path(self.path_spec[key]).is_file():
                text += hashlib.sha256(Path(self.path_spec[key]).read_bytes()).hexdigest()
        return hashlib.sha256(text.encode()).hexdigest()[:16]


__all__ = ["Scenario"]
