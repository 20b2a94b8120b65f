"""The receding-horizon loop of MPPO (and later sMPPO), over any horizon NLP and solver.

Each step: build the parameters for the horizon starting at the current time (the measured
state x0, the references p(s(t)) at the collocation points, the remaining path time), solve
warm-started from the previous solution shifted by one interval (primal and dual), apply the
first interval, and shift.  A failed step is retried once from a cold initial guess (the
pseudo-inverse IK along the horizon, with a larger iteration budget); if that fails too, the
previous solution's next interval is applied and the step flagged.  Where no converged plan is
left to fall back on, the best solution found is applied and the step flagged as unconverged.
The run ends when the path is done and every joint is at rest, or ``settle_limit`` seconds after
the path's end (reported).  Ctrl-C aborts the running solve and ends the loop with what was
applied before it (``interrupted``); a step whose solution is not finite and has nothing to fall
back on ends it too (``failed``), so no NaN is ever applied.
"""
from __future__ import annotations

import time
from collections import Counter
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from poseopt.interrupt import trap
from poseopt.methods.ik import IKTerms, converge_pose
from poseopt.path import RampedFeed, ReferencePath
from poseopt.progress import progress

if TYPE_CHECKING:  # the loop runs over any horizon NLP and solver with this interface
    from poseopt.methods.mppo import HorizonNLP, IpoptSolver, Solution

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
    step_seconds: list[float] = field(default_factory=list)
    iterations: list[int] = field(default_factory=list)
    applied_energy: list[float] = field(default_factory=list)  # [J] each applied interval's energy
    settle_time: float = 0.0  # [s] after the path's end until at rest
    at_rest: bool = False
    interrupted: bool = False  # Ctrl-C: the loop stopped after the last applied step
    failed: str = ""  # why the loop stopped early with nothing sane to apply (a non-finite solution)


def ik_guess(nlp: HorizonNLP, terms: IKTerms, x0: np.ndarray, references: np.ndarray, t0: float) -> np.ndarray:
    """A cold initial guess: pseudo-inverse IK through the horizon's references, FD velocities."""
    n, d, big_n = nlp.n, nlp.d, nlp.N
    times = np.concatenate([[t0], nlp.collocation_times(t0).ravel()])
    q = np.empty((len(times), n))
    q[0] = x0[:n]
    for i, target in enumerate(references.reshape(-1, 2), start=1):
        q[i], _, _ = converge_pose(terms, q[i - 1], target, 1.0, 1e-10, 30, False)
    qd = np.gradient(q, times, axis=0, edge_order=2) if len(times) > 2 else np.zeros_like(q)
    qd[0] = x0[n:]
    xs = np.concatenate([q[1:], qd[1:]], axis=1).reshape(big_n, d, 2 * n)
    holding = -np.asarray(nlp.robot.gravity.map(len(q) - 1)(q[1:].T)).T.reshape(big_n, d, n)  # tau = -g at rest
    us = holding[:, d - nlp.n_torques:, :]  # every collocation point, or the interval's end
    return nlp.pack(xs, np.clip(us, -nlp.robot.max_effort, nlp.robot.max_effort))


def run_receding(nlp: HorizonNLP, solver: IpoptSolver, path: ReferencePath, timing: RampedFeed, x0: np.ndarray,
                 label: str = "mppo") -> RecedingResult:
    settings = nlp.settings
    h, big_n, n = settings.h, nlp.N, nlp.n
    terms = IKTerms(nlp.robot)
    result = RecedingResult()
    end = timing.duration
    steps_path = int(np.ceil(end / h - 1e-9))
    max_steps = steps_path + int(np.ceil(settings.settle_limit / h - 1e-9))
    x = np.asarray(x0, float).copy()
    tau_prev = -np.asarray(nlp.robot.gravity(x[:n])).ravel()  # at rest: holding torque
    previous: Solution | None = None
    offset = 0  # intervals of `previous` already applied since it was solved
    energy = 0.0
    bar = progress(range(max_steps), desc=f"{label}: steps", unit="step")
    with trap() as ctrl_c:
        for step in bar:
            if ctrl_c.requested:  # Ctrl-C while the last step was being applied
                result.interrupted = True
                break
            t0 = step * h
            references = path.position(timing.s(nlp.collocation_times(t0).ravel())).reshape(big_n, nlp.d, 2)
            p = nlp.parameters(x, references, end - (t0 + big_n * h), tau_prev)
            lbx, ubx = nlp.bounds(t0, end + settings.rest_after)
            started = time.perf_counter()
            with ctrl_c.abortable():
                if previous is not None:  # warm start: the last converged plan, shifted to the current step
                    shifts = offset + 1
                    sol = solver.solve(_shifted(nlp, previous.x, shifts), p, lbx, ubx,
                                       _shifted(nlp, previous.lam_x, shifts),
                                       _shifted(nlp, previous.lam_g, shifts, per=nlp.constraints_per_interval))
                    if not sol.success and not ctrl_c.requested:  # retry once from a cold initial guess
                        result.retried += 1
                        sol = solver.solve(ik_guess(nlp, terms, x, references, t0), p, lbx, ubx)
                else:
                    sol = solver.solve(ik_guess(nlp, terms, x, references, t0), p, lbx, ubx)
            if ctrl_c.requested:  # Ctrl-C: this step's solve was aborted; keep what was applied before it
                result.interrupted = True
                break
            result.step_seconds.append(time.perf_counter() - started)
            result.iterations.append(sol.iterations)
            result.status[sol.status] += 1
            if sol.success:
                previous, offset = sol, 0
            elif previous is not None and offset + 1 < big_n:  # apply the previous plan's next interval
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
            xs, us = nlp.unpack(previous.x)
            k = min(offset, big_n - 1)
            interval_states = np.vstack([x[None, :], xs[k]])
            result.states.append(interval_states)
            result.torques.append(us[k].copy())
            e_step = float(_interval_energy(nlp, interval_states, us[k]))
            energy += e_step
            result.applied_energy.append(e_step)
            x = xs[k, -1].copy()
            tau_prev = us[k, -1].copy()
            if hasattr(bar, "set_postfix"):
                bar.set_postfix(step_ms=f"{1e3 * result.step_seconds[-1]:.0f}", E_J=f"{energy:.0f}", refresh=False)
            if t0 + h >= end - 1e-9 and np.all(np.abs(x[n:]) < REST_SPEED):
                result.at_rest = True
                result.settle_time = max(0.0, t0 + h - end)
                break
        else:
            result.settle_time = settings.settle_limit
    if hasattr(bar, "close"):
        bar.close()
    return result


def _interval_energy(nlp: HorizonNLP, states: np.ndarray, torques: np.ndarray) -> float:
    """Radau quadrature of P_w over one interval with the torques applied."""
    n, d = nlp.n, nlp.d
    total = 0.0
    for j in range(1, d + 1):
        tau = torques[j - 1] if nlp.n_torques == d else torques[0]
        total += nlp.settings.h * nlp.colloc.B[j - 1] * float(nlp.drives.power(tau, states[j, n:])[0])
    return total


def _shifted(nlp: HorizonNLP, values: np.ndarray, times: int, per: int | None = None) -> np.ndarray:
    """``values`` (interval-major, ``per`` entries an interval) shifted by ``times`` intervals."""
    for _ in range(times):
        values = nlp.shift(values, per=per)
    return values


__all__ = ["RecedingResult", "ik_guess", "run_receding"]
