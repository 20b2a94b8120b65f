"""Real-time iterations on a :class:`~poseopt.ocp.horizon_nlp.HorizonNLP`: a few Newton steps a
receding-horizon step instead of a converged IPOPT solve (``solver = "rti"``, the default).

Each warm step starts, as IPOPT's warm start does, from the last plan shifted by one interval,
primal and dual, and takes at most ``rti_max_iter`` primal-dual Newton steps on the barrier
problem of the horizon NLP (the step IPOPT computes at a fixed barrier parameter mu, the
settings' ``rti_mu``; IPOPT's own solves stop at the same mu, its ``mu_target``, so that a plan
IPOPT solved lies on the central path the next Newton steps start from):

    [ W + Sigma + delta I   J' ] [ dw  ]     [ grad f + J' lam - mu / (w - l) + mu / (u - w) ]
    [ J                     -D ] [ dlam ] = -[ g - s                                           ]

with W the exact Hessian of the Lagrangian f + lam' g, Sigma = z_l / (w - l) + z_u / (u - w)
from the bounds' multipliers, D = eps for the equalities and (s - l_g) / z_g for the one-sided
rows (sMPPO's s_j - s_{j-1} >= 0, with slacks s), and the fraction-to-the-boundary rule for
the step length (no line search: the shifted plan is one interval's drift from the last optimum,
where Newton's method converges).  The KKT matrix keeps one sparsity pattern for the whole run,
so it is ordered once (C's by nested dissection, :mod:`poseopt.solvers.ldl`) and factorised by
QDLDL at every iteration; each step is refined against the matrix without its regularisation
(the exact Newton step, so the iterates converge quadratically), and a bound's multiplier whose
step is blocked takes its barrier value mu / s instead of shortening every multiplier's step.

A step is near enough to be applied when (:meth:`RealTimeIteration._applicable`):

- its first interval -- the one applied -- meets the constraints to ``constr_viol_tol`` (servo
  residual in mm, dynamics per max effort, as IPOPT's);
- the plan after it meets them to RTI_HORIZON_VIOL but for its last RTI_TAIL intervals (a
  prediction that later steps refine: one Newton step leaves most there), and those but for the
  last RTI_FRESH to RTI_TAIL_VIOL (an infeasible stretch entering the horizon shows there first,
  and a plan accepted across it would leave the loop no feasible plan to fall back on);
- with ``rti_dual_tol`` > 0, the Lagrangian's gradient grad f + J' lam - z_l + z_u is within it
  on all but the last RTI_DUAL_TAIL intervals (a residual left there moves the robot, step after
  step, along directions that holding still costs nothing along: C's rail / hexapod-x).

Newton steps that diverge (a violation beyond RTI_DIVERGED: the KKT matrix's inertia is wrong,
as on the KR210 from its first warm step), or on C's NLP cannot be applied while the factors
count more negative pivots than constraints, are taken again, and from then on, with IPOPT's inertia
correction (:class:`~poseopt.solvers.kkt.BarrierKKT`) while the inertia needs it.

A step not near enough is solved by IPOPT from the same warm start (``fallbacks``); cold starts
(the first step, retries) and steps whose bounds hold variables at rest (the end phase, rest at
the interval boundaries, ``held_at_rest``: the NLP changes by more than the shift from step to
step) are IPOPT's too.  A Newton-step plan is converged by IPOPT (:meth:`RealTimeIteration.firm_up`) before
the loop falls back on it -- a fallback then applies a plan feasible to the horizon's end, not
only its leading ``feasible_intervals`` (those within RTI_FALLBACK_VIOL) -- and before its tail
may fix sMPPO's end time, which a Newton step's predicted tail would fix too early.
"""

from __future__ import annotations

import dataclasses
import time

import casadi as ca
import numpy as np

from poseopt.ocp.horizon_nlp import HorizonNLP, held_at_rest
from poseopt.runtime.calls import BufferedCall
from poseopt.solvers.base import Solution, SolveStatus
from poseopt.solvers.ipopt import IpoptSolver
from poseopt.solvers.kkt import DUAL_REG, PRIMAL_REG, BarrierKKT

RTI_HORIZON_VIOL = 1e-2  # largest constraint violation left in an applied plan but for its last RTI_TAIL intervals
RTI_TAIL = 8  # the horizon's last intervals, left out of that check (where one Newton step leaves the most)
RTI_TAIL_VIOL = 1e-1  # ... held to this looser bound instead, but for the last RTI_FRESH (an infeasible stretch ahead)
RTI_FRESH = 4  # unchecked: the last two (kept by the shift), the copy inserted before them, and the one before that
RTI_FALLBACK_VIOL = 1e-4  # largest violation of the intervals a fallback may apply from a Newton-step plan
TO_BOUNDARY = 0.995  # fraction-to-the-boundary factor (IPOPT's tau_min)
RTI_DUAL_TAIL = 8  # the horizon's last intervals, left out of the stationarity check (rti_dual_tol)
CORRECTED_MAX_ITER = 5  # Newton steps a step at most with the inertia correction (D's rti_max_iter is 2)
CORRECTED_DUAL_TOL = 1e-2  # the stationarity D's inertia-corrected steps must reach
RTI_DIVERGED = 1.0  # a violation beyond this before the fresh intervals: the Newton steps ran away
RTI_STATUS = "RTI_Step"  # a step's status (solver_status) when its Newton steps were applied


class RealTimeIteration:
    """Newton steps on the barrier KKT system of a horizon NLP, with IPOPT for cold starts and as
    the fallback; the same ``solve`` interface as :class:`IpoptSolver` (the loop does not know which)."""

    def __init__(self, nlp: HorizonNLP, ipopt: IpoptSolver | None = None) -> None:
        self.nlp = nlp
        self.max_iter = nlp.settings.rti_max_iter
        # (IPOPT's plans on the central path of the Newton steps' barrier problem)
        self.ipopt = (ipopt or IpoptSolver(nlp)).stop_at(nlp.settings.rti_mu)
        self.fallbacks = 0  # warm steps the Newton steps did not bring near enough: solved by IPOPT
        self.end_phase = 0  # warm steps in the end phase (bounds fixing variables): IPOPT's
        lbg, ubg = nlp.lbg, nlp.ubg
        self.equality = lbg == ubg
        self.lower = ~self.equality & np.isfinite(lbg) & ~np.isfinite(ubg)  # g >= lbg rows (sMPPO)
        if np.any(~self.equality & ~self.lower):
            raise NotImplementedError("real-time iterations handle equalities and g >= lbg rows only")
        terms, g_fun, stationarity = self._functions(nlp)
        self._terms, self._g, self._stationarity = BufferedCall(terms), BufferedCall(g_fun), BufferedCall(stationarity)
        self.kkt = BarrierKKT(nlp, self.equality)  # its pattern, factors and inertia correction
        self.firmed = 0  # Newton-step plans converged by IPOPT when the loop had to fall back on them (firm_up)
        # the last Newton-step plans (consecutive steps, newest last) with their NLPs' p, lbx, ubx (firm_up)
        self._history: list[tuple[Solution, np.ndarray, np.ndarray, np.ndarray]] = []
        self._newton_last = False  # the last solve was an accepted Newton step

    # ------------------------------------------------------------------ set-up
    @staticmethod
    def _functions(nlp: HorizonNLP) -> tuple[ca.Function, ca.Function, ca.Function]:
        """(w, p, lam) -> (grad of the Lagrangian, g, the nonzeros of dg/dw, those of the upper
        triangle of its Hessian), one call a Newton step; (w, p) -> g; and (w, p, lam) -> (grad of
        the Lagrangian, g) for the check after a step: the NLP's own (``HorizonNLP.newton_functions``,
        compiled where its derivatives are)."""
        terms, stationarity = nlp.newton_functions
        return terms, nlp.constraints, stationarity

    # ------------------------------------------------------------------ a step
    def solve(
        self,
        guess: np.ndarray,
        p: np.ndarray,
        lbx: np.ndarray,
        ubx: np.ndarray,
        lam_x: np.ndarray | None = None,
        lam_g: np.ndarray | None = None,
    ) -> Solution:
        """Newton steps from a warm start (``lam_x``, ``lam_g`` given); IPOPT for a cold start."""
        if lam_x is None or lam_g is None:
            return self._ipopt(guess, p, lbx, ubx)
        if held_at_rest(lbx, ubx):  # the end phase: IPOPT, converged (see the module doc)
            self.end_phase += 1
            return self._ipopt(guess, p, lbx, ubx, lam_x, lam_g)
        started = time.perf_counter()
        w, lam, z_l, z_u, iterations, violation = self.newton(guess, p, lbx, ubx, lam_x, lam_g)
        if not self.kkt.inertia and self._inertia_wrong(w, violation):  # corrected from here on
            self.kkt.inertia = True
            w, lam, z_l, z_u, more, violation = self.newton(guess, p, lbx, ubx, lam_x, lam_g)
            iterations += more
        if np.all(np.isfinite(w)) and self._applicable(violation):
            per = self.nlp.constraints_per_interval
            within = violation.reshape(self.nlp.N, per).max(axis=1) <= RTI_FALLBACK_VIOL
            sol = Solution(
                x=w,
                lam_x=z_u - z_l,
                lam_g=lam,
                status=SolveStatus.NEWTON_STEP,
                detail=RTI_STATUS,
                iterations=iterations,
                seconds=time.perf_counter() - started,
                feasible_intervals=int(np.argmin(within)) if not within.all() else self.nlp.N,
            )
            # (consecutive Newton-step results are consecutive steps, each of which applied its plan)
            self._history = (self._history if self._newton_last else []) + [(sol, p, lbx, ubx)]
            self._history = self._history[-(RTI_FRESH + 1) :]
            self._newton_last = True
            return sol
        self.fallbacks += 1  # not near enough: IPOPT from the same warm start
        sol = self._ipopt(guess, p, lbx, ubx, lam_x, lam_g)
        sol.iterations += iterations
        sol.seconds = time.perf_counter() - started
        return sol

    def _ipopt(self, *args: np.ndarray | None) -> Solution:
        """IPOPT's solve.  A converged plan is the loop's next to fall back on, not a Newton
        step's: the history is then dropped; after a failed one it is kept for ``firm_up`` (the
        loop calls it next, in the same step) and dropped at the next Newton step."""
        sol = self.ipopt.solve(*args)
        self._newton_last = False
        if sol.success:
            self._history = []
        return sol

    def polish(
        self, guess: np.ndarray, p: np.ndarray, lbx: np.ndarray, ubx: np.ndarray, lam_x: np.ndarray, lam_g: np.ndarray
    ) -> Solution:
        """IPOPT's converged solve from an unconverged point (the Newton steps would stop near it)."""
        return self.ipopt.solve(guess, p, lbx, ubx, lam_x, lam_g)

    def counters(self) -> dict[str, int | str]:
        """For the summary: warm steps solved by IPOPT because the Newton steps fell short, warm
        steps of the end phase (IPOPT's), plans firmed up before a fallback, and the KKT
        factorisation's order (``BarrierKKT.order``)."""
        return {
            "rti_fallbacks": self.fallbacks,
            "rti_end_phase_steps": self.end_phase,
            "rti_firmed_plans": self.firmed,
            "kkt_order": self.kkt.order,
        }

    def firm_up(self, plan: Solution, converge: bool = False) -> Solution | None:
        """The last Newton-step plan, which the loop is about to fall back on, replaced by one
        IPOPT converged: a plan feasible to (nearly) the horizon's end instead of only its leading
        ``feasible_intervals``.  Tried on the NLP of the last step, then of the steps before it
        (up to RTI_FRESH + 1 back, as long as they were Newton steps), each with the intervals
        applied since held -- the last step's own NLP may already be infeasible, its infeasible
        part in the fresh intervals the check leaves out -- and the converged plan shifted to the
        last step (so that its first interval is the one applied there; ``feasible_intervals``
        N - j for the j-th step back).  None if ``plan`` is not the last Newton-step plan, is
        feasible throughout already (unless ``converge``: a plan feasible throughout whose tail is
        to decide something, see ``mpc/loop.py``), or IPOPT converges on none of them."""
        history = self._history
        if (
            not history
            or history[-1][0] is not plan
            or plan.feasible_intervals is None
            or (plan.feasible_intervals >= self.nlp.N and not converge)
        ):
            return None
        per, nlp = self.nlp.per_interval, self.nlp
        for back in range(len(history)):
            base, p, lbx, ubx = history[-1 - back]
            held = np.concatenate([history[i][0].x[:per] for i in range(len(history) - 1 - back, len(history))])
            guess, lbx, ubx = base.x.copy(), lbx.copy(), ubx.copy()
            guess[: len(held)] = lbx[: len(held)] = ubx[: len(held)] = held
            sol = self.ipopt.solve(guess, p, lbx, ubx, base.lam_x, base.lam_g)
            if not sol.success:
                continue
            self.firmed += int(not converge)
            x, lam_x, lam_g = sol.x, sol.lam_x, sol.lam_g
            for _ in range(back):  # (the last ``back`` intervals then made up: not feasible)
                x, lam_x = nlp.shift(x, keep=0, path_state=True), nlp.shift(lam_x, keep=0)
                lam_g = nlp.shift(lam_g, per=nlp.constraints_per_interval, keep=0)
            return dataclasses.replace(
                sol, x=x, lam_x=lam_x, lam_g=lam_g, feasible_intervals=nlp.N - back if back else None
            )
        return None

    def _near(self, violation: np.ndarray) -> bool:
        """Near enough to apply: the first interval (the one the loop applies) within
        ``constr_viol_tol``, the plan but for its last RTI_TAIL intervals within RTI_HORIZON_VIOL,
        and those but for the last RTI_FRESH within RTI_TAIL_VIOL."""
        per = self.nlp.constraints_per_interval
        applied, planned = violation[:per], violation[: max(per, len(violation) - RTI_TAIL * per)]
        tail = violation[: max(per, len(violation) - RTI_FRESH * per)]
        limits = (self.nlp.settings.constr_viol_tol, RTI_HORIZON_VIOL, RTI_TAIL_VIOL)
        return all(part.max() <= limit for part, limit in zip((applied, planned, tail), limits, strict=True))

    def _inertia_wrong(self, w: np.ndarray, violation: np.ndarray) -> bool:
        """Plain Newton steps to take again with the inertia correction: they diverged
        (:meth:`_diverged`), or, on C's NLP (equalities only), they cannot be applied and the last
        factorisation counted more negative pivots than constraints (the KR210's from its first
        warm step: depending on the order of elimination they either run away or stall)."""
        if self._diverged(w, violation):
            return True
        if not (self.kkt.equalities_only and self.kkt.plain_inertia_wrong):
            return False
        return not (np.all(np.isfinite(w)) and self._applicable(violation))  # (stalled)

    def _diverged(self, w: np.ndarray, violation: np.ndarray) -> bool:
        """Newton steps that ran away from the shifted plan (a violation beyond RTI_DIVERGED before
        the fresh intervals, or a non-finite iterate): steps along negative curvature, the KKT
        matrix's inertia wrong (:class:`~poseopt.solvers.kkt.BarrierKKT`)."""
        per = self.nlp.constraints_per_interval
        tail = violation[: max(per, len(violation) - RTI_FRESH * per)]
        return not np.all(np.isfinite(w)) or not np.all(np.isfinite(tail)) or float(tail.max()) > RTI_DIVERGED

    def _applicable(self, violation: np.ndarray) -> bool:
        """Near enough (:meth:`_near`) and, with ``rti_dual_tol``, stationary enough: the last
        iterate's Lagrangian gradient (``dual``, set by :meth:`newton`) within it."""
        dual_tol = self._dual_tol()
        return self._near(violation) and (not dual_tol or self.dual <= dual_tol)

    def _dual_tol(self) -> float:
        """The stationarity a step must reach to be applied: the settings' ``rti_dual_tol``, and for
        D's inertia-corrected steps at most CORRECTED_DUAL_TOL (a shifted Hessian damps the step:
        feasible after one or two steps but not yet stationary, such plans were seen to stop D
        short of the path's end and to spend more than C within the same duration; at 1e-4 instead
        43 of the KR210's first 100 steps fell back on IPOPT, at 1e-2 9, with 0.05 % less energy)."""
        tol = self.nlp.settings.rti_dual_tol
        if self.kkt.inertia and self.nlp.n_extra:
            return min(tol, CORRECTED_DUAL_TOL) if tol else CORRECTED_DUAL_TOL
        return tol

    def newton(self, guess, p, lbx, ubx, lam_x, lam_g, max_iter: int | None = None, until_near: bool = True):
        """Up to ``max_iter`` (default the settings' ``rti_max_iter``) primal-dual Newton steps at
        barrier parameter ``rti_mu`` (module doc), stopping once near enough to apply (``until_near``:
        the constraints met, and with ``rti_dual_tol`` the Lagrangian's gradient within it but for
        the last RTI_DUAL_TAIL intervals; ``dual`` then holds it for the iterate returned);
        the iterate, its constraints' and its bounds' lower and upper multipliers, the iterations
        taken and the constraint violation per row.  ``steps`` then holds each step's largest
        change of a variable (for tests of the convergence rate).  No variable may be held at rest
        by its bounds (``solve`` gives such steps to IPOPT)."""
        if held_at_rest(lbx, ubx):
            raise ValueError("Newton steps need every variable free (not held at rest): the end phase is IPOPT's")
        mu = self.nlp.settings.rti_mu
        n = len(guess)
        has_l, has_u = np.isfinite(lbx), np.isfinite(ubx)
        # strictly inside the bounds (IPOPT's warm_start_bound_push)
        push = np.minimum(1e-9 * np.maximum(1.0, np.abs(guess)), 0.5 * np.where(has_l & has_u, ubx - lbx, np.inf))
        w = np.clip(guess, np.where(has_l, lbx + push, -np.inf), np.where(has_u, ubx - push, np.inf))
        s_l, s_u = np.where(has_l, w - lbx, 1.0), np.where(has_u, ubx - w, 1.0)
        z_l = np.where(has_l, np.maximum(np.maximum(-lam_x, 0.0), mu / s_l), 0.0)
        z_u = np.where(has_u, np.maximum(np.maximum(lam_x, 0.0), mu / s_u), 0.0)
        lam = np.array(lam_g, float)
        low, lbg = self.lower, self.nlp.lbg
        violation = np.full(len(lam), np.inf)
        iterations = 0
        self.steps: list[float] = []
        self.dual = np.inf
        dual_tol = self._dual_tol()
        head = max(self.nlp.per_interval, n - RTI_DUAL_TAIL * self.nlp.per_interval)
        default = max(self.max_iter, CORRECTED_MAX_ITER) if self.kkt.inertia else self.max_iter
        for iterations in range(1, (max_iter or default) + 1):  # noqa: B007 (returned)
            grad_l, g, jac, hess = self._terms(w, p, lam)
            # the one-sided rows' slacks and their multipliers (sMPPO), from g at this iterate
            slack = np.where(low, np.maximum(g, lbg + 1e-9), g)
            s_g = np.where(low, slack - lbg, 1.0)
            z_g = np.where(low, np.maximum(-lam, mu / s_g), 1.0)
            sigma = np.where(has_l, z_l / s_l, 0.0) + np.where(has_u, z_u / s_u, 0.0) + PRIMAL_REG
            r_x = -(grad_l - np.where(has_l, mu / s_l, 0.0) + np.where(has_u, mu / s_u, 0.0))
            r_g = -(g - slack) + np.where(low, s_g / z_g * (lam + mu / s_g), 0.0)
            r_g[self.equality] = -(g - lbg)[self.equality]
            step = self.kkt.step(hess, jac, sigma, np.where(low, s_g / z_g, DUAL_REG), np.concatenate([r_x, r_g]))
            if step is None:
                break  # (violation as it was: the step is then IPOPT's)
            dw, dlam = step[:n], step[n:]
            dz_l = np.where(has_l, (mu - z_l * s_l - z_l * dw) / s_l, 0.0)
            dz_u = np.where(has_u, (mu - z_u * s_u + z_u * dw) / s_u, 0.0)
            ds = np.where(low, s_g / z_g * (lam + dlam + mu / s_g), 0.0)
            alpha = min(_to_boundary(s_l, dw, has_l), _to_boundary(s_u, -dw, has_u), _to_boundary(s_g, ds, low))
            w = w + alpha * dw
            self.steps.append(float(np.abs(alpha * dw).max()))
            lam = lam + alpha * dlam
            s_l, s_u = np.where(has_l, w - lbx, 1.0), np.where(has_u, ubx - w, 1.0)
            # (not one step length for all multipliers: a bound left behind would hold them all to
            # a fraction of a step for many iterations, its multiplier falling by half each)
            z_l, z_u = _bound_multipliers(z_l, dz_l, s_l, has_l, mu), _bound_multipliers(z_u, dz_u, s_u, has_u, mu)
            if dual_tol:  # the constraints and the Lagrangian's gradient at the new iterate
                grad_new, g = self._stationarity(w, p, lam)
                self.dual = float(np.abs(grad_new - z_l + z_u)[:head].max())
            else:
                g = self._g(w, p)[0]
            violation = np.abs(g - np.clip(g, self.nlp.lbg, self.nlp.ubg))
            if until_near and self._applicable(violation):
                break
        return w, lam, z_l, z_u, iterations, violation


def _bound_multipliers(z: np.ndarray, dz: np.ndarray, slack: np.ndarray, mask: np.ndarray, mu: float) -> np.ndarray:
    """The bounds' multipliers after a Newton step: each its full step where that keeps it above
    (1 - tau) of its value, else mu / its new slack (the value the barrier's complementarity
    z s = mu gives it: a bound that was active and no longer is)."""
    full = z + dz
    blocked = mask & (full < (1.0 - TO_BOUNDARY) * z)
    return np.where(mask, np.where(blocked, mu / np.maximum(slack, 1e-300), full), 0.0)


def _to_boundary(value: np.ndarray, change: np.ndarray, mask: np.ndarray) -> float:
    """The largest step in (0, 1] that keeps ``value + step * change`` above (1 - tau) ``value``
    where ``mask`` (the fraction-to-the-boundary rule)."""
    shrinking = mask & (change < 0.0)
    if not shrinking.any():
        return 1.0
    return min(1.0, float(np.min(-TO_BOUNDARY * value[shrinking] / change[shrinking])))
