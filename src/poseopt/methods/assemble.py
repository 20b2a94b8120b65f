"""A receding-horizon run (or the offline solve) as a :class:`~poseopt.trajectory.CollocationTrajectory`
with its summary facts."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from poseopt.ik.common import differentiate
from poseopt.mpc.stats import RecedingRun
from poseopt.ocp.horizon_nlp import HorizonNLP
from poseopt.trajectory import CollocationTrajectory, run_status


def assemble(
    nlp: HorizonNLP, run: RecedingRun, s_of_t: Callable | None, sd_of_t: Callable | None, method: str, solve_time: float
) -> CollocationTrajectory:
    """Rows at t_0 and every collocation point of the applied intervals, with their polynomials.

    ``s_of_t``/``sd_of_t`` give the fixed timing law (C); None takes s and sd from the states (D).
    """
    n, d, h, col = nlp.n, nlp.d, nlp.settings.h, nlp.colloc
    states = np.array(run.states)  # (K, d+1, nx)
    torques = np.array(run.torques)[:, :, :n]  # (K, n_torques, n)
    k_count = len(states)
    times = [0.0]
    qdd0 = (col.state_derivative_weights(0.0)[0] @ states[0][:, n : 2 * n]) / h
    tau0 = (col.control_weights(0.0)[0] @ torques[0]) if nlp.n_torques == d else torques[0, 0]
    rows, qdd, tau, weights = [states[0, 0]], [qdd0], [tau0], [0.0]
    for k in range(k_count):
        for j in range(1, d + 1):
            times.append((k + col.tau[j]) * h)
            rows.append(states[k, j])
            qdd.append(col.C[:, j] @ states[k][:, n : 2 * n] / h)
            tau.append(torques[k, j - 1] if nlp.n_torques == d else torques[k, 0])
            weights.append(h * col.B[j - 1])
    x_rows = np.array(rows)
    q, qd = x_rows[:, :n], x_rows[:, n : 2 * n]
    t = np.array(times)
    q_arr, qd_arr = q, qd
    energy_fd = _paper_energy(nlp, t[::d], q_arr[::d])
    end_speed = float(np.linalg.norm(np.asarray(nlp.robot.jacobian(q_arr[-1]))[:3] @ qd_arr[-1]))  # (the TCP's)
    stats = run.stats
    step_ms = 1e3 * np.array(stats.step_seconds)
    info = {
        "status": run_status(
            run.interrupted,
            bool(stats.fallback_steps or stats.unconverged_steps) or run.path_end_time is None,
            run.failed,
        ),
        "path_end_s": run.path_end_time,  # when the path was done (None: not within the run)
        **({"failure": run.failed} if run.failed else {}),
        **({"stopped": run.stopped} if run.stopped else {}),
        "solve_time_s": solve_time,
        "steps": k_count,
        "step_ms": _stats(step_ms),  # wall time of the solved steps
        **({"step_cpu_ms": _stats(1e3 * np.array(stats.step_cpu_seconds))} if stats.step_cpu_seconds else {}),
        "solver": nlp.settings.solver,  # "ipopt", or "rti": Newton steps on warm steps (IPOPT's where they fall back)
        "derivatives": nlp.evaluation,  # "compiled" (C code), "interpreted", or "interpreted (why not compiled)"
        # (per step: IPOPT's iterations, or with "rti" the Newton steps, plus IPOPT's where it fell back)
        "ipopt_iterations": {"median": float(np.median(stats.iterations)), "max": int(max(stats.iterations))},
        **(
            {
                **stats.solver,
                "rti_end_checks": stats.end_checked,
                "rti_max_iter": nlp.settings.rti_max_iter,
                "rti_dual_tol": nlp.settings.rti_dual_tol,
                "rti_mu": nlp.settings.rti_mu,  # the Newton steps' barrier parameter, IPOPT's mu_target
            }
            if nlp.settings.solver == "rti"
            else {}
        ),
        "end_phase_start": stats.end_phase_start,  # {} if the run never got there
        "end_phase": nlp.settings.end_phase,  # "follow": its first converged plan applied as it is
        "end_phase_followed_steps": stats.end_phase_followed,
        "end_phase_solve_s": stats.end_phase_seconds,  # {"first_step", "all"} (timing: differs from run to run)
        "solver_status": dict(stats.status),
        "retried_steps": stats.retried,
        "barrier_retried_steps": stats.barrier_retried,  # steps with a warm solve redone with the adaptive barrier
        "fallback_cold_starts": stats.fallback_cold_starts,  # steps after a fallback, started cold only
        "infeasible_waited_steps": stats.infeasible_waited,  # fallback steps unsolved after an infeasible one
        "rest_relaxed": stats.rest_relaxed,  # times rest after the path was required later to stay feasible
        "fallback_steps": stats.fallback_steps,
        "unconverged_steps": stats.unconverged_steps,
        "at_rest": run.at_rest,
        "settle_time_s": run.settle_time,
        "tcp_speed_end_m_s": end_speed,
        "energy_paper_fd_J": energy_fd,
        "formulation": nlp.settings.formulation,
        "terminal_cost": nlp.settings.terminal_cost,
        "objective": nlp.settings.objective,  # "spent" (E - dV) or "paper" (E)
        "cyclic": nlp.settings.cyclic,
        "torque_smoothing": nlp.settings.torque_smoothing,
        "loss_floor_W": nlp.settings.loss_floor,
        "ipopt": {
            "tol": nlp.settings.tol,
            "constr_viol_tol": nlp.settings.constr_viol_tol,
            "warm_mu_strategy": nlp.settings.warm_mu_strategy,
            "warm_mu_init": nlp.settings.warm_mu_init,
            "kkt_regularization": nlp.settings.kkt_regularization,
        },
        "h_s": h,
        "horizon": nlp.N,
        "degree": d,
    }
    if s_of_t is not None:
        s_rows, sd_rows = s_of_t(t), sd_of_t(t)
    else:  # sd as the rate of the s polynomials (= the sd state to the collocation equations' tolerance),
        s_rows = x_rows[:, 2 * n]  # which is also what a result read back from trajectory.csv gets
        sd_rows = col.rates(states[:, :, 2 * n], h, start=float(x_rows[0, 2 * n + 1]))
    return CollocationTrajectory(
        method=method,
        joint_names=nlp.robot.names,
        t=t,
        s=s_rows,
        sd=sd_rows,
        q=q_arr,
        qd=qd_arr,
        qdd=np.array(qdd),
        tau=np.array(tau),
        weights=np.array(weights),
        info=info,
        states=states,
        h=h,
        colloc=col,
        path_parameter=s_of_t,
    )


def _stats(ms: np.ndarray) -> dict[str, float]:
    """Median, p95 and max of step times [ms]."""
    return {"median": float(np.median(ms)), "p95": float(np.percentile(ms, 95)), "max": float(ms.max())}


def _paper_energy(nlp: HorizonNLP, t: np.ndarray, q: np.ndarray) -> float:
    """The paper's way of evaluating E: finite differences of q(t_k), inverse dynamics, trapezoid.

    Reported beside the quadrature of the applied torques only to show the difference: it is the
    energy of a different motion (the one the samples q(t_k) describe, not the one applied).
    """
    if len(t) < 4:
        return float("nan")
    qd, qdd = differentiate(q, t)
    tau = nlp.robot.inverse_dynamics(q, qd, qdd)
    return float(np.trapezoid(nlp.drives.evaluate(tau, qd)["P_w"], t))


__all__ = ["assemble"]
