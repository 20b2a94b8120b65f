"""A programmed contour as the reference path: segments blended, sampled by arc length, splined.

The methods need p(s) as one smooth function with CasADi derivatives; the exact geometry (lines,
arcs, curves, blends) is therefore sampled at known arc lengths (spacing from each segment's
curvature, graded down to 20 um at every segment end) and interpolated by a cubic B-spline in s.
On arcs the interpolation error is below 1e-8 m; the tests check the spline against the exact
geometry.  The :class:`PathLayout` keeps the geometry: the segments, where each starts, the blends,
the programmed length and feeds, for the timing law, ``validate`` and the figures.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from poseopt.path.blending import BlendInfo, blend_corners, turn_angle
from poseopt.path.geometry import Blend, Segment
from poseopt.path.spline import ReferencePath

SPACING_MAX = 0.01  # [m] largest sample spacing (on lines)
SPACING_MIN = 2e-5  # [m] the first sample after each segment end
SAMPLES_PER_RADIUS = 20  # samples per radius of curvature


@dataclass(frozen=True)
class PathLayout:
    """The geometry behind a reference path."""

    segments: tuple[Segment, ...]  # in order, blends included
    starts: np.ndarray  # s where each segment starts [m]
    blends: tuple[BlendInfo, ...]
    tolerance: float  # blend_tolerance [m]
    programmed_length: float  # the segments' length before blending [m]
    blocks: int  # motion blocks (G-code), entities (DXF) or pieces (waypoints) programmed
    sharp_corners: int = 0  # corners left sharp (tolerance 0)
    kind: str = "waypoints"  # "gcode", "dxf", "waypoints", "reference"
    notes: tuple[str, ...] = field(default=())  # warnings from reading the source

    @property
    def length(self) -> float:
        return float(self.starts[-1] + self.segments[-1].length)

    def segment_at(self, s: np.ndarray) -> np.ndarray:
        """Index of the segment each s lies on."""
        return np.clip(np.searchsorted(self.starts, np.asarray(s, float), side="right") - 1, 0, len(self.segments) - 1)

    def feeds(self, rapid_feed: float, override: float = 1.0) -> np.ndarray:
        """Each segment's programmed feed [m/s], times the feed ``override`` (rapids at
        ``rapid_feed``; NaN where none)."""
        return np.array(
            [
                rapid_feed if g.origin.rapid else (np.nan if g.origin.feed is None else override * g.origin.feed)
                for g in self.segments
            ]
        )

    @property
    def blend_shortening(self) -> float:
        """How much shorter the blended path is than the programmed one [m]."""
        return self.programmed_length - self.length


def _samples(segment: Segment) -> np.ndarray:
    """Arc lengths at which a segment is sampled, 0 and its length included."""
    length, kappa = segment.length, segment.max_curvature
    spacing = SPACING_MAX if kappa <= 0 else min(SPACING_MAX, 1.0 / (SAMPLES_PER_RADIUS * kappa))
    u = np.linspace(0.0, length, int(np.ceil(length / spacing)) + 1)
    graded = SPACING_MIN * 2.0 ** np.arange(int(np.ceil(np.log2(max(spacing / SPACING_MIN, 1.0)))))
    graded = graded[graded < 0.5 * min(length, spacing)]
    return np.unique(np.concatenate([u, graded, length - graded]))


def build_path(
    segments: list[Segment], tolerance: float, *, source: str, blocks: int, kind: str, notes: tuple[str, ...] = ()
) -> ReferencePath:
    """The reference path of a segment chain, its corners blended within ``tolerance`` [m]."""
    programmed = float(sum(seg.length for seg in segments))
    sharp = sum(1 for a, b in zip(segments[:-1], segments[1:]) if turn_angle(a, b) > 1e-3) if tolerance <= 0 else 0
    chain, blends = blend_corners(segments, tolerance)
    starts = np.concatenate([[0.0], np.cumsum([seg.length for seg in chain])[:-1]])
    s_parts, p_parts = [np.zeros(1)], [chain[0].point(0.0)[None]]
    for start, seg in zip(starts, chain):
        u = _samples(seg)[1:]
        s_parts.append(start + u)
        p_parts.append(seg.evaluate(u)[0])
    s, points = np.concatenate(s_parts), np.vstack(p_parts)
    keep = np.concatenate([[True], np.diff(s) > 1e-12])
    layout = PathLayout(
        segments=tuple(chain),
        starts=starts,
        blends=tuple(blends),
        tolerance=tolerance,
        programmed_length=programmed,
        blocks=blocks,
        sharp_corners=sharp,
        kind=kind,
        notes=notes,
    )
    return ReferencePath.from_samples(s[keep], points[keep], source=source, layout=layout)


@dataclass(frozen=True)
class ProgramFeed:
    """The programmed feed along the path, F(s) [m/s] (G0 at the rapid feed; inf where none)."""

    starts: np.ndarray  # [m] where each segment starts
    feeds: np.ndarray  # [m/s] each segment's

    @classmethod
    def of(cls, layout: PathLayout, rapid_feed: float, override: float = 1.0) -> ProgramFeed | None:
        """None where the path programs no feed at all."""
        feeds = layout.feeds(rapid_feed, override)
        if np.all(np.isnan(feeds)):
            return None
        return cls(np.asarray(layout.starts, float), np.where(np.isnan(feeds), np.inf, feeds))

    def at(self, s: np.ndarray) -> np.ndarray:
        i = np.clip(np.searchsorted(self.starts, np.asarray(s, float), side="right") - 1, 0, len(self.feeds) - 1)
        return self.feeds[i]

    def lowest(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """The lowest programmed feed on each stretch [a, b] of the path."""
        shape = np.shape(a)
        a, b = np.ravel(np.asarray(a, float)), np.ravel(np.asarray(b, float))
        last = len(self.feeds) - 1
        i0 = np.clip(np.searchsorted(self.starts, a, side="right") - 1, 0, last)
        i1 = np.clip(np.searchsorted(self.starts, b, side="right") - 1, 0, last)
        out = self.feeds[i0].copy()
        for k in np.nonzero(i1 > i0)[0]:
            out[k] = self.feeds[i0[k] : i1[k] + 1].min()
        return out.reshape(shape)


def exact_position(layout: PathLayout, s: np.ndarray) -> np.ndarray:
    """p(s) from the exact geometry (not the spline): for tests and figures."""
    s = np.asarray(s, float)
    index = layout.segment_at(s)
    out = np.empty((len(s), layout.segments[0].point(0.0).shape[0]))
    for i in np.unique(index):
        mask = index == i
        out[mask] = layout.segments[i].evaluate(s[mask] - layout.starts[i])[0]
    return out


def blend_spans(layout: PathLayout) -> list[tuple[float, float]]:
    """(s_start, s_end) of every blend in the path."""
    return [(float(st), float(st + g.length)) for st, g in zip(layout.starts, layout.segments) if isinstance(g, Blend)]


__all__ = ["PathLayout", "ProgramFeed", "blend_spans", "build_path", "exact_position"]
