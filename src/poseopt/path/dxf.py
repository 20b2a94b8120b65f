"""2-D contours from DXF drawings (read with ezdxf), chained into one path of exact segments.

LINE, ARC, CIRCLE, LWPOLYLINE (with bulges) and SPLINE entities of the model space are chained
end to end: the path starts at the start of the first such entity in the file and follows its
direction; each next entity is the one whose start (or end: it is then reversed) lies within
0.01 mm of the chain's end.  A gap is an error naming the entities.  Units from ``$INSUNITS``
(mm when unset).  Other entity types (text, dimensions, hatches) are not geometry of the
contour; they are skipped with one note.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from poseopt.errors import ScenarioError
from poseopt.path.geometry import Arc, Curve, Line, Origin, Segment
from poseopt.path.spline import ReferencePath

GAP_TOL = 1e-5  # [m] 0.01 mm
_UNITS = {0: 0.001, 1: 0.0254, 2: 0.3048, 4: 0.001, 5: 0.01, 6: 1.0}  # $INSUNITS -> m
_CONTOUR = ("LINE", "ARC", "CIRCLE", "LWPOLYLINE", "SPLINE")
_E1, _E2 = np.array([1.0, 0.0]), np.array([0.0, 1.0])


@dataclass(frozen=True)
class Piece:
    """One reversible piece of the contour, in metres."""

    kind: str  # "line", "arc", "points"
    handle: str
    data: tuple  # line: (p0, p1); arc: (center, radius, phi0, sweep); points: (array,)

    @property
    def start(self) -> np.ndarray:
        return self._ends()[0]

    @property
    def end(self) -> np.ndarray:
        return self._ends()[1]

    def _ends(self) -> tuple[np.ndarray, np.ndarray]:
        if self.kind == "line":
            return self.data[0], self.data[1]
        if self.kind == "arc":
            c, r, phi0, sweep = self.data
            return (
                c + r * np.array([math.cos(phi0), math.sin(phi0)]),
                c + r * np.array([math.cos(phi0 + sweep), math.sin(phi0 + sweep)]),
            )
        return self.data[0][0], self.data[0][-1]

    def reversed(self) -> Piece:
        if self.kind == "line":
            return Piece("line", self.handle, (self.data[1], self.data[0]))
        if self.kind == "arc":
            c, r, phi0, sweep = self.data
            return Piece("arc", self.handle, (c, r, phi0 + sweep, -sweep))
        return Piece("points", self.handle, (self.data[0][::-1].copy(),))

    def segment(self) -> Segment:
        origin = Origin(where=f"entity {self.handle}")
        if self.kind == "line":
            return Line(self.data[0], self.data[1], origin)
        if self.kind == "arc":
            c, r, phi0, sweep = self.data
            return Arc(c, _E1, _E2, r, phi0, sweep, origin)
        fit = ReferencePath.from_waypoints(self.data[0])
        return Curve(fit.spline, fit.length, origin)


def _pieces(entity, unit: float, fail) -> list[Piece]:
    kind, handle = entity.dxftype(), entity.dxf.handle

    def xy(v) -> np.ndarray:
        return np.array([v[0], v[1]], float) * unit

    if kind == "LINE":
        p0, p1 = xy(entity.dxf.start), xy(entity.dxf.end)
        if np.linalg.norm(p1 - p0) < 1e-12:
            fail("LINE of zero length")
        return [Piece("line", handle, (p0, p1))]
    if kind in ("ARC", "CIRCLE"):
        if tuple(entity.dxf.extrusion) not in ((0, 0, 1), (0.0, 0.0, 1.0)):
            fail(f"{kind} with extrusion {tuple(entity.dxf.extrusion)}: only arcs in the XY plane (0, 0, 1)")
        c, r = xy(entity.dxf.center), entity.dxf.radius * unit
        if not r > 0:
            fail(f"{kind} radius must be > 0")
        if kind == "CIRCLE":
            return [Piece("arc", handle, (c, r, 0.0, 2 * math.pi))]
        a0, a1 = math.radians(entity.dxf.start_angle), math.radians(entity.dxf.end_angle)
        sweep = (a1 - a0) % (2 * math.pi) or 2 * math.pi
        return [Piece("arc", handle, (c, r, a0, sweep))]
    if kind == "LWPOLYLINE":
        from ezdxf.math import bulge_to_arc

        pts = [(x * unit, y * unit, b) for x, y, b in entity.get_points("xyb")]
        if entity.closed:
            pts.append(pts[0][:2] + (0.0,))
        out = []
        for (x0, y0, bulge), (x1, y1, _) in zip(pts[:-1], pts[1:]):
            p0, p1 = np.array([x0, y0]), np.array([x1, y1])
            if np.linalg.norm(p1 - p0) < 1e-12:
                continue
            if abs(bulge) < 1e-12:
                out.append(Piece("line", handle, (p0, p1)))
                continue
            center, a0, _, radius = bulge_to_arc(p0, p1, bulge)
            sweep = 4 * math.atan(bulge)  # the bulge is tan(sweep / 4), positive counter-clockwise
            phi0 = math.atan2(y0 - center[1], x0 - center[0])
            out.append(Piece("arc", handle, (np.array([center[0], center[1]]), float(radius), phi0, sweep)))
        if not out:
            fail("LWPOLYLINE without a segment of non-zero length")
        return out
    spline = entity.construction_tool()
    points = np.array([[p[0], p[1]] for p in spline.points(spline.params(max(200, 50 * spline.count)))]) * unit
    keep = np.concatenate([[True], np.linalg.norm(np.diff(points, axis=0), axis=1) > 1e-12])
    if keep.sum() < 2:
        fail("SPLINE of zero length")
    return [Piece("points", handle, (points[keep],))]


def read_dxf(path: Path) -> tuple[list[Segment], int, list[str]]:
    """The contour's segments (metres, the drawing's frame), its entity count, and notes."""
    import ezdxf

    name = str(path)
    try:
        raw = path.read_bytes()
    except OSError as err:
        raise ScenarioError(name, "", f"cannot read DXF file ({err.strerror})") from None
    if not raw.strip():
        raise ScenarioError(name, "", "empty file: expected a DXF drawing")
    try:
        doc = ezdxf.readfile(str(path))
    except Exception as err:  # ezdxf raises many kinds on a damaged file; each is the same answer
        what = " ".join(str(err).split())[:160]
        raise ScenarioError(name, "", f"not a readable DXF drawing ({type(err).__name__}: {what})") from None
    code = int(doc.header.get("$INSUNITS", 0))
    if code not in _UNITS:
        raise ScenarioError(name, "header $INSUNITS", f"unsupported drawing units code {code} (0, 1, 2, 4, 5, 6)")
    unit = _UNITS[code]
    pieces: list[Piece] = []
    skipped: dict[str, int] = {}
    entities = 0
    for entity in doc.modelspace():
        kind = entity.dxftype()
        if kind not in _CONTOUR:
            skipped[kind] = skipped.get(kind, 0) + 1
            continue

        def fail(message: str, handle=entity.dxf.handle):
            raise ScenarioError(name, f"entity {handle}", message)

        new = _pieces(entity, unit, fail)
        for piece in new:
            values = np.concatenate([np.ravel(np.asarray(d, float)) for d in piece.data])
            if not np.all(np.isfinite(values)):
                fail("non-finite coordinates")
        pieces.extend(new)
        entities += 1
    if not pieces:
        raise ScenarioError(name, "", f"no contour entities ({', '.join(_CONTOUR)}) in the model space")
    chain = [pieces.pop(0)]
    while pieces:
        end = chain[-1].end
        dist = [(min(np.linalg.norm(p.start - end), np.linalg.norm(p.end - end)), i) for i, p in enumerate(pieces)]
        d, i = min(dist)
        if d > GAP_TOL:
            nearest, left = pieces[i], {p.handle for p in pieces}
            raise ScenarioError(
                name,
                f"entity {chain[-1].handle}",
                f"gap in the contour: it ends at ({end[0] / unit:.6g}, {end[1] / unit:.6g}) (drawing units) and the "
                f"nearest free end "
                f"(entity {nearest.handle}) is {d * 1e3:.4g} mm away (more than 0.01 mm); "
                f"{len(left)} entit{'y' if len(left) == 1 else 'ies'} not connected",
            )
        piece = pieces.pop(i)
        chain.append(
            piece if np.linalg.norm(piece.start - end) <= np.linalg.norm(piece.end - end) else piece.reversed()
        )
    notes = [
        f"skipped {n} {k} entit{'y' if n == 1 else 'ies'} (not contour geometry)" for k, n in sorted(skipped.items())
    ]
    return [p.segment() for p in chain], entities, notes


__all__ = ["read_dxf"]
