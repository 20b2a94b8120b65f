"""Inverse-kinematics methods on a sampled time grid (paper Sect. 4).

Method A (:func:`pseudo_inverse_ik`): at every sample t_i the update of eq. (4.4) with W = I,

    q_{k+1} = q_k + alpha_0 J^+(q_k) e_k,   e_k = p_i - h(q_k)   (eq. 4.3-4.5),

iterated until |e_k| < tol, warm-started from the previous sample's pose.  Joint velocities
and accelerations come from finite differences of q(t_i) and the torques from the inverse
dynamics, as the paper does (Sect. 5).
"""
from __future__ import annotations

import time
from collections import Counter

import casadi as ca
import numpy as np

from poseopt.model import Robot
from poseopt.path import RampedFeed, ReferencePath
from poseopt.progress import progress
from poseopt.scenario import IKSettings
from poseopt.trajectory import Trajectory


def time_grid(duration: float, dt: float) -> np.ndarray:
    """Equal steps of at most ``dt`` from 0 to ``duration``, both included."""
    n = max(1, int(np.ceil(duration / dt - 1e-9)))
    return np.linspace(0.0, duration, n + 1)


def differentiate(q: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """qd and qdd of uniformly sampled q by second-order finite differences.

    Central differences inside, one-sided second-order formulas at the two ends.
    """
    dt = float(t[1] - t[0])
    qd = np.gradient(q, dt, axis=0, edge_order=2)
    qdd = np.empty_like(q)
    qdd[1:-1] = (q[2:] - 2 * q[1:-1] + q[:-2]) / dt**2
    if len(q) >= 4:
        qdd[0] = (2 * q[0] - 5 * q[1] + 4 * q[2] - q[3]) / dt**2
        qdd[-1] = (2 * q[-1] - 5 * q[-2] + 4 * q[-3] - q[-4]) / dt**2
    else:
        qdd[0], qdd[-1] = qdd[1], qdd[-2]
    return qd, qdd


def _residual_and_jacobian(robot: Robot) -> ca.Function:
    q, p = ca.SX.sym("q", robot.n), ca.SX.sym("p", 2)
    return ca.Function("e_J", [q, p], [p - robot.forward_kinematics(q), robot.jacobian(q)])


def pseudo_inverse_ik(robot: Robot, path: ReferencePath, timing: RampedFeed, q0: np.ndarray,
                      settings: IKSettings, method: str = "ik") -> Trajectory:
    """Method A: iterative pseudo-inverse IK with W = I (eq. 4.4) along the timing law."""
    started = time.perf_counter()
    t = time_grid(timing.duration, settings.dt)
    s, sd, _ = timing.evaluate(t)
    targets = path.position(s)
    e_and_j = _residual_and_jacobian(robot)
    q = np.empty((len(t), robot.n))
    qk = np.asarray(q0, float).copy()
    status: Counter[str] = Counter()
    iterations = np.zeros(len(t), int)
    for i in progress(range(len(t)), desc=f"{method}: samples", unit="sample"):
        for k in range(settings.max_iter + 1):
            e, jac = (np.asarray(x) for x in e_and_j(qk, targets[i]))
            e = e.ravel()
            if np.linalg.norm(e) < settings.tol:
                status["converged"] += 1
                break
            if k == settings.max_iter:
                status["max_iter"] += 1
                break
            # J_W^+ e with W = I: J' (J J')^-1 e, eq. (4.3)
            qk = qk + settings.alpha * jac.T @ np.linalg.solve(jac @ jac.T, e)
        iterations[i] = k
        q[i] = qk
    qd, qdd = differentiate(q, t)
    tau = robot.inverse_dynamics(q, qd, qdd)
    info = {
        "solve_time_s": time.perf_counter() - started,
        "solver_status": dict(status),
        "ik_iterations": {"median": float(np.median(iterations)), "max": int(iterations.max())},
        "dt_s": float(t[1] - t[0]),
    }
    return Trajectory(method, robot.names, t, s, sd, q, qd, qdd, tau, info=info)
