"""Guesses for a horizon's plan: the pseudo-inverse IK along its references (cold starts), the
holding torques, and a shifted plan's new last interval moved on along the path."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from poseopt.ik.common import IKTerms, converge_pose

if TYPE_CHECKING:
    from poseopt.ocp.horizon_nlp import HorizonNLP


def ik_states(
    nlp: HorizonNLP, terms: IKTerms, x0: np.ndarray, references: np.ndarray, t0: float
) -> tuple[np.ndarray, np.ndarray]:
    """Pseudo-inverse IK through the horizon's references: q and FD qd at the (N, d) collocation points."""
    n, d, big_n = nlp.n, nlp.d, nlp.N
    times = np.concatenate([[t0], nlp.collocation_times(t0).ravel()])
    q = np.empty((len(times), n))
    q[0] = x0[:n]
    for i, target in enumerate(references.reshape(-1, nlp.robot.reference_dim), start=1):
        q[i], _, _ = converge_pose(terms, q[i - 1], target, 1.0, 1e-10, 30, False)
    qd = np.gradient(q, times, axis=0, edge_order=2) if len(times) > 2 else np.zeros_like(q)
    return q[1:].reshape(big_n, d, n), qd[1:].reshape(big_n, d, n)


def extend_last_interval(nlp: HorizonNLP, terms: IKTerms, plan: np.ndarray, targets) -> np.ndarray:
    """Fill the shifted plan's last interval (a copy of the one before it) with a guess on the path.

    ``shift = "extend"`` (not the default).  The copy stands still while the reference moves on
    by one interval (4.7 mm at the reference feed), the largest residual a warm step starts
    from.  Here each collocation point of the new interval moves on from the interval's start at
    its velocity and is pulled onto its reference by IK within the joint ranges, with the torques
    of that motion.  (The residual drops from 4.66 to 0.17, scaled, but a step takes about 9 more
    IPOPT iterations: the shifted multipliers no longer fit the guess.)  ``targets(xs)`` gives the
    (d, reference_dim) references of the last interval from the extrapolated states xs (d, nx) (the
    task's; sMPPO's depend on s).
    """
    xs, us = nlp.unpack(np.array(plan, float))  # a copy: unpack's blocks are views
    n, h = nlp.n, nlp.settings.h
    start = xs[-2, -1] if nlp.N > 1 else xs[-1, -1]
    tau = nlp.colloc.tau[1:]
    new = np.tile(start, (nlp.d, 1))
    new[:, :n] = start[:n] + np.outer(tau * h, start[n : 2 * n])
    new = _extend_path_state(nlp, new, start, tau * h)
    robot = nlp.robot
    for j, target in enumerate(targets(new)):
        new[j, :n] = bounded_pose(terms, robot, new[j, :n], target)
    new[:, n : 2 * n] = np.clip(new[:, n : 2 * n], -robot.max_speed, robot.max_speed)
    # the torques that keep these velocities (qdd = 0): tau = c(q, qd) - g(q), eq. (2.1)
    tau = robot.inverse_dynamics(new[:, :n], new[:, n : 2 * n], np.zeros((nlp.d, n)))
    us[-1, :, :n] = np.clip(tau[nlp.d - nlp.n_torques :], -robot.max_effort, robot.max_effort)
    xs[-1] = new
    return nlp.pack(xs, us)


def bounded_pose(terms: IKTerms, robot, q: np.ndarray, target: np.ndarray, iterations: int = 10) -> np.ndarray:
    """Pseudo-inverse IK onto ``target`` within the joint ranges: a joint that reaches its limit
    stays there and the others take over (a guess outside the bounds is pushed back in by IPOPT,
    and off the path: the hexapod often works at its travel limit)."""
    q = np.clip(q, robot.lower, robot.upper)
    for _ in range(iterations):
        e, jac, _ = terms.tracking(q, target)
        e = e.ravel()
        if np.linalg.norm(e) < 1e-10:
            break
        free = ~(((q <= robot.lower) & (jac.T @ e < 0)) | ((q >= robot.upper) & (jac.T @ e > 0)))
        step = np.zeros_like(q)
        step[free] = np.linalg.pinv(jac[:, free]) @ e
        q = np.clip(q + step, robot.lower, robot.upper)
    return q


def _extend_path_state(nlp: HorizonNLP, new: np.ndarray, start: np.ndarray, dt: np.ndarray) -> np.ndarray:
    """sMPPO's s and sd moved on at the feed (s at most L, the feed 0 there)."""
    if not nlp.n_extra:
        return new
    i_s = 2 * nlp.n
    length = nlp.extra_bounds[0][1]
    new[:, i_s] = np.minimum(length, start[i_s] + start[i_s + 1] * dt)
    new[:, i_s + 1] = np.where(new[:, i_s] < length, start[i_s + 1], 0.0)
    return new


def holding_torques(nlp: HorizonNLP, q: np.ndarray) -> np.ndarray:
    """tau = -g(q) (at rest) at the (N, d) points q, as the NLP's torque values, within the limits."""
    big_n, d, n = q.shape
    holding = -np.asarray(nlp.robot.gravity.map(big_n * d)(q.reshape(-1, n).T)).T.reshape(big_n, d, n)
    us = holding[:, d - nlp.n_torques :, :]  # every collocation point, or the interval's end
    return np.clip(us, -nlp.robot.max_effort, nlp.robot.max_effort)


__all__ = ["bounded_pose", "extend_last_interval", "holding_torques", "ik_states"]
