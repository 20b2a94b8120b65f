"""Robot and drive models: the symbolic dynamics every method shares."""

from poseopt.model.drives import DriveModel
from poseopt.model.planar import BodySpec, ChainSpec, JointSpec, build_robot, reduced_robot
from poseopt.model.robot import Joint, Robot

__all__ = ["BodySpec", "ChainSpec", "DriveModel", "Joint", "JointSpec", "Robot", "build_robot", "reduced_robot"]
