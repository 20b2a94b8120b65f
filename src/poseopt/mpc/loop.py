"""The receding-horizon loop of methods C and D, over any horizon NLP, solver and task.

Each step (:meth:`RecedingHorizon.run`) goes through named stages:

1. **warm start** -- the last plan shifted to this step (primal and dual, ``HorizonNLP.shift``);
2. **solve** -- warm-started, retried once from a cold guess (the pseudo-inverse IK along the
   horizon) if that fails, and where the rest required after the path's end is what makes it
   fail, with rest required later (the task's ``relax``);
3. **end phase** -- the first step whose bounds require rest has its horizon end where rest is
   required, so its plan is the whole rest of the task; it is solved warm and from a cold guess
   (``end_phase_start = "best"``) and one of the two plans kept by :func:`choose_end_phase_plan`;
   with ``end_phase = "follow"`` that plan is then applied to the end without solving again;
4. **fall back** -- a step without a solution applies the last plan's next interval (of a
   real-time iteration's plan only the leading ones that meet the constraints,
   ``Solution.feasible_intervals``, after the solver has tried to firm it up); after a fallback
   the next step starts cold only, and once a step was found infeasible the loop solves again
   only every ``infeasible_retry_every`` steps while the plan lasts; with no plan left, the best
   iterate found is applied and the step flagged as unconverged, or -- nothing finite to apply --
   the run ends ``failed``;
5. **apply** -- the plan's current interval is applied and the state moves to its end.

The run ends when the path is done and every joint is at rest, or ``settle_limit`` seconds after
the path's end.  Ctrl-C aborts the running solve and ends the loop with what was applied before
it (``interrupted``); no NaN is ever applied.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from poseopt.ik.common import IKTerms
from poseopt.mpc.stats import RecedingRun
from poseopt.mpc.task import HorizonTask, interval_energy
from poseopt.ocp.horizon_nlp import HorizonNLP
from poseopt.runtime.interrupt import trap
from poseopt.runtime.progress import progress
from poseopt.solvers.base import HorizonSolver, Solution, SolveStatus

REST_SPEED = 1e-6  # [m/s], [rad/s]: every joint slower than this counts as at rest


class _InterruptedError(Exception):
    """Ctrl-C during a solve: the loop ends with what was applied before this step."""


class _FailedError(Exception):
    """Nothing sane to apply: the loop ends with what was applied before this step."""


class RecedingHorizon:
    """The loop (module doc) for one task; :meth:`run` returns what it applied and its statistics."""

    def __init__(self, nlp: HorizonNLP, solver: HorizonSolver, task: HorizonTask, label: str = "mppo") -> None:
        self.nlp, self.solver, self.task, self.label = nlp, solver, task, label
        self.terms = IKTerms(nlp.robot)

    # ------------------------------------------------------------------ the loop
    def run(self, x0: np.ndarray) -> RecedingRun:
        """Apply the task from state ``x0``, step by step (module doc)."""
        settings, task = self.nlp.settings, self.task
        self.result = RecedingRun()
        self.x = np.asarray(x0, float).copy()
        self.u_prev = task.rest_control(self.x)  # at rest: the holding torque
        self.previous: Solution | None = None  # the plan being applied
        self.offset = 0  # intervals of it applied since it was solved
        self.following = False  # end_phase "follow": the end phase's plan is applied as it is
        self.infeasible = False  # the last solve found its NLP infeasible
        self.end_phase_from = 0  # index in step_seconds of the end phase's first step
        energy, path_end = 0.0, None
        bar = progress(range(task.max_steps), desc=f"{self.label}: steps", unit="step")
        with trap() as self.ctrl_c:
            for step in bar:
                if self.ctrl_c.requested:  # Ctrl-C while the last step was being applied
                    self.result.interrupted = True
                    break
                t0 = step * settings.h
                try:
                    self._step(step, t0)
                except _InterruptedError:
                    self.result.interrupted = True
                    break
                except _FailedError:
                    break
                states, controls = self._apply()
                energy += self.result.applied_energy[-1]
                stop = task.applied(states, controls, t0 + settings.h)
                if stop:  # the task says this run cannot end as asked (sMPPO: the feed stalled)
                    self.result.stopped = stop
                    break
                if hasattr(bar, "set_postfix"):
                    bar.set_postfix(
                        step_ms=f"{1e3 * self.result.stats.step_seconds[-1]:.0f}", E_J=f"{energy:.0f}", refresh=False
                    )
                if path_end is None and task.path_done(self.x, t0 + settings.h):
                    path_end = t0 + settings.h
                if path_end is not None and self._settled(t0 + settings.h, path_end):
                    break
        self.result.path_end_time = path_end
        self._end_phase_times()
        if hasattr(bar, "close"):
            bar.close()
        self.result.stats.solver = self.solver.counters()
        return self.result

    def _step(self, step: int, t0: float) -> None:
        """Decide what this step applies: the followed plan, a fallback plan unsolved, or a solve."""
        settings, stats, big_n = self.nlp.settings, self.result.stats, self.nlp.N
        feasible = _feasible(self.previous, big_n)
        self.following = self.following and self.offset + 1 < feasible
        # after a step found infeasible while a fallback plan is applied: the next solve a few steps
        # later (a hard stretch stays infeasible for a while), as long as the plan has intervals to spare
        waiting = (
            self.infeasible
            and self.offset % settings.infeasible_retry_every != 0
            and self.offset + 1 + settings.infeasible_retry_every < feasible
        )
        keep = self.nlp.kept_end(self.previous.x) if self.previous is not None else 0  # (plan and multipliers)
        plan = self._warm_start(t0, keep)
        started, started_cpu = time.perf_counter(), time.process_time()
        if (
            plan is not None
            and self.offset == 0
            and self.previous.feasible_intervals is not None
            and self.task.fixes_end(self.x, plan)
        ):
            plan, keep = self._firm_up_before_the_end(t0, plan, keep)
        p, lbx, ubx = self.task.step(self.x, t0, self.u_prev, plan)
        if self.following:
            self.offset += 1
            stats.end_phase_followed += 1
        elif waiting:  # the fallback plan's next interval, unsolved
            self.offset += 1
            stats.fallback_steps.append(step)
            stats.infeasible_waited += 1
        else:
            sol = self._solve(t0, plan, keep, p, lbx, ubx)
            stats.step_seconds.append(time.perf_counter() - started)
            stats.step_cpu_seconds.append(time.process_time() - started_cpu)
            stats.iterations.append(sol.iterations)
            stats.barrier_retried += int(sol.barrier_retried)
            stats.status[sol.detail] += 1
            self.infeasible = sol.status is SolveStatus.INFEASIBLE
            self._accept_or_fall_back(step, t0, sol)
            if (
                settings.end_phase == "follow"
                and sol.success
                and self.previous.feasible_intervals is None
                and self.task.ends_within(t0)
            ):
                self.following = True  # a converged plan of the end phase: the whole rest of the task

    # ------------------------------------------------------------------ the stages
    def _warm_start(self, t0: float, keep: int) -> np.ndarray | None:
        """The last plan shifted to this step, its new last interval as ``shift`` asks (none while
        following: no plan decides anything then)."""
        if self.previous is None or self.following:
            return None
        return self._shifted_plan(self.previous, self.offset + 1, keep, t0)

    def _shifted_plan(self, plan: Solution, shifts: int, keep: int, t0: float) -> np.ndarray:
        warm = shifted(self.nlp, plan.x, shifts, keep, path_state=True)
        return self.task.extend(self.terms, warm, t0) if self.nlp.settings.shift == "extend" else warm

    def _firm_up_before_the_end(self, t0: float, plan: np.ndarray, keep: int) -> tuple[np.ndarray, int]:
        """A real-time iteration's plan that would fix the end time (sMPPO), which its tail decides:
        a Newton step's tail is a prediction, so the solver converges it first."""
        firmed = None
        with self.ctrl_c.abortable():
            firmed = self.solver.firm_up(self.previous, converge=True)
        if self.ctrl_c.requested:
            raise _InterruptedError
        if firmed is None:
            return plan, keep
        self.result.stats.end_checked += 1
        self.previous, keep = firmed, self.nlp.kept_end(firmed.x)
        return self._shifted_plan(self.previous, 1, keep, t0), keep

    def _solve(
        self, t0: float, plan: np.ndarray | None, keep: int, p: np.ndarray, lbx: np.ndarray, ubx: np.ndarray
    ) -> Solution:
        """This step's solution: warm, with a cold retry, with rest relaxed where that helps, and at
        the end phase's first step (the task's end within the horizon) the chosen plan."""
        stats, previous, x = self.result.stats, self.previous, self.x
        redone = False  # a warm solve of this step redone with IPOPT's adaptive barrier, whichever solution it keeps

        def solve(*args: np.ndarray | None) -> Solution:
            nonlocal redone
            result = self.solver.solve(*args)
            redone = redone or result.barrier_retried
            return result

        def cold_guess() -> np.ndarray:
            return self.task.cold_guess(self.terms, x, t0)

        cold: Solution | None = None  # this step's solve from the cold guess, if it made one after a warm start
        with self.ctrl_c.abortable():
            if previous is not None and self.offset > 0:  # the last step applied a fallback: start cold (the
                # warm start would be the plan that just failed, shifted once more)
                stats.fallback_cold_starts += 1
                sol = cold = solve(cold_guess(), p, lbx, ubx)
            elif previous is not None:  # warm start: the last plan, shifted to this step
                shifts = self.offset + 1
                sol = solve(
                    plan,
                    p,
                    lbx,
                    ubx,
                    shifted(self.nlp, previous.lam_x, shifts, keep),
                    shifted(self.nlp, previous.lam_g, shifts, keep, per=self.nlp.constraints_per_interval),
                )
                if not sol.success and not self.ctrl_c.requested:  # retried once from a cold guess
                    stats.retried += 1
                    sol = cold = solve(cold_guess(), p, lbx, ubx)
            else:
                sol = solve(cold_guess(), p, lbx, ubx)
            if not sol.success and not self.ctrl_c.requested and self.task.relax(t0):  # rest later, if that helps
                stats.rest_relaxed += 1
                p, lbx, ubx = self.task.step(x, t0, self.u_prev, plan)
                sol = solve(plan if plan is not None else cold_guess(), p, lbx, ubx)
                cold = None  # (other bounds now)
            if (
                not stats.end_phase_start
                and previous is not None
                and self.task.ends_within(t0)
                and not self.ctrl_c.requested
            ):  # the end phase begins (a first step there is cold anyway)
                self.end_phase_from = len(stats.step_seconds)  # (this step's entry)
                sol = self._start_end_phase(t0, sol, cold, cold_guess, p, lbx, ubx)
        if self.ctrl_c.requested:  # this step's solve was aborted: keep what was applied before it
            raise _InterruptedError
        if not sol.success and previous is not None and self.offset == 0:
            # a fallback on a real-time iteration's plan: firmed up if feasible only in part
            with self.ctrl_c.abortable():
                self.previous = self.solver.firm_up(previous) or previous
            if self.ctrl_c.requested:
                raise _InterruptedError
        sol.barrier_retried = sol.barrier_retried or redone  # (counted with the step)
        return sol

    def _start_end_phase(
        self,
        t0: float,
        sol: Solution,
        cold: Solution | None,
        cold_guess: Callable[[], np.ndarray],
        p: np.ndarray,
        lbx: np.ndarray,
        ubx: np.ndarray,
    ) -> Solution:
        """The end phase's first step: ``sol`` (the warm start's), or the cold start's plan, by
        :func:`choose_end_phase_plan`; recorded in the statistics' ``end_phase_start``.  ``cold``:
        the step's own solve from the cold guess where it made one (its warm start failed, or it
        started cold after a fallback); ``sol`` then is no warm start's."""
        record = self.result.stats.end_phase_start
        record.update({"t_s": t0, "kept": "warm"})
        if self.nlp.settings.end_phase_start == "warm":
            return sol
        alt = cold if cold is not None else self.solver.solve(cold_guess(), p, lbx, ubx)
        if not alt.success and alt.applicable:  # an unconverged cold iterate, converged from where it ended
            polished = self.solver.polish(alt.x, p, lbx, ubx, alt.lam_x, alt.lam_g)
            alt = polished if polished.success else alt
        warm_cost = self.nlp.cost(sol.x, p) if sol.success and cold is None else None
        cold_cost = self.nlp.cost(alt.x, p) if alt.success else None
        record.update({"warm_cost_J": warm_cost, "cold_cost_J": cold_cost})
        if choose_end_phase_plan(warm_cost, cold_cost, self.nlp.settings.end_phase_margin) == "cold":
            record["kept"] = "cold"
            return alt
        return sol

    def _accept_or_fall_back(self, step: int, t0: float, sol: Solution) -> None:
        """Take ``sol`` as the plan to apply, or fall back (module doc)."""
        stats = self.result.stats
        if sol.success:
            self.previous, self.offset = sol, 0
        elif self.previous is not None and self.offset + 1 < _feasible(self.previous, self.nlp.N):
            self.offset += 1  # the previous plan's next interval
            stats.fallback_steps.append(step)
        elif not sol.applicable:  # nothing sane to apply (NaN): stop, keep what was applied
            self.result.failed = (
                f"step {step} (t = {t0:.3f} s) ended {sol.detail}, its cold retry too, and no "
                "converged plan was left to fall back on"
            )
            raise _FailedError
        else:  # nothing converged to fall back on: apply the best found, and say so
            self.previous, self.offset = sol, 0
            stats.fallback_steps.append(step)
            stats.unconverged_steps.append(step)

    def _apply(self) -> tuple[np.ndarray, np.ndarray]:
        """Apply the plan's current interval: record it and move the state to its end."""
        xs, us = self.nlp.unpack(self.previous.x)
        k = min(self.offset, self.nlp.N - 1)
        states = np.vstack([self.x[None, :], xs[k]])
        self.result.states.append(states)
        self.result.torques.append(us[k].copy())
        self.result.applied_energy.append(interval_energy(self.nlp, states, us[k]))
        self.x = xs[k, -1].copy()
        self.u_prev = us[k, -1].copy()
        return states, us[k]

    def _settled(self, t: float, path_end: float) -> bool:
        """After the path's end: at rest (the run ends), or the settle limit reached."""
        if np.all(np.abs(self.task.speeds(self.x)) < REST_SPEED):
            self.result.at_rest = True
            self.result.settle_time = max(0.0, t - path_end)
            return True
        if t - path_end >= self.nlp.settings.settle_limit - 1e-9:
            self.result.settle_time = t - path_end
            return True
        return False

    def _end_phase_times(self) -> None:
        """What the end phase's solves took [s]: its first step (two solves with "best"), and all."""
        stats = self.result.stats
        if stats.end_phase_start and len(stats.step_seconds) > self.end_phase_from:
            stats.end_phase_seconds = {
                "first_step": stats.step_seconds[self.end_phase_from],
                "all": float(sum(stats.step_seconds[self.end_phase_from :])),
            }


def choose_end_phase_plan(warm_cost: float | None, cold_cost: float | None, margin: float) -> str:
    """The end phase's first plan, "warm" or "cold", by the NLP's cost of each [J] (None: that
    solve did not converge).  The cold plan is kept only where it is cheaper by more than
    ``margin`` [J]: two nearly equal local optima (seen 0.03-0.05 J apart) are then not chosen
    between by rounding, and whichever is kept, the rest of the task -- the end phase's horizon --
    costs at most ``margin`` more than the other would."""
    if cold_cost is not None and (warm_cost is None or cold_cost < warm_cost - margin):
        return "cold"
    return "warm"


def _feasible(plan: Solution | None, big_n: int) -> int:
    """How many of a plan's intervals a fallback may apply: those that meet the constraints (all of
    a converged plan; of a real-time iteration's, its leading ``feasible_intervals``)."""
    if plan is None:
        return 0
    return big_n if plan.feasible_intervals is None else min(big_n, plan.feasible_intervals)


def shifted(
    nlp: HorizonNLP, values: np.ndarray, times: int, keep: int, per: int | None = None, path_state: bool = False
) -> np.ndarray:
    """``values`` (interval-major, ``per`` entries an interval) shifted by ``times`` intervals
    (:meth:`HorizonNLP.shift`, keeping ``keep`` intervals at the end; ``path_state``: primal
    values, whose path parameter moves on)."""
    for _ in range(times):
        values = nlp.shift(values, per=per, keep=keep, path_state=path_state)
    return values


def run_receding(
    nlp: HorizonNLP, solver: HorizonSolver, task: HorizonTask, x0: np.ndarray, label: str = "mppo"
) -> RecedingRun:
    """:class:`RecedingHorizon` ``(nlp, solver, task, label).run(x0)``."""
    return RecedingHorizon(nlp, solver, task, label).run(x0)


__all__ = ["REST_SPEED", "RecedingHorizon", "choose_end_phase_plan", "run_receding", "shifted"]
