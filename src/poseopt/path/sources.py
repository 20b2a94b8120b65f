"""Where a reference path comes from: the registry of path sources.

A ``[path]`` table selects its source by one key (``waypoints = "file.csv"``, ``reference =
"iso9283"``); the source's other keys are its options, declared as settings
(``config/settings.py``) and checked by the loader.  A source whose key names a file gets the
file's path relative to the scenario file.  A new source (a CAM format) is one :class:`PathSource`
entry of :data:`PATH_SOURCES`.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from poseopt.config.settings import setting
from poseopt.path.iso9283 import iso9283_waypoints
from poseopt.path.spline import ReferencePath
from poseopt.path.waypoints import read_waypoints


@dataclass(frozen=True)
class NoOptions:
    """A source without options."""


@dataclass(frozen=True)
class ISO9283Options:
    """The built-in DIN ISO 9283 style test path (spec, "Path")."""

    spacing: float = setting(0.01, "m", gt=0.0, le=1.0, doc="waypoint spacing")
    center: tuple[float, float] = setting((1.8, 1.0), "m", doc="test plane centre P1")
    cube_edge: float = setting(1.0, "m", gt=0.0, doc="edge of the test cube")


@dataclass(frozen=True)
class PathSource:
    """One way to give a path: the ``[path]`` key that selects it and how to build the path."""

    key: str  # the [path] key whose value selects this source
    what: str  # what the value must be, for error messages
    options: type  # the settings class of the other [path] keys this source reads
    build: Callable[[str, Any], ReferencePath]  # (value, options) -> p(s)
    file: bool = False  # the value is a file, relative to the scenario file
    choices: tuple[str, ...] | None = None  # the values allowed where it is not a file


def _waypoints(file: str, options: NoOptions) -> ReferencePath:
    return ReferencePath.from_waypoints(read_waypoints(Path(file)), source=file)


def _reference(name: str, options: ISO9283Options) -> ReferencePath:
    return _iso9283_path(tuple(options.center), options.cube_edge, options.spacing)


@functools.lru_cache(maxsize=8)
def _iso9283_path(center: tuple[float, float], cube_edge: float, spacing: float) -> ReferencePath:
    """The built-in path, built once per set of options in a process (its spline takes ~0.2 s)."""
    return ReferencePath.from_waypoints(iso9283_waypoints(center, cube_edge, spacing), source="iso9283")


PATH_SOURCES: dict[str, PathSource] = {
    "waypoints": PathSource("waypoints", "a waypoint CSV file (header x,y)", NoOptions, _waypoints, file=True),
    "reference": PathSource("reference", "a built-in path", ISO9283Options, _reference, choices=("iso9283",)),
}

__all__ = ["PATH_SOURCES", "ISO9283Options", "NoOptions", "PathSource"]
