"""The limit check: an excess within the solvers' tolerance (1e-6 of the limit) is not reported,
one beyond it is, with its size, per joint and kind."""

from __future__ import annotations

import numpy as np
import pytest

from poseopt.evaluate import LIMIT_TOL, limit_violations
from poseopt.model.planar import build_robot
from poseopt.trajectory import Trajectory


def test_an_excess_within_a_millionth_of_the_limit_is_not_one(paper):
    robot = build_robot(paper.chain)
    rows = 3
    q, tau = np.tile(0.5 * (robot.lower + robot.upper), (rows, 1)), np.zeros((rows, robot.n))
    tau[1, -1] = robot.max_effort[-1] * (1 + 0.5 * LIMIT_TOL)  # hex_y: 3000 N + 1.5 mN
    zeros = np.zeros(rows)

    def check():
        traj = Trajectory("x", robot.names, zeros, zeros, zeros, q, np.zeros_like(q), np.zeros_like(q), tau)
        return limit_violations(traj, robot)

    assert check() == {}
    tau[1, -1] = robot.max_effort[-1] * (1 + 2 * LIMIT_TOL)
    tau[2, 0] = -robot.max_effort[0] * 1.01  # the rail, 1 % over, negative
    q[0, 1] = robot.upper[1] + 0.01  # the shoulder 0.01 rad beyond its range (of 4.7 rad: 2e-3 of it)
    out = check()
    assert out["effort"][robot.names[-1]] == pytest.approx(2 * LIMIT_TOL * robot.max_effort[-1], rel=1e-6)
    assert out["effort"][robot.names[0]] == pytest.approx(0.01 * robot.max_effort[0], rel=1e-9)
    assert out["position"] == {robot.names[1]: pytest.approx(0.01, rel=1e-9)} and "speed" not in out
