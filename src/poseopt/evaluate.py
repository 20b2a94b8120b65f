"""Figures of merit of a trajectory: one code path for every method, so comparisons are fair.

- energy E = integral of P_w dt (eq. 5.21) with the trajectory's own quadrature, split into the
  loss part (tau' Ka tau) and the mechanical part (tau' Kb qd);
- the change of potential energy dV = V(q_end) - V(q_start), which a method can "earn" by ending
  lower, and the energy without regeneration (each drive's power clipped at zero, as drives that
  burn braking energy in a resistor) -- the spec's "Energy accounting";
- the tracking error e(t) = |p(s(t)) - h(q(t))| and its RMSE (eq. 5.19-5.20), at the samples and
  on a dense grid between them;
- how far the motion leaves the joint ranges, speed and effort limits (0 where it does not).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from poseopt.model.drives import DriveModel
from poseopt.model.robot import Robot
from poseopt.path.spline import ReferencePath
from poseopt.trajectory import Trajectory

DENSE_PER_INTERVAL = 10


@dataclass(frozen=True)
class Evaluation:
    P_w: np.ndarray  # (N,) [W]
    P_loss: np.ndarray
    P_mech: np.ndarray
    energy_J: float
    energy_loss_J: float
    energy_mech_J: float
    energy_potential_change_J: float
    energy_no_regen_J: float
    tcp: np.ndarray  # (N, task_dim) h(q)
    p_ref: np.ndarray  # (N, task_dim) p(s)
    error: np.ndarray  # (N,) e(t) [m]
    rmse_m: float
    max_error_m: float
    t_dense: np.ndarray
    error_dense: np.ndarray
    rmse_dense_m: float
    max_error_dense_m: float
    limit_violations: dict[str, dict[str, float]]
    axis: np.ndarray | None = None  # (N, 3) the tool axis z(q), 3-D tool paths only
    axis_ref: np.ndarray | None = None  # (N, 3) a(s)
    axis_error: np.ndarray | None = None  # (N,) the angle between them [rad]
    max_axis_error_rad: float | None = None  # at the rows and dense

    def cumulative_energy(self, weights: np.ndarray, part: str = "P_w") -> np.ndarray:
        """E(t) at the samples (running sum of the quadrature); ``part="P_mech"``: its mechanical part."""
        return np.cumsum(weights * getattr(self, part))


def evaluate(
    traj: Trajectory,
    robot: Robot,
    drives: DriveModel,
    path: ReferencePath,
    dense_per_interval: int = DENSE_PER_INTERVAL,
) -> Evaluation:
    """The figures of merit of ``traj`` (module doc), the same code for every method.

    Args:
        traj: the trajectory; its own quadrature weights integrate the power.
        robot: the robot it ran on (its joints, in the trajectory's order).
        drives: that robot's drives.
        path: the reference path p(s) the trajectory's ``s`` refers to.
        dense_per_interval: times per interval between the rows at which the error is evaluated.

    Returns:
        Powers [W] per row, energies [J], the tracking error [m] at the rows and dense, and the
        limits exceeded (joint, largest excess in the joint's unit).
    """
    w = traj.quadrature_weights()
    power = drives.evaluate(traj.tau, traj.qd)
    p_ref = path.position(traj.s)
    h = robot.tcp(traj.q)
    tcp = h[:, : p_ref.shape[1]]  # (a 3-D robot's h(q) goes on with the tool axis)
    error = np.linalg.norm(p_ref - tcp, axis=1)
    t_dense = traj.dense_times(dense_per_interval)
    q_dense, s_dense = traj.sample(t_dense)
    h_dense = robot.tcp(q_dense)
    error_dense = np.linalg.norm(path.position(s_dense) - h_dense[:, : p_ref.shape[1]], axis=1)
    potential = robot.potential(traj.q[[0, -1]])
    axes = {}
    if hasattr(path, "axis"):  # a tool path: the tool axis too
        axis_ref = path.axis(traj.s)
        axis_error = _angle(h[:, 3:6], axis_ref)
        dense = _angle(h_dense[:, 3:6], path.axis(s_dense))
        axes = {
            "axis": h[:, 3:6],
            "axis_ref": axis_ref,
            "axis_error": axis_error,
            "max_axis_error_rad": float(max(axis_error.max(), dense.max())),
        }
    return Evaluation(
        P_w=power["P_w"],
        P_loss=power["P_loss"],
        P_mech=power["P_mech"],
        energy_J=float(w @ power["P_w"]),
        energy_loss_J=float(w @ power["P_loss"]),
        energy_mech_J=float(w @ power["P_mech"]),
        energy_potential_change_J=float(potential[1] - potential[0]),
        energy_no_regen_J=float(w @ np.clip(power["P_joint"], 0.0, None).sum(axis=1)),
        tcp=tcp,
        p_ref=p_ref,
        error=error,
        rmse_m=float(np.sqrt(np.mean(error**2))),  # eq. (5.20)
        max_error_m=float(error.max()),
        t_dense=t_dense,
        error_dense=error_dense,
        rmse_dense_m=float(np.sqrt(np.mean(error_dense**2))),
        max_error_dense_m=float(error_dense.max()),
        limit_violations=limit_violations(traj, robot),
        **axes,
    )


def _angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The angle between unit vectors, row by row [rad] (atan2 of |a x b| and a.b: exact near 0)."""
    return np.arctan2(np.linalg.norm(np.cross(a, b), axis=1), np.sum(a * b, axis=1))


LIMIT_TOL = 1e-6  # an excess below this share of a limit (of a range's width) is the solvers' tolerance


def limit_violations(traj: Trajectory, robot: Robot) -> dict[str, dict[str, float]]:
    """Largest excess over each limit, per joint; only the limits exceeded by more than LIMIT_TOL
    of the limit (IPOPT's constraint tolerance on the dynamics is 1e-6 of the largest effort: an
    excess of 2e-7 N over 3 kN is rounding, and which side of zero it falls on changes with the
    CPU)."""
    out: dict[str, dict[str, float]] = {}
    checks = {
        "position": (np.maximum(traj.q - robot.upper, robot.lower - traj.q), robot.upper - robot.lower),
        "speed": (np.abs(traj.qd) - robot.max_speed, robot.max_speed),
        "effort": (np.abs(traj.tau) - robot.max_effort, robot.max_effort),
    }
    for kind, (excess, limit) in checks.items():
        worst = excess.max(axis=0)
        scale = np.where(np.isfinite(limit), np.abs(limit), 1.0)
        bad = {name: float(v) for name, v, c in zip(robot.names, worst, scale) if v > LIMIT_TOL * max(c, 1e-3)}
        if bad:
            out[kind] = bad
    return out
