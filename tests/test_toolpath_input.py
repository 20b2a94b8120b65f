"""Bad NC programs and drawings: one line naming the file and the line (or entity), exit 2,
nothing written; any G-code text reads or gives that line (hypothesis); DXF contours chain."""

from __future__ import annotations

import contextlib
import io
import math
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import poseopt
from poseopt.cli import main
from poseopt.errors import ScenarioError
from poseopt.path.gcode import read_gcode
from poseopt.path.geometry import Arc

HEAD = "G21 G17 G90\nG0 X0 Y0\n"

BAD_GCODE = [  # (program, line of the error, words the message must contain)
    (HEAD + "G5 X10 Y10 F100\n", 3, "G5: unsupported"),
    (HEAD + "G41 D1\nG1 X10 F100\n", 3, "G41: unsupported"),
    (HEAD + "G68 X0 Y0 R30\n", 3, "G68: unsupported"),
    (HEAD + "G1 X F100\n", 3, "'X' without a number"),
    (HEAD + "G1 X10 Y0 F100\nG2 X20 Y0\n", 4, "arc without a centre"),
    (HEAD + "G1 X10 Y0 F100\nG2 X20 Y0 I4 J0\n", 4, "inconsistent arc"),
    (HEAD + "G1 X10 Y0 F100\nG3 X30 Y0 R5\n", 4, "inconsistent radius"),
    (HEAD + "G1 X1" + "9" * 400 + " F100\n", 3, "not a finite number"),
    (HEAD + "G1 X10 Y0\n", 3, "without a feed"),
    (HEAD + "G1 X10 Y0 F0\n", 3, "must be > 0"),
    (HEAD + "G1 X10 Y0 F100 (open comment\n", 3, "not closed"),
    (HEAD + "G1 X10 Y0 X20 F100\n", 3, "X given twice"),
    (HEAD + "G18 G2 X10 Z10 I5 K5 F100\n", 3, "G18 arc"),
    ("G2 X10 Y0 I5 J0 F100\n", 1, "first move is an arc"),
    ("G91 G1 X10 F100\n", 1, "before the program's first position"),
    (HEAD + "G1 X10 Y0 F100\nG1 X0 Y0\n", 4, "reverses"),
    (HEAD + "G1 X10 Y0 F100\nG4 P1\n", 4, "G4: unsupported"),
    (HEAD + "G1 X10 Y0 F100\nG1 X1e5\n", 4, "unsupported word"),
]


def _scenario(folder: Path, program: bytes | str, name: str = "part.nc") -> Path:
    f = folder / name
    f.write_bytes(program if isinstance(program, bytes) else program.encode())
    toml = folder / "part.toml"
    toml.write_text(f'base = "paper"\n[path]\ngcode = "{name}"\norigin = [1.5, 0.8]\n')
    return toml


def _run(args: list[str]) -> tuple[int, str]:
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            code = main(args)
        except SystemExit as exit_:
            code = exit_.code
    return code, err.getvalue()


@pytest.mark.parametrize("program,line,words", BAD_GCODE, ids=[b[2] for b in BAD_GCODE])
def test_a_bad_program_is_one_line_with_its_line_number_exit_2_and_nothing_written(tmp_path, program, line, words):
    toml = _scenario(tmp_path, program)
    out = tmp_path / "out"
    code, err = _run(["run", str(toml), "--method", "ik", "--out", str(out)])
    assert code == 2 and not out.exists()
    lines = [x for x in err.splitlines() if x.startswith("poseopt: error")]
    assert len(lines) == 1 and "Traceback" not in err
    assert f"{tmp_path / 'part.nc'}: line {line}: " in lines[0] and words in lines[0], lines[0]


@pytest.mark.parametrize(
    "content,words",
    [
        (b"", "no motion"),
        (b"\x00\x01G1", "binary"),
        (b"(only a comment)\n%\n", "no motion"),
        (b"G0 X0 Y0\n", "no motion after"),
    ],
)
def test_empty_binary_and_motionless_programs_are_refused(tmp_path, content, words):
    code, err = _run(["validate", str(_scenario(tmp_path, content))])
    assert code == 2 and words in err and err.count("\n") == 1


def test_a_program_out_of_reach_is_refused_before_solving(tmp_path):
    toml = _scenario(tmp_path, HEAD + "G1 X3000 Y3000 F6000\n")  # 3 m up: beyond the arm
    code, err = _run(["run", str(toml), "--method", "ik", "--out", str(tmp_path / "o")])
    assert code == 2 and "out of reach" in err and not (tmp_path / "o").exists()


def test_m30_ends_the_program_and_other_words_are_said_once(tmp_path):
    text = HEAD + "S1000 M3\nG1 X100 F3000\nM30\nG1 X0 Y50 F3000\n"
    program = read_gcode(Path(_scenario(tmp_path, text)).parent / "part.nc")
    assert len(program.moves) == 1 and program.notes == ["ignored (no motion): M3 S1000"]
    code, err = _run(["validate", str(tmp_path / "part.toml")])
    assert code == 0 and err.count("ignored (no motion): M3 S1000") == 1


gcode_lines = st.lists(
    st.one_of(
        st.tuples(
            st.sampled_from(["G0", "G1", "G2", "G3", "G17", "G18", "G20", "G21", "G90", "G91", "G5", "M30", "N10", ""]),
            st.lists(
                st.tuples(
                    st.sampled_from(list("XYZIJKRFQ")),
                    st.one_of(st.floats(-500, 500, allow_nan=False), st.sampled_from(["", "-", ".", "1e9", "nan"])),
                ),
                max_size=4,
            ),
        ).map(lambda t: t[0] + " " + " ".join(f"{a}{b}" for a, b in t[1])),
        st.text(alphabet="GXYIJR0123456789.-+ ();%\t", max_size=30),
    ),
    max_size=8,
)


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(gcode_lines)
def test_any_gcode_text_reads_or_gives_one_line(lines):
    with tempfile.TemporaryDirectory() as folder:
        toml = _scenario(Path(folder), HEAD + "\n".join(lines) + "\n")
        try:
            scenario = poseopt.load_scenario(toml)
        except ScenarioError as err:
            assert "\n" not in str(err) and str(err).startswith(str(Path(folder)))
            return
    path = scenario.path
    assert path.length > 0 and np.all(np.isfinite(path.position(np.linspace(0, path.length, 101))))
    assert scenario.timing.duration > 0


def test_the_dxf_contour_chains_its_entities_and_keeps_their_geometry(tmp_path):
    """A LINE, a tangent ARC, an LWPOLYLINE with a bulge (a half circle) and a LINE drawn the wrong
    way round: one closed contour from the first LINE's start, the bulge arc exact, in mm."""
    import ezdxf

    doc = ezdxf.new()
    doc.header["$INSUNITS"] = 4
    msp = doc.modelspace()
    msp.add_line((0, 0), (200, 0))
    msp.add_arc((200, 50), 50, -90, 0)
    msp.add_lwpolyline([(250, 50, 1.0), (250, 150, 0.0)], format="xyb")  # bulge 1: a half circle (CCW)
    msp.add_line((0, 0), (250, 150))  # back to the start, drawn from the start
    doc.saveas(tmp_path / "c.dxf")
    (tmp_path / "c.toml").write_text(
        'base = "paper"\n[path]\ndxf = "c.dxf"\norigin = [1.4, 0.6]\n[timing]\nduration = 10.0\n'
    )
    path = poseopt.load_scenario(tmp_path / "c.toml").path
    layout = path.layout
    assert layout.blocks == 4 and len(layout.blends) == 2  # the line-arc junction is tangent; the start is no corner
    assert path.position(0.0) == pytest.approx([1.4, 0.6]) and path.position(path.length) == pytest.approx([1.4, 0.6])
    half = 0.05 * math.pi
    programmed = 0.2 + 0.05 * math.pi / 2 + half + math.hypot(0.25, 0.15)
    assert layout.programmed_length == pytest.approx(programmed, rel=1e-12)
    # the bulge's half circle: centre (250, 100) mm, radius 50 mm, counter-clockwise from (250, 50)
    arcs = [getattr(g, "base", g) for g in layout.segments]  # (trimmed by the blends at its ends)
    arc = next(g for g in arcs if isinstance(g, Arc) and abs(g.sweep) > 3)
    assert arc.sweep > 0 and arc.center == pytest.approx([1.4 + 0.25, 0.6 + 0.1])


@pytest.mark.parametrize(
    "build,where,words",
    [
        (lambda m: (m.add_line((0, 0), (100, 0)), m.add_line((100, 1), (100, 50))), "entity", "gap in the contour"),
        (lambda m: m.add_text("no geometry"), "", "no contour entities"),
    ],
    ids=["gap", "no contour"],
)
def test_a_bad_drawing_names_the_entity(tmp_path, build, where, words):
    import ezdxf

    doc = ezdxf.new()
    build(doc.modelspace())
    doc.saveas(tmp_path / "d.dxf")
    (tmp_path / "d.toml").write_text('base = "paper"\n[path]\ndxf = "d.dxf"\n[timing]\nduration = 5.0\n')
    code, err = _run(["validate", str(tmp_path / "d.toml")])
    assert code == 2 and err.count("\n") == 1 and words in err and f"d.dxf: {where}" in err
    (tmp_path / "e.dxf").write_bytes(b"")
    (tmp_path / "e.toml").write_text('base = "paper"\n[path]\ndxf = "e.dxf"\n[timing]\nduration = 5.0\n')
    code, err = _run(["validate", str(tmp_path / "e.toml")])
    assert code == 2 and "empty file" in err


def test_a_dxf_path_under_the_feed_law_needs_a_feed(tmp_path):
    import ezdxf

    doc = ezdxf.new()
    doc.modelspace().add_line((0, 0), (100, 0))
    doc.saveas(tmp_path / "l.dxf")
    (tmp_path / "l.toml").write_text(
        'base = "paper"\n[path]\ndxf = "l.dxf"\norigin = [1.5, 0.8]\n[timing]\nlaw = "feed"\n'
    )
    code, err = _run(["validate", str(tmp_path / "l.toml")])
    assert code == 2 and "timing.feed" in err and "programs none" in err
    with (tmp_path / "l.toml").open("a") as f:
        f.write("feed = 0.05\n")
    scenario = poseopt.load_scenario(tmp_path / "l.toml")
    assert scenario.timing.feed == pytest.approx(0.05)


def test_validate_says_the_programs_length_blocks_blends_and_duration(capsys):
    """The example part: 19 motion blocks, 4 corners blended within 0.5 mm, the feed law's duration."""
    examples = Path(__file__).resolve().parents[1] / "examples"
    assert main(["validate", str(examples / "bracket.toml")]) == 0
    out = capsys.readouterr().out
    scenario = poseopt.load_scenario(examples / "bracket.toml")
    layout, timing = scenario.path.layout, scenario.timing
    assert layout.blocks == 19 and len(layout.blends) == 4
    assert f"path {scenario.path.length:.4f} m, {layout.programmed_length:.4f} m programmed" in out
    assert "program of 19 motion blocks; 4 corners blended within 0.5 mm" in out
    assert f'law "feed": {timing.duration:.4g} s feed-limited' in out
    # the duration is at least the programmed length at the programmed feeds, plus the slowing down
    at_feed = sum(g.length / f for g, f in zip(layout.segments, layout.feeds(0.25)))
    assert at_feed < timing.duration < 1.2 * at_feed
    e = timing.motion_envelope(np.linspace(0, timing.duration, 1001))  # B's envelope: 0 at both ends
    assert np.all(np.isfinite(e)) and e[0] == 0 and e[-1] == 0 and e.max() == pytest.approx(1.0)


def _dxf_variants() -> st.SearchStrategy[bytes]:
    """Garbage, and a real drawing cut or with one byte changed."""
    import ezdxf

    doc = ezdxf.new()
    msp = doc.modelspace()
    msp.add_line((0, 0), (100, 0))
    msp.add_arc((100, 50), 50, -90, 90)
    stream = io.StringIO()
    doc.write(stream)
    good = stream.getvalue().encode()
    cut = st.integers(0, len(good)).map(lambda n: good[:n])
    flipped = st.tuples(st.integers(0, len(good) - 1), st.integers(0, 255)).map(
        lambda t: good[: t[0]] + bytes([t[1]]) + good[t[0] + 1 :]
    )
    return st.one_of(st.binary(max_size=300), cut, flipped)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_dxf_variants())
def test_any_dxf_file_reads_or_gives_one_line(content):
    with tempfile.TemporaryDirectory() as folder:
        (Path(folder) / "d.dxf").write_bytes(content)
        toml = Path(folder) / "d.toml"
        toml.write_text('base = "paper"\n[path]\ndxf = "d.dxf"\norigin = [1.5, 0.8]\n[timing]\nduration = 5.0\n')
        try:
            scenario = poseopt.load_scenario(toml)
        except ScenarioError as err:
            assert "\n" not in str(err) and str(err).startswith(str(Path(folder)))
            return
    assert scenario.path.length > 0 and np.all(np.isfinite(scenario.path.position(np.linspace(0, 1, 11))))


def test_the_path_starts_where_x_and_y_are_first_known(tmp_path):
    """A program that first lifts the tool (G0 Z50) and then moves to X10 Y20 starts at (10, 20) mm;
    incremental moves after that add to it."""
    f = tmp_path / "z.nc"
    f.write_text("G21 G90\nG0 Z50\nG0 X10 Y20\nG91 G1 X30 F1000\nG1 Y-20\n")
    program = read_gcode(f)
    assert program.start == pytest.approx([0.01, 0.02, 0.05])
    assert len(program.moves) == 2 and program.moves[-1].end == pytest.approx([0.04, 0.0, 0.05])
