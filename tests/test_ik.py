"""Method A: exact path following, minimum-norm motion, energy balance."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import poseopt
from poseopt.feasibility import start_pose
from poseopt.ik.common import differentiate, time_grid


@pytest.fixture(scope="module")
def result_a(paper):
    return poseopt.run(paper, "ik")


def test_tcp_on_path_at_every_sample(result_a):
    ev = result_a.evaluation
    assert ev.error.max() < 1e-6
    assert result_a.trajectory.info["solver_status"] == {"converged": len(result_a.trajectory.t)}


def test_reference_run_figures(result_a):
    """A few kJ on the reference scenario, RMSE below 1e-6 m, 45 s, starting and ending at rest."""
    s = result_a.summary()
    assert 2000 < s["energy_J"] < 10000
    assert s["rmse_m"] < 1e-6
    assert s["duration_s"] == pytest.approx(45.0)
    qd = result_a.trajectory.qd
    assert np.abs(qd[0]).max() < 1e-6 and np.abs(qd[-1]).max() < 1e-6


def test_work_energy_balance(result_a):
    """At rest at both ends: integral tau' qd dt = dT + dV = dV (work-energy theorem)."""
    ev = result_a.evaluation
    assert ev.energy_mech_J == pytest.approx(ev.energy_potential_change_J, rel=2e-3)
    assert ev.energy_J == pytest.approx(ev.energy_loss_J + ev.energy_mech_J)


def test_motion_is_minimum_norm(result_a, robot3):
    """W = I: qd = J^+ pd has no nullspace part, (I - J^+ J) qd = 0 (to the differencing error)."""
    tr = result_a.trajectory
    worst = 0.0
    for i in range(100, len(tr.t) - 100, 997):
        jac = np.asarray(robot3.jacobian(tr.q[i]))
        projector = np.eye(3) - np.linalg.pinv(jac) @ jac
        worst = max(worst, np.linalg.norm(projector @ tr.qd[i]) / max(np.linalg.norm(tr.qd[i]), 1e-9))
    assert worst < 1e-3


def test_start_pose_is_elbow_up_analytic_ik(paper, robot3):
    q0 = start_pose(paper, robot3)
    x, y = paper.path.position(0.0) - np.array([0.0, 0.8])
    beta = -np.arccos((x**2 + y**2 - 1.2**2 - 1.3**2) / (2 * 1.2 * 1.3))
    alpha = np.arctan2(y, x) - np.arctan2(1.3 * np.sin(beta), 1.2 + 1.3 * np.cos(beta))
    assert np.allclose(q0, [0.0, alpha, beta], atol=1e-9)
    assert np.allclose(start_pose(paper, paper.robot), [0.0, alpha, beta, 0.0, 0.0], atol=1e-9)


def test_differentiation_exact_for_quadratics():
    t = np.linspace(0.0, 1.0, 11)
    q = np.column_stack([3 * t**2 - t + 2, -(t**2)])
    qd, qdd = differentiate(q, t)
    assert np.allclose(qd, np.column_stack([6 * t - 1, -2 * t]))
    assert np.allclose(qdd, np.column_stack([np.full_like(t, 6.0), np.full_like(t, -2.0)]))


def test_time_grid_covers_duration_with_steps_at_most_dt():
    t = time_grid(1.0, 0.3)
    assert t[0] == 0.0 and t[-1] == 1.0 and np.diff(t).max() <= 0.3


def test_step_size_alpha_still_converges(paper):
    short = dataclasses.replace(paper, ik=dataclasses.replace(paper.ik, dt=0.05, alpha=0.5, max_iter=200))
    r = poseopt.run(short, "ik")
    assert r.evaluation.error.max() < 1e-6
    assert r.trajectory.info["ik_iterations"]["median"] > 5  # a damped step needs more iterations


def test_a_holds_every_effort_limit_on_the_blended_reference(result_a):
    """The reference's corners blended within 2 mm make the task physical: A's torques (inverse
    dynamics at every sample) stay within every joint's effort limit, with margin."""
    tau = result_a.robot.inverse_dynamics(result_a.trajectory.q, result_a.trajectory.qd, result_a.trajectory.qdd)
    ratio = np.abs(np.asarray(tau)).max(axis=0) / result_a.robot.max_effort
    assert ratio.max() < 0.7 and not result_a.evaluation.limit_violations
