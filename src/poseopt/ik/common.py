"""What both inverse-kinematics methods share (paper Sect. 4): the time grid, finite differences,
the per-sample model terms, the weighted pseudo-inverse (eq. 4.3) and its iteration (eq. 4.4), and
the sampled trajectory with its inverse dynamics (as the paper evaluates B, Sect. 5)."""

from __future__ import annotations

import time
from collections import Counter

import casadi as ca
import numpy as np

from poseopt.model.robot import Robot
from poseopt.runtime.calls import DenseCall
from poseopt.trajectory import Trajectory, run_status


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


BARRIER_HEIGHT = 10.0  # barrier value at a joint limit, in units of the start pose's load w(q0)


class IKTerms:
    """The per-sample model terms both IK methods need, in one CasADi call each (on NumPy arrays:
    :class:`~poseopt.methods.calls.DenseCall`; each returns dense arrays of the outputs' shapes)."""

    def __init__(self, robot: Robot, range_margin: float = 0.0) -> None:
        q, r = ca.SX.sym("q", robot.n), ca.SX.sym("r", robot.reference_dim)
        g = robot.gravity(q)
        w = ca.dot(g, g)  # gravitational load, eq. (4.13)
        c = robot.servo_function(q, r)  # the task residual: h(q) - p for the TCP position
        # e = -c (the error p - h(q) of eq. 4.4) and J = dc/dq (dh/dq of eq. 4.3)
        self.tracking = DenseCall(ca.Function("e_J_M", [q, r], [-c, ca.jacobian(c, q), robot.mass_matrix(q)]))
        self.load = DenseCall(ca.Function("w", [q], [w, ca.gradient(w, q), ca.hessian(w, q)[0]]))
        # Joint-range barrier: zero inside, a cubic rising to BARRIER_HEIGHT across the outer
        # `range_margin` share of each range, so the nullspace descent pushes joints back from
        # their limits (w/w(q0) is of order 1, so the wall is ten times the whole load).
        zone = max(range_margin, 1e-9) * (robot.upper - robot.lower)
        depth = ca.fmax(0, ca.DM(robot.lower + zone) - q) + ca.fmax(0, q - ca.DM(robot.upper - zone))
        b = BARRIER_HEIGHT * ca.sum1((depth / ca.DM(zone)) ** 3)
        self.barrier = DenseCall(ca.Function("b", [q], [b, ca.gradient(b, q), ca.hessian(b, q)[0]]))


def weighted_pseudo_inverse(jac: np.ndarray, w_inv: np.ndarray) -> np.ndarray:
    """J_W^+ = W^-1 J' (J W^-1 J')^-1, eq. (4.3); pass W^-1 (I for A, M^-1 for B)."""
    wj = w_inv @ jac.T
    return wj @ np.linalg.inv(jac @ wj)


def converge_pose(
    terms: IKTerms, q: np.ndarray, target: np.ndarray, alpha: float, tol: float, max_iter: int, mass_weighted: bool
) -> tuple[np.ndarray, int, bool]:
    """Iterate q += alpha J_W^+ e until |e| < tol (eq. 4.4 with W = I, or the first term of 4.15)."""
    for k in range(max_iter + 1):
        e, jac, mass = terms.tracking(q, target)
        e = e.ravel()
        if np.linalg.norm(e) < tol:
            return q, k, True
        if k == max_iter:
            return q, k, False
        w_inv = np.linalg.inv(mass) if mass_weighted else np.eye(len(q))
        q = q + alpha * weighted_pseudo_inverse(jac, w_inv) @ e
    return q, max_iter, False  # pragma: no cover


MIN_SAMPLES = 4  # an interrupted run keeps its samples only from this many on (second-order differences)


def sampled_trajectory(
    robot: Robot,
    method: str,
    t: np.ndarray,
    s: np.ndarray,
    sd: np.ndarray,
    q: np.ndarray,
    started: float,
    status: Counter,
    iterations: np.ndarray,
    done: int,
    **extra: object,
) -> Trajectory:
    """Finite differences and inverse dynamics (as the paper evaluates B, Sect. 5), and the IK record.

    ``done`` samples were computed: fewer than ``len(t)`` when Ctrl-C stopped the loop, and the
    trajectory then covers those (status "interrupted"); with fewer than MIN_SAMPLES nothing is kept.
    """
    interrupted = done < len(t)
    if interrupted and done < MIN_SAMPLES:
        raise KeyboardInterrupt
    t, s, sd, q, iterations = t[:done], s[:done], sd[:done], q[:done], iterations[:done]
    qd, qdd = differentiate(q, t)
    tau = robot.inverse_dynamics(q, qd, qdd)
    info = {
        "status": run_status(interrupted, any(k != "converged" for k in status)),
        "solve_time_s": time.perf_counter() - started,
        "solver_status": dict(status),
        "ik_iterations": {"median": float(np.median(iterations)), "max": int(iterations.max())},
        "dt_s": float(t[1] - t[0]),
        **extra,
    }
    return Trajectory(method, robot.names, t, s, sd, q, qd, qdd, tau, info=info)
