"""The DIN ISO 9283 style test path of the spec ("Path" section), as waypoints."""

from __future__ import annotations

import numpy as np


def segment_points(start: np.ndarray, end: np.ndarray, spacing: float) -> np.ndarray:
    """A straight segment split into equal parts of at most ``spacing``, both ends included."""
    n = max(1, int(np.ceil(np.linalg.norm(end - start) / spacing - 1e-9)))
    return start + np.linspace(0.0, 1.0, n + 1)[:, None] * (end - start)


def circle_points(center: np.ndarray, start: np.ndarray, spacing: float) -> np.ndarray:
    """A full counter-clockwise circle about ``center`` from ``start`` back to it, arcs <= spacing."""
    r_vec = start - center
    radius = float(np.linalg.norm(r_vec))
    n = max(3, int(np.ceil(2 * np.pi * radius / spacing - 1e-9)))
    phi = np.arctan2(r_vec[1], r_vec[0]) + np.linspace(0.0, 2 * np.pi, n + 1)
    pts = center + radius * np.c_[np.cos(phi), np.sin(phi)]
    pts[-1] = start  # close exactly
    return pts


def iso9283_waypoints(
    center: tuple[float, float] = (1.8, 1.0),
    cube_edge: float = 1.0,
    spacing: float = 0.01,
) -> np.ndarray:
    """Waypoints of the reference path: rectangle, diagonal, lead-in, circle (spec, "Path").

    Rectangle corners at 80 % of the test plane's half-extents from its centre P1
    (half-width 0.4·sqrt(2)·a, half-height 0.4·a); circle of radius 0.4·a about P1.
    """
    p1 = np.asarray(center, float)
    hw, hh = 0.4 * np.sqrt(2.0) * cube_edge, 0.4 * cube_edge
    p2, p3 = p1 + (-hw, -hh), p1 + (hw, -hh)
    p4, p5 = p1 + (hw, hh), p1 + (-hw, hh)
    c0 = p1 + (0.4 * cube_edge, 0.0)
    pieces = [segment_points(a, b, spacing) for a, b in ((p2, p3), (p3, p4), (p4, p5), (p5, p2), (p2, p4), (p4, c0))]
    pieces.append(circle_points(p1, c0, spacing))
    # Consecutive pieces share their joining point: keep it once.
    return np.vstack([pieces[0]] + [piece[1:] for piece in pieces[1:]])
