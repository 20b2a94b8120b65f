"""The Python API the CLI is a thin layer over.

import poseopt
scenario = poseopt.load_scenario("paper")
result = poseopt.run(scenario, "ik")
print(result.evaluation.energy_J, result.evaluation.rmse_m)
poseopt.write_result(result, "out/ik")
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from poseopt import __version__
from poseopt.config.scenario import Scenario
from poseopt.errors import PoseoptError
from poseopt.evaluate import Evaluation, evaluate
from poseopt.feasibility import check_reachable, check_speed, start_pose
from poseopt.methods.registry import METHODS
from poseopt.model.drives import DriveModel
from poseopt.model.robot import Robot
from poseopt.trajectory import Trajectory

# summary.json keys that come from the result itself; every other key is the method's ``info``
SUMMARY_KEYS = (
    "method",
    "scenario",
    "joints",
    "duration_s",
    "energy_J",
    "energy_loss_J",
    "energy_mech_J",
    "energy_potential_change_J",
    "energy_no_regen_J",
    "rmse_m",
    "max_error_m",
    "rmse_dense_m",
    "max_error_dense_m",
    "limit_violations",
    "samples",
    "poseopt_version",
    "scenario_digest",
)


@dataclass(frozen=True)
class Result:
    """A method's trajectory on a scenario, with its evaluation."""

    method: str
    scenario: Scenario
    robot: Robot
    drives: DriveModel
    trajectory: Trajectory
    evaluation: Evaluation

    def summary(self) -> dict[str, Any]:
        """The ``summary.json`` contents (spec, "Output files")."""
        ev, info = self.evaluation, self.trajectory.info
        out: dict[str, Any] = {
            "method": self.method,
            "scenario": self.scenario.name,
            "joints": self.robot.names,
            "duration_s": self.trajectory.duration,
            "energy_J": ev.energy_J,
            "energy_loss_J": ev.energy_loss_J,
            "energy_mech_J": ev.energy_mech_J,
            "energy_potential_change_J": ev.energy_potential_change_J,
            "energy_no_regen_J": ev.energy_no_regen_J,
            "rmse_m": ev.rmse_m,
            "max_error_m": ev.max_error_m,
            "rmse_dense_m": ev.rmse_dense_m,
            "max_error_dense_m": ev.max_error_dense_m,
            "limit_violations": ev.limit_violations,
            "samples": len(self.trajectory.t),
        }
        if ev.max_axis_error_rad is not None:  # a 3-D tool path
            out["max_axis_error_deg"] = float(np.degrees(ev.max_axis_error_rad))
        out.update(info)
        out["poseopt_version"] = __version__
        out["scenario_digest"] = self.scenario.digest
        return out


def robot_for(scenario: Scenario, method: str) -> Robot:
    """The robot a method runs on: without the additional kinematics for A and B."""
    return scenario.reduced_robot if METHODS[method].robot == "reduced" else scenario.robot


def check(scenario: Scenario, method: str) -> None:
    """Feasibility checks before solving: the feed against the speed limits, the start pose and
    the reachability of the whole path."""
    robot = robot_for(scenario, method)
    if METHODS[method].timing == "reference":  # sMPPO's feed is bounded, not demanded
        check_speed(scenario, robot)
    check_reachable(scenario, robot)


def run(scenario: Scenario, method: str, horizon: str = "receding") -> Result:
    """Check, solve and evaluate one method on a scenario.

    Args:
        scenario: a loaded scenario (:func:`poseopt.load_scenario`).
        method: a name of :data:`~poseopt.methods.registry.METHODS` ("ik", "energy-ik", "mppo",
            "mppo-3joint", "smppo").
        horizon: "receding", or "full" (C only): after the receding-horizon run, the whole task as
            one NLP from several starts (``methods/offline.py``).

    Returns:
        The trajectory and its evaluation (energy in J, errors in m, limit violations).

    Raises:
        PoseoptError: an unknown method, or "full" for a method without a receding horizon.
        FeasibilityError: the path or its feed is beyond the robot (before any solving).
        SolverError: not even the first receding-horizon step could be applied.
        KeyboardInterrupt: Ctrl-C before anything was done (after that, the result is returned
            with status "interrupted").
    """
    if method not in METHODS:
        raise PoseoptError(f"unknown method {method!r}; available: {', '.join(METHODS)}")
    spec = METHODS[method]
    if horizon == "full" and spec.solve_offline is None:
        raise PoseoptError(f"--horizon full needs a receding-horizon method (mppo, mppo-3joint), not {method!r}")
    robot = robot_for(scenario, method)
    check(scenario, method)
    q0 = start_pose(scenario, robot)
    solve = spec.solve_offline if horizon == "full" else spec.solve
    trajectory = solve(scenario, robot, q0)
    drives = scenario.drives_for(robot)
    return Result(method, scenario, robot, drives, trajectory, evaluate(trajectory, robot, drives, scenario.path))
