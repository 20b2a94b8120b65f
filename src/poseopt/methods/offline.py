"""The whole task as one NLP (``--horizon full``): the optimum for the timing law, against which
the receding horizon is measured."""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from poseopt.config.settings import MPPOSettings
from poseopt.methods.assemble import assemble
from poseopt.methods.mppo import mppo
from poseopt.model.drives import DriveModel
from poseopt.model.robot import Robot
from poseopt.mpc.stats import RecedingRun
from poseopt.ocp.transcription import build_horizon_nlp
from poseopt.path.spline import ReferencePath
from poseopt.path.timing import TimingLaw
from poseopt.runtime.interrupt import trap
from poseopt.solvers.ipopt import IpoptSolver
from poseopt.trajectory import CollocationTrajectory


def mppo_offline(
    robot: Robot,
    drives: DriveModel,
    path: ReferencePath,
    timing: TimingLaw,
    q0: np.ndarray,
    settings: MPPOSettings,
    method: str = "mppo",
) -> CollocationTrajectory:
    """Offline MPPO (``--horizon full``): the whole task as one NLP -- the optimum for this timing law.

    It is started from the receding-horizon solution (a cold start of the whole path was seen to
    stall in IPOPT's restoration phase), covers the same intervals (the path and the settling
    after it), has no terminal cost (nothing is left after it) and the same bounds and rest
    requirement.  Its summary reports both energies and E_mpc / E_full.
    """
    started = time.perf_counter()
    mpc = mppo(robot, drives, path, timing, q0, settings, method=method)
    if mpc.info["status"] == "interrupted":
        return mpc
    steps = len(mpc.states)
    # nothing after the task: no terminal cost, unless what is stored at its end counts (end_credit)
    end = "stored" if settings.end_credit == "stored" else "none"
    full = build_horizon_nlp(robot, drives, dataclasses.replace(settings, horizon=steps, terminal_cost=end))
    d, n = full.d, robot.n
    tau_rows = mpc.tau[1:].reshape(steps, d, n)
    guess = full.pack(mpc.states[:, 1:, :], tau_rows if full.n_torques == d else tau_rows[:, :1, :])
    x0 = mpc.states[0, 0]
    references = path.position(timing.s(full.collocation_times(0.0).ravel())).reshape(steps, d, -1)
    p = full.parameters(x0, references, -1.0, -np.asarray(robot.gravity(q0)).ravel())
    lbx, ubx = full.bounds(0.0, timing.duration + settings.rest_after)
    solver = IpoptSolver(full, {"max_iter": settings.cold_max_iter, "max_cpu_time": settings.cold_max_time})
    with trap() as ctrl_c, ctrl_c.abortable():
        if not ctrl_c.requested:  # (Ctrl-C since the receding loop ended: no offline solve)
            sol = solver.solve(guess, p, lbx, ubx)
    if ctrl_c.requested:  # keep the finished receding-horizon result, and say the offline solve was stopped
        mpc.info.update({"status": "interrupted", "horizon": "full (interrupted: receding-horizon result)"})
        return mpc
    xs, us = full.unpack(sol.x)
    run = RecedingRun()
    starts = np.vstack([x0[None, :], xs[:-1, -1]])
    run.states = [np.vstack([starts[k][None, :], xs[k]]) for k in range(steps)]
    run.torques = [us[k] for k in range(steps)]
    run.stats.status[sol.detail] += 1
    run.stats.step_seconds, run.stats.iterations = [sol.seconds], [sol.iterations]
    run.at_rest = bool(np.all(np.abs(xs[-1, -1, n:]) < 1e-6))
    run.settle_time = mpc.info["settle_time_s"]
    run.path_end_time = mpc.info["path_end_s"]  # the same timing law: done when the MPC run was
    if not sol.success:
        run.stats.unconverged_steps = [0]
        run.stats.fallback_steps = [0]
    trajectory = assemble(full, run, timing.s, lambda t: timing.evaluate(t)[1], method, time.perf_counter() - started)
    e_mpc = float(mpc.weights @ drives.evaluate(mpc.tau, mpc.qd)["P_w"])
    e_full = float(trajectory.weights @ drives.evaluate(trajectory.tau, trajectory.qd)["P_w"])
    trajectory.info.update(
        {
            # the ratio only where it means something: E can be negative (a run that ends low)
            "horizon": "full",
            "energy_mpc_J": e_mpc,
            "energy_full_J": e_full,
            "E_mpc_over_E_full": e_mpc / e_full if e_full > 0.0 else None,
            "E_mpc_minus_E_full_J": e_mpc - e_full,
            "mpc_solver_status": mpc.info["solver_status"],
            "mpc_step_ms": mpc.info["step_ms"],
            "mpc_solve_time_s": mpc.info["solve_time_s"],
            "offline_solve_time_s": sol.seconds,
            "offline_iterations": sol.iterations,
        }
    )
    return trajectory


__all__ = ["mppo_offline"]
