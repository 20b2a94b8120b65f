"""Method D, sMPPO (paper Sect. 6): the receding horizon with the timing law optimised too."""

from __future__ import annotations

import time

import numpy as np

from poseopt.config.settings import SMPPOSettings
from poseopt.methods.assemble import assemble
from poseopt.methods.mppo import receding
from poseopt.model.drives import DriveModel
from poseopt.model.robot import Robot
from poseopt.mpc.scaled_timing import ScaledTiming
from poseopt.ocp.transcription import build_horizon_nlp
from poseopt.path.contour import ProgramFeed
from poseopt.path.spline import ReferencePath
from poseopt.path.timing import TimingLaw
from poseopt.trajectory import CollocationTrajectory


def smppo(
    robot: Robot,
    drives: DriveModel,
    path: ReferencePath,
    q0: np.ndarray,
    settings: SMPPOSettings,
    method: str = "smppo",
    program_feed: ProgramFeed | None = None,
    start_law: TimingLaw | None = None,
    deadline: float | None = None,
) -> CollocationTrajectory:
    """Method D: receding-horizon sMPPO from the pose ``q0`` at rest (``mpc/scaled_timing.py``).

    Args:
        robot, drives: the robot with all its joints and their drives.
        path: p(s) [m]; the timing law is the result's (its feed within the settings' limits).
        q0: the start pose, on p(0).
        settings: MPPO's settings and the time scaling's.
        method: the name the trajectory carries.
        program_feed: the program's feed F(s) where the path has one (G-code): sd stays below it.
        start_law: the program's feed law (``law = "feed"``), or the scenario's timing law with
            ``finish = "duration"``: D's cold guesses follow it.
        deadline: ``finish = "duration"``: the path done and at rest by then [s].

    Returns:
        As :func:`~poseopt.methods.mppo.mppo`, with s and sd from the collocated path states;
        the duration is part of the result (``duration_s``, ``path_end_s``).

    Raises:
        SolverError: not even the first step could be applied.
    """
    started = time.perf_counter()
    nlp = build_horizon_nlp(robot, drives, settings, path)
    x0 = np.concatenate([q0, np.zeros(robot.n), [0.0, 0.0]])
    task = ScaledTiming(
        nlp,
        path,
        settings,
        end_pose=q0 if settings.cyclic else None,
        program_feed=program_feed,
        start_law=start_law,
        deadline=deadline,
    )
    run = receding(nlp, task, x0, method)
    trajectory = assemble(nlp, run, None, None, method, time.perf_counter() - started)
    trajectory.info.update(
        {
            "timing_law": "optimised",
            "feed_weight": settings.feed_weight,
            "feed_limits_m_s": [settings.feed_min, settings.feed_max],
            "progress_weight": settings.progress_weight if settings.progress_weight is not None else "holding",
            "feed_max_reached_m_s": float(trajectory.sd.max()),
            "finish": settings.finish,
        }
    )
    if program_feed is not None:  # how far the feed went above the program's (by the bounds' look-ahead)
        over = trajectory.sd - program_feed.at(trajectory.s)
        trajectory.info["feed_limit"] = "program"
        trajectory.info["program_feed_exceeded_m_s"] = float(max(over.max(), 0.0))
    return trajectory


__all__ = ["smppo"]
