"""Tool paths from CAM: G-code and DXF geometry, corner blends, the feed law (issue 21).

The geometry is checked against independent computations: distances to the programmed lines and
circles written out here, the programmed length from the program's own numbers, the spline's arc
length by quadrature, the feed law's limits by finite differences of s(t).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import poseopt
from poseopt.path.blending import blend_corner
from poseopt.path.contour import blend_spans, build_path, exact_position
from poseopt.path.feed import ramp_distance, ramp_time
from poseopt.path.geometry import Arc, Line, Origin

E1, E2 = np.array([1.0, 0.0]), np.array([0.0, 1.0])


def _line_distance(p, a, b):
    ab = b - a
    w = np.clip((p - a) @ ab / (ab @ ab), 0.0, 1.0)
    return np.linalg.norm(p - (a + w[:, None] * ab), axis=1)


def _arc_distance(p, c, r, phi0, sweep):
    """Distance to a circular arc: to the circle where the angle lies in the arc, else to its ends."""
    rel = p - c
    phi = np.arctan2(rel[:, 1], rel[:, 0])
    lo, hi = (phi0, phi0 + sweep) if sweep > 0 else (phi0 + sweep, phi0)
    inside = ((phi - lo) % (2 * np.pi)) <= (hi - lo) + 1e-12
    ends = [c + r * np.array([math.cos(a), math.sin(a)]) for a in (lo, hi)]
    to_ends = np.minimum(*(np.linalg.norm(p - e, axis=1) for e in ends))
    return np.where(inside, np.abs(np.linalg.norm(rel, axis=1) - r), to_ends)


# A program in mm: lines, a tangent IJ arc, an R arc, sharp corners, three feeds.
PROGRAM = """%
(test part)
N10 G21 G17 G90 G94
N20 G0 X0 Y0
N30 G1 X100. F6000
N40 G3 X120. Y20. I0 J20.
N50 G1 Y80. F3000 ; a sharp corner follows
N60 G1 X60. Y100.
N70 G2 X20. Y60. R40.
N80 G1 X0 Y0 F1200
M30
"""
ORIGIN = np.array([1.5, 0.7])
MM = 1e-3


def _programmed():
    """The programmed geometry, in metres, from the program's numbers (not from the reader)."""
    o = ORIGIN
    # G2 from (60,100) to (20,60) R40 clockwise: chord 40 sqrt2, so a quarter circle about (20,100)
    return [
        ("line", o + (0, 0), o + MM * np.array([100, 0])),
        ("arc", o + MM * np.array([100, 20]), 20 * MM, -np.pi / 2, np.pi / 2),
        ("line", o + MM * np.array([120, 20]), o + MM * np.array([120, 80])),
        ("line", o + MM * np.array([120, 80]), o + MM * np.array([60, 100])),
        ("arc", o + MM * np.array([20, 100]), 40 * MM, 0.0, -np.pi / 2),
        ("line", o + MM * np.array([20, 60]), o),
    ]


def _distance_to_program(points):
    d = []
    for piece in _programmed():
        d.append(
            _line_distance(points, piece[1], piece[2]) if piece[0] == "line" else _arc_distance(points, *piece[1:])
        )
    return np.min(d, axis=0)


def _program_length():
    return sum(np.linalg.norm(p[2] - p[1]) if p[0] == "line" else p[2] * abs(p[4]) for p in _programmed())


@pytest.fixture(scope="module")
def program_scenario(tmp_path_factory):
    folder = tmp_path_factory.mktemp("gcode")
    (folder / "part.nc").write_text(PROGRAM)
    (folder / "part.toml").write_text(
        f'base = "paper"\nname = "part"\n[path]\ngcode = "part.nc"\norigin = [{ORIGIN[0]}, {ORIGIN[1]}]\n'
        "blend_tolerance = 0.0005\n[timing]\nmax_acceleration = 1.0\nmax_jerk = 8.0\n"
    )
    return poseopt.load_scenario(folder / "part.toml")


def test_the_path_lies_on_the_programmed_lines_and_arcs_within_the_tolerance(program_scenario):
    path, layout = program_scenario.path, program_scenario.path.layout
    s = np.linspace(0.0, path.length, 40001)
    points = path.position(s)
    distance = _distance_to_program(points)
    assert distance.max() <= 0.0005 * (1 + 1e-6) + 1e-8
    outside = np.ones(len(s), bool)
    for a, b in blend_spans(layout):
        outside &= (s < a) | (s > b)
    assert distance[outside].max() < 1e-7  # off the blends the path is the programmed geometry
    assert path.position(0.0) == pytest.approx(ORIGIN, abs=1e-12)  # the first G0 target is the start
    assert np.abs(points - exact_position(layout, s)).max() < 1e-7  # the spline is the exact geometry


def test_the_length_is_the_programmed_one_minus_the_blends_shortening(program_scenario):
    path, layout = program_scenario.path, program_scenario.path.layout
    assert layout.programmed_length == pytest.approx(_program_length(), abs=1e-12)
    # the arc-length parameterisation: the length of p(s) by quadrature is s
    s = np.linspace(0.0, path.length, 200001)
    chord = np.sum(np.linalg.norm(np.diff(path.position(s), axis=0), axis=1))
    assert chord == pytest.approx(path.length, abs=1e-7)
    shortening = 0.0
    for info, (a, b) in zip(layout.blends, blend_spans(layout)):
        blend_s = np.linspace(a, b, 2001)
        blend_length = np.sum(np.linalg.norm(np.diff(path.position(blend_s), axis=0), axis=1))
        shortening += sum(info.trim) - blend_length
    assert path.length == pytest.approx(_program_length() - shortening, abs=1e-7)
    # the corners: (120, 80), (60, 100) and (20, 60) -> (0, 0) are sharp; the arc at (100, 0) is tangent
    assert [tuple(np.round((b.corner - ORIGIN) / MM, 6)) for b in layout.blends] == [(120, 80), (60, 100), (20, 60)]


def test_blends_are_curvature_continuous_and_within_the_tolerance():
    """Line-line corners of 5-170 degrees and a line into a non-tangent arc: at both ends of each
    blend position, tangent and curvature vector equal the neighbours'; its largest distance from
    the programmed corner equals the tolerance (to 1e-6), and its curvature stays near a circular
    fillet's of the same deviation (the peak is at most 1.1 x a fillet's)."""
    tol = 1e-3
    for turn in (5.0, 45.0, 90.0, 135.0, 170.0):
        th = math.radians(turn)
        a = Line(np.array([-1.0, 0.0]), np.zeros(2), Origin("a"))
        b = Line(np.zeros(2), np.array([math.cos(th), math.sin(th)]), Origin("b"))
        blend, info = blend_corner(a, b, tol, 0.5, 0.5)
        u = np.linspace(0.0, blend.length, 4001)
        p, t, k = blend.evaluate(u)
        assert np.linalg.norm(p[0] - a.point(a.length - info.trim[0])) < 1e-12
        assert np.linalg.norm(p[-1] - b.point(info.trim[1])) < 1e-12
        assert np.linalg.norm(t[0] - a.tangent(0.0)) < 1e-9 and np.linalg.norm(t[-1] - b.tangent(0.0)) < 1e-9
        assert np.linalg.norm(k[0]) < 1e-6 / tol and np.linalg.norm(k[-1]) < 1e-6 / tol  # lines: zero curvature
        dist = np.minimum(_line_distance(p, a.start, a.end), _line_distance(p, b.start, b.end))
        assert dist.max() == pytest.approx(tol, rel=1e-4) and not info.limited
        fillet = (1 - math.cos(th / 2)) / tol  # the curvature of a circular fillet with deviation tol
        assert np.linalg.norm(k, axis=1).max() <= 1.1 * fillet
    # a line into an arc it is not tangent to: the blend meets the arc's curvature 1/r
    arc = Arc(np.array([0.0, 0.05]), E1, E2, 0.05, -np.pi / 2 + 0.6, 1.0, Origin("arc"))
    line = Line(arc.point(0.0) - 0.1 * E1, arc.point(0.0), Origin("line"))
    blend, info = blend_corner(line, arc, tol, 0.05, 0.5 * arc.length)
    _, t, k = blend.evaluate(np.array([blend.length]))
    _, t_arc, k_arc = arc.evaluate(np.array([info.trim[1]]))
    assert np.linalg.norm(t[0] - t_arc[0]) < 1e-9 and np.linalg.norm(k[0] - k_arc[0]) < 1e-6 * np.linalg.norm(k_arc)
    p = blend.evaluate(np.linspace(0, blend.length, 2001))[0]
    dist = np.minimum(_line_distance(p, line.start, line.end), _arc_distance(p, arc.center, 0.05, arc.phi0, 1.0))
    assert dist.max() <= tol * (1 + 1e-4)


def test_a_short_neighbour_limits_the_blend_and_blends_never_overlap():
    pts = [np.array(p, float) for p in [(0, 0), (0.1, 0), (0.1, 0.002), (0.2, 0.002)]]  # a 2 mm step
    segments = [Line(a, b, Origin(f"l{i}")) for i, (a, b) in enumerate(zip(pts[:-1], pts[1:]))]
    path = build_path(segments, 1e-3, source="t", blocks=3, kind="gcode")
    infos = path.layout.blends
    assert len(infos) == 2 and all(i.limited and i.deviation < 1e-3 for i in infos)
    assert infos[0].trim[1] + infos[1].trim[0] <= 0.002 + 1e-15  # the middle segment is used up, not overlapped
    s = np.linspace(0, path.length, 20001)
    assert np.abs(np.linalg.norm(path.tangent(s), axis=1) - 1).max() < 1e-4


def test_arcs_are_exact_in_every_format_and_inches_convert(tmp_path):
    """The same quarter circle by I/J, by R, with absolute centres (G90.1) and in inches: radius 25.4 mm."""
    from poseopt.path.gcode import planar_moves, read_gcode

    variants = {
        "ij": "G21 G0 X25.4 Y0\nG3 X0 Y25.4 I-25.4 J0 F100\n",
        "r": "G21 G0 X25.4 Y0\nG3 X0 Y25.4 R25.4 F100\n",
        "abs": "G21 G90.1 G0 X25.4 Y0\nG3 X0 Y25.4 I0 J0 F100\n",
        "inch": "G20 G0 X1 Y0\nG3 X0 Y1 I-1 J0 F4\n",
        "incremental": "G21 G0 X25.4 Y0\nG91 G3 X-25.4 Y25.4 I-25.4 J0 F100\n",
    }
    for name, text in variants.items():
        f = tmp_path / f"{name}.nc"
        f.write_text(text)
        segments, _ = planar_moves(read_gcode(f), np.zeros(2), str(f))
        (arc,) = segments
        u = np.linspace(0, arc.length, 101)
        p = arc.evaluate(u)[0]
        assert arc.length == pytest.approx(0.0254 * np.pi / 2, rel=1e-12), name
        assert np.abs(np.linalg.norm(p, axis=1) - 0.0254).max() < 1e-12, name
        assert p[-1] == pytest.approx([0.0, 0.0254], abs=1e-12), name
        assert arc.origin.feed == pytest.approx((4 * 0.0254 if name == "inch" else 0.1) / 60), name
    f = tmp_path / "full.nc"
    f.write_text("G0 X10 Y0\nG2 X10 Y0 I-10 J0 F600\n")  # a full circle, clockwise
    (arc,), _ = planar_moves(read_gcode(f), np.zeros(2), str(f))
    assert arc.sweep == pytest.approx(-2 * np.pi) and arc.length == pytest.approx(2 * np.pi * 0.01)


def test_the_feed_law_holds_every_limit_and_the_programs_feeds(program_scenario):
    """sd <= each block's F, |sdd| <= a_max, |jerk| <= j_max, v^2 kappa <= a_max; rest to rest."""
    timing, path = program_scenario.timing, program_scenario.path
    t = np.linspace(0.0, timing.duration, 200001)
    s, sd, sdd = timing.evaluate(t)
    feeds = path.layout.feeds(0.4)[path.layout.segment_at(s)]
    assert np.all(sd <= feeds * (1 + 1e-12))
    assert np.abs(sdd).max() <= 1.0 * (1 + 1e-9)
    jerk = np.diff(sdd) / np.diff(t)
    assert np.abs(jerk).max() <= 8.0 * (1 + 1e-6)
    kappa = np.linalg.norm(path.curvature_vector(s), axis=1)
    assert np.max(sd**2 * kappa) <= 1.0 * (1 + 1e-9)
    assert s[0] == 0 and sd[0] == 0 and s[-1] == pytest.approx(path.length, abs=1e-9) and abs(sd[-1]) < 1e-9
    assert np.all(np.diff(s) >= -1e-15)
    ds = np.gradient(s, t)  # s, sd, sdd consistent (the law is one C^2 function)
    assert np.abs(ds - sd)[1:-1].max() < 1e-6
    # at least as long as the path at the programmed feeds, and slowed at the corners
    assert timing.duration > np.sum([g.length / f for g, f in zip(path.layout.segments, path.layout.feeds(0.4))])


def test_the_feed_law_on_one_line_is_the_closed_form(tmp_path):
    """One 0.3 m line at F = 0.1 m/s: S-curve up, cruise, S-curve down: T = 2 T_r + (L - 2 D) / F."""
    f = tmp_path / "line.nc"
    f.write_text("G0 X0 Y0\nG1 X300 F6000\n")
    (tmp_path / "s.toml").write_text(
        'base = "paper"\n[path]\ngcode = "line.nc"\norigin = [1.5, 0.8]\n[timing]\nmax_acceleration = 0.5\n'
        "max_jerk = 2.0\n"
    )
    timing = poseopt.load_scenario(tmp_path / "s.toml").timing
    a, j, v, length = 0.5, 2.0, 0.1, 0.3
    t_ramp = v / a + a / j if v >= a * a / j else 2 * math.sqrt(v / j)
    assert ramp_time(v, a, j) == pytest.approx(t_ramp)
    expected = 2 * t_ramp + (length - 2 * ramp_distance(0.0, v, a, j)) / v
    assert timing.duration == pytest.approx(expected, rel=1e-12)
    assert timing.evaluate(timing.duration / 2)[1] == pytest.approx(v)


@pytest.mark.parametrize("override", [0.5, 1.5])
def test_the_feed_override_scales_every_cutting_feed_and_keeps_the_closed_form(tmp_path, override):
    """The line of the closed-form test at an override k: F -> k F in the closed form; a G0 move
    keeps rapid_feed; D's bound is the overridden program."""
    from poseopt.methods.registry import program_feed

    (tmp_path / "line.nc").write_text("G0 X0 Y0\nG0 X10\nG1 X300 F6000\n")
    (tmp_path / "s.toml").write_text(
        'base = "paper"\n[path]\ngcode = "line.nc"\norigin = [1.5, 0.8]\n[timing]\nmax_acceleration = 0.5\n'
        f"max_jerk = 2.0\nrapid_feed = 0.05\nfeed_override = {override}\n"
    )
    scenario = poseopt.load_scenario(tmp_path / "s.toml")
    layout = scenario.path.layout
    assert list(layout.feeds(0.05, override)) == [0.05, pytest.approx(0.1 * override, rel=1e-15)]
    bound = program_feed(scenario)
    assert bound.at(np.array([0.005, 0.2])) == pytest.approx([0.05, 0.1 * override], rel=1e-15)
    # the law's cruise on the cutting line is k F, reached exactly
    timing = scenario.timing
    t = np.linspace(0.0, timing.duration, 40001)
    s, sd, _ = timing.evaluate(t)
    assert sd.max() == pytest.approx(0.1 * override, rel=1e-9) and np.all(sd[s < 0.01 - 1e-9] <= 0.05 + 1e-12)
    # D done by the cycle time: bound by the program's F, at 100 % below it (the override is what D decides)
    (tmp_path / "d.toml").write_text('base = "s.toml"\n[methods.smppo]\nfinish = "duration"\n')
    bound = program_feed(poseopt.load_scenario(tmp_path / "d.toml"))
    assert bound.at(np.array([0.2]))[0] == pytest.approx(0.1 * max(override, 1.0), rel=1e-15)


def test_the_reference_is_blended_by_the_rule_and_unblended_at_zero(paper, tmp_path):
    """The built-in path: its six corners blended within 2 mm, the deviation 2 mm each; with
    blend_tolerance = 0 it is the spline through the waypoints again (the sharp reference)."""
    layout = paper.path.layout
    assert layout.tolerance == 0.002 and len(layout.blends) == 6
    assert all(b.deviation == pytest.approx(0.002, rel=1e-5) for b in layout.blends)
    kappa = np.linalg.norm(paper.path.curvature_vector(np.linspace(0, paper.path.length, 100001)), axis=1)
    assert 1 / kappa.max() > 2e-3  # the sharpest blend (157.5 deg at C0) has a radius above 2 mm
    (tmp_path / "sharp.toml").write_text('base = "paper"\n[path]\nreference = "iso9283"\nblend_tolerance = 0.0\n')
    sharp = poseopt.load_scenario(tmp_path / "sharp.toml").path
    waypoints = poseopt.path.iso9283_waypoints()
    assert np.array_equal(sharp.waypoints, waypoints)  # (its spline overshoots the corners: 2.6 mm longer)
    assert sharp.length == pytest.approx(8.1946, abs=5e-3) and paper.path.length < 8.1946
    kappa = np.linalg.norm(sharp.curvature_vector(np.linspace(0, sharp.length, 400001)), axis=1)
    assert 1 / kappa.max() < 5e-4  # the spline's own corners: radii well below a millimetre


def test_d_keeps_below_the_programs_feed_and_c_follows_the_feed_law(tmp_path):
    """A line at F9000 (0.15 m/s) into one at F6000 (0.10 m/s) and a corner: D's feed never above
    the block's F (to the solver's tolerance), C on the feed law's s(t) (its duration), both on the path."""
    (tmp_path / "p.nc").write_text("G21 G90 G0 X0 Y0\nG1 X150 F9000\nG1 X250 F6000\nG1 X300 Y40\n")
    (tmp_path / "s.toml").write_text(
        'base = "paper"\n[path]\ngcode = "p.nc"\norigin = [1.5, 0.8]\n'
        "[methods.mppo]\nhorizon = 16\nh = 0.05\ndegree = 3\n"
    )
    scenario = poseopt.load_scenario(tmp_path / "s.toml")
    from poseopt.methods.registry import program_feed

    d = poseopt.run(scenario, "smppo")
    feed = program_feed(scenario)
    traj = d.trajectory
    assert np.max(traj.sd - feed.at(traj.s)) < 1e-6 and traj.sd.max() > 0.149  # the first block at its F
    assert d.summary()["program_feed_exceeded_m_s"] < 1e-6 and d.evaluation.max_error_dense_m < 2e-4
    c = poseopt.run(scenario, "mppo")
    assert c.trajectory.duration == pytest.approx(scenario.timing.duration, abs=0.05 + 1e-9)
    assert np.allclose(c.trajectory.s, scenario.timing.s(c.trajectory.t), atol=1e-12)
    assert c.evaluation.max_error_dense_m < 1e-4 and not c.evaluation.limit_violations
    for method in ("ik", "energy-ik"):  # A and B on the feed law: on the path, at rest at both ends
        r = poseopt.run(scenario, method)
        assert r.evaluation.error.max() < 1e-6 and r.trajectory.duration == pytest.approx(scenario.timing.duration)
        # at rest at both ends, to within what one sample from them moves (the law starts with jerk,
        # sd = j t^2 / 2; B's nullspace motion stops over the last feed change, 0.2 s)
        assert np.abs(r.trajectory.qd[[0, -1]]).max() < 1e-3 * np.abs(r.trajectory.qd).max()


def test_each_zone_of_the_feed_law_is_ruckigs_time_optimal_motion(program_scenario):
    """Independent check: Ruckig's time-optimal jerk-limited 1-D motion over each zone, from the
    feed where it starts to the feed where it ends (zero acceleration at both, the zone's feed
    limit, the same a and j), takes exactly as long as the feed law's zone."""
    from ruckig import InputParameter, Result, Ruckig, Trajectory

    timing = program_scenario.timing
    lengths = np.diff(np.append(timing.zone_starts, timing.length))
    assert timing.zone_durations.sum() == pytest.approx(timing.duration, rel=1e-12)
    for j, length in enumerate(lengths):
        inp = InputParameter(1)
        inp.current_position, inp.current_velocity, inp.current_acceleration = [0.0], [timing.junction_feeds[j]], [0.0]
        inp.target_position, inp.target_velocity, inp.target_acceleration = (
            [length],
            [timing.junction_feeds[j + 1]],
            [0.0],
        )
        inp.max_velocity, inp.max_acceleration, inp.max_jerk = [timing.zone_limits[j]], [1.0], [8.0]
        trajectory = Trajectory(1)
        assert Ruckig(1).calculate(inp, trajectory) in (Result.Working, Result.Finished)
        assert trajectory.duration == pytest.approx(timing.zone_durations[j], rel=1e-7, abs=1e-9), j


def test_d_starts_from_the_programs_feed_law(program_scenario):
    """D's cold guess follows the feed law: from where s is, the law's s(t) and feed."""
    from poseopt.feasibility import start_pose
    from poseopt.ik.common import IKTerms
    from poseopt.mpc.scaled_timing import ScaledTiming
    from poseopt.ocp.transcription import build_horizon_nlp

    sc = program_scenario
    settings = dataclasses.replace(sc.smppo, horizon=8, h=0.05, degree=3)
    nlp = build_horizon_nlp(sc.robot, sc.drives, settings, sc.path)
    law = sc.timing
    task = ScaledTiming(nlp, sc.path, settings, start_law=law)
    t_mid = 0.4 * law.duration
    s_now = float(law.s(t_mid))
    x = np.concatenate([start_pose(sc, sc.robot), np.zeros(nlp.n), [s_now, float(law.evaluate(t_mid)[1])]])
    guess = nlp.unpack(task.cold_guess(IKTerms(sc.robot, 0.02), x, 3.0))[0]
    times = nlp.collocation_times(3.0) - 3.0 + t_mid
    s_law, sd_law, _ = law.evaluate(times)
    assert np.allclose(guess[:, :, 2 * nlp.n], s_law, atol=1e-9) and np.allclose(
        guess[:, :, 2 * nlp.n + 1], sd_law, atol=1e-9
    )


def test_the_feed_law_stays_inside_ds_bounds_when_d_is_done_by_its_duration(tmp_path):
    """finish = "duration" at the feed law's own duration under the program's F (override 100 %):
    at every step, along the law (the plan and the state on it), the law's s at the intervals'
    ends is at or above D's lower bound (it must keep up with the law) and the law's feed at every
    collocation point at or below D's upper bound -- the law, C's motion, is a feasible timing of
    D's problem also where F rises and falls (the program's look-ahead bound alone is below the
    law's feed up to two intervals after a rise)."""
    from poseopt.feasibility import start_pose
    from poseopt.ik.common import IKTerms
    from poseopt.methods.registry import program_feed
    from poseopt.mpc.scaled_timing import ScaledTiming
    from poseopt.ocp.transcription import build_horizon_nlp

    (tmp_path / "p.nc").write_text("G21 G90 G0 X0 Y0\nG1 X60 F3000\nG1 X150 F6000\nG1 X200 F1800\n")
    (tmp_path / "s.toml").write_text(
        'base = "paper"\n[path]\ngcode = "p.nc"\norigin = [1.5, 0.8]\n[methods.smppo]\nfinish = "duration"\n'
    )
    sc = poseopt.load_scenario(tmp_path / "s.toml")
    settings = dataclasses.replace(sc.smppo, horizon=8, h=0.05, degree=3)
    nlp = build_horizon_nlp(sc.robot, sc.drives, settings, sc.path)
    law, feed = sc.timing, program_feed(sc)
    task = ScaledTiming(nlp, sc.path, settings, program_feed=feed, start_law=law, deadline=law.duration)
    terms, q0, i_s = IKTerms(sc.robot, 0.02), start_pose(sc, sc.robot), 2 * nlp.n
    u_prev = np.append(-np.asarray(sc.robot.gravity(q0)).ravel(), 0.0)
    lowest_margin = np.inf
    for t0 in np.arange(0.0, law.duration - nlp.N * settings.h, settings.h):
        s0, sd0, _ = law.evaluate(t0)
        x = np.concatenate([q0, np.zeros(nlp.n), [float(s0), float(sd0)]])
        plan = task.cold_guess(terms, x, t0)  # (along the law from where s is)
        _, lbx, ubx = task.step(x, t0, u_prev, plan)
        (lo, _), (hi, _) = nlp.unpack(lbx), nlp.unpack(ubx)
        times = nlp.collocation_times(t0)
        s_law, sd_law, _ = law.evaluate(times)
        assert np.all(s_law[:, -1] >= lo[:, -1, i_s] - 1e-12), t0
        assert np.all(sd_law <= hi[:, :, i_s + 1] + 1e-9), t0
        lowest_margin = min(lowest_margin, float(np.min(hi[:, :, i_s + 1] - sd_law)))
    assert lowest_margin < 1e-9  # (the law is at the bound somewhere: the test sees the binding case)
    assert np.all(
        feed.at(law.s(np.linspace(0, law.duration, 2001)))
        >= law.evaluate(np.linspace(0, law.duration, 2001))[1] - 1e-12
    )


def test_d_done_by_the_feed_laws_duration_spends_no_more_than_c_and_keeps_to_f(tmp_path):
    """The program of the test above (F 50, 100, 30 mm/s) with D done by the feed law's own
    duration at 100 %: its only timing freedom is what its path acceleration (torque-bound) has
    beyond the law's jerk limit. D is done in time, at rest, never above the program's F, every
    step solved, and spends no more than C on the law (the law's motion is a feasible point of
    D's problem)."""
    (tmp_path / "p.nc").write_text("G21 G90 G0 X0 Y0\nG1 X60 F3000\nG1 X150 F6000\nG1 X200 F1800\n")
    (tmp_path / "s.toml").write_text(
        'base = "paper"\n[path]\ngcode = "p.nc"\norigin = [1.5, 0.8]\n[methods.mppo]\nhorizon = 16\nh = 0.05\n'
        'degree = 3\n[methods.smppo]\nfinish = "duration"\n'
    )
    sc = poseopt.load_scenario(tmp_path / "s.toml")
    c, d = poseopt.run(sc, "mppo"), poseopt.run(sc, "smppo")
    spent = {r.method: r.evaluation.energy_J - r.evaluation.energy_potential_change_J for r in (c, d)}
    summary = d.summary()
    assert summary["status"] == "ok" and summary["at_rest"]
    assert summary["path_end_s"] <= sc.timing.duration + sc.smppo.h + 1e-9  # (at the first boundary after it)
    assert summary["program_feed_exceeded_m_s"] < 1e-6
    assert spent["smppo"] <= spent["mppo"]
