"""The receding-horizon loop of MPPO (and later sMPPO), over any horizon NLP and solver.

Each step: build the parameters for the horizon starting at the current time (the measured
state x0, the references p(s(t)) at the collocation points, the remaining path time), solve
warm-started from the previous solution shifted by one interval (primal and dual), apply the
first interval, and shift.  A failed step is retried once from a cold initial guess (the
pseudo-inverse IK along the horizon, with a larger iteration budget), and where the rest
required after the path's end is what makes it fail, with rest required later (the task's
``relax``: "stop it by T where the limits allow, otherwise let it settle"); if that fails too, the
previous solution's next interval is applied and the step flagged (of a real-time iteration's
plan only the leading intervals that meet the constraints: ``Solution.feasible_intervals``).  While the loop applies such a
fallback plan, each step is solved from a cold start only: the warm start would be the same
plan that just failed, shifted once more (on the 3-joint reference, where 65 steps at the corner
P2 are infeasible, those warm solves took 3-5 s each to fail -- 200 monotone iterations and an
adaptive redo -- where the cold start detects the infeasibility in 0.5 s).  And once such a step
was found infeasible, the loop solves again only at every ``infeasible_retry_every``-th step
(default 4; sooner where the plan's feasible intervals would run short), applying the plan's
next intervals meanwhile: a hard stretch stays infeasible for a while (on the 3-joint reference,
64 steps at P2), and each of those cold starts took ~0.5 s to say so (that run: 47 -> 27 s of
CPU, the same energy to the last digit shown, docs/performance.md).  Where no converged plan is
left to fall back on, the best solution found is applied and the step flagged as unconverged.
The end phase -- from the first step whose bounds require rest within the horizon -- begins
with two solves (``end_phase_start = "best"``): the warm start, and a cold start from the IK
guess (an unconverged cold iterate polished by a warm IPOPT solve from it), and the plan of
lower cost is kept.  The NLP there is the whole rest of the task, and it has two kinds of local
optimum: ending with the arm where it is, or lowering it while the TCP holds the path's end and
regenerating the potential energy (with ``end_credit = "none"`` that lowers E).  The warm start
stays with the ending it comes from; on the reference's first end-phase step the cold start's
plan was 183 J (C) and 165 J (D) cheaper over the horizon, and on 3 joints, whose warm start had
the low ending already, as cheap (docs/results.md) -- where before, which ending a run took
depended on tiny differences of the state it entered the end phase in (docs/performance.md).
That first step's horizon ends where rest is required (C: at T + ``rest_after``, or within an
interval after it; D: at the end time the task fixes), so its plan is the whole rest of the task.  With ``end_phase = "follow"``
the loop applies that plan to the end without solving again; with ``"resolve"`` each later step
is solved anew, and its NLP is not the tail of the first one: the horizon keeps its length, so
its last intervals lie after the required rest, where holding the end pose still costs losses,
and each step weighs the end pose's holding power a little more than the task does (the run
ends at rest).  Every later step's NLP is met by the rest of the plan followed by rest in its
end pose (tests), so re-solving buys nothing the task asks for, only that bias; on the reference
it took 21.8 s of C's run and 100 s of D's (docs/performance.md).  Under real-time iterations a
plan's tail also decides when sMPPO's end time is fixed (``fixes_end``), and a Newton step's tail
is a prediction: such a plan is converged by IPOPT (``firm_up``) before it may fix the end.
The run ends when the path is done and every joint is at rest, or ``settle_limit`` seconds after
the path's end (reported).  Ctrl-C aborts the running solve and ends the loop with what was
applied before it (``interrupted``); a step whose solution is not finite and has nothing to fall
back on ends it too (``failed``), so no NaN is ever applied.
"""
from __future__ import annotations

import time
from collections import Counter
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Callable, Protocol

import numpy as np

from poseopt.interrupt import trap
from poseopt.methods.ik import IKTerms, converge_pose
from poseopt.path import RampedFeed, ReferencePath
from poseopt.progress import progress

if TYPE_CHECKING:  # the loop runs over any horizon NLP and solver with this interface
    from poseopt.methods.mppo import HorizonNLP, IpoptSolver, Solution

INFEASIBLE = "Infeasible_Problem_Detected"  # IPOPT's status for an NLP it found (locally) infeasible
REST_SPEED = 1e-6  # [m/s], [rad/s]: every joint slower than this counts as at rest


@dataclass
class RecedingResult:
    """What the loop applied: interval by interval, plus the solver's record."""

    states: list[np.ndarray] = field(default_factory=list)  # (d+1, 2n) per applied interval
    torques: list[np.ndarray] = field(default_factory=list)  # (n_torques, n) per applied interval
    status: Counter = field(default_factory=Counter)  # final status of every step
    retried: int = 0
    fallback_steps: list[int] = field(default_factory=list)  # steps that applied something else
    unconverged_steps: list[int] = field(default_factory=list)  # ... an unconverged solution
    step_seconds: list[float] = field(default_factory=list)  # wall time of each solved step
    step_cpu_seconds: list[float] = field(default_factory=list)  # ... and this process's CPU time (time.process_time):
    # what the step costs on one core, also when other processes share the cores (compare --jobs)
    iterations: list[int] = field(default_factory=list)
    applied_energy: list[float] = field(default_factory=list)  # [J] each applied interval's energy
    settle_time: float = 0.0  # [s] after the path's end until at rest
    at_rest: bool = False
    interrupted: bool = False  # Ctrl-C: the loop stopped after the last applied step
    failed: str = ""  # why the loop stopped early with nothing sane to apply (a non-finite solution)
    path_end_time: float | None = None  # [s] when the path was done (None: never)
    stopped: str = ""  # why the task ended the run early (the path not done), or ""
    rest_relaxed: int = 0  # times the rest requirement was moved later because a step was infeasible
    barrier_retried: int = 0  # warm solves redone with IPOPT's adaptive barrier update (see IpoptSolver.solve)
    fallback_cold_starts: int = 0  # steps after a fallback, solved from a cold start only (see the module doc)
    rti_fallbacks: int = 0  # solver "rti": warm steps its Newton steps left too far from the path, solved by IPOPT
    rti_end_phase: int = 0  # solver "rti": warm steps of the end phase (rest required), solved by IPOPT
    rti_firmed: int = 0  # solver "rti": Newton-step plans converged by IPOPT before a fallback on them
    # the end phase's first step (end_phase_start "best"): when, both plans' cost [J], which was kept
    end_phase_start: dict = field(default_factory=dict)
    end_checked: int = 0  # solver "rti": Newton-step plans converged by IPOPT before they fixed the end (sMPPO)
    end_phase_seconds: dict = field(default_factory=dict)  # [s] the end phase's solves: its first step's, all
    end_phase_followed: int = 0  # end_phase "follow": steps that applied the end phase's plan without a solve
    infeasible_waited: int = 0  # steps that applied a fallback plan unsolved, after an infeasible step (infeasible_retry_every)


def ik_states(nlp: HorizonNLP, terms: IKTerms, x0: np.ndarray, references: np.ndarray,
              t0: float) -> tuple[np.ndarray, np.ndarray]:
    """Pseudo-inverse IK through the horizon's references: q and FD qd at the (N, d) collocation points."""
    n, d, big_n = nlp.n, nlp.d, nlp.N
    times = np.concatenate([[t0], nlp.collocation_times(t0).ravel()])
    q = np.empty((len(times), n))
    q[0] = x0[:n]
    for i, target in enumerate(references.reshape(-1, 2), start=1):
        q[i], _, _ = converge_pose(terms, q[i - 1], target, 1.0, 1e-10, 30, False)
    qd = np.gradient(q, times, axis=0, edge_order=2) if len(times) > 2 else np.zeros_like(q)
    return q[1:].reshape(big_n, d, n), qd[1:].reshape(big_n, d, n)


def extend_last_interval(nlp: HorizonNLP, terms: IKTerms, plan: np.ndarray, targets) -> np.ndarray:
    """Fill the shifted plan's last interval (a copy of the one before it) with a guess on the path.

    ``shift = "extend"`` (not the default).  The copy stands still while the reference moves on
    by one interval (4.7 mm at the reference feed), the largest residual a warm step starts
    from.  Here each collocation point of the new interval moves on from the interval's start at
    its velocity and is pulled onto its reference by IK within the joint ranges, with the torques
    of that motion.  Measured: the residual drops from 4.66 to 0.17 (scaled), but a step takes
    about 9 more IPOPT iterations, since the shifted multipliers no longer fit the guess
    (docs/performance.md).  ``targets(xs)`` gives the (d, 2) references of the last interval from
    the extrapolated states xs (d, nx) (the task's; sMPPO's depend on s).
    """
    xs, us = nlp.unpack(np.array(plan, float))  # a copy: unpack's blocks are views
    n, h = nlp.n, nlp.settings.h
    start = xs[-2, -1] if nlp.N > 1 else xs[-1, -1]
    tau = nlp.colloc.tau[1:]
    new = np.tile(start, (nlp.d, 1))
    new[:, :n] = start[:n] + np.outer(tau * h, start[n:2 * n])
    new = _extend_path_state(nlp, new, start, tau * h)
    robot = nlp.robot
    for j, target in enumerate(targets(new)):
        new[j, :n] = _bounded_pose(terms, robot, new[j, :n], target)
    new[:, n:2 * n] = np.clip(new[:, n:2 * n], -robot.max_speed, robot.max_speed)
    # the torques that keep these velocities (qdd = 0): tau = c(q, qd) - g(q), eq. (2.1)
    tau = robot.inverse_dynamics(new[:, :n], new[:, n:2 * n], np.zeros((nlp.d, n)))
    us[-1, :, :n] = np.clip(tau[nlp.d - nlp.n_torques:], -robot.max_effort, robot.max_effort)
    xs[-1] = new
    return nlp.pack(xs, us)


def _bounded_pose(terms: IKTerms, robot, q: np.ndarray, target: np.ndarray, iterations: int = 10) -> np.ndarray:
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
    us = holding[:, d - nlp.n_torques:, :]  # every collocation point, or the interval's end
    return np.clip(us, -nlp.robot.max_effort, nlp.robot.max_effort)


class HorizonTask(Protocol):
    """What the loop asks of a task (C: :class:`FixedTiming`; D: ``smppo.ScaledTiming``)."""

    max_steps: int

    def step(self, x: np.ndarray, t0: float, u_prev: np.ndarray,
             plan: np.ndarray | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...  # p, lbx, ubx
    def cold_guess(self, terms: IKTerms, x: np.ndarray, t0: float) -> np.ndarray: ...
    def extend(self, terms: IKTerms, plan: np.ndarray, t0: float) -> np.ndarray: ...  # the shifted plan's new last interval
    def relax(self, t0: float) -> bool: ...  # loosen what made this step infeasible, if anything
    def path_done(self, x: np.ndarray, t: float) -> bool: ...
    def fixes_end(self, x: np.ndarray, plan: np.ndarray) -> bool: ...  # step() with this plan fixes the end time
    def rest_control(self, x: np.ndarray) -> np.ndarray: ...
    def speeds(self, x: np.ndarray) -> np.ndarray: ...  # all zero at rest
    def applied(self, states: np.ndarray, controls: np.ndarray, t: float) -> str: ...  # "" or why to stop


class FixedTiming:
    """What the loop needs to know about a task whose timing law is fixed (method C).

    Each step's parameters: the references p(s(t)) at the horizon's collocation points, the path
    time left after the horizon; its bounds: rest from ``rest_after`` past the path's end on.
    The path is done at T = the timing law's duration.
    """

    def __init__(self, nlp: HorizonNLP, path: ReferencePath, timing: RampedFeed) -> None:
        self.nlp, self.path, self.timing = nlp, path, timing
        settings = nlp.settings
        self.max_steps = int(np.ceil(timing.duration / settings.h - 1e-9)) + int(
            np.ceil(settings.settle_limit / settings.h - 1e-9))
        self.rest_from = timing.duration + settings.rest_after  # [s] rest required from then on

    def relax(self, t0: float) -> bool:
        """Where rest by ``rest_from`` makes a step infeasible, require it later ("let it settle"),
        by a quarter horizon at a time, up to ``settle_limit`` after the path's end."""
        settings = self.nlp.settings
        horizon_end = t0 + self.nlp.N * settings.h
        latest = self.timing.duration + settings.settle_limit
        if self.rest_from > horizon_end or self.rest_from >= latest or settings.formulation == "paper":
            return False  # rest is not what this step is asked for
        self.rest_from = min(latest, self.rest_from + max(settings.h, 0.25 * self.nlp.N * settings.h))
        return True

    def _references(self, t0: float) -> np.ndarray:
        nlp = self.nlp
        return self.path.position(self.timing.s(nlp.collocation_times(t0).ravel())).reshape(nlp.N, nlp.d, 2)

    def step(self, x: np.ndarray, t0: float, u_prev: np.ndarray, plan: np.ndarray | None):
        nlp, end = self.nlp, self.timing.duration
        p = nlp.parameters(x, self._references(t0), end - (t0 + nlp.N * nlp.settings.h), u_prev,
                           after_end=nlp.after_end(t0, self.rest_from))
        lbx, ubx = nlp.bounds(t0, self.rest_from)
        return p, lbx, ubx

    def cold_guess(self, terms: IKTerms, x: np.ndarray, t0: float) -> np.ndarray:
        nlp = self.nlp
        q, qd = ik_states(nlp, terms, x, self._references(t0), t0)
        return nlp.pack(np.concatenate([q, qd], axis=2), holding_torques(nlp, q))

    def extend(self, terms: IKTerms, plan: np.ndarray, t0: float) -> np.ndarray:
        """The shifted plan with its new last interval on the path (see :func:`extend_last_interval`)."""
        return extend_last_interval(self.nlp, terms, plan, lambda xs: self._references(t0)[-1])

    def path_done(self, x: np.ndarray, t: float) -> bool:
        return t >= self.timing.duration - 1e-9

    def fixes_end(self, x: np.ndarray, plan: np.ndarray) -> bool:
        """Never: the end time is the timing law's (no plan decides it)."""
        return False

    def rest_control(self, x: np.ndarray) -> np.ndarray:
        """The control that holds the robot at rest: tau = -g(q)."""
        return -np.asarray(self.nlp.robot.gravity(x[: self.nlp.n])).ravel()

    def speeds(self, x: np.ndarray) -> np.ndarray:
        """Everything that must be zero at rest: the joint velocities."""
        return x[self.nlp.n: 2 * self.nlp.n]

    def applied(self, states: np.ndarray, controls: np.ndarray, t: float) -> str:
        """Told of every applied interval; a reason to stop the run early, or "" (never, here)."""
        return ""


def run_receding(nlp: HorizonNLP, solver: IpoptSolver, task: HorizonTask, x0: np.ndarray,
                 label: str = "mppo") -> RecedingResult:
    """The receding-horizon loop over any horizon NLP, solver and task (see the module doc)."""
    settings = nlp.settings
    h, big_n = settings.h, nlp.N
    terms = IKTerms(nlp.robot)
    result = RecedingResult()
    x = np.asarray(x0, float).copy()
    u_prev = task.rest_control(x)  # at rest: holding torque
    previous: Solution | None = None
    offset = 0  # intervals of `previous` already applied since it was solved
    energy = 0.0
    path_end: float | None = None  # when the path was done
    following = False  # end_phase "follow": the converged end-phase plan in `previous` is applied as it is
    end_phase_from = 0  # index in result.step_seconds of the end phase's first step
    infeasible = False  # the last solve found its NLP infeasible (see waiting, below)

    def warm_plan(plan: Solution, shifts: int, keep: int, t0: float) -> np.ndarray:
        """``plan`` shifted to the current step, its new last interval as ``shift`` asks."""
        warm = _shifted(nlp, plan.x, shifts, keep, path_state=True)
        return task.extend(terms, warm, t0) if settings.shift == "extend" else warm

    bar = progress(range(task.max_steps), desc=f"{label}: steps", unit="step")
    with trap() as ctrl_c:
        for step in bar:
            if ctrl_c.requested:  # Ctrl-C while the last step was being applied
                result.interrupted = True
                break
            t0 = step * h
            following = following and offset + 1 < _feasible(previous, big_n)  # end_phase "follow": its plan, unsolved
            # after a step found infeasible while a fallback plan is applied: the next solve a few steps later
            # (a hard stretch stays infeasible for a while; each cold start takes ~0.5 s to say so), as long as
            # the plan has intervals to spare
            waiting = (infeasible and offset % settings.infeasible_retry_every != 0
                       and offset + 1 + settings.infeasible_retry_every < _feasible(previous, big_n))
            keep = nlp.kept_end(previous.x) if previous is not None else 0  # the same for plan and multipliers
            # the warm start (none while following: the task's end time is fixed then, no plan decides anything)
            plan = warm_plan(previous, offset + 1, keep, t0) if previous is not None and not following else None
            started, started_cpu = time.perf_counter(), time.process_time()
            if plan is not None and offset == 0 and previous.feasible_intervals is not None \
                    and hasattr(solver, "firm_up") and task.fixes_end(x, plan):
                # a real-time iteration's plan would fix the end time (sMPPO), which its tail decides: a
                # Newton step's tail is a prediction (seen: the end fixed 1.2 s early), so IPOPT converges it
                firmed = None
                with ctrl_c.abortable():
                    firmed = solver.firm_up(previous, converge=True)
                if ctrl_c.requested:
                    result.interrupted = True
                    break
                if firmed is not None:
                    result.end_checked += 1
                    previous, keep = firmed, nlp.kept_end(firmed.x)
                    plan = warm_plan(previous, 1, keep, t0)
            p, lbx, ubx = task.step(x, t0, u_prev, plan)
            if following:
                offset += 1
                result.end_phase_followed += 1
            elif waiting:  # the fallback plan's next interval, unsolved
                offset += 1
                result.fallback_steps.append(step)
                result.infeasible_waited += 1
            else:
                cold: Solution | None = None  # this step's solve from the cold guess, if it made one after a warm start
                with ctrl_c.abortable():
                    if previous is not None and offset > 0:  # the last step applied a fallback: start cold
                        # (its warm start from this plan and its cold retry both failed; warm starts from the
                        # stale plan were seen to take 10x as long as a cold start to fail again, see the module doc)
                        result.fallback_cold_starts += 1
                        sol = cold = solver.solve(task.cold_guess(terms, x, t0), p, lbx, ubx)
                    elif previous is not None:  # warm start: the last converged plan, shifted to the current step
                        shifts = offset + 1
                        sol = solver.solve(plan, p, lbx, ubx, _shifted(nlp, previous.lam_x, shifts, keep),
                                           _shifted(nlp, previous.lam_g, shifts, keep, per=nlp.constraints_per_interval))
                        if not sol.success and not ctrl_c.requested:  # retry once from a cold initial guess
                            result.retried += 1
                            sol = cold = solver.solve(task.cold_guess(terms, x, t0), p, lbx, ubx)
                    else:
                        sol = solver.solve(task.cold_guess(terms, x, t0), p, lbx, ubx)
                    if not sol.success and not ctrl_c.requested and task.relax(t0):  # rest later, if that helps
                        result.rest_relaxed += 1
                        p, lbx, ubx = task.step(x, t0, u_prev, plan)
                        sol = solver.solve(plan if plan is not None else task.cold_guess(terms, x, t0), p, lbx, ubx)
                        cold = None  # (other bounds now)
                    if not result.end_phase_start and previous is not None and np.any(lbx == ubx) \
                            and not ctrl_c.requested:  # the end phase begins (a first step there is cold anyway)
                        end_phase_from = len(result.step_seconds)  # (this step's entry)
                        sol = _best_end_phase_start(nlp, solver, sol, cold, lambda: task.cold_guess(terms, x, t0),
                                                    p, lbx, ubx, t0, result)
                if ctrl_c.requested:  # Ctrl-C: this step's solve was aborted; keep what was applied before it
                    result.interrupted = True
                    break
                if not sol.success and previous is not None and offset == 0 and hasattr(solver, "firm_up"):
                    # a fallback on a real-time iteration's plan: firmed up if feasible only in part (rti.py)
                    with ctrl_c.abortable():
                        previous = solver.firm_up(previous) or previous
                    if ctrl_c.requested:
                        result.interrupted = True
                        break
                result.step_seconds.append(time.perf_counter() - started)
                result.step_cpu_seconds.append(time.process_time() - started_cpu)
                result.iterations.append(sol.iterations)
                result.barrier_retried += int(sol.barrier_retried)
                result.status[sol.status] += 1
                infeasible = sol.status == INFEASIBLE
                if sol.success:
                    previous, offset = sol, 0
                elif previous is not None and offset + 1 < _feasible(previous, big_n):  # the previous plan's next interval
                    offset += 1
                    result.fallback_steps.append(step)
                elif not sol.applicable:  # nothing sane to apply (NaN): stop, keep what was applied
                    result.failed = (f"step {step} (t = {t0:.3f} s) ended {sol.status}, its cold retry too, and no "
                                     "converged plan was left to fall back on")
                    break
                else:  # nothing converged to fall back on: apply the best found, and say so
                    previous, offset = sol, 0
                    result.fallback_steps.append(step)
                    result.unconverged_steps.append(step)
                if settings.end_phase == "follow" and sol.success and previous.feasible_intervals is None \
                        and np.any(lbx == ubx):
                    following = True  # a converged plan of the end phase: the whole rest of the task
            xs, us = nlp.unpack(previous.x)
            k = min(offset, big_n - 1)
            interval_states = np.vstack([x[None, :], xs[k]])
            result.states.append(interval_states)
            result.torques.append(us[k].copy())
            e_step = interval_energy(nlp, interval_states, us[k])
            energy += e_step
            result.applied_energy.append(e_step)
            x = xs[k, -1].copy()
            u_prev = us[k, -1].copy()
            stop = task.applied(interval_states, us[k], t0 + h)
            if stop:  # the task says this run cannot end as asked (sMPPO: the feed stalled)
                result.stopped = stop
                break
            if hasattr(bar, "set_postfix"):
                bar.set_postfix(step_ms=f"{1e3 * result.step_seconds[-1]:.0f}", E_J=f"{energy:.0f}", refresh=False)
            if path_end is None and task.path_done(x, t0 + h):
                path_end = t0 + h
            if path_end is not None and np.all(np.abs(task.speeds(x)) < REST_SPEED):
                result.at_rest = True
                result.settle_time = max(0.0, t0 + h - path_end)
                break
            if path_end is not None and t0 + h - path_end >= settings.settle_limit - 1e-9:
                result.settle_time = t0 + h - path_end
                break
    result.path_end_time = path_end
    if result.end_phase_start and len(result.step_seconds) > end_phase_from:  # what the end phase's solves
        # took [s]: its first step (with "best", two solves), and all of them
        result.end_phase_seconds = {"first_step": result.step_seconds[end_phase_from],
                                    "all": float(sum(result.step_seconds[end_phase_from:]))}
    if hasattr(bar, "close"):
        bar.close()
    return result


def _best_end_phase_start(nlp: HorizonNLP, solver, sol: Solution, cold: Solution | None,
                          cold_guess: Callable[[], np.ndarray], p: np.ndarray, lbx: np.ndarray, ubx: np.ndarray,
                          t0: float, result: RecedingResult) -> Solution:
    """The end phase's first step (module doc): ``sol`` (the warm start's), or the cold start's
    plan if it converged to a lower cost; recorded in ``result.end_phase_start``.  ``cold``: the
    step's own solve from ``cold_guess()`` where the loop made one (its warm start failed, or it
    started cold after a fallback); ``sol`` then is no warm start's."""
    result.end_phase_start = {"t_s": t0, "kept": "warm"}
    if nlp.settings.end_phase_start == "warm":
        return sol
    alt = cold if cold is not None else solver.solve(cold_guess(), p, lbx, ubx)
    if not alt.success and alt.applicable:  # (IPOPT's own, under real-time iterations too: a converged plan)
        polished = getattr(solver, "ipopt", solver).solve(alt.x, p, lbx, ubx, alt.lam_x, alt.lam_g)
        alt = polished if polished.success else alt
    warm_cost = nlp.cost(sol.x, p) if sol.success and cold is None else None
    cold_cost = nlp.cost(alt.x, p) if alt.success else None
    result.end_phase_start.update({"warm_cost_J": warm_cost, "cold_cost_J": cold_cost})
    if cold_cost is not None and (warm_cost is None or cold_cost < warm_cost):
        result.end_phase_start["kept"] = "cold"
        return alt
    return sol


def _feasible(plan: Solution, big_n: int) -> int:
    """How many of a plan's intervals a fallback may apply: those that meet the constraints (all of
    a converged IPOPT plan; of a real-time iteration's, the leading ones within rti.RTI_FALLBACK_VIOL
    -- its later intervals are a prediction, mm off the path near the horizon's end)."""
    return big_n if plan.feasible_intervals is None else min(big_n, plan.feasible_intervals)


def interval_energy(nlp: HorizonNLP, states: np.ndarray, controls: np.ndarray, part: int = 0) -> float:
    """Radau quadrature over one interval, with the torques applied, of P_w (``part`` 0; 1: P_loss, 2: P_mech)."""
    n, d = nlp.n, nlp.d
    total = 0.0
    for j in range(1, d + 1):
        tau = controls[j - 1] if nlp.n_torques == d else controls[0]
        total += nlp.settings.h * nlp.colloc.B[j - 1] * float(nlp.drives.power(tau[:n], states[j, n:2 * n])[part])
    return total


def _shifted(nlp: HorizonNLP, values: np.ndarray, times: int, keep: int, per: int | None = None,
             path_state: bool = False) -> np.ndarray:
    """``values`` (interval-major, ``per`` entries an interval) shifted by ``times`` intervals
    (:meth:`HorizonNLP.shift`, keeping ``keep`` intervals at the end; ``path_state``: primal
    values, whose path parameter moves on)."""
    for _ in range(times):
        values = nlp.shift(values, per=per, keep=keep, path_state=path_state)
    return values


__all__ = ["FixedTiming", "HorizonTask", "RecedingResult", "extend_last_interval", "holding_torques", "ik_states", "interval_energy", "run_receding"]
