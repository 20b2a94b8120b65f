"""Robots in 3-D from URDF: the composed cell (track + arm + stage + tool) against Pinocchio on
the written robot.urdf -- inverse dynamics, mass matrix, gravity, TCP pose and Jacobians at random
states to 1e-9 relative -- and facts of its own: M symmetric positive definite, g = -dV/dq, the
stage locked at 0 is the sub-block of the full model, for the KUKA KR210 and a UR10."""

from __future__ import annotations

import math
from importlib import metadata
from pathlib import Path

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")

from poseopt.model.spatial import spatial_robot  # noqa: E402
from poseopt.model.urdf import Body, Cell, Limits, Stage, Tool, Track, compose_urdf  # noqa: E402

G = 9.81


def _kr210_urdf() -> str:
    import rtbdata

    return (Path(rtbdata.__file__).parent / "xacro/kuka_description/kuka_kr210/urdf/kr210l150.urdf").read_text()


def _ur10_urdf() -> str:
    dist = metadata.distribution("example-robot-data")
    return Path(
        dist.locate_file("cmeel.prefix/share/example-robot-data/robots/ur_description/urdf/ur10_robot.urdf")
    ).read_text()


TOOL = Tool(Body(50.0, (0.0, 0.0, 0.15), (0.4, 0.4, 0.1)), (0.0, 0.0, 0.35))
TRACK = Track(Limits(-0.5, 4.0, 1.0, 30000.0), Body(1000.0, (0.0, 0.0, 0.1), (50.0, 80.0, 100.0)))


def kr210_cell(stage: bool = False) -> Cell:
    efforts = {f"joint_a{i}": 1e4 for i in range(1, 7)}
    return Cell(
        _kr210_urdf(), "tool0", efforts, TOOL, TRACK, Stage() if stage else None, flange_rpy=(0.0, math.pi / 2, 0.0)
    )


def ur10_cell() -> Cell:
    names = [
        "shoulder_pan_joint",
        "shoulder_lift_joint",
        "elbow_joint",
        "wrist_1_joint",
        "wrist_2_joint",
        "wrist_3_joint",
    ]
    return Cell(
        _ur10_urdf(),
        "tool0",
        dict.fromkeys(names, 330.0),
        Tool(Body(5.0), (0.0, 0.0, 0.1)),
        TRACK,
        mount=(0.0, 0.0, 0.5),
    )


CELLS = {"kr210": lambda: kr210_cell(), "kr210-stage": lambda: kr210_cell(stage=True), "ur10": ur10_cell}


@pytest.fixture(scope="module", params=list(CELLS))
def composed(request):
    urdf = compose_urdf(CELLS[request.param]())
    model = pin.buildModelFromXML(urdf)
    model.gravity.linear = np.array([0.0, 0.0, -G])
    return urdf, spatial_robot(urdf, G), model


def _states(robot, n_samples=5, seed=0):
    rng = np.random.default_rng(seed)
    lo, hi = np.maximum(robot.lower, -np.pi), np.minimum(robot.upper, np.pi)
    q = rng.uniform(lo, hi, (n_samples, robot.n))
    return q, rng.normal(0, 1, q.shape), rng.normal(0, 2, q.shape)


def _to_pin(model, robot, q):
    """Pinocchio's configuration for ours (its joint order, by name)."""
    out = np.zeros(model.nq)
    for name, value in zip(robot.names, q):
        out[model.idx_qs[model.getJointId(name)]] = value
    return out


def _from_pin(model, robot, v):
    return np.array([v[model.idx_vs[model.getJointId(name)]] for name in robot.names])


def _close(a, b, rel=1e-9):
    scale = max(np.abs(b).max(), 1.0)
    assert np.abs(np.asarray(a) - np.asarray(b)).max() <= rel * scale


def test_every_joint_and_limit_of_the_composed_urdf(composed):
    urdf, robot, model = composed
    assert robot.names[0] == "track" and model.nq == robot.n
    assert robot.joints[0].max_effort == 30000.0 and robot.joints[0].upper == 4.0
    if "stage_x" in robot.names:
        assert robot.names[-3:] == ["stage_x", "stage_y", "stage_z"] and robot.n == 10
        assert all(j.max_effort == 3000.0 and j.upper == 0.05 for j in robot.joints[-3:])
    assert model.existFrame("tcp") and model.existFrame("flange")


def test_inverse_dynamics_mass_matrix_and_gravity_are_pinocchios(composed):
    _, robot, model = composed
    data = model.createData()
    q, qd, qdd = _states(robot)
    tau = robot.inverse_dynamics(q, qd, qdd)
    for i in range(len(q)):
        qp, vp, ap = (_to_pin(model, robot, x[i]) for x in (q, qd, qdd))
        _close(tau[i], _from_pin(model, robot, pin.rnea(model, data, qp, vp, ap)))
        m_pin = pin.crba(model, data, qp)
        m_pin = np.triu(m_pin) + np.triu(m_pin, 1).T
        order = [model.idx_vs[model.getJointId(n)] for n in robot.names]
        _close(np.asarray(robot.mass_matrix(q[i])), m_pin[np.ix_(order, order)])
        _close(
            -np.asarray(robot.gravity(q[i])).ravel(),
            _from_pin(model, robot, pin.computeGeneralizedGravity(model, data, qp)),
        )


def test_the_tcp_its_tool_axis_and_their_jacobians_are_pinocchios(composed):
    _, robot, model = composed
    data = model.createData()
    frame = model.getFrameId("tcp")
    q, _, _ = _states(robot, seed=1)
    h = robot.tcp(q)
    for i in range(len(q)):
        qp = _to_pin(model, robot, q[i])
        pin.framesForwardKinematics(model, data, qp)
        pose = data.oMf[frame]
        _close(h[i, :3], pose.translation)
        _close(h[i, 3:], pose.rotation[:, 2])
        jac = pin.computeFrameJacobian(model, data, qp, frame, pin.LOCAL_WORLD_ALIGNED)
        order = [model.idx_vs[model.getJointId(n)] for n in robot.names]
        linear, angular = jac[:3, order], jac[3:, order]
        axis = pose.rotation[:, 2]
        skew = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        ours = np.asarray(robot.jacobian(q[i]))
        _close(ours[:3], linear)
        _close(ours[3:], -skew @ angular)  # d(axis)/dt = omega x axis


def test_the_mass_matrix_is_symmetric_positive_definite_and_g_is_minus_dv_dq(composed):
    _, robot, _ = composed
    q, _, _ = _states(robot, seed=2)
    for qi in q:
        m = np.asarray(robot.mass_matrix(qi))
        assert np.abs(m - m.T).max() <= 1e-12 * np.abs(m).max()
        assert np.linalg.eigvalsh(m).min() > 0
        step = 1e-6
        dv = [
            (robot.potential(qi + step * e)[0] - robot.potential(qi - step * e)[0]) / (2 * step)
            for e in np.eye(robot.n)
        ]
        _close(np.asarray(robot.gravity(qi)).ravel(), -np.array(dv), rel=1e-6)


def test_the_stage_locked_at_zero_is_the_sub_block_of_the_full_model():
    urdf = compose_urdf(kr210_cell(stage=True))
    full = spatial_robot(urdf, G)
    locked = spatial_robot(urdf, G, locked=("stage_x", "stage_y", "stage_z"))
    assert locked.n == 7 and locked.names == full.names[:7]
    q, qd, qdd = _states(locked, seed=3)
    pad = np.zeros((len(q), 3))
    full_tau = full.inverse_dynamics(np.hstack([q, pad]), np.hstack([qd, pad]), np.hstack([qdd, pad]))
    _close(locked.inverse_dynamics(q, qd, qdd), full_tau[:, :7])
    _close(locked.tcp(q), full.tcp(np.hstack([q, pad])))


def test_the_kr210s_links_weigh_what_the_urdf_says():
    """The URDF's solid-CAD link masses (4.9 t, more than the real robot's 1.1 t) as shipped,
    with the cell's carriage, spindle and (in the stage variant) the stage's 50 kg."""
    model = pin.buildModelFromXML(compose_urdf(kr210_cell()))
    total = sum(inertia.mass for inertia in model.inertias)
    assert total == pytest.approx(4879.2654 + 1000.0 + 50.0, rel=1e-12)


def test_the_tool_axis_basis_is_a_right_handed_orthonormal_frame():
    from poseopt.model.tool_axis import axis_basis

    rng = np.random.default_rng(4)
    for axis in [*rng.normal(size=(50, 3)), (0.0, 0.0, -1.0), (1.0, 0.0, 0.0), (1e-9, 1.0, 0.0)]:
        frame = np.column_stack(axis_basis(np.asarray(axis)))
        _close(frame.T @ frame, np.eye(3), rel=1e-14)
        assert np.linalg.det(frame) == pytest.approx(1.0, abs=1e-14)
        _close(frame[:, 0], np.asarray(axis) / np.linalg.norm(axis), rel=1e-14)
    with pytest.raises(ValueError, match="direction"):
        axis_basis(np.zeros(3))


@pytest.mark.parametrize("stage", [False, True])
def test_a_pose_is_found_for_a_tcp_and_tool_axis_and_the_rotation_about_the_axis_is_free(stage):
    """Five constraints: from a perturbed pose, Gauss-Newton on the 5-row task reaches the TCP and
    the axis of a known pose to 1e-10; the task Jacobian has rank 5, so n - 5 directions are
    free (2 on the track-mounted KR210: the track and the rotation about the tool axis; 5 with
    the stage) -- and moving along them keeps the TCP and the axis."""
    from poseopt.model.tool_axis import solve_pose, tool_reference

    urdf = compose_urdf(kr210_cell(stage=stage))
    robot, model = spatial_robot(urdf, G), pin.buildModelFromXML(urdf)
    rng = np.random.default_rng(5)
    task = robot.servo_jacobian  # (q, r) -> (c, dc/dq)
    for _ in range(5):
        target = np.array([1.0, 0.2, -0.6, 0.0, 1.0, 0.5, 0.0, 0.0, 0.0, 0.0][: robot.n]) + rng.uniform(
            -0.3, 0.3, robot.n
        )
        h = robot.tcp(target)[0]
        q, residual = solve_pose(robot, h[:3], h[3:], target + rng.uniform(-0.05, 0.05, robot.n))
        assert residual < 1e-10
        found = robot.tcp(q)[0]
        _close(found[:3], h[:3], rel=1e-10)
        assert found[3:] @ h[3:] == pytest.approx(1.0, abs=1e-12)  # the same direction
        jac = np.asarray(task(q, tool_reference(h[:3], h[3:]))[1])
        singular = np.linalg.svd(jac, compute_uv=False)
        assert len(singular) == 5 and singular.min() > 1e-3 * singular.max()
        null = np.linalg.svd(jac)[2][5:].T  # (n, n - 5)
        assert null.shape[1] == robot.n - 5
        moved = robot.tcp(q + 1e-4 * null[:, 0])[0]  # first order: the task does not move
        assert np.linalg.norm(moved[:3] - h[:3]) < 1e-6 and np.linalg.norm(moved[3:] - h[3:]) < 1e-6
        # Pinocchio's angular velocity of the tcp frame for the free directions: along the axis
        # only (it stays put), and not zero for all of them (the rotation about it is free)
        qp = _to_pin(model, robot, q)
        frame = model.getFrameId("tcp", pin.FrameType.BODY)
        order = [model.idx_vs[model.getJointId(n)] for n in robot.names]
        omega = (
            pin.computeFrameJacobian(model, model.createData(), qp, frame, pin.LOCAL_WORLD_ALIGNED)[3:, order] @ null
        )
        along = h[3:] @ omega
        assert np.abs(omega - np.outer(h[3:], along)).max() < 1e-9 * max(1.0, np.abs(omega).max())
        assert np.abs(along).max() > 0.1


def test_the_kr210_cell_reaches_the_iso_path_in_its_test_plane_with_the_tool_axis_normal_to_it():
    """The built-in cell's geometry: in the zero pose the tool points along +y (the flange frame
    turned from tool0's x axis); the planar reference path placed in the test frame is followed
    by Gauss-Newton poses along it, every joint within its range, the track following along."""
    from poseopt.model.cells import KR210_JOINTS, TEST_FRAME, kr210_cell
    from poseopt.model.tool_axis import solve_pose
    from poseopt.path.iso9283 import iso9283_waypoints
    from poseopt.path.spline import ReferencePath

    robot = spatial_robot(compose_urdf(kr210_cell(dict.fromkeys(KR210_JOINTS, 1.0))), G)
    h = robot.tcp(np.zeros(robot.n))[0]
    _close(h[3:], [0.0, 1.0, 0.0], rel=1e-12)
    assert abs(h[0]) < 1e-3 and h[1] > 2.0 and h[2] > 1.5  # (the URDF's offsets are sub-millimetre)
    planar = iso9283_waypoints(center=(0.0, 0.0), cube_edge=1.0, spacing=0.05)
    path = ReferencePath.from_waypoints(TEST_FRAME.points(np.c_[planar, np.zeros(len(planar))]))
    axis = TEST_FRAME.directions(np.array([[0.0, 0.0, -1.0]]))[0]
    _close(axis, [0.0, 1.0, 0.0], rel=1e-12)  # normal to the plane, into the wall
    q = np.zeros(robot.n)
    points = path.position(np.linspace(0.0, path.length, 120))
    q[0] = points[0, 0]
    poses = []
    for p in points:
        q, residual = solve_pose(robot, p, axis, q)
        assert residual < 1e-9
        poses.append(q)
    poses = np.array(poses)
    assert np.all(poses >= robot.lower) and np.all(poses <= robot.upper)
    assert np.ptp(poses[:, 0]) > 0.5  # (the track moves: the minimum-norm steps share the motion)


@pytest.mark.parametrize(
    "change,words",
    [
        (lambda u: u.replace('type="revolute"', 'type="floating"', 1), "joint type 'floating' is not supported"),
        (lambda u: u.replace("<robot", "<robot><link name='x'/></robot><robot", 1)[:40], "not a URDF"),
    ],
    ids=["floating joint", "not XML"],
)
def test_a_urdf_poseopt_cannot_use_is_one_line(change, words):
    from poseopt.errors import ScenarioError

    cell = kr210_cell()
    bad = Cell(change(cell.arm_urdf), cell.flange_link, cell.efforts, cell.tool, cell.track, source="arm.urdf")
    with pytest.raises(ScenarioError) as err:
        compose_urdf(bad)
    assert words in str(err.value) and "arm.urdf" in str(err.value) and "\n" not in str(err.value)
    missing = Cell(cell.arm_urdf, cell.flange_link, {"joint_a1": 1.0}, cell.tool, source="arm.urdf")
    with pytest.raises(ScenarioError, match="joint_a2: no effort limit"):
        compose_urdf(missing)
    with pytest.raises(ScenarioError, match="no link 'tool9'"):
        compose_urdf(Cell(cell.arm_urdf, "tool9", cell.efforts, cell.tool, source="arm.urdf"))
