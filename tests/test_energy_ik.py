"""Method B: the nullspace step, the load gradient, and what each gain does."""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
import pytest
from conftest import random_q

import poseopt
from poseopt.feasibility import start_pose
from poseopt.ik.common import weighted_pseudo_inverse
from poseopt.ik.energy import nullspace_descent


def _terms(robot, q):
    jac = np.asarray(robot.jacobian(q))
    mass = np.asarray(robot.mass_matrix(q))
    g = np.asarray(robot.gravity(q)).ravel()
    return jac, mass, g


def _grad_w(robot):
    q = ca.SX.sym("q", robot.n)
    g = robot.gravity(q)
    w = ca.dot(g, g)
    return ca.Function("w", [q], [w]), ca.Function("dw", [q], [ca.gradient(w, q)])


def test_nullspace_projector_annihilated_by_jacobian(robot3, rng):
    """J P = 0 for P = I - J_M^+ J, and J J_M^+ = I (eq. 4.6 with W = M)."""
    for q in random_q(robot3, rng, 30):
        jac, mass, _ = _terms(robot3, q)
        jm = weighted_pseudo_inverse(jac, np.linalg.inv(mass))
        assert np.allclose(jac @ jm, np.eye(2), atol=1e-10)
        assert np.abs(jac @ (np.eye(3) - jm @ jac)).max() < 1e-10


def test_load_gradient_equals_finite_differences(robot3, rng):
    w, dw = _grad_w(robot3)
    eps = 1e-6
    for q in random_q(robot3, rng):
        fd = np.array([(float(w(q + eps * e)) - float(w(q - eps * e))) / (2 * eps) for e in np.eye(3)])
        assert np.allclose(np.asarray(dw(q)).ravel(), fd, rtol=1e-6, atol=1e-3)


def test_nullspace_step_is_descent_and_keeps_tcp_to_first_order(robot3, rng):
    w, dw = _grad_w(robot3)
    for q in random_q(robot3, rng, 30):
        jac, mass, _ = _terms(robot3, q)
        grad = np.asarray(dw(q)).ravel()
        d, projector = nullspace_descent(jac, mass, grad)
        assert grad @ d <= 1e-12 * np.linalg.norm(grad) ** 2 / np.linalg.eigvalsh(mass).max()
        assert np.abs(jac @ d).max() < 1e-9 * max(1.0, np.abs(d).max())
        if grad @ d < -1e-9:
            eps = 1e-4 / np.linalg.norm(d)
            assert float(w(q + eps * d)) < float(w(q))
            h0 = np.asarray(robot3.forward_kinematics(q)).ravel()
            drift1 = np.linalg.norm(np.asarray(robot3.forward_kinematics(q + eps * d)).ravel() - h0)
            drift2 = np.linalg.norm(np.asarray(robot3.forward_kinematics(q + 2 * eps * d)).ravel() - h0)
            assert drift2 == pytest.approx(4 * drift1, rel=0.05, abs=1e-13)  # second order: TCP kept to first order


def test_plain_projected_gradient_is_not_always_a_descent(robot3, rng):
    """-P dw/dq with the non-symmetric M-projector can point uphill: why B uses -P M^-1 dw/dq."""
    _, dw = _grad_w(robot3)
    uphill = 0
    for q in random_q(robot3, rng, 300):
        jac, mass, _ = _terms(robot3, q)
        grad = np.asarray(dw(q)).ravel()
        projector = np.eye(3) - weighted_pseudo_inverse(jac, np.linalg.inv(mass)) @ jac
        uphill += grad @ (-projector @ grad) > 0
    assert uphill > 0


@pytest.fixture(scope="module")
def coarse(paper):
    """The reference scenario at 5 ms samples (quick), A and B."""
    sc = dataclasses.replace(
        paper, ik=dataclasses.replace(paper.ik, dt=0.005), energy_ik=dataclasses.replace(paper.energy_ik, dt=0.005)
    )
    return sc, poseopt.run(sc, "ik"), poseopt.run(sc, "energy-ik")


def _mean_load(result):
    q = result.trajectory.q
    g = np.asarray(result.robot.gravity.map(len(q))(q.T))
    return float(np.mean(np.sum(g**2, axis=0)))


def test_energy_ik_lowers_load_and_energy_and_keeps_limits(coarse):
    _, a, b = coarse
    assert _mean_load(b) < 0.35 * _mean_load(a)
    assert b.evaluation.energy_J < 0.5 * a.evaluation.energy_J
    assert b.evaluation.error.max() < 1e-6
    assert "position" not in b.evaluation.limit_violations
    assert "speed" not in b.evaluation.limit_violations


def test_k0_zero_is_the_mass_weighted_ik(coarse, robot3):
    """Without the secondary task the motion has no M-nullspace part: (I - J_M^+ J) qd = 0."""
    sc, a, _ = coarse
    no_null = poseopt.run(dataclasses.replace(sc, energy_ik=dataclasses.replace(sc.energy_ik, k0=0.0)), "energy-ik")

    def m_nullspace_share(tr):
        worst = 0.0
        for i in range(50, len(tr.t) - 50, 211):
            jac, mass, _ = _terms(robot3, tr.q[i])
            projector = np.eye(3) - weighted_pseudo_inverse(jac, np.linalg.inv(mass)) @ jac
            worst = max(worst, np.linalg.norm(projector @ tr.qd[i]) / max(np.linalg.norm(tr.qd[i]), 1e-9))
        return worst

    assert m_nullspace_share(no_null.trajectory) < 1e-2  # O(dt) from the discrete warm-started iteration
    assert m_nullspace_share(a.trajectory) > 0.1  # A's minimum-norm motion (W = I) is not M-minimal
    assert no_null.evaluation.error.max() < 1e-6
    assert np.abs(no_null.trajectory.q - a.trajectory.q).max() > 0.01  # W = M moves differently from W = I


def test_larger_k0_relaxes_the_load_faster(short_scenario):
    sc = poseopt.load_scenario(short_scenario)
    loads = []
    for k0 in (0.0, 0.3, 3.0):
        r = poseopt.run(
            dataclasses.replace(sc, energy_ik=dataclasses.replace(sc.energy_ik, dt=0.005, k0=k0)), "energy-ik"
        )
        loads.append(_mean_load(r))
    assert loads[0] > loads[1] > loads[2]


def test_speed_fraction_caps_the_nullspace_speed(short_scenario):
    sc = poseopt.load_scenario(short_scenario)
    slow = dataclasses.replace(sc.energy_ik, dt=0.005, k0=50.0, speed_fraction=0.1)
    r = poseopt.run(dataclasses.replace(sc, energy_ik=slow), "energy-ik")
    a = poseopt.run(dataclasses.replace(sc, ik=dataclasses.replace(sc.ik, dt=0.005)), "ik")
    # the cart (rail) mostly moves in the nullspace here: it stays under 10 % of 1 m/s plus the path's share
    assert np.abs(r.trajectory.qd[:, 0]).max() < 0.1 + np.abs(a.trajectory.qd[:, 0]).max() + 0.02


def test_alpha_damps_the_primary_task_without_changing_the_result(short_scenario):
    """alpha < 1 takes more iterations per sample and still follows the path exactly.

    The robot is redundant: a damped iteration ends at a slightly different point of the
    self-motion manifold (second order in the step), so the poses agree closely, not exactly.
    """
    sc = poseopt.load_scenario(short_scenario)
    runs = {}
    for alpha in (1.0, 0.5):
        settings = dataclasses.replace(sc.energy_ik, dt=0.005, alpha=alpha, max_iter=200)
        runs[alpha] = poseopt.run(dataclasses.replace(sc, energy_ik=settings), "energy-ik")
    assert runs[0.5].trajectory.info["ik_iterations"]["median"] > runs[1.0].trajectory.info["ik_iterations"]["median"]
    assert runs[0.5].evaluation.error.max() < 1e-6
    assert np.abs(runs[0.5].trajectory.q - runs[1.0].trajectory.q).max() < 1e-3


def _short_b(short_scenario, **gains):
    sc = poseopt.load_scenario(short_scenario)
    return poseopt.run(
        dataclasses.replace(sc, energy_ik=dataclasses.replace(sc.energy_ik, dt=0.005, **gains)), "energy-ik"
    )


def test_range_margin_holds_joints_off_their_limits(short_scenario):
    """On this path the load's nullspace minimum lies past the elbow's limit: the margin decides
    how close B lets it come."""
    narrow, wide = _short_b(short_scenario, range_margin=0.005), _short_b(short_scenario, range_margin=0.1)
    lower = wide.robot.lower[2]
    assert narrow.trajectory.q[:, 2].min() >= lower and wide.trajectory.q[:, 2].min() >= lower
    assert wide.trajectory.q[:, 2].min() > narrow.trajectory.q[:, 2].min() + 0.05


def test_accel_time_caps_the_nullspace_acceleration(short_scenario):
    """Before the path's corner (t < 1 s) the cart moves in the nullspace only.  Once the timing
    law's ramp is done (the nullspace motion is scaled by its envelope up to then), the cart's
    acceleration stays within speed_fraction * max_speed / accel_time; and the shorter accel_time
    has the nullspace speed up sooner."""
    speed_at_ramp_end = {}
    for accel_time in (0.1, 1.0):
        r = _short_b(short_scenario, accel_time=accel_time)
        tr, ramp = r.trajectory, r.scenario.timing.ramp
        cap = r.scenario.energy_ik.speed_fraction * r.robot.max_speed[0] / accel_time
        cruising = (tr.t >= ramp) & (tr.t < 1.0)
        assert np.abs(tr.qdd[cruising, 0]).max() <= 1.02 * cap
        speed_at_ramp_end[accel_time] = abs(np.interp(ramp, tr.t, tr.qd[:, 0]))
    assert speed_at_ramp_end[0.1] > 1.5 * speed_at_ramp_end[1.0]


def test_the_nullspace_motion_starts_and_ends_at_rest(short_scenario):
    """B starts in the start pose at rest and ends at rest, as the timing law does: the nullspace
    motion is scaled by the law's envelope (0 at both ends).  At the ends every joint moves no
    faster than A's, whose motion is the path's alone (the finite differences' floor)."""
    b = _short_b(short_scenario)
    sc = b.scenario
    a = poseopt.run(dataclasses.replace(sc, ik=dataclasses.replace(sc.ik, dt=0.005)), "ik")
    q0 = start_pose(sc, b.robot)
    assert np.array_equal(b.trajectory.q[0], q0)
    floor = max(np.abs(a.trajectory.qd[[0, -1]]).max(), 1e-6)
    assert np.abs(b.trajectory.qd[[0, -1]]).max() <= 2 * floor
    assert np.abs(b.trajectory.qd).max() > 100 * floor  # (and it does move in between)


def test_b_holds_every_effort_limit_on_the_blended_reference(coarse):
    """B too (A's test: test_ik.py): no range, speed or effort limit exceeded on the reference."""
    _, _, b = coarse
    assert not b.evaluation.limit_violations
    assert (np.abs(b.trajectory.tau).max(axis=0) / b.robot.max_effort).max() < 0.7
