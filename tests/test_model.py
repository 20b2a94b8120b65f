"""Physical facts of the robot model: M, J, g, k, energy conservation, Pinocchio agreement."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import random_q
from scipy.integrate import solve_ivp

from poseopt.model import BodySpec, ChainSpec, build_robot


@pytest.mark.parametrize("which", ["robot5", "robot3"])
def test_mass_matrix_symmetric_positive_definite(which, request, rng):
    robot = request.getfixturevalue(which)
    for q in random_q(robot, rng, 20):
        m = np.asarray(robot.mass_matrix(q))
        assert np.allclose(m, m.T, rtol=0, atol=1e-9 * np.abs(m).max())
        assert np.linalg.eigvalsh(m).min() > 0.0


@pytest.mark.parametrize("which", ["robot5", "robot3"])
def test_jacobian_equals_finite_differences(which, request, rng):
    robot = request.getfixturevalue(which)
    eps = 1e-6
    for q in random_q(robot, rng):
        jac = np.asarray(robot.jacobian(q))
        fd = np.column_stack(
            [
                (
                    np.asarray(robot.forward_kinematics(q + eps * e))
                    - np.asarray(robot.forward_kinematics(q - eps * e))
                ).ravel()
                / (2 * eps)
                for e in np.eye(robot.n)
            ]
        )
        assert np.allclose(jac, fd, atol=1e-8)


@pytest.mark.parametrize("which", ["robot5", "robot3"])
def test_gravity_is_minus_gradient_of_potential(which, request, rng):
    robot = request.getfixturevalue(which)
    eps = 1e-6
    for q in random_q(robot, rng):
        g = np.asarray(robot.gravity(q)).ravel()
        dv = np.array(
            [
                (float(robot.potential_energy(q + eps * e)) - float(robot.potential_energy(q - eps * e))) / (2 * eps)
                for e in np.eye(robot.n)
            ]
        )
        assert np.allclose(g, -dv, rtol=1e-7, atol=1e-6)


def test_forward_kinematics_matches_spec_formula(robot5, rng):
    for s, a, b, x, y in random_q(robot5, rng):
        tcp = np.asarray(robot5.forward_kinematics([s, a, b, x, y])).ravel()
        want = (s + 1.2 * np.cos(a) + 1.3 * np.cos(a + b) + x, 0.8 + 1.2 * np.sin(a) + 1.3 * np.sin(a + b) + y)
        assert np.allclose(tcp, want, atol=1e-12)


def test_free_motion_conserves_energy(robot5, rng):
    """tau = 0: T + V is constant (checks M, k and g against each other)."""
    fd = robot5.forward_dynamics_function
    q0 = np.array([0.5, 0.6, -1.2, 0.01, -0.02])
    qd0 = rng.uniform(-0.5, 0.5, robot5.n)

    def rhs(_t, x):
        q, qd = x[:5], x[5:]
        return np.concatenate([qd, np.asarray(fd(q, qd, np.zeros(5))).ravel()])

    sol = solve_ivp(
        rhs,
        (0.0, 3.0),
        np.concatenate([q0, qd0]),
        method="DOP853",
        rtol=1e-11,
        atol=1e-11,
        t_eval=np.linspace(0, 3, 61),
    )
    assert sol.success
    energy = [float(robot5.kinetic_energy(x[:5], x[5:])) + float(robot5.potential_energy(x[:5])) for x in sol.y.T]
    assert np.ptp(sol.y[1]) > 0.5  # the arm really falls and swings
    assert np.max(np.abs(np.array(energy) - energy[0])) < 1e-6 * abs(energy[0])


@pytest.mark.parametrize("which", ["robot5", "robot3"])
def test_inverse_and_forward_dynamics_are_inverses(which, request, rng):
    robot = request.getfixturevalue(which)
    q = random_q(robot, rng, 20)
    qd = rng.uniform(-1, 1, q.shape)
    qdd = rng.uniform(-3, 3, q.shape)
    tau = robot.inverse_dynamics(q, qd, qdd)
    assert np.allclose(robot.forward_dynamics(q, qd, tau), qdd, atol=1e-9)
    tau2 = rng.uniform(-1e3, 1e3, q.shape)
    assert np.allclose(robot.inverse_dynamics(q, qd, robot.forward_dynamics(q, qd, tau2)), tau2, atol=1e-6)


def test_coriolis_is_quadratic_in_velocity(robot5, rng):
    for q in random_q(robot5, rng):
        qd = rng.uniform(-1, 1, robot5.n)
        k1 = np.asarray(robot5.coriolis(q, qd)).ravel()
        assert np.allclose(np.asarray(robot5.coriolis(q, 2 * qd)).ravel(), 4 * k1, atol=1e-9)
        assert np.allclose(np.asarray(robot5.coriolis(q, np.zeros(5))).ravel(), 0.0)


def test_three_joint_robot_is_five_joint_with_hexapod_locked(robot3, robot5, rng):
    """Locking the hexapod at its centre: same M block and g, same TCP (spec, "Bodies")."""
    for q in random_q(robot3, rng):
        q5 = np.concatenate([q, [0.0, 0.0]])
        assert np.allclose(np.asarray(robot3.mass_matrix(q)), np.asarray(robot5.mass_matrix(q5))[:3, :3], atol=1e-9)
        assert np.allclose(np.asarray(robot3.gravity(q)).ravel(), np.asarray(robot5.gravity(q5)).ravel()[:3])
        assert np.allclose(np.asarray(robot3.forward_kinematics(q)), np.asarray(robot5.forward_kinematics(q5)))


def test_three_joint_robot_has_lumped_50kg_at_flange(paper, robot3, rng):
    """The same robot built independently with one 50 kg point mass at the flange."""
    bodies = [b for b in paper.chain.bodies if b.name in ("cart", "link1", "link2")]
    bodies.append(BodySpec("lumped_hexapod", "elbow", 50.0, (1.3, 0.0), 0.0))
    chain = ChainSpec(paper.chain.joints[:3], tuple(bodies), tcp=(1.3, 0.0), gravity=9.81)
    lumped = build_robot(chain)
    for q in random_q(robot3, rng):
        qd, qdd = rng.uniform(-1, 1, 3), rng.uniform(-1, 1, 3)
        assert np.allclose(robot3.inverse_dynamics(q, qd, qdd), lumped.inverse_dynamics(q, qd, qdd), atol=1e-8)


def test_inverse_dynamics_equal_pinocchio_rnea(robot3, rng):
    pin = pytest.importorskip("pinocchio")
    model = pin.Model()
    model.gravity = pin.Motion(np.array([0.0, -9.81, 0.0]), np.zeros(3))

    def inertia(mass, com_x, izz):
        return pin.Inertia(mass, np.array([com_x, 0.0, 0.0]), np.diag([1.0, 1.0, izz]))

    rail = model.addJoint(0, pin.JointModelPX(), pin.SE3.Identity(), "rail")
    model.appendBodyToJoint(rail, inertia(800.0, 0.0, 1.0), pin.SE3.Identity())
    shoulder = model.addJoint(rail, pin.JointModelRZ(), pin.SE3(np.eye(3), np.array([0.0, 0.8, 0.0])), "shoulder")
    model.appendBodyToJoint(shoulder, inertia(250.0, 0.5, 30.0), pin.SE3.Identity())
    elbow = model.addJoint(shoulder, pin.JointModelRZ(), pin.SE3(np.eye(3), np.array([1.2, 0.0, 0.0])), "elbow")
    model.appendBodyToJoint(elbow, inertia(150.0, 0.55, 21.0), pin.SE3.Identity())
    model.appendBodyToJoint(elbow, pin.Inertia(50.0, np.array([1.3, 0.0, 0.0]), np.zeros((3, 3))), pin.SE3.Identity())
    data = model.createData()
    for q in random_q(robot3, rng, 20):
        qd, qdd = rng.uniform(-1, 1, 3), rng.uniform(-2, 2, 3)
        want = pin.rnea(model, data, q, qd, qdd)
        got = robot3.inverse_dynamics(q, qd, qdd)[0]
        assert np.allclose(got, want, rtol=1e-10, atol=1e-8)
