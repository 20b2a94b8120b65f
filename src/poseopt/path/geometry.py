"""Exact path geometry by arc length: lines, circular arcs, smooth curves and corner blends.

A programmed path (G-code blocks, DXF entities, pieces of a waypoint spline) is a chain of
segments.  Each evaluates its position p(u), unit tangent dp/du and curvature vector d^2p/du^2 at
its own arc length u in [0, length] exactly (a circle is a circle, not a chord polygon), in any
dimension, and carries what the timing law needs from its source: the programmed feed, whether it
is a rapid move, and where it came from (``line 12``, ``entity 1F``) for messages.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np
from scipy.interpolate import BSpline

_GAUSS_X, _GAUSS_W = np.polynomial.legendre.leggauss(8)


@dataclass(frozen=True)
class Origin:
    """What a segment carries from its source."""

    where: str = ""  # "line 12", "entity 1F", "waypoint 31": where it was programmed
    feed: float | None = None  # programmed feed [m/s]; None where the source gives none
    rapid: bool = False  # a G0 move (at [timing] rapid_feed)


class Segment:
    """A piece of the path by its own arc length u in [0, length]."""

    length: float
    origin: Origin

    def evaluate(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(p, dp/du, d^2p/du^2) at arc lengths u (each (n, dimension))."""
        raise NotImplementedError

    def point(self, u: float) -> np.ndarray:
        return self.evaluate(np.array([u]))[0][0]

    def tangent(self, u: float) -> np.ndarray:
        return self.evaluate(np.array([u]))[1][0]

    def curvature(self, u: float) -> np.ndarray:
        return self.evaluate(np.array([u]))[2][0]

    @cached_property
    def max_curvature(self) -> float:
        """The largest |d^2p/du^2| [1/m] (sampled; exact for lines and arcs)."""
        return self._sampled_max_curvature()

    def _sampled_max_curvature(self) -> float:
        u = np.linspace(0.0, self.length, 129)
        return float(np.max(np.linalg.norm(self.evaluate(u)[2], axis=1)))

    def trimmed(self, a: float, b: float) -> Segment:
        """The part between arc lengths a < b."""
        return Trimmed(self, a, b, self.origin)


@dataclass(frozen=True, eq=False)
class Line(Segment):
    start: np.ndarray
    end: np.ndarray
    origin: Origin = field(default_factory=Origin)

    @cached_property
    def length(self) -> float:
        return float(np.linalg.norm(self.end - self.start))

    def evaluate(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        u = np.asarray(u, float)
        direction = (self.end - self.start) / self.length
        p = self.start + u[:, None] * direction
        return p, np.broadcast_to(direction, p.shape).copy(), np.zeros_like(p)

    @property
    def max_curvature(self) -> float:
        return 0.0


@dataclass(frozen=True, eq=False)
class Arc(Segment):
    """A circular arc about ``center`` in the plane of the orthonormal axes e1, e2, from the angle
    ``phi0`` (measured from e1 towards e2) through the signed ``sweep`` (positive: towards e2)."""

    center: np.ndarray
    e1: np.ndarray
    e2: np.ndarray
    radius: float
    phi0: float
    sweep: float
    origin: Origin = field(default_factory=Origin)

    @cached_property
    def length(self) -> float:
        return self.radius * abs(self.sweep)

    def evaluate(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        u = np.asarray(u, float)
        sign = 1.0 if self.sweep >= 0 else -1.0
        phi = self.phi0 + sign * u / self.radius
        c, s = np.cos(phi)[:, None], np.sin(phi)[:, None]
        radial = c * self.e1 + s * self.e2
        return (
            self.center + self.radius * radial,
            sign * (-s * self.e1 + c * self.e2),
            -radial / self.radius,
        )

    @property
    def max_curvature(self) -> float:
        return 1.0 / self.radius


@dataclass(frozen=True, eq=False)
class Curve(Segment):
    """A smooth curve given as a B-spline by arc length on [0, length] (a waypoint piece, a DXF
    SPLINE re-parameterised by arc length)."""

    spline: BSpline
    length: float
    origin: Origin = field(default_factory=Origin)

    def evaluate(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        u = np.clip(np.asarray(u, float), 0.0, self.length)
        return self.spline(u), self.spline(u, 1), self.spline(u, 2)


@dataclass(frozen=True, eq=False)
class Trimmed(Segment):
    """The part [a, b] of another segment."""

    base: Segment
    a: float
    b: float
    origin: Origin = field(default_factory=Origin)

    @property
    def length(self) -> float:
        return self.b - self.a

    def evaluate(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.base.evaluate(self.a + np.asarray(u, float))

    def trimmed(self, a: float, b: float) -> Segment:
        return Trimmed(self.base, self.a + a, self.a + b, self.origin)

    @cached_property
    def max_curvature(self) -> float:
        return self.base.max_curvature if isinstance(self.base, (Line, Arc)) else self._sampled_max_curvature()


_BINOMIAL5 = np.array([1.0, 5.0, 10.0, 10.0, 5.0, 1.0])


@dataclass(frozen=True, eq=False)
class Blend(Segment):
    """A quintic Bezier curve that meets its neighbours in position, tangent and curvature (G2).

    Control points P0..P5 from the end states (p, t, k) of the pieces it joins and the end
    speeds lambda0, lambda1 (|dB/dw| at w = 0, 1): P1 = P0 + lambda0 t0 / 5,
    P2 = 2 P1 - P0 + lambda0^2 k0 / 20 (so B'(0) = lambda0 t0, B''(0) = lambda0^2 k0, whose normal
    part over |B'|^2 is k0), and the mirror image at the end.  Evaluated by arc length through a
    table of w(u) refined by Newton's method.
    """

    control: np.ndarray  # (6, dimension)
    origin: Origin = field(default_factory=Origin)

    @classmethod
    def between(cls, p0, t0, k0, p1, t1, k1, lambda0: float, lambda1: float, origin: Origin) -> Blend:
        c1 = p0 + lambda0 * t0 / 5.0
        c2 = 2 * c1 - p0 + lambda0**2 * k0 / 20.0
        c4 = p1 - lambda1 * t1 / 5.0
        c3 = 2 * c4 - p1 + lambda1**2 * k1 / 20.0
        return cls(np.array([p0, c1, c2, c3, c4, p1], float), origin)

    def _bezier(self, w: np.ndarray, order: int) -> np.ndarray:
        pts = self.control
        for _ in range(order):  # hodograph
            n = len(pts) - 1
            pts = n * np.diff(pts, axis=0)
        n = len(pts) - 1
        binom = np.array([np.prod(np.arange(n - i + 1, n + 1)) / np.prod(np.arange(1, i + 1)) for i in range(n + 1)])
        w = np.asarray(w, float)[:, None]
        basis = binom * w ** np.arange(n + 1) * (1 - w) ** (n - np.arange(n + 1))
        return basis @ pts

    @cached_property
    def _table(self) -> tuple[np.ndarray, np.ndarray]:
        """(w, u) at 257 parameter values: the arc length from w = 0 by 8-point Gauss per piece."""
        w = np.linspace(0.0, 1.0, 257)
        mid, half = 0.5 * (w[1:] + w[:-1]), 0.5 * (w[1:] - w[:-1])
        x = (mid[:, None] + half[:, None] * _GAUSS_X).ravel()
        speed = np.linalg.norm(self._bezier(x, 1), axis=1).reshape(len(mid), -1)
        return w, np.concatenate([[0.0], np.cumsum(half * (speed @ _GAUSS_W))])

    def _arc_length(self, w: np.ndarray) -> np.ndarray:
        grid, u = self._table
        i = np.clip(np.searchsorted(grid, w) - 1, 0, len(grid) - 2)
        a, b = grid[i], w
        mid, half = 0.5 * (a + b), 0.5 * (b - a)
        x = (mid[:, None] + half[:, None] * _GAUSS_X).ravel()
        speed = np.linalg.norm(self._bezier(x, 1), axis=1).reshape(len(w), -1)
        return u[i] + half * (speed @ _GAUSS_W)

    @cached_property
    def length(self) -> float:
        return float(self._table[1][-1])

    def parameter(self, u: np.ndarray) -> np.ndarray:
        """w with arc length u from the blend's start (Newton's method from the table)."""
        grid, table_u = self._table
        u = np.clip(np.asarray(u, float), 0.0, self.length)
        w = np.interp(u, table_u, grid)
        for _ in range(4):
            w = np.clip(w - (self._arc_length(w) - u) / np.linalg.norm(self._bezier(w, 1), axis=1), 0.0, 1.0)
        return w

    def evaluate(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        w = self.parameter(u)
        d1, d2 = self._bezier(w, 1), self._bezier(w, 2)
        speed = np.linalg.norm(d1, axis=1)[:, None]
        t = d1 / speed
        k = (d2 - np.sum(d2 * t, axis=1)[:, None] * t) / speed**2
        return self._bezier(w, 0), t, k


def shifted(segment: Segment, offset: np.ndarray) -> Segment:
    """The segment moved by ``offset`` (a program placed at ``[path] origin``)."""
    if isinstance(segment, Line):
        return replace(segment, start=segment.start + offset, end=segment.end + offset)
    if isinstance(segment, Arc):
        return replace(segment, center=segment.center + offset)
    if isinstance(segment, Curve):
        spline = segment.spline
        return replace(segment, spline=BSpline(spline.t, spline.c + offset, spline.k))
    if isinstance(segment, Trimmed):
        return replace(segment, base=shifted(segment.base, offset))
    if isinstance(segment, Blend):
        return replace(segment, control=segment.control + offset)
    raise TypeError(f"cannot shift a {type(segment).__name__}")


__all__ = ["Arc", "Blend", "Curve", "Line", "Origin", "Segment", "Trimmed", "shifted"]
