"""The reference path p(s): a cubic B-spline through the waypoints, by arc length s.

Construction (spec, "Path"): a cubic interpolating B-spline through every waypoint,
parameterised by cumulative chord length u; its arc length s(u) by Gauss-Legendre quadrature
on every knot span; then the curve is re-sampled at equal arc-length steps inside each span
(``subdivisions`` points per span, found by Newton's method on s(u)) and interpolated again by
a cubic B-spline in s through the waypoints and those points.  The result passes through every
waypoint and has |dp/ds| = 1 up to the re-sampling error, checked by the tests.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import casadi as ca
import numpy as np
from scipy.interpolate import BSpline, make_interp_spline

_GAUSS_X, _GAUSS_W = np.polynomial.legendre.leggauss(12)


def _arc_length(spline: BSpline, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Arc length of ``spline`` between parameters a and b (elementwise), 12-point Gauss."""
    mid, half = 0.5 * (a + b), 0.5 * (b - a)
    u = mid[:, None] + half[:, None] * _GAUSS_X[None, :]
    speed = np.linalg.norm(spline(u, 1), axis=-1)
    return half * (speed @ _GAUSS_W)


@dataclass(frozen=True)
class ReferencePath:
    """p(s), dp/ds and d^2p/ds^2 for s in [0, L] (arc length, metres)."""

    waypoints: np.ndarray  # (N, dimension) [m]
    spline: BSpline  # p(s), values of the waypoints' dimension
    waypoint_s: np.ndarray  # arc length at each waypoint [m]
    source: str = field(default="")
    layout: Any = field(default=None, compare=False)  # the PathLayout of a programmed contour (path/contour.py)

    @classmethod
    def from_waypoints(cls, waypoints: np.ndarray, speed_tol: float = 2e-4, source: str = "") -> ReferencePath:
        """Interpolate waypoints (at least 2, no two consecutive ones equal).

        Spans are re-sampled more finely, by halving, until |dp/ds| - 1 is below ``speed_tol``
        everywhere (sharp corners need many samples; straight spans need few).
        """
        pts = np.asarray(waypoints, float)
        chord = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        if len(pts) < 2 or np.any(chord <= 0.0):
            raise ValueError("need at least two waypoints and no repeated consecutive waypoints")
        u = np.concatenate([[0.0], np.cumsum(chord)])
        k = min(3, len(pts) - 1)
        by_chord = make_interp_spline(u, pts, k=k)
        span = _arc_length(by_chord, u[:-1], u[1:])
        s_way = np.concatenate([[0.0], np.cumsum(span)])
        parts = np.full(len(span), 4)
        for _ in range(12):
            by_arc = _resample(by_chord, u, s_way, parts, k)
            error = _speed_error(by_arc, s_way, parts)
            bad = error > speed_tol
            if not bad.any():
                break
            parts[bad] *= 2
        return cls(waypoints=pts, spline=by_arc, waypoint_s=s_way, source=source)

    @classmethod
    def from_samples(cls, s: np.ndarray, points: np.ndarray, source: str = "", layout: Any = None) -> ReferencePath:
        """A cubic B-spline through points sampled at known arc lengths s (exact geometry)."""
        return cls(
            waypoints=np.asarray(points, float),
            spline=make_interp_spline(s, points, k=3),
            waypoint_s=np.asarray(s, float),
            source=source,
            layout=layout,
        )

    @property
    def length(self) -> float:
        return float(self.waypoint_s[-1])

    def position(self, s: np.ndarray | float) -> np.ndarray:
        """p(s), clamped to the path's ends (the reference holds the end point past L)."""
        return self.spline(np.clip(s, 0.0, self.length))

    def reference(self, s: np.ndarray | float) -> np.ndarray:
        """The servo reference r(s) of a TCP-position task: p(s) itself, (N, dimension)."""
        return self.position(s)

    def tangent(self, s: np.ndarray | float) -> np.ndarray:
        """dp/ds, a unit vector along the path."""
        return self.spline(np.clip(s, 0.0, self.length), 1)

    def curvature_vector(self, s: np.ndarray | float) -> np.ndarray:
        """d^2p/ds^2."""
        return self.spline(np.clip(s, 0.0, self.length), 2)

    @cached_property
    def casadi(self) -> ca.Function:
        """p(s) as a CasADi B-spline function (derivatives by CasADi), s in [0, L].

        Wrapped so that it is never inlined: CasADi's B-spline node has no SX form, and SX
        expressions (the horizon NLP's) then call it as a function, with its derivatives.
        Outside [0, L] it goes on along the end tangents (the B-spline itself is zero outside its
        knots): an interior-point solver may step a hair past a bound it relaxes, and where s = L
        follows from the collocation equations (sMPPO's end) a clamp, whose derivative jumps to
        zero at L, made IPOPT's dual infeasibility blow up to 1e7 and the steps fail.  Within
        [0, L] it is :meth:`position`.
        """
        coeffs = np.asarray(self.spline.c, float).reshape(-1).tolist()
        dimension = self.waypoints.shape[1]
        spline = ca.Function.bspline("p_bspline", [list(self.spline.t)], coeffs, [int(self.spline.k)], dimension)
        s = ca.MX.sym("s")
        length = self.length
        p0, t0 = ca.DM(self.position(0.0)), ca.DM(self.tangent(0.0))
        p1, t1 = ca.DM(self.position(length)), ca.DM(self.tangent(length))
        inside = spline(ca.fmin(ca.fmax(s, 0.0), length))
        p = ca.if_else(s >= length, p1 + t1 * (s - length), ca.if_else(s <= 0.0, p0 + t0 * s, inside))
        return ca.Function("p", [s], [p], {"never_inline": True})


def _resample(by_chord: BSpline, u: np.ndarray, s_way: np.ndarray, parts: np.ndarray, k: int) -> BSpline:
    """Cubic spline in arc length through the waypoints and ``parts[i] - 1`` points per span."""
    span_index = np.repeat(np.arange(len(parts)), parts - 1)
    frac = np.concatenate([np.arange(1, m) / m for m in parts])
    u0 = u[span_index]
    target = (s_way[span_index + 1] - s_way[span_index]) * frac  # arc length from the span start
    ui = u0 + (u[span_index + 1] - u0) * frac
    for _ in range(30):  # Newton's method on S(u) - target = 0, S' = |dP/du|
        step = (_arc_length(by_chord, u0, ui) - target) / np.linalg.norm(by_chord(ui, 1), axis=-1)
        ui -= step
        if np.max(np.abs(step), initial=0.0) < 1e-14:
            break
    s_all = np.concatenate([s_way, s_way[span_index] + target])
    p_all = np.vstack([by_chord(u), by_chord(ui)])
    order = np.argsort(s_all)
    return make_interp_spline(s_all[order], p_all[order], k=k)


def _speed_error(by_arc: BSpline, s_way: np.ndarray, parts: np.ndarray) -> np.ndarray:
    """max | |dp/ds| - 1 | on each waypoint span, sampled 8 times per re-sampled piece."""
    n = 8 * parts
    span_index = np.repeat(np.arange(len(parts)), n)
    frac = np.concatenate([(np.arange(m) + 0.5) / m for m in n])
    s = s_way[span_index] + (s_way[span_index + 1] - s_way[span_index]) * frac
    dev = np.abs(np.linalg.norm(by_arc(s, 1), axis=1) - 1.0)
    return np.maximum.reduceat(dev, np.concatenate([[0], np.cumsum(n)[:-1]]))
