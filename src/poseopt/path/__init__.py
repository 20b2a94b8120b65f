"""Reference paths p(s) and timing laws s(t)."""

from poseopt.path.iso9283 import iso9283_waypoints
from poseopt.path.sources import PATH_SOURCES, PathSource
from poseopt.path.spline import ReferencePath
from poseopt.path.timing import TIMING_LAWS, RampedFeed, TimingLaw
from poseopt.path.waypoints import read_waypoints

__all__ = [
    "PATH_SOURCES",
    "TIMING_LAWS",
    "PathSource",
    "RampedFeed",
    "ReferencePath",
    "TimingLaw",
    "iso9283_waypoints",
    "read_waypoints",
]
