"""The methods of the paper by their CLI names, each turning a scenario into a
:class:`~poseopt.trajectory.Trajectory`.

Each entry says which robot the method uses ("reduced": without the additional kinematics;
"full": all joints), whether it follows the scenario's timing law or optimises its own, and how
to run it.  A new method is one :class:`MethodSpec` entry.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from poseopt.config.scenario import Scenario
from poseopt.ik.energy import energy_ik
from poseopt.ik.pseudo_inverse import pseudo_inverse_ik
from poseopt.methods.mppo import mppo
from poseopt.methods.offline import mppo_offline
from poseopt.methods.smppo import smppo
from poseopt.model.robot import Robot
from poseopt.path.contour import ProgramFeed
from poseopt.path.timing import FeedOptions
from poseopt.trajectory import Trajectory

Solve = Callable[[Scenario, Robot, np.ndarray], Trajectory]  # (scenario, robot, start pose) -> trajectory


@dataclass(frozen=True)
class MethodSpec:
    name: str  # the CLI name
    label: str  # the paper's letter and name
    robot: str  # "reduced" | "full"
    solve: Solve
    solve_offline: Solve | None = None  # --horizon full
    timing: str = "reference"  # "reference": follows the scenario's timing law; "optimised": its own
    receding: bool = False  # a receding-horizon run (minutes on the reference, where the others take seconds)
    settings: tuple[str, ...] = ()  # the [methods.X] tables it reads (its own name where empty)

    def reads(self, field: str) -> bool:
        """Whether a scenario field (a dotted name) can change this method's result: every field
        but the ``methods.X`` tables it does not read."""
        parts = field.split(".")
        return parts[0] != "methods" or len(parts) < 2 or parts[1] in (self.settings or (self.name,))


def _c(method: str, offline: bool = False) -> Solve:
    run = mppo_offline if offline else mppo
    return lambda sc, robot, q0: run(robot, sc.drives_for(robot), sc.path, sc.timing, q0, sc.mppo, method=method)


METHODS: dict[str, MethodSpec] = {
    "ik": MethodSpec(
        "ik",
        "A: IK",
        "reduced",
        lambda sc, robot, q0: pseudo_inverse_ik(robot, sc.path, sc.timing, q0, sc.ik, method="ik"),
    ),
    "energy-ik": MethodSpec(
        "energy-ik",
        "B: Energy IK",
        "reduced",
        lambda sc, robot, q0: energy_ik(robot, sc.path, sc.timing, q0, sc.energy_ik, method="energy-ik"),
    ),
    "mppo": MethodSpec("mppo", "C: MPPO", "full", _c("mppo"), _c("mppo", offline=True), receding=True),
    # The same MPPO without the hexapod: separates what the horizon saves from what the hexapod saves.
    "mppo-3joint": MethodSpec(
        "mppo-3joint",
        "C: MPPO, 3 joints",
        "reduced",
        _c("mppo-3joint"),
        _c("mppo-3joint", offline=True),
        receding=True,
        settings=("mppo",),
    ),
    "smppo": MethodSpec(
        "smppo",
        "D: sMPPO",
        "full",
        lambda sc, robot, q0: smppo(
            robot,
            sc.drives_for(robot),
            sc.path,
            q0,
            sc.smppo,
            method="smppo",
            **smppo_task(sc),
        ),
        timing="optimised",
        receding=True,
        settings=("mppo", "smppo"),  # [methods.smppo] starts from [methods.mppo]
    ),
}


def compared(scenario: Scenario) -> list[str]:
    """The methods ``compare`` runs on a scenario: every one, but "mppo-3joint" where the robot has
    no additional joints (it would be "mppo" itself)."""
    same_as_full = not scenario.additional_joints
    return [m for m, spec in METHODS.items() if not (spec.robot == "reduced" and spec.receding and same_as_full)]


def smppo_task(scenario) -> dict:
    """What D's task takes from the scenario beside its settings (``ScaledTiming``'s keywords):
    the program's feed, the law its cold guesses follow, and the deadline of ``finish =
    "duration"``."""
    duration = scenario.smppo.finish == "duration"
    return {
        "program_feed": program_feed(scenario),
        "start_law": scenario.timing if scenario.timing_spec.get("law") == "feed" or duration else None,
        "deadline": scenario.timing.duration if duration else None,
    }


def program_feed(scenario) -> ProgramFeed | None:
    """The program's F(s) that bounds D's feed, where the path programs feeds (G0 at the timing
    law's ``rapid_feed``, or its default under another law), at the feed override; with
    ``finish = "duration"`` at 100 % where the override is below it: the programmed F is the
    process's limit, and the override the operator's way of trading cycle time for it, which D
    done by that cycle time decides itself (C follows the overridden law; D may go up to F)."""
    layout = scenario.path.layout
    if layout is None:
        return None
    rapid = scenario.timing_spec.get("rapid_feed", FeedOptions.rapid_feed)
    override = scenario.timing_spec.get("feed_override", FeedOptions.feed_override)
    if scenario.smppo.finish == "duration":
        override = max(override, 1.0)
    return ProgramFeed.of(layout, rapid, override)


__all__ = ["METHODS", "MethodSpec", "compared", "program_feed", "smppo_task"]
