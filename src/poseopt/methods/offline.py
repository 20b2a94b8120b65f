"""The whole task as one NLP (``--horizon full``): the optimum for the timing law, against which
the receding horizon is measured.

The NLP is the horizon NLP over every interval the receding-horizon run applied (the path and
the settling after it), without a terminal cost (nothing is left after it; with ``objective =
"spent"`` the credit of what is stored at the end) and with the same bounds and rest
requirement.  It has local optima (an arm that ends high or low, for one), so it is solved by
IPOPT from several starts (:data:`STARTS`): the receding-horizon run's plan, the pseudo-inverse
IK along the whole path with holding torques, and the start pose held still; the best converged
one by the objective is kept, and every start's outcome is reported.  The receding horizon's gap
is measured against that best, in the energy spent (E - dV) and in E.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any

import numpy as np

from poseopt.config.settings import MPPOSettings
from poseopt.ik.common import IKTerms
from poseopt.methods.assemble import assemble
from poseopt.methods.mppo import mppo
from poseopt.model.drives import DriveModel
from poseopt.model.robot import Robot
from poseopt.mpc.fixed_timing import FixedTiming
from poseopt.mpc.guesses import holding_torques
from poseopt.mpc.stats import RecedingRun
from poseopt.ocp.horizon_nlp import HorizonNLP
from poseopt.ocp.transcription import build_horizon_nlp
from poseopt.path.spline import ReferencePath
from poseopt.path.timing import TimingLaw
from poseopt.runtime.interrupt import trap
from poseopt.solvers.base import Solution
from poseopt.solvers.ipopt import IpoptSolver
from poseopt.trajectory import CollocationTrajectory

STARTS = ("receding", "ik", "held")  # the offline solve's initial guesses (module doc)


def _guesses(full: HorizonNLP, mpc: CollocationTrajectory, task: FixedTiming, q0: np.ndarray) -> dict[str, np.ndarray]:
    """The initial guesses of :data:`STARTS` for the whole-task NLP ``full``."""
    steps, d, n = full.N, full.d, full.n
    tau_rows = mpc.tau[1:].reshape(steps, d, n)
    receding = full.pack(mpc.states[:, 1:, :], tau_rows if full.n_torques == d else tau_rows[:, :1, :])
    x0 = mpc.states[0, 0]
    ik = task.cold_guess(IKTerms(full.robot), x0, 0.0)
    q_held = np.tile(q0, (steps, d, 1))
    held = full.pack(np.concatenate([q_held, np.zeros_like(q_held)], axis=2), holding_torques(full, q_held))
    return {"receding": receding, "ik": ik, "held": held}


def _energies(full: HorizonNLP, trajectory: CollocationTrajectory) -> tuple[float, float]:
    """(E, E - dV) [J] of a collocation trajectory: the quadrature of P_w, and less the change of V."""
    energy = float(trajectory.weights @ full.drives.evaluate(trajectory.tau, trajectory.qd)["P_w"])
    v = full.robot.potential(trajectory.q[[0, -1]])
    return energy, energy - float(v[1] - v[0])


def _as_run(full: HorizonNLP, sol: Solution, x0: np.ndarray, mpc: CollocationTrajectory) -> RecedingRun:
    """An offline solution in the form of a receding-horizon run (one "step" of every interval)."""
    xs, us = full.unpack(sol.x)
    run = RecedingRun()
    starts = np.vstack([x0[None, :], xs[:-1, -1]])
    run.states = [np.vstack([starts[k][None, :], xs[k]]) for k in range(full.N)]
    run.torques = [us[k] for k in range(full.N)]
    run.stats.status[sol.detail] += 1
    run.stats.step_seconds, run.stats.iterations = [sol.seconds], [sol.iterations]
    run.at_rest = bool(np.all(np.abs(xs[-1, -1, full.n :]) < 1e-6))
    run.settle_time = mpc.info["settle_time_s"]
    run.path_end_time = mpc.info["path_end_s"]  # the same timing law: done when the receding run was
    if not sol.success:
        run.stats.unconverged_steps = [0]
        run.stats.fallback_steps = [0]
    return run


def mppo_offline(
    robot: Robot,
    drives: DriveModel,
    path: ReferencePath,
    timing: TimingLaw,
    q0: np.ndarray,
    settings: MPPOSettings,
    method: str = "mppo",
) -> CollocationTrajectory:
    """Offline MPPO: the receding-horizon run, then the whole task as one NLP from every start of
    :data:`STARTS` (module doc); the best converged solution as the trajectory (the receding run's
    plan's own solve if none converged, flagged unconverged), every start's outcome in
    ``offline_starts`` and the receding horizon's gap to the best.  Ctrl-C during the offline
    solves keeps the receding-horizon result (status "interrupted")."""
    started = time.perf_counter()
    mpc = mppo(robot, drives, path, timing, q0, settings, method=method)
    if mpc.info["status"] == "interrupted":
        return mpc
    end = "stored" if settings.objective == "spent" else "none"
    full = build_horizon_nlp(robot, drives, dataclasses.replace(settings, horizon=len(mpc.states), terminal_cost=end))
    task = FixedTiming(full, path, timing, end_pose=q0 if settings.cyclic else None)
    x0 = mpc.states[0, 0]
    p, lbx, ubx = task.step(x0, 0.0, -np.asarray(robot.gravity(q0)).ravel(), None)
    solver = IpoptSolver(full, {"max_iter": settings.cold_max_iter, "max_cpu_time": settings.cold_max_time})
    solutions: dict[str, Solution] = {}
    with trap() as ctrl_c:
        for name, guess in _guesses(full, mpc, task, q0).items():
            if ctrl_c.requested:  # (Ctrl-C since the receding loop ended, or during a start)
                break
            with ctrl_c.abortable():
                solutions[name] = solver.solve(guess, p, lbx, ubx)
    if ctrl_c.requested:  # keep the finished receding-horizon result, and say the offline solve was stopped
        mpc.info.update({"status": "interrupted", "horizon": "full (interrupted: receding-horizon result)"})
        return mpc
    converged = [name for name in STARTS if solutions[name].success]
    best = min(converged, key=lambda name: full.cost(solutions[name].x, p)) if converged else "receding"
    trajectories = {
        name: assemble(full, _as_run(full, sol, x0, mpc), timing.s, lambda t: timing.evaluate(t)[1], method, 0.0)
        for name, sol in solutions.items()
    }
    trajectory = trajectories[best]
    trajectory.info["solve_time_s"] = time.perf_counter() - started
    e_mpc, spent_mpc = _energies(full, mpc)
    e_full, spent_full = _energies(full, trajectory)
    starts: list[dict[str, Any]] = []
    for name, sol in solutions.items():
        energy, spent = _energies(full, trajectories[name])
        starts.append(
            {
                "start": name,
                "status": sol.detail,
                "iterations": sol.iterations,
                "seconds": sol.seconds,
                "cost_J": full.cost(sol.x, p),
                "energy_J": energy,
                "energy_spent_J": spent,
            }
        )
    trajectory.info.update(
        {
            "horizon": "full",
            "offline_starts": starts,  # each start's outcome, in the order of STARTS
            "offline_best_start": best if converged else None,  # None: no start converged
            "energy_mpc_J": e_mpc,
            "energy_full_J": e_full,
            "energy_spent_mpc_J": spent_mpc,
            "energy_spent_full_J": spent_full,
            # the gaps; ratios only where they mean something (E can be negative: a run that ends low)
            "spent_mpc_minus_spent_full_J": spent_mpc - spent_full,
            "spent_mpc_over_spent_full": spent_mpc / spent_full if spent_full > 0.0 else None,
            "E_mpc_minus_E_full_J": e_mpc - e_full,
            "E_mpc_over_E_full": e_mpc / e_full if e_full > 0.0 else None,
            "mpc_solver_status": mpc.info["solver_status"],
            "mpc_step_ms": mpc.info["step_ms"],
            "mpc_solve_time_s": mpc.info["solve_time_s"],
            "offline_solve_time_s": sum(sol.seconds for sol in solutions.values()),
        }
    )
    return trajectory


__all__ = ["STARTS", "mppo_offline"]
