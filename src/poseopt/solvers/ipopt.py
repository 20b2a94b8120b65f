"""IPOPT on a :class:`~poseopt.ocp.horizon_nlp.HorizonNLP`, with the NLP's own derivatives.

Warm starts (primal and dual from the shifted plan) use IPOPT's monotone barrier update from a
small mu; cold starts (the first step, retries) the adaptive update with a larger budget.  The
real-time iterations' IPOPT stops at their barrier parameter (:meth:`IpoptSolver.stop_at`,
``rti_mu``): the barrier problem's optimum they start from, not the NLP's.  Every
budget is an iteration count; the CPU-time caps (``max_step_time``, ``cold_max_time``) are CPU
time, so that what shares the cores does not change a result.
"""

from __future__ import annotations

import time
from typing import Any

import casadi as ca
import numpy as np

from poseopt.ocp.horizon_nlp import HorizonNLP
from poseopt.solvers.base import Solution, SolveStatus

SUCCESS = ("Solve_Succeeded", "Solved_To_Acceptable_Level")  # IPOPT's return statuses of a solution
INFEASIBLE = "Infeasible_Problem_Detected"  # IPOPT's status for an NLP it found (locally) infeasible
ABANDONED = ("Invalid_Number_Detected", "NonIpopt_Exception_Thrown", "Unrecoverable_Exception", "Internal_Error")
WARM_BOUND_PUSH = 1e-9  # how far inside its bounds a warm start's variables and multipliers are moved
# ... on the retry of a failed warm solve: with 1e-9, C's warm solve at step 1371 of kr210 crawled
# along at step lengths of 0.5-5 % (the filter line search backtracking 6-8 times an iteration),
# 200 monotone and 200 adaptive iterations without converging (86-102 s), before a cold retry;
# with 1e-6 the adaptive update converges in 33 iterations (12.6 s), the monotone one in 21
RETRY_BOUND_PUSH = 1e-6


def ipopt_status(detail: str, x: np.ndarray) -> SolveStatus:
    """The :class:`SolveStatus` of IPOPT's return status ``detail`` with the iterate ``x``."""
    if detail in ABANDONED or not np.all(np.isfinite(x)):
        return SolveStatus.ABANDONED
    if detail in SUCCESS:
        return SolveStatus.CONVERGED
    if detail == INFEASIBLE:
        return SolveStatus.INFEASIBLE
    return SolveStatus.FAILED


class IpoptSolver:
    """IPOPT on a :class:`HorizonNLP`: one instance for cold starts, one for warm starts (and one
    with the adaptive barrier update for the warm solves the monotone one fails; see :meth:`solve`)."""

    def __init__(self, nlp: HorizonNLP, options: dict[str, Any] | None = None, own_derivatives: bool = True) -> None:
        """``own_derivatives``: hand IPOPT the NLP's :attr:`HorizonNLP.derivatives` (False: let
        CasADi derive them itself from f and g; for benchmarks/solver_configs.py)."""
        self.nlp = nlp
        self.own_derivatives = own_derivatives
        s = nlp.settings
        self.base = {
            "print_level": 0,
            "sb": "yes",
            "tol": s.tol,
            "constr_viol_tol": s.constr_viol_tol,
            "max_iter": s.max_iter,
            # a safety net only, far above what a step needs (a result must not depend on time), and
            # CPU time, not wall time: what else shares the cores cannot change a result either
            "max_cpu_time": s.max_step_time,
            "mu_strategy": "adaptive",
            "bound_relax_factor": 1e-10,  # IPOPT relaxes bounds by 1e-8 by default: results then leave them
            # The constraint block of IPOPT's KKT system regularised at every iteration, not only when IPOPT
            # finds it singular: near the task's end (rest at the boundaries, servo constraints on a held
            # point) the constraint Jacobian is close to rank-deficient, and warm and cold starts there were
            # seen to stop with "Error_In_Step_Computation" (after "Slack too small") under every barrier
            # update tried; with it they converge (test_iteration_limit_of_one_is_recovered_by_the_cold_retry)
            "perturb_always_cd": "yes" if s.kkt_regularization == "always" else "no",
        }
        self.options = dict(options or {})  # given options win over the warm and cold defaults below
        self._solvers: dict[tuple[bool, str, float], ca.Function] = {}  # (warm, barrier, push)

    def stop_at(self, mu: float) -> IpoptSolver:
        """Every solve from now on stops at the barrier parameter ``mu`` (IPOPT's ``mu_target``; its
        warm starts begin there at least): the barrier problem's optimum, on the central path that
        the real-time iterations' Newton steps at ``mu`` start from, instead of the NLP's."""
        self.base["mu_target"] = mu
        self._solvers.clear()
        return self

    def _solver(self, warm: bool, barrier: str | None = None, push: float = WARM_BOUND_PUSH) -> ca.Function:
        """Warm starts (primal and dual from the shifted solution, moved ``push`` inside their
        bounds; IPOPT's barrier update ``barrier``, default the settings' ``warm_mu_strategy``) and
        cold starts (a larger budget: from a rough guess IPOPT creeps along a nearly flat,
        indefinite direction for hundreds of iterations before it converges)."""
        barrier = barrier or self.nlp.settings.warm_mu_strategy
        key = (warm, barrier if warm else "", push if warm else 0.0)
        if key not in self._solvers:
            opts = dict(self.base)
            if warm:
                opts.update(
                    {
                        "warm_start_init_point": "yes",
                        "warm_start_bound_push": push,
                        "warm_start_mult_bound_push": push,
                        # (at least the barrier parameter the solves stop at: stop_at)
                        "mu_init": max(self.nlp.settings.warm_mu_init, self.base.get("mu_target", 0.0)),
                        "mu_strategy": barrier,
                    }
                )
            else:
                opts.update(
                    {"max_iter": self.nlp.settings.cold_max_iter, "max_cpu_time": self.nlp.settings.cold_max_time}
                )
            opts.update(self.options)
            problem = {"x": self.nlp.x, "p": self.nlp.p, "f": self.nlp.f, "g": self.nlp.g}
            # inputs_check off: CasADi counts fixed variables (lbx = ubx: rest, sMPPO's end) as equality
            # constraints and warns "NLP is overconstrained" where IPOPT just removes them; the
            # bounds are built here, consistent by construction
            self._solvers[key] = ca.nlpsol(
                "mppo_horizon",
                "ipopt",
                problem,
                {
                    "ipopt": opts,
                    "print_time": False,
                    "inputs_check": False,
                    # the parameters' multipliers are never used: not computed
                    # (CasADi's default does, ~4 ms a solve on the reference)
                    "calc_lam_p": False,
                    **(self.nlp.derivatives if self.own_derivatives else {}),
                },
            )
        return self._solvers[key]

    def solve(
        self,
        guess: np.ndarray,
        p: np.ndarray,
        lbx: np.ndarray,
        ubx: np.ndarray,
        lam_x: np.ndarray | None = None,
        lam_g: np.ndarray | None = None,
    ) -> Solution:
        """One solve.  A warm start with the monotone barrier update that fails is redone from the
        same start with IPOPT's adaptive update (which is slower -- ~24 instead of ~11 iterations a
        step on the reference -- but was seen to converge where the monotone one did not, near the
        task's end), its variables and multipliers moved RETRY_BOUND_PUSH inside their bounds, before
        the loop falls back on a cold retry."""
        warm = lam_x is not None and lam_g is not None
        sol = self._solve(self._solver(warm), guess, p, lbx, ubx, lam_x, lam_g)
        if (
            warm
            and not sol.success
            and self.nlp.settings.warm_mu_strategy == "monotone"
            and "mu_strategy" not in self.options
        ):
            retry = self._solver(True, "adaptive", RETRY_BOUND_PUSH)
            again = self._solve(retry, guess, p, lbx, ubx, lam_x, lam_g)
            again.iterations += sol.iterations
            again.seconds += sol.seconds
            again.barrier_retried = True
            return again
        return sol

    def _solve(self, solver: ca.Function, guess, p, lbx, ubx, lam_x, lam_g) -> Solution:
        args = {"x0": guess, "p": p, "lbx": lbx, "ubx": ubx, "lbg": self.nlp.lbg, "ubg": self.nlp.ubg}
        if lam_x is not None and lam_g is not None:
            args.update({"lam_x0": lam_x, "lam_g0": lam_g})
        started = time.perf_counter()
        out = solver(**args)
        seconds = time.perf_counter() - started
        stats = solver.stats()
        detail = str(stats.get("return_status", "unknown"))
        x = np.asarray(out["x"]).ravel()
        return Solution(
            x=x,
            lam_x=np.asarray(out["lam_x"]).ravel(),
            lam_g=np.asarray(out["lam_g"]).ravel(),
            status=ipopt_status(detail, x),
            detail=detail,
            iterations=int(stats.get("iter_count", -1)),
            seconds=seconds,
            stats={k: float(v) for k, v in stats.items() if k.startswith("t_wall_nlp_")},  # [s] per NLP function
        )

    def polish(
        self, guess: np.ndarray, p: np.ndarray, lbx: np.ndarray, ubx: np.ndarray, lam_x: np.ndarray, lam_g: np.ndarray
    ) -> Solution:
        """A warm solve from an unconverged point: IPOPT converges it."""
        return self.solve(guess, p, lbx, ubx, lam_x, lam_g)

    def firm_up(self, plan: Solution, converge: bool = False) -> Solution | None:
        """Nothing to firm up: IPOPT's plans are converged."""
        return None

    def counters(self) -> dict[str, int]:
        return {}


__all__ = ["INFEASIBLE", "SUCCESS", "IpoptSolver", "ipopt_status"]
