"""Reference paths p(s) and timing laws s(t)."""
from poseopt.path.io import read_waypoints
from poseopt.path.iso9283 import iso9283_waypoints
from poseopt.path.spline import ReferencePath
from poseopt.path.timing import RampedFeed

__all__ = ["RampedFeed", "ReferencePath", "iso9283_waypoints", "read_waypoints"]
