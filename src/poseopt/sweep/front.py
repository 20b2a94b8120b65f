"""The energy-cycle-time front of a sweep: per series, the cases no other case beats in both.

A *series* is one method with the same values of every axis but those that set the cycle time
(``timing.duration`` for the methods that follow the timing law and for D with ``finish =
"duration"``; ``methods.smppo.feed_weight``, lambda of eq. 6.10, for the paper's D, which chooses
its own).  Its points are (cycle time, energy spent E - dV); a point is *usable* where the run
finished (status "ok" or "degraded"), reached the path's end and held every limit.  The front is
the usable points that no other usable point of the series beats in both cycle time and energy; between two neighbours
on it, the **marginal cost** is the energy one more second of cycle time saves,
-(E_{i+1} - E_i) / (T_{i+1} - T_i) [J/s], and the **knee** is the front point farthest below the
chord from its fastest to its slowest point, both scaled to [0, 1] (Satopaa et al.'s "Kneedle"),
if it lies at least KNEE_GAP below it.
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from poseopt.methods.registry import METHODS

CYCLE_AXES = ("timing.duration", "timing.feed_override", "methods.smppo.feed_weight")
USABLE = ("ok", "degraded")
KNEE_GAP = 0.05  # a knee lies at least this far below the scaled chord (a straight front has none)


@dataclass(frozen=True)
class Point:
    case: str
    cycle_time_s: float
    spent_J: float  # E - dV
    status: str
    violations: int  # limit violations the run reports
    value: str  # the value of the series' cycle-time axis that gave it ("" where none)
    done: bool = True  # the path done (D may stop short of it at max_duration)

    @property
    def usable(self) -> bool:
        return self.status in USABLE and self.violations == 0 and self.done


@dataclass(frozen=True)
class Series:
    method: str
    fixed: dict[str, str]  # its values of the other axes
    axis: str  # the axis along it ("" where none varies)
    points: list[Point]  # by cycle time
    front: list[Point] = field(default_factory=list)
    knee: Point | None = None

    @property
    def label(self) -> str:
        words = [METHODS[self.method].label] + [f"{k.rsplit('.', 1)[-1]} = {v}" for k, v in self.fixed.items()]
        return ", ".join(words) + (f" (over {self.axis.rsplit('.', 1)[-1]})" if self.axis else "")

    def marginal_cost(self) -> list[float]:
        """J/s between each front point and the next slower one (one entry fewer than the front)."""
        f = self.front
        return [(a.spent_J - b.spent_J) / (b.cycle_time_s - a.cycle_time_s) for a, b in zip(f, f[1:])]


def pareto(points: list[Point]) -> list[Point]:
    """The usable points no other usable point beats in both cycle time and energy, by time."""
    out: list[Point] = []
    for p in sorted((p for p in points if p.usable), key=lambda p: (p.cycle_time_s, p.spent_J)):
        if not out or p.spent_J < out[-1].spent_J:
            out.append(p)
    return out


def knee(front: list[Point]) -> Point | None:
    """The front point farthest below the chord of the scaled front (None under three points)."""
    if len(front) < 3:
        return None
    t0, t1 = front[0].cycle_time_s, front[-1].cycle_time_s
    e0, e1 = front[0].spent_J, front[-1].spent_J
    if t1 <= t0 or e0 <= e1:
        return None
    # scaled: x from 0 (fastest) to 1, y from 1 (its energy) to 0; the chord is x + y = 1
    gap = [1.0 - (p.cycle_time_s - t0) / (t1 - t0) - (p.spent_J - e1) / (e0 - e1) for p in front]
    best = max(range(1, len(front) - 1), key=lambda i: gap[i])
    return front[best] if gap[best] >= KNEE_GAP else None


def series_of(rows: list[dict[str, str]], axes: list[str], summaries: dict[str, dict[str, Any]]) -> list[Series]:
    """The series of a sweep's rows (``sweep.csv``; ``summaries`` their cases' summary.json by
    case, :func:`read_summaries`), with their fronts and knees."""
    groups: dict[tuple, list[tuple[str, dict[str, Any]]]] = {}
    for row in rows:
        fixed = tuple((a, row[a]) for a in axes if a not in CYCLE_AXES and row.get(a, "") != "")
        groups.setdefault((row["method"], fixed), []).append((row, summaries[row["case"]]))
    out = []
    for (method, fixed), members in groups.items():
        varying = [a for a in CYCLE_AXES if a in axes and len({r.get(a, "") for r, _ in members}) > 1]
        axis = varying[0] if varying else ""
        points = [_point(row, summary, axis) for row, summary in members]
        points = sorted((p for p in points if p is not None), key=lambda p: p.cycle_time_s)
        front = pareto(points)
        out.append(Series(method, dict(fixed), axis, points, front, knee(front)))
    return out


@dataclass(frozen=True)
class Pair:
    """C and D with finish = "duration" on the same variant: the same cycle time."""

    values: dict[str, str]  # the variant: every axis but the methods' settings
    c: Point
    d: Point

    @property
    def saving(self) -> float:
        """D's energy spent below C's, as a share of C's (negative: D spends more)."""
        return (self.c.spent_J - self.d.spent_J) / self.c.spent_J


def same_cycle_time(rows: list[dict[str, str]], axes: list[str], summaries: dict[str, dict[str, Any]]) -> list[Pair]:
    """Every variant with a C case (``mppo``) and a D case that had to finish by the duration."""
    variants: dict[tuple, dict[str, Point]] = {}
    for row in rows:
        summary = summaries[row["case"]]
        method = "d" if row["method"] == "smppo" and summary.get("finish") == "duration" else row["method"]
        point = _point(row, summary, "")
        if point is not None and method in ("mppo", "d"):
            key = tuple((a, row.get(a, "")) for a in axes if not a.startswith("methods."))
            variants.setdefault(key, {})[method] = point
    return [Pair(dict(k), v["mppo"], v["d"]) for k, v in variants.items() if {"mppo", "d"} <= set(v)]


def read_summaries(rows: list[dict[str, str]], folder: Path) -> dict[str, dict[str, Any]]:
    """Each row's case summary.json (read once), by case; {} where it cannot be read."""
    out = {}
    for row in rows:
        try:
            out[row["case"]] = json.loads((folder / row["folder"] / "summary.json").read_text())
        except (OSError, ValueError):
            out[row["case"]] = {}
    return out


def _point(row: dict[str, str], summary: dict[str, Any], axis: str) -> Point | None:
    try:
        t = float(row["duration_s"])
        spent = float(row["energy_J"]) - float(row["energy_potential_change_J"])
    except (KeyError, ValueError):  # a failed case: no figures
        return None
    violations = summary.get("limit_violations") or []
    done = summary.get("path_end_s", 0.0) is not None  # (None: D stopped before the path's end)
    return Point(row["case"], t, spent, row["status"], len(violations), row.get(axis, "") if axis else "", done)


def read_rows(csv_file: Path) -> list[dict[str, str]]:
    with open(csv_file, newline="") as fh:
        return list(csv.DictReader(fh))


__all__ = [
    "CYCLE_AXES",
    "Pair",
    "Point",
    "Series",
    "knee",
    "pareto",
    "read_rows",
    "read_summaries",
    "same_cycle_time",
    "series_of",
]
