"""Waypoint CSV files: header ``x,y``, one waypoint a row, metres; and the text-file reading they
share with NC programs."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from poseopt.errors import ScenarioError

MAX_COORDINATE = 1e4  # [m] largest |x|, |y| of a waypoint


def read_text_lines(path: Path, reading: str, text: str, encoding: str = "UTF-8") -> list[str]:
    """The lines of a text file (UTF-8, a BOM allowed); unreadable, binary or otherwise encoded
    content is a one-line :class:`ScenarioError`: "cannot read ``reading``", "not a text ``text``",
    "not a ``encoding`` text ``text``"."""
    name = str(path)
    try:
        raw = path.read_bytes()
    except OSError as err:
        raise ScenarioError(name, "", f"cannot read {reading} ({err.strerror})") from None
    if b"\0" in raw:
        raise ScenarioError(name, "", f"not a text {text} (binary content)")
    try:
        return raw.decode("utf-8-sig").splitlines()
    except UnicodeDecodeError:
        raise ScenarioError(name, "", f"not a {encoding} text {text}") from None


def read_waypoints(path: Path) -> np.ndarray:
    """Read and check a waypoint CSV; every problem is a one-line :class:`ScenarioError`."""
    name = str(path)
    lines = read_text_lines(path, "waypoint file", "CSV file")
    rows = [(n, row) for n, row in enumerate(csv.reader(lines), start=1) if any(c.strip() for c in row)]
    if not rows:
        raise ScenarioError(name, "", "empty file: expected a header 'x,y' and at least two waypoints")
    line, head = rows[0]
    if [c.strip().lower() for c in head] != ["x", "y"]:
        raise ScenarioError(name, f"line {line}", f"header must be 'x,y', got {','.join(head)!r}")
    points = []
    for line, row in rows[1:]:
        if len(row) != 2:
            raise ScenarioError(name, f"line {line}", f"expected 2 cells (x,y), got {len(row)}")
        try:
            x, y = (float(c) for c in row)
        except ValueError:
            raise ScenarioError(name, f"line {line}", f"non-numeric cell in {','.join(row)!r}") from None
        if not (math.isfinite(x) and math.isfinite(y)):
            raise ScenarioError(name, f"line {line}", "coordinates must be finite numbers (metres)")
        if (
            max(abs(x), abs(y)) > MAX_COORDINATE
        ):  # (a robot cell is metres; beyond this the path's arithmetic overflows)
            raise ScenarioError(
                name, f"line {line}", f"coordinates must be within +-{MAX_COORDINATE:g} m, got ({x:g}, {y:g})"
            )
        if points and (x, y) == points[-1]:
            raise ScenarioError(name, f"line {line}", f"waypoint ({x}, {y}) repeats the one before it")
        points.append((x, y))
    if len(points) < 2:
        raise ScenarioError(name, "", f"a path needs at least 2 waypoints, got {len(points)}")
    return np.array(points)
