"""Method D on the KR210 (a file of its own: the suite's two workers take a file each)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import kr210_arc

import poseopt
from poseopt.mpc.loop import REST_SPEED
from poseopt.ocp.horizon_nlp import REST_BOX
from poseopt.solvers.ipopt import IpoptSolver


def test_d_on_the_kr210_holds_the_path_comes_to_rest_and_every_solve_converges(tmp_path, monkeypatch):
    """D on the tests' KR210 arc at the scenario's horizon for D (33 x 50 ms, degree 3, which
    holds the whole 0.16 m arc): the 5-row servo constraint met at every row (the collocation
    points), every limit held, the path done and every joint at rest at the end, so that the
    drives' mechanical work is the potential energy gained (no kinetic energy left: the energy
    balance); and every IPOPT solve of the run converged.  (With the joints' rest at the end time
    as fixed variables, qd = 0, IPOPT stopped at its iteration limit or with
    "Error_In_Step_Computation" here: 366 s of CPU for the arc, which D then finished 1.2 s late
    at 1110 J of losses against 643 J.)"""
    scenario = kr210_arc(tmp_path)
    solves, plain = [], IpoptSolver.solve

    def recorded(self, *args):
        sol = plain(self, *args)
        solves.append(sol.detail)
        return sol

    monkeypatch.setattr(IpoptSolver, "solve", recorded)
    result = poseopt.run(scenario, "smppo")
    summary, ev, trajectory = result.summary(), result.evaluation, result.trajectory
    assert solves and all(detail == "Solve_Succeeded" for detail in solves), solves
    assert summary["status"] == "ok" and summary["at_rest"] and summary["settle_time_s"] <= 1e-9
    assert summary["path_end_s"] == pytest.approx(summary["duration_s"], abs=1e-9)  # at rest with the path done
    assert summary["duration_s"] < 2.5  # (C's ramped law takes 2.5 s)
    assert trajectory.s[-1] >= scenario.path.length - 1e-6 and np.all(np.diff(trajectory.s) >= -1e-9)
    assert ev.max_error_m < 1e-7 and np.abs(ev.axis_error).max() < 1e-7  # [m], [rad] at the rows
    c = result.robot.servo_jacobian.map(len(trajectory.q))(trajectory.q.T, scenario.path.reference(trajectory.s).T)[0]
    assert np.abs(np.asarray(c)).max() < 1e-7  # the five rows themselves
    assert ev.limit_violations == {}
    assert np.abs(trajectory.qd[-1]).max() <= REST_BOX < REST_SPEED
    assert abs(ev.energy_mech_J - ev.energy_potential_change_J) <= 1e-5 * abs(ev.energy_potential_change_J)
    assert ev.energy_loss_J > 0.0
