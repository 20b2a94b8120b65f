"""Scenario files: merging onto a base, and a one-line error for each kind of bad input."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import poseopt
from poseopt.cli import main

PAPER = 'base = "paper"\n'


def test_builtin_scenario_is_the_spec(paper):
    assert paper.chain.names == ["rail", "shoulder", "elbow", "hex_x", "hex_y"]
    assert paper.reduced_robot.names == ["rail", "shoulder", "elbow"]
    assert sum(b.mass for b in paper.chain.bodies) == pytest.approx(1250.0)
    assert paper.timing.duration == 45.0 and paper.timing.ramp == 1.0
    assert paper.drives.ka == (1e-5,) * 5 and paper.drives.kb == (1.0,) * 5


def test_derived_scenario_changes_only_what_it_lists(tmp_path, paper):
    f = tmp_path / "heavy.toml"
    f.write_text(
        PAPER + "[robot.bodies.cart]\nmass = 900.0\n[timing]\nduration = 12.0\n[drives]\nka = { rail = 2e-5 }\n"
    )
    sc = poseopt.load_scenario(f)
    assert sc.name == "heavy" and sc.timing.duration == 12.0
    assert sc.drives.ka == (2e-5,) + (1e-5,) * 4
    q = np.array([0.3, 0.5, -1.0, 0.0, 0.0])
    m_new, m_old = np.asarray(sc.robot.mass_matrix(q)), np.asarray(paper.robot.mass_matrix(q))
    assert m_new[0, 0] - m_old[0, 0] == pytest.approx(100.0)
    assert np.allclose(m_new[1:, 1:], m_old[1:, 1:])


def test_waypoint_csv_is_relative_to_the_toml_file(tmp_path):
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "p.csv").write_text("x,y\n1.5,0.8\n1.8,0.8\n1.8,1.0\n")
    (tmp_path / "sub" / "s.toml").write_text(PAPER + '[path]\nwaypoints = "p.csv"\n[timing]\nduration = 5.0\n')
    sc = poseopt.load_scenario(tmp_path / "sub" / "s.toml")
    assert np.allclose(sc.path.waypoints, [[1.5, 0.8], [1.8, 0.8], [1.8, 1.0]])
    assert 0.5 < sc.path.length < 0.6  # a curve through the points is no shorter than the polyline


GOOD_CSV = "x,y\n1.5,0.8\n1.8,0.8\n"
# (toml text, csv text or None, fragments the one-line message must contain)
BAD = {
    "malformed toml": ('base = "paper"\n[robot\n', None, ["malformed TOML"]),
    "unknown top key": (PAPER + "colour = 3\n", None, ["colour", "unknown key"]),
    "unknown joint key": (
        PAPER + "[robot.joints.elbow]\nlength = 1.2\n",
        None,
        ["robot.joints.elbow.length", "unknown key"],
    ),
    "unknown method": (PAPER + "[methods.fast]\nx = 1\n", None, ["methods.fast", "unknown key"]),
    "wrong type": (
        PAPER + '[robot.bodies.cart]\nmass = "heavy"\n',
        None,
        ["robot.bodies.cart.mass", "must be a number"],
    ),
    "feed override above 2": (
        PAPER + '[timing]\nlaw = "feed"\nfeed = 0.1\nfeed_override = 2.5\n',
        None,
        ["timing.feed_override", "<= 2", "got 2.5"],
    ),
    "bool as number": (PAPER + "[timing]\nduration = true\n", None, ["timing.duration", "must be a number"]),
    "nan mass": (PAPER + "[robot.bodies.link1]\nmass = nan\n", None, ["robot.bodies.link1.mass", "finite"]),
    "inf effort": (PAPER + "[robot.joints.rail]\nmax_effort = inf\n", None, ["robot.joints.rail.max_effort", "finite"]),
    "zero mass": (PAPER + "[robot.bodies.link2]\nmass = 0.0\n", None, ["robot.bodies.link2.mass", "> 0 kg", "got 0"]),
    "negative mass": (PAPER + "[robot.bodies.cart]\nmass = -800.0\n", None, ["robot.bodies.cart.mass", "> 0 kg"]),
    "negative inertia": (
        PAPER + "[robot.bodies.link1]\ninertia = -1.0\n",
        None,
        ["robot.bodies.link1.inertia", ">= 0"],
    ),
    "zero link length": (
        PAPER + "[robot.joints.elbow]\norigin = [0.0, 0.0]\n",
        None,
        ["robot.joints.elbow.origin", "link length", "> 0 m"],
    ),
    "inverted range": (
        PAPER + "[robot.joints.elbow]\nrange = [-0.05, -2.8]\n",
        None,
        ["robot.joints.elbow.range", "lower < upper"],
    ),
    "empty range": (
        PAPER + "[robot.joints.rail]\nrange = [1.0, 1.0]\n",
        None,
        ["robot.joints.rail.range", "lower < upper"],
    ),
    "range not a pair": (
        PAPER + "[robot.joints.rail]\nrange = [1.0]\n",
        None,
        ["robot.joints.rail.range", "list of 2"],
    ),
    "bad joint type": (
        PAPER + '[robot.joints.rail]\ntype = "spherical"\n',
        None,
        ["robot.joints.rail.type", "'revolute'"],
    ),
    "non-unit axis": (
        PAPER + "[robot.joints.rail]\naxis = [2.0, 0.0]\n",
        None,
        ["robot.joints.rail.axis", "unit vector"],
    ),
    "body on unknown joint": (
        PAPER + '[robot.bodies.cart]\njoint = "wrist"\n',
        None,
        ["robot.bodies.cart.joint", "wrist"],
    ),
    "zero speed": (
        PAPER + "[robot.joints.shoulder]\nmax_speed = 0\n",
        None,
        ["robot.joints.shoulder.max_speed", "> 0 rad/s"],
    ),
    "duration below ramps": (PAPER + "[timing]\nduration = 1.5\n", None, ["timing.duration", ">= 2 ramps"]),
    "negative duration": (PAPER + "[timing]\nduration = -4.0\n", None, ["timing.duration", "> 0 s"]),
    "alpha above 1": (PAPER + "[methods.ik]\nalpha = 1.5\n", None, ["methods.ik.alpha", "<= 1"]),
    "max_iter float": (PAPER + "[methods.ik]\nmax_iter = 2.5\n", None, ["methods.ik.max_iter", "integer"]),
    "start out of range": (PAPER + "[start]\nq = { rail = 9.0 }\n", None, ["start.q.rail", "[-0.5, 4]"]),
    "start unknown joint": (PAPER + "[start]\nq = { wrist = 0.0 }\n", None, ["start.q.wrist", "unknown key"]),
    "unknown additional joint": (PAPER + '[robot]\nadditional_joints = ["hexa"]\n', None, ["robot.additional_joints"]),
    "unknown base": ('base = "nothere"\n', None, ["nothere", "no such file"]),
    "both path kinds": (
        PAPER + '[path]\nwaypoints = "p.csv"\nreference = "iso9283"\n',
        GOOD_CSV,
        ["path.waypoints", "not both"],
    ),
    "missing csv": (
        PAPER + '[path]\nwaypoints = "missing.csv"\n',
        None,
        ["path.waypoints", "missing.csv", "no such file"],
    ),
    "empty csv": (PAPER + '[path]\nwaypoints = "p.csv"\n', "", ["p.csv", "empty file"]),
    "header only csv": (PAPER + '[path]\nwaypoints = "p.csv"\n', "x,y\n", ["p.csv", "at least 2 waypoints"]),
    "one point csv": (
        PAPER + '[path]\nwaypoints = "p.csv"\n',
        "x,y\n1.5,0.8\n",
        ["p.csv", "at least 2 waypoints, got 1"],
    ),
    "repeated waypoint": (
        PAPER + '[path]\nwaypoints = "p.csv"\n',
        "x,y\n1.5,0.8\n1.5,0.8\n1.8,0.8\n",
        ["p.csv", "line 3", "repeats"],
    ),
    "non-numeric cell": (
        PAPER + '[path]\nwaypoints = "p.csv"\n',
        "x,y\n1.5,0.8\n1.6,abc\n",
        ["p.csv", "line 3", "non-numeric"],
    ),
    "nan cell": (PAPER + '[path]\nwaypoints = "p.csv"\n', "x,y\n1.5,0.8\nnan,0.8\n", ["p.csv", "line 3", "finite"]),
    "three cells": (PAPER + '[path]\nwaypoints = "p.csv"\n', "x,y\n1.5,0.8,0\n", ["p.csv", "line 2", "2 cells"]),
    "wrong header": (
        PAPER + '[path]\nwaypoints = "p.csv"\n',
        "a,b\n1.5,0.8\n1.8,0.8\n",
        ["p.csv", "header must be 'x,y'"],
    ),
    "mppo bad formulation": (
        PAPER + '[methods.mppo]\nformulation = "exact"\n',
        None,
        ["methods.mppo.formulation", "'collocated'"],
    ),
    "mppo bad shift": (PAPER + '[methods.mppo]\nshift = "extrapolate"\n', None, ["methods.mppo.shift", "'repeat'"]),
    "mppo bad barrier": (
        PAPER + '[methods.mppo]\nwarm_mu_strategy = "fast"\n',
        None,
        ["methods.mppo.warm_mu_strategy", "'monotone'"],
    ),
    "mppo bad end phase start": (
        PAPER + '[methods.mppo]\nend_phase_start = "cold"\n',
        None,
        ["methods.mppo.end_phase_start", "'best'", "'warm'"],
    ),
    "empty waypoint name": (PAPER + '[path]\nwaypoints = ""\n', None, ["path.waypoints", "a folder"]),
    "mppo negative rti dual tolerance": (
        PAPER + "[methods.mppo]\nrti_dual_tol = -1e-4\n",
        None,
        ["methods.mppo.rti_dual_tol", ">= 0"],
    ),
    "smppo bad end phase": (
        PAPER + '[methods.smppo]\nend_phase = "replan"\n',
        None,
        ["methods.smppo.end_phase", "'follow'", "'resolve'"],
    ),
    "mppo bad objective": (
        PAPER + "[methods.mppo]\nobjective = true\n",
        None,
        ["methods.mppo.objective", "must be a string"],
    ),
    "smppo bad objective": (
        PAPER + '[methods.smppo]\nobjective = "all"\n',
        None,
        ["methods.smppo.objective", "'spent', 'paper'"],
    ),
    "cyclic not a boolean": (
        PAPER + '[methods.mppo]\ncyclic = "yes"\n',
        None,
        ["methods.mppo.cyclic", "must be true or false"],
    ),
    "cyclic on an open path": (
        PAPER + "[methods.smppo]\ncyclic = true\n",
        None,
        ["methods.smppo.cyclic", "closed path", "ends 1.045 m from its start"],
    ),
    "end phase margin negative": (
        PAPER + "[methods.mppo]\nend_phase_margin = -1.0\n",
        None,
        ["methods.mppo.end_phase_margin", ">= 0 J"],
    ),
    "mppo bad kkt regularization": (
        PAPER + '[methods.mppo]\nkkt_regularization = "never"\n',
        None,
        ["methods.mppo.kkt_regularization", "'always', 'as-needed'"],
    ),
    "mppo zero constraint tol": (
        PAPER + "[methods.mppo]\nconstr_viol_tol = 0.0\n",
        None,
        ["methods.mppo.constr_viol_tol", "> 0"],
    ),
    "mppo zero warm mu": (PAPER + "[methods.mppo]\nwarm_mu_init = 0.0\n", None, ["methods.mppo.warm_mu_init", "> 0"]),
    "mppo zero horizon": (PAPER + "[methods.mppo]\nhorizon = 0\n", None, ["methods.mppo.horizon", ">= 1"]),
    "mppo negative h": (PAPER + "[methods.mppo]\nh = -0.025\n", None, ["methods.mppo.h", "> 0 and <= 1 s"]),
    "mppo unknown key": (PAPER + "[methods.mppo]\nqp_solver = 3\n", None, ["methods.mppo.qp_solver", "unknown key"]),
    "energy-ik negative k0": (PAPER + "[methods.energy-ik]\nk0 = -1.0\n", None, ["methods.energy-ik.k0", ">= 0"]),
    "binary csv": (PAPER + '[path]\nwaypoints = "p.csv"\n', b"\x89PNG\r\n\x1a\n\x00\x00", ["p.csv", "binary"]),
    "latin-1 csv": (PAPER + '[path]\nwaypoints = "p.csv"\n', b"x,y\n1.5,0.8\n1.8,0.8\xe9\n", ["p.csv", "UTF-8"]),
    "inf cell": (PAPER + '[path]\nwaypoints = "p.csv"\n', "x,y\n1.5,0.8\ninf,0.8\n", ["p.csv", "line 3", "finite"]),
    "huge cell": (
        PAPER + '[path]\nwaypoints = "p.csv"\n',
        "x,y\n1.5,0.8\n1e300,0.8\n",
        ["p.csv", "line 3", "within +-10000 m", "1e+300"],
    ),
    "empty cell": (PAPER + '[path]\nwaypoints = "p.csv"\n', "x,y\n1.5,\n1.8,0.8\n", ["p.csv", "line 2", "non-numeric"]),
    "duration too short for the speed limits": (
        PAPER + "[timing]\nduration = 2.2\n",
        None,
        ["timing.duration", "joint speed limits", "duration must be >= 2.5 s"],
    ),
    "nan start": (PAPER + "[start]\nq = { rail = nan }\n", None, ["start.q.rail", "finite"]),
    "tcp not a pair": (PAPER + "[robot]\ntcp = [0.0]\n", None, ["robot.tcp", "list of 2"]),
    "nan gravity": (PAPER + "[robot]\ngravity = nan\n", None, ["robot.gravity", "finite"]),
    "negative gravity": (PAPER + "[robot]\ngravity = -9.81\n", None, ["robot.gravity", ">= 0 m/s^2"]),
    "negative ramp": (PAPER + "[timing]\nramp = -1.0\n", None, ["timing.ramp", "> 0 s"]),
    "mppo degree 0": (PAPER + "[methods.mppo]\ndegree = 0\n", None, ["methods.mppo.degree", ">= 1 and <= 9"]),
    "ik zero dt": (PAPER + "[methods.ik]\ndt = 0.0\n", None, ["methods.ik.dt", "> 0"]),
    "table as number": (PAPER + "[timing]\nduration = { a = 1 }\n", None, ["timing.duration", "got a table"]),
    "bad axis frame": (PAPER + '[robot.joints.hex_x]\naxis_frame = "tool"\n', None, ["robot.joints.hex_x.axis_frame"]),
    "nan com": (PAPER + "[robot.bodies.cart]\ncom = [0.0, nan]\n", None, ["robot.bodies.cart.com", "finite"]),
    "negative tol": (PAPER + "[methods.mppo]\ntol = -1e-6\n", None, ["methods.mppo.tol", "> 0"]),
    "bad terminal cost": (PAPER + '[methods.mppo]\nterminal_cost = "big"\n', None, ["methods.mppo.terminal_cost"]),
    "name not a string": (PAPER + "name = 3\n", None, ["name", "must be a string"]),
    "joint not a table": (PAPER + "[robot.joints]\nrail = 5\n", None, ["robot.joints.rail", "must be a table"]),
    "body without mass": (PAPER + '[robot.bodies.new]\njoint = "rail"\n', None, ["robot.bodies.new.mass", "missing"]),
}


def _write(tmp_path: Path, toml: str, csv: str | bytes | None) -> Path:
    if csv is not None:
        (tmp_path / "p.csv").write_bytes(csv if isinstance(csv, bytes) else csv.encode())
    f = tmp_path / "bad.toml"
    f.write_text(toml)
    return f


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_input_gives_one_line_error(case, tmp_path, capsys):
    toml, csv, fragments = BAD[case]
    f = _write(tmp_path, toml, csv)
    assert main(["validate", str(f)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("poseopt: error: ")
    for fragment in fragments:
        assert fragment in err, (fragment, err)
    if "(built-in)" not in err and case != "unknown base":
        assert "bad.toml" in err or "p.csv" in err or "missing.csv" in err


def test_unreachable_point_names_the_point_and_why(tmp_path, capsys):
    f = _write(tmp_path, PAPER + '[path]\nwaypoints = "p.csv"\n[timing]\nduration = 10.0\n', "x,y\n1.5,0.8\n1.5,3.8\n")
    assert main(["validate", str(f)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "out of reach" in err and "point" in err and "s = " in err and "mm away" in err


def test_path_beyond_rail_names_the_rail_limit(tmp_path, capsys):
    f = _write(tmp_path, PAPER + '[path]\nwaypoints = "p.csv"\n[timing]\nduration = 30.0\n', "x,y\n1.5,0.8\n7.5,0.8\n")
    assert main(["run", str(f), "--method", "ik", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "rail at its upper limit 4" in err
    assert not (tmp_path / "out").exists()  # nothing written when nothing ran


def test_cli_error_has_no_traceback_and_exit_code_2(tmp_path):
    f = _write(tmp_path, PAPER + "[robot.bodies.cart]\nmass = -1.0\n", None)
    proc = subprocess.run([sys.executable, "-m", "poseopt.cli", "validate", str(f)], capture_output=True, text=True)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and proc.stderr.count("\n") == 1
    assert "bad.toml: robot.bodies.cart.mass: must be > 0 kg, got -1" in proc.stderr


def test_unreachable_start_names_the_fixed_joints(tmp_path, capsys):
    """With the rail fixed at 0 m, a path starting 3.5 m out is beyond the arm's 2.5 m reach."""
    f = _write(tmp_path, PAPER + '[path]\nwaypoints = "p.csv"\n[timing]\nduration = 10.0\n', "x,y\n3.5,0.8\n3.8,0.8\n")
    assert main(["validate", str(f)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "start.q" in err and "rail = 0" in err and "out of reach" in err


def test_the_digest_covers_the_settings_as_they_apply_defaults_included():
    """compare reuses a finished result only for the same digest: a result computed with other
    defaults (another version's, e.g. IPOPT at every step before real-time iterations became the
    default) must not pass for this one's; the same scenario read twice has the same digest."""
    sc = poseopt.load_scenario("paper")
    assert poseopt.load_scenario("paper").digest == sc.digest
    other = dataclasses.replace(sc, mppo=dataclasses.replace(sc.mppo, solver="ipopt"))
    assert other.data == sc.data and other.digest != sc.digest
    assert dataclasses.replace(sc, smppo=dataclasses.replace(sc.smppo, rti_dual_tol=1e-3)).digest != sc.digest


def test_smppo_has_its_own_real_time_iteration_defaults_unless_mppo_sets_them(tmp_path):
    """D's Newton steps are applied once the constraints are met (no stationarity check, at most 2
    a step) unless [methods.mppo] sets rti_max_iter or rti_dual_tol (then D takes both from it)
    or [methods.smppo] sets them; C's defaults are the checked ones."""

    def load(text: str):
        (tmp_path / "s.toml").write_text('base = "paper"\n' + text)
        return poseopt.load_scenario(tmp_path / "s.toml")

    sc = load("")
    assert (sc.mppo.rti_max_iter, sc.mppo.rti_dual_tol) == (5, 1e-4)
    assert (sc.smppo.rti_max_iter, sc.smppo.rti_dual_tol) == (2, 0.0) and sc.smppo.solver == "rti"
    sc = load("[methods.mppo]\nrti_dual_tol = 1e-5\n")
    assert (sc.smppo.rti_max_iter, sc.smppo.rti_dual_tol) == (5, 1e-5) == (sc.mppo.rti_max_iter, sc.mppo.rti_dual_tol)
    sc = load("[methods.smppo]\nrti_dual_tol = 1e-4\nrti_max_iter = 6\n")
    assert (sc.smppo.rti_max_iter, sc.smppo.rti_dual_tol) == (6, 1e-4) and sc.mppo.rti_max_iter == 5
    sc = load('[methods.mppo]\nsolver = "ipopt"\n')
    assert sc.smppo.solver == "ipopt"


def test_the_docs_list_every_setting_as_it_is_declared():
    """docs/scenarios.md's settings tables are the declarations' own (each setting declared once:
    the loader checks against them, the docs show them); regenerate a table with
    ``poseopt.config.settings.settings_table`` where this fails."""
    from poseopt.config.loader import REGISTRIES
    from poseopt.config.settings import EnergyIKSettings, IKSettings, MPPOSettings, SMPPOSettings, settings_table
    from poseopt.path.sources import ISO9283Options, ProgramOptions, WaypointOptions
    from poseopt.path.timing import FeedOptions, RampedOptions

    text = (Path(__file__).resolve().parents[1] / "docs" / "scenarios.md").read_text()
    tables = [
        settings_table(ISO9283Options),
        settings_table(WaypointOptions),
        settings_table(ProgramOptions),
        settings_table(RampedOptions),
        settings_table(FeedOptions),
        settings_table(IKSettings),
        settings_table(EnergyIKSettings),
        settings_table(MPPOSettings, registries=REGISTRIES),
        settings_table(SMPPOSettings, MPPOSettings, registries=REGISTRIES),
    ]
    for table in tables:
        assert table in text, table
