"""NC programs (G-code, RS-274 / ISO 6983 subset) read into exact path segments.

Supported (docs/paths.md): G0, G1, G2, G3 (arcs by I/J/K centre offsets, or by R, in the
G17/G18/G19 plane), G17/G18/G19, G20/G21, G90/G91, G90.1/G91.1 (absolute or incremental arc
centres; incremental by default), G94, modal F, N numbers, comments in parentheses and after
``;``, ``%`` lines, M2/M30 (end of program).  Accepted without effect: G40, G49, G54, G80 (they
cancel modes poseopt does not have, or select the zero that ``[path] origin`` places).  Other M,
S and T words are ignored with one note.  Everything else is refused with the line number.

The program's first position -- its first G0/G1 target once X and Y are both known (a first
``G0 Z50`` only lifts the tool) -- is the path's start; Z starts at 0 unless named before.
Coordinates are in the program's units (mm by default, G20 inch) and leave here in metres.  Why
not a library: pygcode (2017) is unmaintained, gcodeparser tokenises 3-D printer dialects but has
no modal state, arcs or line-numbered errors; a strict reader of this subset is ~300 lines and
says exactly which line is wrong.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from poseopt.errors import ScenarioError
from poseopt.path.geometry import Arc, Line, Origin, Segment
from poseopt.path.waypoints import read_text_lines

MAX_COORDINATE = 1e4  # [m]
RADIUS_TOL = 1e-5  # [m] start and end radius of an arc may differ by this much (0.01 mm)
_UNITS = {20: 0.0254, 21: 0.001}  # G20 inch, G21 mm -> m
_PLANES = {17: (0, 1, 2), 18: (2, 0, 1), 19: (1, 2, 0)}  # (first axis, second axis, normal) in XYZ
_NO_EFFECT = {40, 49, 54, 80, 94}
_E1, _E2 = np.array([1.0, 0.0]), np.array([0.0, 1.0])
_WORD = re.compile(r"([A-Za-z])\s*([+-]?(?:\d+\.?\d*|\.\d+))")


@dataclass(frozen=True)
class Move:
    """One motion block: a line or an arc, in metres, with where it was programmed."""

    kind: str  # "line" or "arc"
    start: np.ndarray  # (3,) XYZ
    end: np.ndarray  # (3,)
    line: int  # line number in the file
    feed: float | None  # [m/s]; None where no F was given (or a rapid)
    rapid: bool
    center: np.ndarray | None = None  # (3,) arcs
    plane: int = 17
    sweep: float = 0.0  # signed, about the plane's normal [rad]


@dataclass
class Program:
    """The motion of an NC program."""

    moves: list[Move] = field(default_factory=list)
    start: np.ndarray | None = None  # the first position [m]
    blocks: int = 0  # motion blocks
    notes: list[str] = field(default_factory=list)


def _strip_comments(text: str, fail) -> str:
    out, depth = [], 0
    for ch in text:
        if ch == ";" and depth == 0:
            break
        if ch == "(":
            if depth:
                fail("nested '(' in a comment")
            depth = 1
        elif ch == ")":
            if not depth:
                fail("')' without '('")
            depth = 0
        elif not depth:
            out.append(ch)
    if depth:
        fail("comment '(' not closed on its line")
    return "".join(out)


def _words(code: str, fail) -> list[tuple[str, float, str]]:
    words, pos = [], 0
    code = code.strip()
    while pos < len(code):
        if code[pos].isspace():
            pos += 1
            continue
        m = _WORD.match(code, pos)
        if m is None:
            rest = code[pos:].split()[0]
            if rest[0].isalpha():
                fail(f"word {rest!r} without a number")
            fail(f"unexpected {rest!r} (a word is a letter and a number, e.g. G1 or X10.5)")
        letter, text = m.group(1).upper(), m.group(2)
        value = float(text)
        if not math.isfinite(value):
            fail(f"{letter}{text[:20]}: not a finite number")
        words.append((letter, value, text))
        pos = m.end()
    return words


def read_gcode(path: Path) -> Program:
    """Read an NC program; every problem is a one-line :class:`ScenarioError` with the line number."""
    name = str(path)
    lines = read_text_lines(path, "NC program", "NC program", encoding="UTF-8 (or ASCII)")
    program = Program()
    state = {"motion": None, "plane": 17, "unit": 21, "absolute": True, "abs_center": False, "feed": None}
    pos = np.zeros(3)
    known = False  # the first position: set by the first G0/G1 after which X and Y are both known
    named: set[str] = set()  # the axes positioned so far
    ignored: set[str] = set()
    for number, text in enumerate(lines, start=1):

        def fail(message: str, number=number):
            raise ScenarioError(name, f"line {number}", message)

        code = _strip_comments(text, fail).strip()
        if not code or code.startswith("%"):
            continue
        words = _words(code, fail)
        gs = [w for w in words if w[0] == "G"]
        axes = {w[0]: w[1] for w in words if w[0] in "XYZIJKR"}
        for letter in "XYZIJKRF":
            if sum(1 for w in words if w[0] == letter) > 1:
                fail(f"{letter} given twice in one block")
        end_program = False
        motion_now = None
        for _, value, text_value in gs:
            code_g = text_value.lstrip("+0") or "0"
            if value in (0, 1, 2, 3):
                motion_now = int(value)
            elif value in (17, 18, 19):
                state["plane"] = int(value)
            elif value in (20, 21):
                state["unit"] = int(value)
            elif value in (90, 91):
                state["absolute"] = value == 90
            elif code_g in ("90.1", "91.1"):
                state["abs_center"] = code_g == "90.1"
            elif value in _NO_EFFECT:
                pass
            else:
                fail(
                    f"G{text_value}: unsupported code "
                    "(supported: G0-G3, G17-G19, G20/G21, G90/G91, G94; see docs/paths.md)"
                )
        for letter, value, text_value in words:
            if letter == "M":
                if value in (2, 30):
                    end_program = True
                else:
                    ignored.add(f"M{text_value}")
            elif letter in "ST":
                ignored.add(f"{letter}{text_value}")
            elif letter not in "GNOXYZIJKRF":
                fail(f"{letter}{text_value}: unsupported word (axes X, Y, Z; arcs I, J, K or R; F; G; M; N)")
        unit = _UNITS[state["unit"]]
        if "F" in {w[0] for w in words}:
            f = next(w[1] for w in words if w[0] == "F")
            if f <= 0:
                fail(f"F{f:g}: a feed must be > 0 (units per minute)")
            state["feed"] = f * unit / 60.0
        if motion_now is not None:
            state["motion"] = motion_now
        if any(k in axes for k in "XYZ") or (motion_now in (2, 3) and any(k in axes for k in "IJKR")):
            motion = state["motion"]
            if motion is None:
                fail("coordinates without a motion mode (G0, G1, G2 or G3) before them")
            target = pos.copy()
            for i, letter in enumerate("XYZ"):
                if letter in axes:
                    target[i] = axes[letter] * unit + (0.0 if state["absolute"] or not known else pos[i])
            if not state["absolute"] and not known:
                fail("incremental move (G91) before the program's first position is known")
            if np.max(np.abs(target)) > MAX_COORDINATE:
                fail(f"coordinates must be within +-{MAX_COORDINATE / unit:g} program units")
            if not known:
                if motion in (2, 3):
                    fail("the first move is an arc: the start position is unknown before it (begin with G0 or G1)")
                named |= {k for k in "XYZ" if k in axes}
                pos = target
                if {"X", "Y"} <= named:  # (a G0 Z50 first only lifts the tool: the path starts at X, Y)
                    program.start, known = target, True
                continue
            if np.linalg.norm(target - pos) < 1e-12 and motion in (0, 1):
                continue
            feed = None if motion == 0 else state["feed"]
            if motion in (0, 1):
                program.moves.append(Move("line", pos, target, number, feed, motion == 0))
            else:
                program.moves.append(_arc(pos, target, axes, motion, state, unit, number, feed, fail))
            program.blocks += 1
            pos = target
        elif any(k in axes for k in "IJKR"):
            fail("I, J, K or R without an arc move (G2 or G3)")
        if end_program:
            break
    if ignored:
        program.notes.append(f"ignored (no motion): {' '.join(sorted(ignored))}")
    if program.start is None:
        raise ScenarioError(name, "", "no motion: the program has no G0/G1 position in X and Y")
    if not program.moves:
        raise ScenarioError(name, "", "no motion after the program's first position (a path needs at least one move)")
    return program


def _arc(pos, target, axes, motion, state, unit, number, feed, fail) -> Move:
    a, b, n = _PLANES[state["plane"]]
    if abs(target[n] - pos[n]) > 1e-12:
        fail(f"helical arc (moves along {'XYZ'[n]} in the G{state['plane']} plane): not supported")
    letters = {0: "I", 1: "J", 2: "K"}
    sweep_sign = 1.0 if motion == 3 else -1.0
    u0, v0 = pos[a], pos[b]
    u1, v1 = target[a], target[b]
    if "R" in axes:
        if any(letters[k] in axes for k in (a, b)):
            fail("arc with both R and I/J/K: give one")
        r = axes["R"] * unit
        chord = math.hypot(u1 - u0, v1 - v0)
        if chord < 1e-12:
            fail("an R arc cannot end where it starts (a full circle needs I/J/K)")
        if abs(r) < 1e-12:
            fail("R0: an arc needs a radius > 0")
        if chord > 2 * abs(r) + RADIUS_TOL:
            fail(f"R{axes['R']:g}: radius smaller than half the chord {chord / 2 / unit:g} (inconsistent radius)")
        h = math.sqrt(max(r * r - chord * chord / 4, 0.0))
        mu, mv = (u0 + u1) / 2, (v0 + v1) / 2
        du, dv = (u1 - u0) / chord, (v1 - v0) / chord
        side = sweep_sign * (1.0 if r > 0 else -1.0)  # centre to the left of the chord for G3 with R > 0
        cu, cv = mu - side * h * dv, mv + side * h * du
    else:
        if not any(letters[k] in axes for k in (a, b)):
            fail(f"arc without a centre (give {letters[a]}/{letters[b]} or R)")
        if state["abs_center"]:
            if not all(letters[k] in axes for k in (a, b)):
                fail(f"absolute arc centres (G90.1) need both {letters[a]} and {letters[b]}")
            cu, cv = axes[letters[a]] * unit, axes[letters[b]] * unit
        else:
            cu, cv = u0 + axes.get(letters[a], 0.0) * unit, v0 + axes.get(letters[b], 0.0) * unit
    r0, r1 = math.hypot(u0 - cu, v0 - cv), math.hypot(u1 - cu, v1 - cv)
    if r0 < 1e-9:
        fail("arc centre on its start point (radius 0)")
    if abs(r0 - r1) > RADIUS_TOL:
        fail(
            f"inconsistent arc: start radius {r0 / unit:.6g} and end radius {r1 / unit:.6g} differ by "
            f"{abs(r0 - r1) * 1e3:.4g} mm (more than 0.01 mm)"
        )
    phi0, phi1 = math.atan2(v0 - cv, u0 - cu), math.atan2(v1 - cv, u1 - cu)
    full = math.hypot(u1 - u0, v1 - v0) < 1e-12
    sweep = (sweep_sign * (phi1 - phi0)) % (2 * math.pi)
    if full or sweep < 1e-12:
        sweep = 2 * math.pi
    center = np.array(pos, float)
    center[a], center[b] = cu, cv
    return Move("arc", pos, target, number, feed, False, center=center, plane=state["plane"], sweep=sweep_sign * sweep)


def planar_moves(program: Program, origin: np.ndarray, file: str) -> tuple[list[Segment], list[str]]:
    """The program's moves in the robot's plane: X/Y (G17) placed at ``origin``; moves along Z alone
    (plunges, retracts) are not part of a planar path and are said in a note, as is Z ignored."""
    segments: list[Segment] = []
    z_only, z_mixed = [], []
    for move in program.moves:
        where = Origin(where=f"line {move.line}", feed=move.feed, rapid=move.rapid)
        p0, p1 = move.start[:2] + origin, move.end[:2] + origin
        if move.kind == "arc":
            if move.plane != 17:
                raise ScenarioError(
                    file, f"line {move.line}", f"G{move.plane} arc: it leaves the X/Y plane of a planar robot (use G17)"
                )
            c = move.center[:2] + origin
            radius = float(np.linalg.norm(p0 - c))
            phi0 = math.atan2(p0[1] - c[1], p0[0] - c[0])
            segments.append(Arc(c, _E1, _E2, radius, phi0, move.sweep, where))
            continue
        if np.linalg.norm(p1 - p0) < 1e-12:
            z_only.append(move.line)
            continue
        if abs(move.end[2] - move.start[2]) > 1e-12:
            z_mixed.append(move.line)
        segments.append(Line(p0, p1, where))
    notes = list(program.notes)
    if z_only:
        notes.append(f"{len(z_only)} move(s) along Z only (first at line {z_only[0]}) are not part of the X/Y path")
    if z_mixed:
        notes.append(f"Z ignored in {len(z_mixed)} move(s) (first at line {z_mixed[0]}): the robot is planar")
    if not segments:
        raise ScenarioError(file, "", "no motion in the X/Y plane (every move is along Z)")
    return segments, notes


__all__ = ["Move", "Program", "planar_moves", "read_gcode"]
