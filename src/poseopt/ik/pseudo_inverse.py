"""Method A (paper Sect. 4): at every sample t_i the update of eq. (4.4) with W = I,

    q_{k+1} = q_k + alpha_0 J^+(q_k) e_k,   e_k = p_i - h(q_k)   (eq. 4.3-4.5),

iterated until |e_k| < tol, warm-started from the previous sample's pose.  Joint velocities
and accelerations come from finite differences of q(t_i) and the torques from the inverse
dynamics, as the paper does (Sect. 5).
"""

from __future__ import annotations

import time
from collections import Counter

import numpy as np

from poseopt.config.settings import IKSettings
from poseopt.ik.common import IKTerms, converge_pose, sampled_trajectory, time_grid
from poseopt.model.robot import Robot
from poseopt.path.spline import ReferencePath
from poseopt.path.timing import TimingLaw
from poseopt.runtime.interrupt import trap
from poseopt.runtime.progress import progress
from poseopt.trajectory import Trajectory


def pseudo_inverse_ik(
    robot: Robot, path: ReferencePath, timing: TimingLaw, q0: np.ndarray, settings: IKSettings, method: str = "ik"
) -> Trajectory:
    """Method A: iterative pseudo-inverse IK with W = I (eq. 4.4) along the timing law.

    Args:
        robot: the robot (A runs on the one without the additional kinematics).
        path: p(s) [m]; timing: s(t), whose duration the samples cover every ``settings.dt`` [s].
        q0: the start pose, on p(0).
        settings: step size, tolerance [m] and iterations per sample.
        method: the name the trajectory carries.

    Returns:
        The sampled trajectory (q, finite-difference qd and qdd, inverse-dynamics tau); status
        "degraded" where a sample did not converge, "interrupted" on Ctrl-C (the samples done).
    """
    started = time.perf_counter()
    t = time_grid(timing.duration, settings.dt)
    s, sd, _ = timing.evaluate(t)
    targets = path.reference(s)
    terms = IKTerms(robot)
    q = np.empty((len(t), robot.n))
    qk = np.asarray(q0, float).copy()
    status: Counter[str] = Counter()
    iterations = np.zeros(len(t), int)
    done = 0
    with trap() as ctrl_c:
        for i in progress(range(len(t)), desc=f"{method}: samples", unit="sample"):
            if ctrl_c.requested:
                break
            qk, iterations[i], ok = converge_pose(
                terms, qk, targets[i], settings.alpha, settings.tol, settings.max_iter, False
            )
            status["converged" if ok else "max_iter"] += 1
            q[i] = qk
            done = i + 1
    return sampled_trajectory(robot, method, t, s, sd, q, started, status, iterations, done)
