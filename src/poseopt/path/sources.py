"""Where a reference path comes from: the registry of path sources.

A ``[path]`` table selects its source by one key (``waypoints = "file.csv"``, ``gcode =
"part.nc"``, ``dxf = "contour.dxf"``, ``reference = "iso9283"``); the source's other keys are its
options, declared as settings (``config/settings.py``) and checked by the loader.  A source whose
key names a file gets the file's path relative to the scenario file.  A new source (a CAM format)
is one :class:`PathSource` entry of :data:`PATH_SOURCES`; each builds a chain of exact segments
(``geometry.py``) that ``contour.py`` blends and samples into p(s).
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from poseopt.config.settings import setting
from poseopt.errors import ScenarioError
from poseopt.path.blending import CornerError
from poseopt.path.contour import PathLayout, build_path
from poseopt.path.dxf import read_dxf
from poseopt.path.gcode import planar_moves, read_gcode
from poseopt.path.geometry import Curve, Line, Origin, Segment
from poseopt.path.geometry import shifted as _shifted
from poseopt.path.iso9283 import iso9283_waypoints
from poseopt.path.spline import ReferencePath
from poseopt.path.waypoints import read_waypoints

REFERENCE_BLEND = 0.002  # [m] the built-in path's blend tolerance (reference-scenario rule; docs/reference-scenario.md)
TOLERANCE = {"unit": "m", "ge": 0.0, "le": 0.1}
CORNER = setting(20.0, "deg", gt=0.0, le=180.0, doc="a waypoint where the polyline turns by more is a corner")


@dataclass(frozen=True)
class WaypointOptions:
    """``[path] waypoints``: a CSV of points, splined; corners blended where ``blend_tolerance`` > 0."""

    blend_tolerance: float = setting(0.0, **TOLERANCE, doc="corner blend tolerance (0: one spline through every point)")
    corner_angle: float = CORNER


@dataclass(frozen=True)
class ISO9283Options:
    """The built-in DIN ISO 9283 style test path (spec, "Path")."""

    spacing: float = setting(0.01, "m", gt=0.0, le=1.0, doc="waypoint spacing")
    center: tuple[float, float] = setting((1.8, 1.0), "m", doc="test plane centre P1")
    cube_edge: float = setting(1.0, "m", gt=0.0, doc="edge of the test cube")
    blend_tolerance: float = setting(REFERENCE_BLEND, **TOLERANCE, doc="corner blend tolerance (0: the sharp spline)")
    corner_angle: float = CORNER


@dataclass(frozen=True)
class ProgramOptions:
    """``[path] gcode`` and ``[path] dxf``: a CAM program or drawing placed in the robot's frame."""

    blend_tolerance: float = setting(1e-4, **TOLERANCE, doc="corner blend tolerance (0: sharp corners)")
    origin: tuple[float, float] = setting((0.0, 0.0), "m", doc="where the program's zero lies in the world frame")


@dataclass(frozen=True)
class PathSource:
    """One way to give a path: the ``[path]`` key that selects it and how to build the path."""

    key: str  # the [path] key whose value selects this source
    what: str  # what the value must be, for error messages
    options: type  # the settings class of the other [path] keys this source reads
    build: Callable[[str, Any], ReferencePath]  # (value, options) -> p(s)
    file: bool = False  # the value is a file, relative to the scenario file
    choices: tuple[str, ...] | None = None  # the values allowed where it is not a file


def _finish(segments: list[Segment], tolerance: float, file: str, label: str, **layout) -> ReferencePath:
    """The path of a segment chain; a corner that cannot be blended names where it was programmed."""
    try:
        return build_path(segments, tolerance, source=label, **layout)
    except CornerError as err:
        raise ScenarioError(file, err.where, str(err)) from None


def waypoint_segments(points: np.ndarray, corner_angle: float) -> list[Segment]:
    """Waypoints split at their corners (where the polyline turns by more than ``corner_angle``
    degrees) into pieces: a line where the piece's points are collinear, else its spline."""
    chord = np.diff(points, axis=0)
    unit = chord / np.linalg.norm(chord, axis=1)[:, None]
    turn = np.degrees(np.arccos(np.clip(np.sum(unit[:-1] * unit[1:], axis=1), -1.0, 1.0)))
    cuts = [0, *(int(i) + 1 for i in np.nonzero(turn > corner_angle)[0]), len(points) - 1]
    segments: list[Segment] = []
    for a, b in zip(cuts[:-1], cuts[1:]):
        piece = points[a : b + 1]
        origin = Origin(where=f"waypoints {a + 1}-{b + 1}")
        span = float(np.linalg.norm(piece[-1] - piece[0]))
        direction = (piece[-1] - piece[0]) / max(span, 1e-300)
        off_line = piece - piece[0] - np.outer((piece - piece[0]) @ direction, direction)
        if span > 0 and np.max(np.linalg.norm(off_line, axis=1)) < 1e-12:
            segments.append(Line(piece[0], piece[-1], origin))
        else:
            fit = ReferencePath.from_waypoints(piece)
            segments.append(Curve(fit.spline, fit.length, origin))
    return segments


def _spline_path(points: np.ndarray, label: str, kind: str) -> ReferencePath:
    """The unblended path: one spline through every point (its layout one curve)."""
    path = ReferencePath.from_waypoints(points, source=label)
    layout = PathLayout(
        segments=(Curve(path.spline, path.length, Origin(where="waypoints")),),
        starts=np.zeros(1),
        blends=(),
        tolerance=0.0,
        programmed_length=path.length,
        blocks=len(points) - 1,
        kind=kind,
    )
    return dataclasses.replace(path, layout=layout)


def _waypoint_path(points: np.ndarray, options, file: str, label: str, kind: str) -> ReferencePath:
    if options.blend_tolerance <= 0.0:
        return _spline_path(points, label, kind)
    segments = waypoint_segments(points, options.corner_angle)
    return _finish(segments, options.blend_tolerance, file, label, blocks=len(segments), kind=kind)


def _waypoints(file: str, options: WaypointOptions) -> ReferencePath:
    return _waypoint_path(read_waypoints(Path(file)), options, file, file, "waypoints")


def _reference(name: str, options: ISO9283Options) -> ReferencePath:
    return _iso9283_path(
        tuple(options.center), options.cube_edge, options.spacing, options.blend_tolerance, options.corner_angle
    )


@functools.lru_cache(maxsize=8)
def _iso9283_path(center: tuple[float, float], cube_edge: float, spacing: float, tolerance: float, corner: float):
    """The built-in path, built once per set of options in a process (its spline takes ~0.2 s)."""
    options = WaypointOptions(blend_tolerance=tolerance, corner_angle=corner)
    points = iso9283_waypoints(center, cube_edge, spacing)
    return _waypoint_path(points, options, "iso9283", "iso9283", "reference")


def _gcode(file: str, options: ProgramOptions) -> ReferencePath:
    program = read_gcode(Path(file))
    segments, notes = planar_moves(program, np.asarray(options.origin, float), file)
    return _finish(
        segments, options.blend_tolerance, file, file, blocks=program.blocks, kind="gcode", notes=tuple(notes)
    )


def _dxf(file: str, options: ProgramOptions) -> ReferencePath:
    segments, entities, notes = read_dxf(Path(file))
    shift = np.asarray(options.origin, float)
    placed = [_shifted(seg, shift) for seg in segments]
    return _finish(placed, options.blend_tolerance, file, file, blocks=entities, kind="dxf", notes=tuple(notes))


PATH_SOURCES: dict[str, PathSource] = {
    "waypoints": PathSource("waypoints", "a waypoint CSV file (header x,y)", WaypointOptions, _waypoints, file=True),
    "reference": PathSource("reference", "a built-in path", ISO9283Options, _reference, choices=("iso9283",)),
    "gcode": PathSource("gcode", "an NC program (G-code)", ProgramOptions, _gcode, file=True),
    "dxf": PathSource("dxf", "a DXF drawing", ProgramOptions, _dxf, file=True),
}

__all__ = ["PATH_SOURCES", "REFERENCE_BLEND", "ISO9283Options", "PathSource", "ProgramOptions", "WaypointOptions"]
