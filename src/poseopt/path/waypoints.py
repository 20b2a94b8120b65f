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
    """Read and check a planar waypoint CSV (header ``x,y``); every problem is a one-line
    :class:`ScenarioError`."""
    return read_table(path, (("x", "y"),))[1]


def read_table(path: Path, headers: tuple[tuple[str, ...], ...]) -> tuple[tuple[str, ...], np.ndarray]:
    """A waypoint CSV whose header is one of ``headers`` (its first three or two columns the
    coordinates [m]): (the header, the rows).  Every problem is a one-line :class:`ScenarioError`:
    no file, not text, a wrong header, a row of the wrong length, a non-numeric or non-finite
    cell, a coordinate beyond +-MAX_COORDINATE, a point repeating the one before it, fewer than
    two points."""
    name = str(path)
    lines = read_text_lines(path, "waypoint file", "CSV file")
    rows = [(n, row) for n, row in enumerate(csv.reader(lines), start=1) if any(c.strip() for c in row)]
    expected = " or ".join(repr(",".join(h)) for h in headers)
    if not rows:
        raise ScenarioError(name, "", f"empty file: expected a header {expected} and at least two waypoints")
    line, head = rows[0]
    header = tuple(c.strip().lower() for c in head)
    if header not in headers:
        raise ScenarioError(name, f"line {line}", f"header must be {expected}, got {','.join(head)!r}")
    width, dims = len(header), 3 if "z" in header else 2
    points: list[tuple[float, ...]] = []
    for line, row in rows[1:]:
        if len(row) != width:
            raise ScenarioError(name, f"line {line}", f"expected {width} cells ({','.join(header)}), got {len(row)}")
        try:
            values = tuple(float(c) for c in row)
        except ValueError:
            raise ScenarioError(name, f"line {line}", f"non-numeric cell in {','.join(row)!r}") from None
        if not all(math.isfinite(v) for v in values):
            raise ScenarioError(name, f"line {line}", "coordinates must be finite numbers (metres)")
        where = values[:dims]
        if max(abs(v) for v in where) > MAX_COORDINATE:  # (a robot cell is metres; beyond this the
            # path's arithmetic overflows)
            shown = ", ".join(f"{v:g}" for v in where)
            raise ScenarioError(
                name, f"line {line}", f"coordinates must be within +-{MAX_COORDINATE:g} m, got ({shown})"
            )
        if points and where == points[-1][:dims]:
            raise ScenarioError(name, f"line {line}", f"waypoint {where} repeats the one before it")
        points.append(values)
    if len(points) < 2:
        raise ScenarioError(name, "", f"a path needs at least 2 waypoints, got {len(points)}")
    return header, np.array(points)
