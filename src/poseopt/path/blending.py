"""Corner blending: every tangent discontinuity of a segment chain replaced by a G2 blend.

A corner between two segments (their tangents differ by more than :data:`TANGENT_TOL`) is cut
back by the same arc length d on both sides (less where a neighbour is short: never more than
half of a segment, so that the blends at its two ends do not meet) and the gap is closed by a
quintic Bezier :class:`~poseopt.path.geometry.Blend` that matches position, tangent and curvature
at both cut points.  d is chosen so that the blend's largest distance from the programmed path it
replaces is the tolerance (like a CNC's G64 P); where a short neighbour limits d, the blend stays
closer than that.  Junctions that are already tangent-continuous (a line into a tangent arc) are
left as they are.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq, minimize_scalar
from scipy.spatial import cKDTree

from poseopt.path.geometry import Blend, Origin, Segment

TANGENT_TOL = 1e-3  # [rad] junctions that turn by less count as tangent-continuous (0.057 deg)
MAX_TURN = np.radians(175.0)  # a turn this close to a reversal cannot be blended: the path must stop
SPEED_RANGE = (0.1, 2.8)  # end speed of the Bezier per metre of chord to the corner (2.5: P2 = P3 = corner)


class CornerError(ValueError):
    """A corner that cannot be blended (a reversal); ``where`` names the segments."""

    def __init__(self, where: str, message: str) -> None:
        self.where = where
        super().__init__(message)


@dataclass(frozen=True)
class BlendInfo:
    """One blended corner."""

    where: str  # the two segments' origins, "line 12 / line 13"
    corner: np.ndarray  # the programmed corner point [m]
    turn_deg: float  # the angle the tangent turns by at the corner
    trim: tuple[float, float]  # arc length cut from the segment before and after [m]
    deviation: float  # largest distance of the blend from the programmed path [m]
    limited: bool  # trim limited by a short neighbour (the deviation is below the tolerance)


def turn_angle(a: Segment, b: Segment) -> float:
    """The angle between a's end tangent and b's start tangent [rad]."""
    t0, t1 = a.tangent(a.length), b.tangent(0.0)
    return float(np.arccos(np.clip(np.dot(t0, t1) / (np.linalg.norm(t0) * np.linalg.norm(t1)), -1.0, 1.0)))


def _polyline_distance(points: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Distance of each point to the polyline through ``poly`` (dense): to the two chords at the
    polyline's vertex nearest to it."""
    nearest = cKDTree(poly).query(points)[1]
    best = np.full(len(points), np.inf)
    for first in (nearest - 1, nearest):  # the chord before and the chord after that vertex
        i = np.clip(first, 0, len(poly) - 2)
        a, ab = poly[i], poly[i + 1] - poly[i]
        w = np.clip(np.sum((points - a) * ab, axis=1) / np.maximum(np.sum(ab * ab, axis=1), 1e-300), 0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(points - (a + w[:, None] * ab), axis=1))
    return best


def _make_blend(a: Segment, b: Segment, d_a: float, d_b: float, origin: Origin, speed: float) -> Blend:
    """The Bezier from a's point d_a before its end to b's point d_b after its start, with end speeds
    ``speed`` times the chords from the cut points to the corner."""
    corner = a.point(a.length)
    pa, ta, ka = (x[0] for x in a.evaluate(np.array([a.length - d_a])))
    pb, tb, kb = (x[0] for x in b.evaluate(np.array([d_b])))
    la = speed * float(np.linalg.norm(pa - corner))
    lb = speed * float(np.linalg.norm(pb - corner))
    return Blend.between(pa, ta, ka, pb, tb, kb, la, lb, origin)


def _peak_curvature(blend: Blend) -> float:
    """max |curvature| of a Bezier, from its derivatives in w (no arc-length inversion)."""
    w = np.linspace(0.0, 1.0, 257)
    d1, d2 = blend._bezier(w, 1), blend._bezier(w, 2)
    n1 = np.sum(d1 * d1, axis=1)
    cross = np.sqrt(np.maximum(n1 * np.sum(d2 * d2, axis=1) - np.sum(d1 * d2, axis=1) ** 2, 0.0))
    return float(np.max(cross / n1**1.5))


def _best_speed(a: Segment, b: Segment, d_a: float, d_b: float, origin: Origin) -> float:
    """The end-speed factor that gives the least peak curvature for a given deviation (on lines
    the blend's shape does not depend on its size, so the factor found at a trial size holds)."""

    def merit(speed: float) -> float:
        blend = _make_blend(a, b, d_a, d_b, origin, speed)
        return _peak_curvature(blend) * deviation(blend, a, b, d_a, d_b)

    return float(minimize_scalar(merit, bounds=SPEED_RANGE, method="bounded", options={"xatol": 1e-3}).x)


def deviation(blend: Blend, a: Segment, b: Segment, d_a: float, d_b: float) -> float:
    """Largest distance of the blend from the programmed path [m]: from a's last and b's first
    4 d (where the nearest points lie), each as a 400-chord polyline (chord error below 1e-5 of
    d^2 / radius)."""
    ref_a = a.evaluate(np.linspace(max(a.length - 4 * d_a, 0.0), a.length, 401))[0]
    ref_b = b.evaluate(np.linspace(0.0, min(4 * d_b, b.length), 401))[0]
    reference = np.vstack([ref_a, ref_b[1:]])
    w = np.linspace(0.0, 1.0, 129)
    distance = _polyline_distance(blend._bezier(w, 0), reference)
    best = float(distance.max())
    for i in range(1, len(w) - 1):  # each high peak zoomed in on 4 times (the distance has kinks: min of two)
        if distance[i] < max(distance[i - 1], distance[i + 1], 0.9 * best):
            continue
        lo, hi = w[i - 1], w[i + 1]
        for _ in range(4):
            x = np.linspace(lo, hi, 17)
            d = _polyline_distance(blend._bezier(x, 0), reference)
            k = int(np.argmax(d))
            best = max(best, float(d[k]))
            lo, hi = x[max(k - 1, 0)], x[min(k + 1, 16)]
    return best


def blend_corner(a: Segment, b: Segment, tolerance: float, cap_a: float, cap_b: float) -> tuple[Blend, BlendInfo]:
    """The blend of the corner between a and b with deviation ``tolerance`` (trims at most cap_a,
    cap_b), and its record."""
    where = f"{a.origin.where} / {b.origin.where}".strip(" /")
    turn = turn_angle(a, b)
    corner = a.point(a.length)
    if turn > MAX_TURN:
        raise CornerError(
            b.origin.where or where,
            f"the path reverses at ({', '.join(f'{c:.4f}' for c in corner)}) m (turns by {np.degrees(turn):.1f} deg): "
            "a corner this sharp cannot be blended; end the path there or add a move that turns",
        )
    feeds = [f for f in (a.origin.feed, b.origin.feed) if f is not None]
    origin = Origin(where=where, feed=min(feeds) if feeds else None, rapid=a.origin.rapid and b.origin.rapid)

    def trims(d: float) -> tuple[float, float]:
        return min(d, cap_a), min(d, cap_b)

    d_max = max(cap_a, cap_b)
    speed = _best_speed(a, b, *trims(min(d_max, 10 * tolerance)), origin)

    def excess(d: float) -> float:
        d_a, d_b = trims(d)
        return deviation(_make_blend(a, b, d_a, d_b, origin, speed), a, b, d_a, d_b) - tolerance

    limited = excess(d_max) <= 0.0
    d = d_max if limited else brentq(excess, 0.0, d_max, xtol=1e-6 * tolerance, rtol=1e-10)
    d_a, d_b = trims(d)
    blend = _make_blend(a, b, d_a, d_b, origin, speed)
    info = BlendInfo(
        where=where,
        corner=corner,
        turn_deg=float(np.degrees(turn)),
        trim=(d_a, d_b),
        deviation=deviation(blend, a, b, d_a, d_b),
        limited=limited,
    )
    return blend, info


def blend_corners(segments: list[Segment], tolerance: float) -> tuple[list[Segment], list[BlendInfo]]:
    """The chain with every corner blended within ``tolerance`` [m] (0: unchanged), and the blends."""
    if tolerance <= 0.0 or len(segments) < 2:
        return list(segments), []
    caps = [0.5 * seg.length for seg in segments]
    cut_start, cut_end = [0.0] * len(segments), [0.0] * len(segments)
    blends: dict[int, Blend] = {}
    infos = []
    for i in range(len(segments) - 1):
        a, b = segments[i], segments[i + 1]
        if turn_angle(a, b) <= TANGENT_TOL:
            continue
        blend, info = blend_corner(a, b, tolerance, caps[i], caps[i + 1])
        cut_end[i], cut_start[i + 1] = info.trim
        blends[i] = blend
        infos.append(info)
    out: list[Segment] = []
    for i, seg in enumerate(segments):
        a, b = cut_start[i], seg.length - cut_end[i]
        if b - a > 1e-12:
            out.append(seg if (a == 0.0 and cut_end[i] == 0.0) else seg.trimmed(a, b))
        if i in blends:
            out.append(blends[i])
    return out, infos


__all__ = ["MAX_TURN", "TANGENT_TOL", "BlendInfo", "CornerError", "blend_corner", "blend_corners", "turn_angle"]
