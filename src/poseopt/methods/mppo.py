"""Method C, MPPO (paper Sect. 5): the receding horizon along the scenario's timing law."""

from __future__ import annotations

import time

import numpy as np

from poseopt.config.settings import MPPOSettings
from poseopt.errors import SolverError
from poseopt.methods.assemble import assemble
from poseopt.model.drives import DriveModel
from poseopt.model.robot import Robot
from poseopt.mpc.fixed_timing import FixedTiming
from poseopt.mpc.loop import run_receding
from poseopt.mpc.stats import RecedingRun
from poseopt.mpc.task import HorizonTask
from poseopt.ocp.horizon_nlp import HorizonNLP
from poseopt.ocp.transcription import build_horizon_nlp
from poseopt.path.spline import ReferencePath
from poseopt.path.timing import TimingLaw
from poseopt.solvers.registry import horizon_solver
from poseopt.trajectory import CollocationTrajectory


def receding(nlp: HorizonNLP, task: HorizonTask, x0: np.ndarray, method: str) -> RecedingRun:
    """The settings' solver in the receding-horizon loop.

    Raises:
        SolverError: not even the first step could be applied (its status named; nothing saved).
        KeyboardInterrupt: Ctrl-C before the first step was applied.
    """
    run = run_receding(nlp, horizon_solver(nlp), task, x0, label=method)
    if not run.states:  # stopped before the first step was applied: nothing to keep
        if run.failed:
            raise SolverError(f"{method}: {run.failed}; nothing was saved")
        raise KeyboardInterrupt
    return run


def mppo(
    robot: Robot,
    drives: DriveModel,
    path: ReferencePath,
    timing: TimingLaw,
    q0: np.ndarray,
    settings: MPPOSettings,
    method: str = "mppo",
) -> CollocationTrajectory:
    """Method C from the pose ``q0`` at rest, along ``timing`` (``mpc/loop.py``).

    Args:
        robot, drives: the robot with all its joints (or without its additional ones) and their drives.
        path: p(s) [m]; timing: the timing law s(t) the TCP follows.
        q0: the start pose, on p(0).
        settings: the horizon NLP's, the solver's and the loop's settings.
        method: the name the trajectory carries.

    Returns:
        Rows at t = 0 and every collocation point of the applied intervals, with their
        polynomials; its ``info`` the run's record for the summary (status, steps, solver counts).

    Raises:
        SolverError: not even the first step could be applied.
    """
    started = time.perf_counter()
    nlp = build_horizon_nlp(robot, drives, settings)
    task = FixedTiming(nlp, path, timing, end_pose=q0 if settings.cyclic else None)
    run = receding(nlp, task, np.concatenate([q0, np.zeros(robot.n)]), method)
    return assemble(nlp, run, timing.s, lambda t: timing.evaluate(t)[1], method, time.perf_counter() - started)


__all__ = ["mppo", "receding"]
