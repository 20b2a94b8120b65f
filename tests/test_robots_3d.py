"""The 3-D scenarios end to end: the built-in ``kr210`` (a KUKA KR210 L150 on a track, from the
rtb-data URDF) and an arm from a URDF file (example-robot-data's UR10), loaded, checked and run by
the IK methods; the written result against Pinocchio on the written ``robot.urdf``.

Facts asserted: the TCP on p(s) and the tool axis along a(s) at every sample; the energy balance
int tau'qd dt = dV (at rest at both ends); the ``tau`` columns are the URDF's inverse dynamics and
the ``tcp``/``axis`` columns its forward kinematics; method B uses the rotation about the tool axis
and spends less than A; the effort limits in kr210.toml follow from their rule.
"""

from __future__ import annotations

import csv
import json
import subprocess
import sys
import tomllib
from importlib import metadata
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from conftest import KR210_ARC, kr210_arc, short_kr210

import poseopt
import poseopt.feasibility as feasibility
from poseopt.report.files import write_result

pin = pytest.importorskip("pinocchio")

SHORT = short_kr210(dt=0.004)


@pytest.fixture(scope="module")
def short(tmp_path_factory):
    folder = tmp_path_factory.mktemp("kr210")
    (folder / "short.toml").write_text(SHORT)
    return poseopt.load_scenario(folder / "short.toml")


@pytest.fixture(scope="module")
def ik_results(short, tmp_path_factory):
    out = {}
    for method in ("ik", "energy-ik"):
        result = poseopt.run(short, method)
        folder = write_result(result, tmp_path_factory.mktemp(method))
        out[method] = (result, folder)
    return out


def test_the_kr210_scenarios_are_the_cell_with_five_task_constraints():
    plain, staged = poseopt.load_scenario("kr210"), poseopt.load_scenario("kr210-stage")
    arm = ["track"] + [f"joint_a{i}" for i in range(1, 7)]
    assert plain.robot.names == arm and plain.reduced_robot.names == arm
    assert staged.robot.names == arm + ["stage_x", "stage_y", "stage_z"] and staged.reduced_robot.names == arm
    assert plain.robot.servo_rows == 5 and plain.robot.reference_dim == 9  # TCP (3) + the tool axis (2)
    # the test plane: the ISO path in the workpiece frame's x-y plane, the tool axis its -z (world +y)
    path = plain.path
    local = path.frame.local(path.position(np.linspace(0.0, path.length, 50)))
    planar = poseopt.load_scenario("paper").path  # the same path about the plane's origin (P1)
    assert np.abs(local[:, 2]).max() < 1e-12
    assert np.abs(local[:, :2]).max() == pytest.approx(np.abs(planar.waypoints - [1.8, 1.0]).max(), abs=1e-3)
    assert np.allclose(path.axis([0.0, 3.0]), [0.0, 1.0, 0.0], atol=1e-12)
    assert path.length == pytest.approx(poseopt.load_scenario("paper").path.length, rel=0.02)


def test_the_ik_methods_keep_the_tcp_on_the_path_and_the_tool_axis_along_it(ik_results):
    for method, (result, _) in ik_results.items():
        ev = result.evaluation
        assert result.summary()["status"] == "ok", method
        assert ev.max_error_m < 1e-8 and ev.max_error_dense_m < 1e-6, method  # (dense: between 4 ms samples)
        assert np.abs(ev.axis_error).max() < 1e-7, method  # [rad] at every sample
        assert np.allclose(ev.axis_ref, [0.0, 1.0, 0.0], atol=1e-12)


def test_energy_ik_turns_the_tool_about_its_axis_and_spends_less(ik_results):
    """The rotation about the tool axis is free: B moves it (the TCP frame's x axis turns about the
    tool axis relative to A's at the same instant) and saves energy with it and the track."""
    (a, _), (b, folder_b) = ik_results["ik"], ik_results["energy-ik"]
    spent = {k: r.evaluation.energy_J - r.evaluation.energy_potential_change_J for k, (r, _) in ik_results.items()}
    assert spent["energy-ik"] < 0.97 * spent["ik"]
    model = pin.buildModelFromXML((folder_b / "robot.urdf").read_text())
    frame = model.getFrameId("tcp")

    def x_axes(result):
        out = []
        for q in result.trajectory.q[::50]:
            data = model.createData()
            pin.framesForwardKinematics(model, data, _to_pin(model, result.robot.names, q))
            out.append(data.oMf[frame].rotation[:, 0])
        return np.array(out)

    xa, xb = x_axes(a), x_axes(b)
    axis = b.evaluation.axis[::50]
    turn = np.arctan2(np.einsum("ij,ij->i", np.cross(xa, xb), axis), np.einsum("ij,ij->i", xa, xb))
    assert np.abs(turn).max() > 0.2  # [rad] B turns the tool about its axis ...
    assert np.abs(np.einsum("ij,ij->i", xb, axis)).max() < 1e-7  # ... which stays the TCP frame's z


def test_the_full_orientation_holds_the_rotation_about_the_tool_axis_and_costs_energy(short, ik_results, tmp_path):
    """``[task] orientation = "full"``: six rows, the TCP frame's x axis held at +-b1(s) (no turn
    about the tool axis), and B, without that freedom, spends more than with it."""
    (tmp_path / "full.toml").write_text(SHORT + '[task]\norientation = "full"\n')
    full = poseopt.load_scenario(tmp_path / "full.toml")
    assert full.robot.servo_rows == 6 and short.robot.servo_rows == 5
    fixed = poseopt.run(full, "energy-ik")
    assert fixed.evaluation.max_error_m < 1e-8 and np.abs(fixed.evaluation.axis_error).max() < 1e-7
    c = np.asarray(
        full.robot.servo_jacobian.map(len(fixed.trajectory.q))(
            fixed.trajectory.q.T, full.path.reference(fixed.trajectory.s).T
        )[0]
    )
    assert np.abs(c).max() < 1e-8  # all six rows, the sixth b2' x(q) among them, at every sample
    free = ik_results["energy-ik"][0].evaluation
    spent_free = free.energy_J - free.energy_potential_change_J
    spent_fixed = fixed.evaluation.energy_J - fixed.evaluation.energy_potential_change_J
    assert spent_fixed > 1.01 * spent_free  # the rotation about the tool axis saves energy


def test_an_nc_program_in_the_workpiece_frame_keeps_its_geometry_and_its_feed_law(tmp_path):
    """examples/kr210_bracket.toml: the bracket's G-code on a table in front of the KR210. Its
    path is the planar program's moved rigidly into the frame (every point to 1e-12 m, the same
    arc length), the tool axis the frame's -z; the feed law, which depends only on the arc length
    and the curvature, is the planar program's to rounding (the curvature of the moved spline at
    its 0.9 mm blends differs in the last digits: the duration by ~1e-10 of itself)."""
    examples = Path(__file__).resolve().parents[1] / "examples"
    spatial = poseopt.load_scenario(examples / "kr210_bracket.toml")
    (tmp_path / "planar.toml").write_text(
        f'base = "paper"\n[path]\ngcode = "{(examples / "bracket.nc").as_posix()}"\norigin = [0.0, 0.0]\n'
        'blend_tolerance = 0.0005\n[timing]\nlaw = "feed"\nmax_acceleration = 1.0\nmax_jerk = 10.0\n'
        "rapid_feed = 0.25\n"
    )
    planar = poseopt.load_scenario(tmp_path / "planar.toml")
    s = np.linspace(0.0, planar.path.length, 20001)
    frame = spatial.path.frame
    on_table = frame.points(np.column_stack([planar.path.position(s), np.zeros(len(s))]))
    assert spatial.path.length == pytest.approx(planar.path.length, rel=1e-14)
    assert np.abs(spatial.path.position(s) - on_table).max() < 1e-12
    assert np.allclose(spatial.path.axis(s), [0.0, 0.0, -1.0], atol=1e-12)  # (the table's frame: z up)
    assert spatial.timing.duration == pytest.approx(planar.timing.duration, rel=1e-9)
    t = np.linspace(0.0, planar.timing.duration, 2001)
    assert np.abs(spatial.timing.s(t) - planar.timing.s(t)).max() < 1e-9


def _to_pin(model, names, q):
    qp = pin.neutral(model)
    for name, v in zip(names, q):
        qp[model.idx_qs[model.getJointId(name)]] = v
    return qp


def _columns(folder: Path) -> dict[str, np.ndarray]:
    with open(folder / "trajectory.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    data = np.array(rows[1:], float)
    return {name: data[:, i] for i, name in enumerate(rows[0])}


def test_the_written_result_is_the_written_urdf_s_dynamics_and_kinematics(ik_results):
    """trajectory.csv's columns (spec robots-3d) against Pinocchio on robot.urdf, gravity 9.81 along
    -z: tau = RNEA(q, qd, qdd), tcp = the tcp frame's origin, axis = its z axis."""
    result, folder = ik_results["energy-ik"]
    cols = _columns(folder)
    names = result.robot.names
    expected = (
        ["t", "s"]
        + [f"{p}_{j}" for p in ("q", "qd", "qdd", "tau") for j in names]
        + [f"{p}_{a}" for p in ("p_ref", "tcp") for a in "xyz"]
        + [f"{p}_{a}" for p in ("axis_ref", "axis") for a in "xyz"]
        + ["P_w", "P_loss", "P_mech"]
    )
    assert list(cols) == expected
    model = pin.buildModelFromXML((folder / "robot.urdf").read_text())
    model.gravity.linear = np.array([0.0, 0.0, -9.81])
    data, frame = model.createData(), model.getFrameId("tcp")
    order = [model.idx_vs[model.getJointId(n)] for n in names]
    for i in np.linspace(0, len(cols["t"]) - 1, 15).round().astype(int):
        q, qd, qdd = (np.array([cols[f"{p}_{j}"][i] for j in names]) for p in ("q", "qd", "qdd"))
        v, a = np.zeros(model.nv), np.zeros(model.nv)
        v[order], a[order] = qd, qdd
        tau = pin.rnea(model, data, _to_pin(model, names, q), v, a)[order]
        written = np.array([cols[f"tau_{j}"][i] for j in names])
        assert np.allclose(written, tau, rtol=1e-9, atol=1e-6 * np.abs(tau).max())
        pin.framesForwardKinematics(model, data, _to_pin(model, names, q))
        pose = data.oMf[frame]
        assert np.allclose([cols[f"tcp_{a}"][i] for a in "xyz"], pose.translation, atol=1e-12)
        assert np.allclose([cols[f"axis_{a}"][i] for a in "xyz"], pose.rotation[:, 2], atol=1e-12)
    limits = {j.name: j for j in result.robot.joints}
    for name in names:  # the limits poseopt enforced are the URDF's
        jid = model.getJointId(name)
        k = model.idx_vs[jid]
        assert model.effortLimit[k] == pytest.approx(limits[name].max_effort)
        assert model.velocityLimit[k] == pytest.approx(limits[name].max_speed)


def test_energy_balance_of_a_motion_from_rest_to_rest(ik_results):
    """int tau'qd dt = dT + dV, and dT = 0 from rest to rest: the mechanical energy is the potential
    energy gained (the drives' kb = 1, no gears)."""
    for method, (result, _) in ik_results.items():
        ev = result.evaluation
        assert ev.energy_mech_J == pytest.approx(ev.energy_potential_change_J, rel=1e-5, abs=1e-3), method


@pytest.mark.parametrize("name", ["kr210", "kr210-stage"])
def test_the_kr210_effort_limits_follow_from_their_rule(name):
    """kr210.toml's and kr210-stage.toml's [robot.efforts]: 1.5 x each joint's largest static
    torque over A's poses of that cell (a1 and a6, unloaded by gravity: 1.5 x A's motion's largest
    torque), to the 4 digits written there."""
    from poseopt.model.cells import effort_rule

    scenario = poseopt.load_scenario(name)
    result = poseopt.run(scenario, "ik")
    rule = effort_rule(result.robot, result.trajectory.q, result.trajectory.tau)
    written = {j.name: j.max_effort for j in scenario.robot.joints if j.name in rule}
    assert written.keys() == rule.keys()
    for name, value in rule.items():
        assert written[name] == pytest.approx(value, rel=2e-3), name


def test_the_reachability_check_finds_poses_with_the_stage_at_its_travel(tmp_path):
    """On the arc with the stage (kr210-stage) the projected Gauss-Newton steps (the least-norm
    step, clipped at the joints' bounds: its cheapest motion is the stage's, which runs into its
    travel) stall at a point, and the check reaches it by Gauss-Newton steps that hold the joints
    they would push past a bound there and solve again for the others -- to 1e-9 m within every
    joint's range, without SciPy's least squares (on the whole kr210-stage path that was needed
    at 818 points: 334 s of CPU for the check, now 12 s)."""
    kr210_arc(tmp_path)
    (tmp_path / "stage.toml").write_text(KR210_ARC.format(extra="").replace('base = "kr210"', 'base = "kr210-stage"'))
    scenario = poseopt.load_scenario(tmp_path / "stage.toml")
    robot, poses, solve = scenario.robot, [], feasibility._gauss_newton_at_bounds

    def recorded(*args, **kwargs):
        q, r = solve(*args, **kwargs)
        poses.append((q, r))
        return q, r

    def refused(*args, **kwargs):
        raise AssertionError("SciPy's least squares was needed")

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(feasibility, "least_squares", refused)
        patch.setattr(feasibility, "_gauss_newton_at_bounds", recorded)
        feasibility.check_reachable(scenario, robot)
    assert poses, "the clipped steps did not stall on this path"
    for q, r in poses:
        assert r < feasibility.TOL and np.all(q >= robot.lower) and np.all(q <= robot.upper)


@pytest.fixture(scope="module")
def arc_c(tmp_path_factory):
    """C on the arc, and the KKT systems of its Newton steps (hess, jac, sigma, diag_g, rhs as the
    real-time iterations pass them; every fifth)."""
    from poseopt.solvers.kkt import BarrierKKT

    scenario = kr210_arc(tmp_path_factory.mktemp("arc_c"))
    systems, step = [], BarrierKKT.step

    def recorded(self, hess, jac, sigma, diag_g, rhs):
        systems.append((self, tuple(np.array(a, copy=True) for a in (hess, jac, sigma, diag_g, rhs))))
        return step(self, hess, jac, sigma, diag_g, rhs)

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(BarrierKKT, "step", recorded)
        result = poseopt.run(scenario, "mppo")
    return scenario, result, systems[::5]


def test_c_holds_the_tcp_and_the_tool_axis_at_its_collocation_points(arc_c):
    """C on the KR210: the 5-row servo constraint met at every row (the collocation points), every
    limit held, at rest at the end, and its steps mostly real-time iterations (their Newton steps
    need the inertia correction on this robot: without it every warm step fell back on IPOPT).
    (D on the KR210: tests/test_robots_3d_smppo.py; its 3-D servo reference r(s) is tested
    against the numeric one in test_tool_path.py.)"""
    scenario, result, _ = arc_c
    summary, ev = result.summary(), result.evaluation
    assert summary["status"] == "ok" and summary["at_rest"]
    assert ev.max_error_m < 1e-7 and np.abs(ev.axis_error).max() < 1e-7  # [m], [rad] at the rows
    assert ev.limit_violations == {}
    c = result.robot.servo_jacobian.map(len(result.trajectory.q))(
        result.trajectory.q.T, scenario.path.reference(result.trajectory.s).T
    )[0]
    assert np.abs(np.asarray(c)).max() < 1e-7  # the five rows themselves
    assert summary["solver_status"].get("RTI_Step", 0) > 0.5 * summary["steps"]


def test_the_inertia_corrected_factors_count_the_kkt_matrixs_inertia_right(arc_c):
    """On the KR210 without the loss floor the reduced Hessian of a warm step had one negative
    eigenvalue of ~-2e-6 (a6 spinning up at the horizon's end), which the smallest shift tried,
    INERTIA_MIN, removes; these are the arc's systems with the floor. There
    the factorisation (the equalities' diagonal INERTIA_DUAL_REG) must succeed and count the
    matrix's inertia as a dense eigen-decomposition does, n positive and m negative (at the 1e-8
    of the plain steps QDLDL met exact zero pivots there, and the shifts grew to 1e-3 ... 4e-2); and
    the refined step is the Newton step of the shifted matrix without any regularisation."""
    from poseopt.solvers.kkt import INERTIA_DUAL_REG, INERTIA_MIN, PRIMAL_REG

    _, _, systems = arc_c
    assert len(systems) >= 3
    for kkt, (hess, jac, sigma, diag_g, rhs) in systems[:4]:
        m = len(diag_g)
        shifted = kkt.matrix(hess, jac, sigma + INERTIA_MIN, diag_g + INERTIA_DUAL_REG * kkt.equality)
        assert kkt.factor.factorise(shifted.data)  # (the nested-dissection order the steps use)
        negative = kkt.factor.negative_pivots
        full = shifted.toarray() + shifted.toarray().T - np.diag(shifted.diagonal())
        assert negative == int(np.count_nonzero(np.linalg.eigvalsh(full) < 0.0)) == m
        kkt.inertia = True
        solved = kkt.step(hess, jac, sigma, diag_g, rhs)
        exact = kkt.matrix(hess, jac, sigma - PRIMAL_REG + kkt.last_delta, np.where(kkt.equality, 0.0, diag_g))
        product = exact @ solved + exact.T @ solved - exact.diagonal() * solved
        assert np.abs(product - rhs).max() <= 1e-9 * np.abs(rhs).max()


def _ur10_urdf() -> Path:
    dist = metadata.distribution("example-robot-data")
    return Path(dist.locate_file("cmeel.prefix/share/example-robot-data/robots/ur_description/urdf/ur10_robot.urdf"))


UR10 = """
name = "ur10-track"
[robot]
urdf = "{urdf}"
flange = "tool0"
mount = [0.0, 0.0, 0.5]
[robot.track]
range = [-0.5, 2.0]
max_speed = 1.0
max_effort = 5000.0
mass = 200.0
[robot.tool]
mass = 3.0
com = [0.0, 0.0, 0.05]
tcp = [0.0, 0.0, 0.15]
[drives]
ka = 1e-4
[path]
reference = "iso9283"
center = [0.0, 0.0]
cube_edge = 0.25
frame = {{ origin = [0.6, 0.7, 0.3], rpy = [0.0, 0.0, 0.0] }}
[timing]
duration = 10.0
[methods.ik]
dt = 0.005
"""


def test_an_arm_from_its_urdf_on_a_track_runs_too(tmp_path):
    """Not one robot's code: example-robot-data's UR10 (efforts from its URDF) on a track, the
    ISO path in a horizontal plane machined from above (the tool axis world -z)."""
    (tmp_path / "ur10.toml").write_text(UR10.format(urdf=_ur10_urdf()))
    scenario = poseopt.load_scenario(tmp_path / "ur10.toml")
    assert scenario.robot.n == 7 and scenario.robot.joints[1].max_effort == pytest.approx(330.0)
    result = poseopt.run(scenario, "ik")
    assert result.evaluation.max_error_m < 1e-8 and np.abs(result.evaluation.axis_error).max() < 1e-7
    assert np.allclose(result.evaluation.axis_ref, [0.0, 0.0, -1.0], atol=1e-12)
    folder = write_result(result, tmp_path / "out")
    back = tomllib.loads((folder / "scenario.toml").read_text())
    assert back["robot"]["urdf"] == "ur10_robot.urdf" and (folder / "ur10_robot.urdf").is_file()
    again = poseopt.load_scenario(folder / "scenario.toml")  # the written scenario loads back
    assert again.robot.names == scenario.robot.names
    # ... and finds the URDF's meshes (package://example-robot-data/...), which stay where they are
    assert Path(back["robot"]["meshes"]) == _ur10_urdf().resolve().parent
    shapes = [(s.link, len(s.faces)) for s in scenario.cell.meshes.shapes]
    assert len(shapes) >= 7 and scenario.cell.meshes.missing == ()
    assert [(s.link, len(s.faces)) for s in again.cell.meshes.shapes] == shapes and again.cell.meshes.missing == ()
    assert np.allclose(again.path.reference(np.linspace(0, 1, 5)), scenario.path.reference(np.linspace(0, 1, 5)))
    assert json.loads((folder / "summary.json").read_text())["max_axis_error_deg"] < 1e-5


@pytest.mark.parametrize(
    "toml,words",
    [
        ('base = "kr210"\n[robot]\ncell = "kr999"\n', "robot.cell: must be one of"),
        ('base = "kr210"\n[robot]\nurdf = "arm.urdf"\n', "set robot.cell (a built-in cell) or robot.urdf"),
        ('base = "kr210"\n[robot.efforts]\njoint_a2 = -1.0\n', "robot.efforts.joint_a2: must be > 0"),
        ('base = "kr210"\n[robot.links.no_such_link]\nmass = 1.0\n', "robot.links.no_such_link: no such link"),
        ('base = "kr210"\n[path]\nframe = { origin = [1, 2] }\n', "path.frame.origin: must be a list of 3 numbers"),
        ('base = "paper"\n[path]\nframe = { origin = [1, 2, 3] }\n', "path.frame: places a path for a 3-D robot"),
        ('base = "kr210"\n[robot.track]\nrange = [1.0, -1.0]\n', "robot.track.range: must be [lower, upper]"),
        ('base = "kr210"\n[robot]\nmeshes = "."\n', "robot.meshes: unknown"),
    ],
)
def test_bad_3d_input_is_one_line_naming_the_field(tmp_path, toml, words):
    (tmp_path / "bad.toml").write_text(toml)
    done = subprocess.run(
        [sys.executable, "-m", "poseopt", "validate", str(tmp_path / "bad.toml")], capture_output=True, text=True
    )
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and words in lines[0] and "Traceback" not in done.stderr, done.stderr


def test_a_meshes_folder_without_the_meshes_is_said_not_refused(tmp_path):
    """``[robot] meshes`` naming a folder without the URDF's meshes (a result's scenario.toml on
    another machine names the original URDF's folder): the scenario still validates and runs, and
    ``validate`` says which links are drawn as the stick figure."""
    toml = UR10.format(urdf=_ur10_urdf()).replace('flange = "tool0"', 'flange = "tool0"\nmeshes = "nowhere"')
    (tmp_path / "arm.toml").write_text(toml)
    done = subprocess.run(
        [sys.executable, "-m", "poseopt", "validate", str(tmp_path / "arm.toml")], capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr
    drawn = [line for line in done.stdout.splitlines() if line.strip().startswith("drawn:")]
    assert len(drawn) == 1 and "7 not found below" in drawn[0] and str(tmp_path / "nowhere") in drawn[0]
    assert "shoulder_link" in drawn[0] and "stick figure" in drawn[0]  # (the tool's cylinders are drawn)


def test_a_urdf_without_efforts_needs_them(tmp_path):
    text = _ur10_urdf().read_text().replace('effort="330.0"', 'effort="0"', 1)
    (tmp_path / "arm.urdf").write_text(text)
    (tmp_path / "arm.toml").write_text(UR10.format(urdf="arm.urdf"))
    done = subprocess.run(
        [sys.executable, "-m", "poseopt", "validate", str(tmp_path / "arm.toml")], capture_output=True, text=True
    )
    assert done.returncode == 2
    assert "robot.efforts.shoulder_pan_joint: needs an effort limit" in done.stderr.strip().splitlines()[0]


def test_the_loss_floor_prices_the_spindle_axis_and_costs_what_it_says(arc_c, tmp_path):
    """The reference drives (K_a = 1e-5 on every joint) lose 1e-4 W at a6's max effort (3.3 N m),
    1.2 W at a5's, 0.27 W at a4's, against a2's 1.4 kW: without the loss floor the spindle's turn
    about its own axis costs nothing the cost can see, and C swung a6 through its range.
    1. The weights: (10 W - that loss) / tau_max^2 for a4, a5 and a6, none for the track and
       a1-a3 (kilowatts) nor for any drive of the planar reference (the floor changes nothing there).
    2. The horizon cost with the floor less the cost without it is the floor's own Radau
       quadrature, sum_k sum_j h b_j sum_i w_i tau_ij^2, at a random point.
    3. On the arc, C with the floor turns a6 less than half as far as without it (measured: a
       fifth), for an energy spent within 0.1 % of the run without it; and a6's turn is then
       fixed by the task, not by rounding: the carriage's mass x (1 + 1e-9) moves it by less than
       1e-4 (measured: 2e-7; without the floor by 2e-2)."""
    import dataclasses

    from poseopt.ocp.horizon_nlp import COST_SCALE
    from poseopt.ocp.transcription import build_horizon_nlp, loss_floor_weights

    scenario, with_floor, _ = arc_c
    robot, drives = scenario.robot, scenario.drives_for(scenario.robot)
    assert scenario.mppo.loss_floor == 10.0
    weights = loss_floor_weights(drives, robot.max_effort, 10.0)
    full = 1e-5 * robot.max_effort**2  # [W] each drive's loss at its max effort
    floored = np.array([name in ("joint_a4", "joint_a5", "joint_a6") for name in robot.names])
    assert np.allclose(weights, np.where(floored, (10.0 - full) / robot.max_effort**2, 0.0), rtol=1e-12, atol=0)
    assert np.all(full[floored] < 1.5) and np.all(full[~floored] > 300.0)
    paper = poseopt.load_scenario("paper")
    assert not loss_floor_weights(paper.drives_for(paper.robot), paper.robot.max_effort, 10.0).any()

    costs = []
    for floor in (10.0, 0.0):
        nlp = build_horizon_nlp(robot, drives, dataclasses.replace(scenario.mppo, loss_floor=floor))
        costs.append(ca.Function("f", [nlp.x, nlp.p], [nlp.f / COST_SCALE]))
    rng = np.random.default_rng(3)
    x, p = rng.uniform(-1.0, 1.0, nlp.x.numel()), rng.uniform(-1.0, 1.0, nlp.p.numel())
    d, n, h = nlp.settings.degree, robot.n, nlp.settings.h
    blocks = x.reshape(nlp.N, nlp.per_interval)[:, d * 2 * n :].reshape(nlp.N, d, n) * robot.max_effort
    quadrature = sum(h * nlp.colloc.B[j] * (blocks[:, j] ** 2 @ weights).sum() for j in range(d))
    assert float(costs[0](x, p) - costs[1](x, p)) == pytest.approx(quadrature, rel=1e-9)

    without = poseopt.run(kr210_arc(tmp_path, "loss_floor = 0.0"), "mppo")
    a6 = robot.names.index("joint_a6")
    turned = [np.abs(np.diff(r.trajectory.q[:, a6])).sum() for r in (with_floor, without)]
    assert turned[0] < 0.5 * turned[1], turned
    spent = [r.evaluation.energy_J - r.evaluation.energy_potential_change_J for r in (with_floor, without)]
    assert spent[0] == pytest.approx(spent[1], rel=1e-3)
    (tmp_path / "moved").mkdir()
    moved = poseopt.run(kr210_arc(tmp_path / "moved", f"[robot.track]\nmass = {1000.0 * (1 + 1e-9)!r}"), "mppo")
    assert np.abs(np.diff(moved.trajectory.q[:, a6])).sum() == pytest.approx(turned[0], rel=1e-4)
