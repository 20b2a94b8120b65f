"""Method B, energy IK (paper eq. 4.6-4.15): the pseudo-inverse IK weighted by the mass matrix,
plus a nullspace motion that lowers the gravitational load w(q) = g'g (see :func:`energy_ik`)."""

from __future__ import annotations

import time
from collections import Counter

import numpy as np

from poseopt.config.settings import EnergyIKSettings
from poseopt.ik.common import IKTerms, converge_pose, sampled_trajectory, time_grid, weighted_pseudo_inverse
from poseopt.model.robot import Robot
from poseopt.path.spline import ReferencePath
from poseopt.path.timing import TimingLaw
from poseopt.runtime.interrupt import trap
from poseopt.runtime.progress import progress
from poseopt.trajectory import Trajectory


def nullspace_descent(jac: np.ndarray, mass: np.ndarray, grad_w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The descent direction of w inside the nullspace of J, and the projector P.

    P = I - J_M^+ J (eq. 4.6 with W = M) is an M-orthogonal projector: not symmetric, so
    -P dw/dq is *not* in general a descent direction of w.  -P M^-1 dw/dq is: P M^-1 is
    symmetric positive semi-definite, so dw/dq' (-P M^-1 dw/dq) <= 0, and J P = 0 keeps the TCP
    still to first order.  (It is the steepest descent of w in the kinetic-energy metric M,
    projected onto the self-motion.)
    """
    m_inv = np.linalg.inv(mass)
    projector = np.eye(len(grad_w)) - weighted_pseudo_inverse(jac, m_inv) @ jac
    return -projector @ m_inv @ grad_w, projector


def _secondary_cost(terms: IKTerms, q: np.ndarray, w_ref: float) -> tuple[np.ndarray, np.ndarray]:
    """Gradient and Hessian of w(q)/w_ref + barrier(q): the load, kept off the joint limits."""
    _, gw, hw = terms.load(q)
    _, gb, hb = terms.barrier(q)
    return gw.ravel() / w_ref + gb.ravel(), hw / w_ref + hb


def _model_minimiser(d: np.ndarray, grad: np.ndarray, hess: np.ndarray, speed_cap: np.ndarray) -> np.ndarray:
    """t* d, the minimiser of the quadratic model along the descent direction d.

    Where the model is not convex along d, the step is as long as the speed cap allows in 1 s.
    """
    slope, curvature = float(grad @ d), float(d @ hess @ d)
    if slope >= 0.0 or not np.any(d):
        return np.zeros_like(d)
    if curvature > 0.0:
        return (-slope / curvature) * d
    return d * _speed_scale(d, speed_cap)


def _speed_scale(v: np.ndarray, cap: np.ndarray) -> float:
    """The largest factor <= 1 that keeps |v_j| <= cap_j."""
    return float(min(1.0, np.min(cap / np.maximum(np.abs(v), 1e-300))))


def _stopping_speed(distance: np.ndarray, accel: np.ndarray, dt: float) -> np.ndarray:
    """The largest speed v from which steps of v dt, then slowing by a dt per step, stop within d.

    The discrete form of v = sqrt(2 a d): v dt + (v - a dt) dt + ... <= d.
    """
    step = accel * dt
    return step * (np.sqrt(0.25 + 2.0 * np.maximum(distance, 0.0) / (step * dt)) - 0.5)


def _within_bounds(
    v_null: np.ndarray,
    v_primary: np.ndarray,
    jac: np.ndarray,
    q: np.ndarray,
    robot: Robot,
    accel: np.ndarray,
    dt: float,
) -> np.ndarray:
    """The nullspace velocity nearest to ``v_null`` that keeps the total joint velocity in bounds.

    Bounds per joint: |qd_j| <= max speed, and qd_j towards a limit at distance d no faster than
    sqrt(2 a_j d) (it can still stop there).  Where ``v_null`` already satisfies them (almost
    always) it is returned unchanged; otherwise it is projected, in nullspace coordinates, onto
    the intersection of the half-spaces (Dykstra's algorithm).  Infeasible bounds (the primary
    task alone breaks them) leave the closest point found; the evaluation reports the excess.
    """
    safety = 1e-4 * (robot.upper - robot.lower)  # covers the first-order estimate of v_primary
    upper = np.minimum(robot.max_speed, _stopping_speed(robot.upper - safety - q, accel, dt))
    lower = np.maximum(-robot.max_speed, -_stopping_speed(q - robot.lower - safety, accel, dt))
    total = v_primary + v_null
    if np.all(total <= upper) and np.all(total >= lower):
        return v_null
    basis = np.linalg.svd(jac)[2][jac.shape[0] :].T  # orthonormal basis of null(J), (n, r)
    rows = np.vstack([basis, -basis])  # rows a_k of a_k' c <= b_k
    bound = np.concatenate([upper - v_primary, v_primary - lower])
    c = basis.T @ v_null
    corrections = np.zeros_like(rows)
    norms = np.maximum(np.sum(rows**2, axis=1), 1e-300)
    for _ in range(200):
        previous = c.copy()
        for k in range(len(rows)):
            y = c + corrections[k]
            c = y - max(0.0, float(rows[k] @ y - bound[k])) / norms[k] * rows[k]
            corrections[k] = y - c
        if np.max(np.abs(c - previous)) < 1e-12:
            break
    return basis @ c


def energy_ik(
    robot: Robot,
    path: ReferencePath,
    timing: TimingLaw,
    q0: np.ndarray,
    settings: EnergyIKSettings,
    method: str = "energy-ik",
) -> Trajectory:
    """Method B: energy IK, eq. (4.15), as a rate- and range-limited descent of w = g'g.

    At each sample, before the primary task is converged with J_M^+ (W = M, eq. 4.14-4.15):

    1. d = -P M^-1 dw/dq, the nullspace descent direction (see :func:`nullspace_descent`);
    2. its length normalised by the curvature of w along it, t* = -(dw/dq'd)/(d'H_w d): t* d is
       the minimiser of the quadratic model of w along d, so no gain has to match the scale of
       w (the "normalised gradient" the paper found it needed);
    3. a nullspace velocity k0 t* d [1/s]: the pose relaxes towards the nullspace minimum with
       time constant 1/k0, capped at ``speed_fraction`` of every joint's max speed, changing by
       at most that per ``accel_time`` (no jumps in q-dot, so no torque spikes);
    4. the nullspace velocity nearest to that which keeps every joint's total velocity (primary
       task + nullspace) within its max speed and slow enough to stop before its limit at that
       deceleration (:func:`_within_bounds`);
    5. applied scaled by the timing law's motion envelope (its ramps: 0 at the start and the end,
       1 at the constant feed), so that B starts and ends at rest as the path does.

    The descent is of w(q)/w(q0) + b(q): the load relative to the start pose's, plus a barrier
    that is zero inside the ranges and rises to 10 across their outer ``range_margin`` share, so
    the nullspace motion also holds every joint off its limits against the primary task.

    k0 = 0 leaves only the M-weighted IK (minimum kinetic energy motion, eq. 4.14).

    Args:
        robot: the robot (B runs on the one without the additional kinematics).
        path: p(s) [m]; timing: s(t), sampled every ``settings.dt`` [s]; its motion envelope
            scales the nullspace motion.
        q0: the start pose, on p(0).
        settings: the gains (k0 [1/s], speed_fraction, accel_time [s], range_margin), step size,
            tolerance [m] and iterations per sample.
        method: the name the trajectory carries.

    Returns:
        As :func:`~poseopt.ik.pseudo_inverse.pseudo_inverse_ik`, with the gains in ``info``.
    """
    started = time.perf_counter()
    t = time_grid(timing.duration, settings.dt)
    dt = float(t[1] - t[0])
    s, sd, _ = timing.evaluate(t)
    envelope = timing.motion_envelope(t)  # the nullspace motion starts and ends at rest with the path
    targets = path.reference(s)
    terms = IKTerms(robot, settings.range_margin)
    speed_cap = settings.speed_fraction * robot.max_speed  # [m/s] or [rad/s]
    accel_cap = speed_cap / settings.accel_time  # [m/s^2] or [rad/s^2]
    w_ref = max(terms.load(q0)[0].item(), 1e-12)  # w is used relative to the start pose's load
    q = np.empty((len(t), robot.n))
    qk = np.asarray(q0, float).copy()
    v_null = np.zeros(robot.n)
    status: Counter[str] = Counter()
    iterations = np.zeros(len(t), int)
    done = 0
    with trap() as ctrl_c:
        for i in progress(range(len(t)), desc=f"{method}: samples", unit="sample"):
            if ctrl_c.requested:
                break
            e, jac, mass = terms.tracking(qk, targets[i])
            jac_m = weighted_pseudo_inverse(jac, np.linalg.inv(mass))
            projector = np.eye(robot.n) - jac_m @ jac
            v_target = np.zeros(robot.n)
            if settings.k0 > 0.0:
                grad, hess = _secondary_cost(terms, qk, w_ref)
                d, _ = nullspace_descent(jac, mass, grad)
                v_target = settings.k0 * _model_minimiser(d, grad, hess, speed_cap)
                v_target *= _speed_scale(v_target, speed_cap)
            v_prev = projector @ v_null  # last sample's nullspace motion, in the current nullspace
            change = (v_target - v_prev) * min(1.0, dt / settings.accel_time)  # first-order low-pass ...
            v_null = projector @ (v_prev + np.clip(change, -accel_cap * dt, accel_cap * dt))  # ... acceleration-capped
            # Hard bounds on the total joint velocity (primary task + nullspace motion): within the
            # max speed, and slow enough to brake before each joint limit at the nullspace deceleration.
            v_primary = jac_m @ e.ravel() / dt
            v_null = _within_bounds(v_null, v_primary, jac, qk, robot, accel_cap, dt)
            v_applied = _within_bounds(envelope[i] * v_null, v_primary, jac, qk, robot, accel_cap, dt)
            qk = qk + v_applied * dt
            qk, iterations[i], ok = converge_pose(
                terms, qk, targets[i], settings.alpha, settings.tol, settings.max_iter, True
            )
            status["converged" if ok else "max_iter"] += 1
            q[i] = qk
            done = i + 1
    gains = {
        "alpha": settings.alpha,
        "k0": settings.k0,
        "speed_fraction": settings.speed_fraction,
        "accel_time": settings.accel_time,
        "range_margin": settings.range_margin,
    }
    return sampled_trajectory(robot, method, t, s, sd, q, started, status, iterations, done, gains=gains)
