"""Fuzzing the scenario and waypoint readers: any input loads or gives one ScenarioError line.

Together with the hand-written table of ``test_scenario.py`` (BAD), this is the bad-input suite
of issue 7: never a traceback, never another exception type, always the file named.
"""

from __future__ import annotations

import dataclasses
import tempfile
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import poseopt
from poseopt.cli import main
from poseopt.errors import ScenarioError
from poseopt.feasibility import tcp_acceleration_warning
from poseopt.path.waypoints import read_waypoints

FUZZ = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])

csv_text = st.one_of(
    st.binary(max_size=200),
    st.text(alphabet='xy0123456789.,-+eEnaif \t\r\n;"', max_size=200).map(str.encode),
    st.lists(st.tuples(st.floats(allow_nan=True, allow_infinity=True), st.floats(allow_nan=True)), max_size=6).map(
        lambda rows: ("x,y\n" + "".join(f"{a!r},{b!r}\n" for a, b in rows)).encode()
    ),
)


@FUZZ
@given(csv_text)
def test_any_waypoint_file_reads_or_gives_one_line(content: bytes):
    with tempfile.TemporaryDirectory() as folder:
        f = Path(folder) / "p.csv"
        f.write_bytes(content)
        try:
            points = read_waypoints(f)
        except ScenarioError as err:
            assert "\n" not in str(err) and str(err).startswith(str(f))
            return
    assert points.ndim == 2 and points.shape[1] == 2 and len(points) >= 2 and np.all(np.isfinite(points))
    assert np.all(np.any(np.diff(points, axis=0) != 0, axis=1))  # no repeated consecutive waypoint


FIELDS = [
    "timing.duration",
    "timing.ramp",
    "robot.gravity",
    "robot.tcp",
    "robot.joints.rail.range",
    "robot.joints.elbow.max_speed",
    "robot.joints.shoulder.origin",
    "robot.joints.hex_x.axis",
    "robot.joints.hex_y.type",
    "robot.bodies.cart.mass",
    "robot.bodies.link1.inertia",
    "robot.bodies.link2.com",
    "drives.ka",
    "drives.kb",
    "drives.gear",
    "start.q",
    "methods.ik.dt",
    "methods.ik.alpha",
    "methods.energy-ik.k0",
    "methods.mppo.h",
    "methods.mppo.horizon",
    "methods.mppo.formulation",
    "path.reference",
    "path.waypoints",
    "robot.additional_joints",
    "name",
    "robot.joints.wrist.range",
    "methods.mppo.unknown",
]


def _toml_value(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return (
            "nan" if value != value else ("inf" if value > 0 else "-inf") if abs(value) == float("inf") else repr(value)
        )
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{k} = {_toml_value(v)}" for k, v in value.items()) + " }"
    return str(value)


scalars = st.one_of(
    st.integers(-(10**6), 10**6),
    st.floats(allow_nan=True, allow_infinity=True),
    st.booleans(),
    st.text(alphabet="abcxyz_ 0.9", max_size=8),
)
values = st.recursive(
    scalars,
    lambda inner: st.one_of(
        st.lists(inner, max_size=3),
        st.dictionaries(st.sampled_from(["rail", "elbow", "hex_x", "a"]), inner, max_size=2),
    ),
    max_leaves=5,
)


@FUZZ
@given(st.lists(st.tuples(st.sampled_from(FIELDS), values), min_size=1, max_size=3))
def test_any_scenario_edit_loads_or_gives_one_line(edits):
    tables: dict[str, list[str]] = {}
    for dotted, value in edits:
        table, key = dotted.rpartition(".")[::2]
        tables.setdefault(table, []).append(f"{key} = {_toml_value(value)}")
    text = 'base = "paper"\n' + "".join(
        f"[{t}]\n" * bool(t) + "\n".join(dict.fromkeys(lines)) + "\n" for t, lines in tables.items()
    )
    with tempfile.TemporaryDirectory() as folder:
        f = Path(folder) / "fuzz.toml"
        f.write_text(text)
        try:
            poseopt.load_scenario(f)
        except ScenarioError as err:
            assert "\n" not in str(err)
            assert str(err).startswith((str(f), "paper (built-in)")), str(err)


@FUZZ
@given(st.text(max_size=300))
def test_any_toml_text_loads_or_gives_one_line(text: str):
    with tempfile.TemporaryDirectory() as folder:
        f = Path(folder) / "fuzz.toml"
        f.write_text(text, encoding="utf-8", errors="surrogatepass")
        try:
            poseopt.load_scenario(f)
        except ScenarioError as err:
            assert "\n" not in str(err) and str(err).startswith(str(f)), str(err)


def test_path_needing_more_hexapod_travel_than_it_has(tmp_path, paper, capsys):
    """With the arm pinched to one pose, only the hexapod's +-0.05 m is left: a 0.1 m path is beyond it."""
    pose = {"rail": 1.0, "shoulder": 0.5, "elbow": -1.0}
    flange = np.asarray(paper.robot.forward_kinematics([*pose.values(), 0.0, 0.0])).ravel()
    (tmp_path / "p.csv").write_text(f"x,y\n{flange[0]},{flange[1]}\n{flange[0] + 0.1},{flange[1]}\n")
    ranges = "".join(f"[robot.joints.{j}]\nrange = [{v}, {v + 1e-4}]\n" for j, v in pose.items())
    f = tmp_path / "pinched.toml"
    f.write_text(
        'base = "paper"\n[path]\nwaypoints = "p.csv"\n[timing]\nduration = 4.0\n[start]\nq = { rail = 1.0 }\n' + ranges
    )
    assert main(["run", str(f), "--method", "mppo", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "pinched.toml: path: point" in err
    assert "out of reach of the 5-joint robot" in err and "hex_x at its upper limit 0.05" in err
    assert not (tmp_path / "out").exists()


def test_corner_acceleration_beyond_the_hexapod_is_warned(tmp_path, paper, capsys):
    """Newton for the 30 kg platform alone: at the feed v the TCP needs m (v^2 |p''(s)| + g) of hex_y
    at the sharpest spline corner; the unblended reference asks 3x its 3000 N, a 4.5x slower feed
    does not, nor does the reference with its corners blended (2 mm)."""
    assert main(["validate", "paper"]) == 0
    assert "demands" not in capsys.readouterr().err and tcp_acceleration_warning(paper, paper.robot) == ""
    (tmp_path / "sharp.toml").write_text('base = "paper"\n[path]\nreference = "iso9283"\nblend_tolerance = 0\n')
    assert main(["validate", str(tmp_path / "sharp.toml")]) == 0
    err = capsys.readouterr().err
    paper = poseopt.load_scenario(tmp_path / "sharp.toml")
    s = np.linspace(5.68, 5.69, 20001)
    kappa = np.linalg.norm(paper.path.curvature_vector(s), axis=1).max()
    demand = paper.timing.feed**2 * kappa
    import re

    said = float(re.search(r"demands (\d+) m/s\^2", err).group(1))
    assert "at the TCP at s = 5.684 m" in err and "hex_y" in err
    assert abs(said - demand) < 0.02 * demand  # the check samples the path every 10 um
    assert 30.0 * (demand + 9.81) > 3000.0  # and it is right to warn
    slow = dataclasses.replace(paper, timing=dataclasses.replace(paper.timing, duration=200.0))
    assert tcp_acceleration_warning(slow, slow.robot) == ""
