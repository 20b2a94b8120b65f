"""The methods of the paper, each turning a scenario into a :class:`~poseopt.trajectory.Trajectory`.

Each entry of :data:`METHODS` says which robot the method uses ("reduced": without the
additional kinematics; "full": all joints) and how to run it.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from poseopt.methods.ik import energy_ik, pseudo_inverse_ik
from poseopt.methods.mppo import mppo, mppo_offline
from poseopt.methods.smppo import smppo
from poseopt.model import Robot
from poseopt.scenario import Scenario
from poseopt.trajectory import Trajectory


@dataclass(frozen=True)
class MethodSpec:
    name: str  # the CLI name
    label: str  # the paper's letter and name
    robot: str  # "reduced" | "full"
    solve: Callable[[Scenario, Robot, np.ndarray], Trajectory]
    solve_offline: Callable[[Scenario, Robot, np.ndarray], Trajectory] | None = None  # --horizon full
    timing: str = "reference"  # "reference": follows the scenario's timing law; "optimised": its own
    receding: bool = False  # a receding-horizon run (minutes on the reference, where the others take seconds)


METHODS: dict[str, MethodSpec] = {
    "ik": MethodSpec(
        "ik", "A: IK", "reduced",
        lambda sc, robot, q0: pseudo_inverse_ik(robot, sc.path, sc.timing, q0, sc.ik, method="ik"),
    ),
    "energy-ik": MethodSpec(
        "energy-ik", "B: Energy IK", "reduced",
        lambda sc, robot, q0: energy_ik(robot, sc.path, sc.timing, q0, sc.energy_ik, method="energy-ik"),
    ),
    "mppo": MethodSpec(
        "mppo", "C: MPPO", "full",
        lambda sc, robot, q0: mppo(robot, sc.drives_for(robot), sc.path, sc.timing, q0, sc.mppo, method="mppo"),
        lambda sc, robot, q0: mppo_offline(robot, sc.drives_for(robot), sc.path, sc.timing, q0, sc.mppo, method="mppo"),
        receding=True,
    ),
    # The same MPPO without the hexapod: separates what the horizon saves from what the hexapod saves.
    "mppo-3joint": MethodSpec(
        "mppo-3joint", "C: MPPO, 3 joints", "reduced",
        lambda sc, robot, q0: mppo(robot, sc.drives_for(robot), sc.path, sc.timing, q0, sc.mppo, method="mppo-3joint"),
        lambda sc, robot, q0: mppo_offline(robot, sc.drives_for(robot), sc.path, sc.timing, q0, sc.mppo,
                                           method="mppo-3joint"),
        receding=True,
    ),
    "smppo": MethodSpec(
        "smppo", "D: sMPPO", "full",
        lambda sc, robot, q0: smppo(robot, sc.drives_for(robot), sc.path, q0, sc.smppo, method="smppo"),
        timing="optimised", receding=True,
    ),
}

__all__ = ["METHODS", "MethodSpec"]
