"""Real-time iterations (``solver = "rti"``, methods/rti.py): Newton steps on the horizon NLP's
barrier KKT system, against IPOPT on the same NLPs, on a short path with a small horizon."""

from __future__ import annotations

import dataclasses
import importlib

import casadi as ca
import numpy as np
import pytest
import scipy.sparse as sp
from conftest import SHORT_PATH

import poseopt
from poseopt.feasibility import start_pose
from poseopt.ik.common import IKTerms
from poseopt.mpc.fixed_timing import FixedTiming
from poseopt.mpc.loop import run_receding
from poseopt.mpc.scaled_timing import ScaledTiming
from poseopt.ocp.horizon_nlp import COST_SCALE
from poseopt.ocp.transcription import build_horizon_nlp
from poseopt.solvers.base import SolveStatus
from poseopt.solvers.ipopt import IpoptSolver
from poseopt.solvers.kkt import DUAL_REG, PRIMAL_REG
from poseopt.solvers.rti import RTI_DUAL_TAIL, RTI_STATUS, RealTimeIteration

rti_module = importlib.import_module("poseopt.solvers.rti")
kkt_module = importlib.import_module("poseopt.solvers.kkt")

SETTINGS = {"horizon": 16, "h": 0.025, "degree": 3}


@pytest.fixture(scope="module")
def short(tmp_path_factory):
    folder = tmp_path_factory.mktemp("rti")
    (folder / "p.csv").write_text(SHORT_PATH)
    (folder / "s.toml").write_text(
        'base = "paper"\n[path]\nwaypoints = "p.csv"\n[timing]\nduration = 3.0\nramp = 0.5\n'
    )
    sc = poseopt.load_scenario(folder / "s.toml")
    return dataclasses.replace(
        sc, mppo=dataclasses.replace(sc.mppo, **SETTINGS), smppo=dataclasses.replace(sc.smppo, **SETTINGS)
    )


def _warm_step(nlp, task, x, steps: int = 6):
    """IPOPT through the first ``steps`` steps from the state ``x`` (as the loop does it); then
    the next step's parameters, bounds and warm start (the last solution shifted, primal and dual)."""
    solver, terms, h = IpoptSolver(nlp), IKTerms(nlp.robot), nlp.settings.h
    u_prev = task.rest_control(x)
    sol = None
    for step in range(steps + 1):
        plan = None if sol is None else nlp.shift(sol.x, path_state=True)
        p, lbx, ubx = task.step(x, step * h, u_prev, plan)
        if step == steps:
            return p, lbx, ubx, plan, nlp.shift(sol.lam_x), nlp.shift(sol.lam_g, per=nlp.constraints_per_interval)
        sol = (
            solver.solve(task.cold_guess(terms, x, 0.0), p, lbx, ubx)
            if sol is None
            else solver.solve(
                plan, p, lbx, ubx, nlp.shift(sol.lam_x), nlp.shift(sol.lam_g, per=nlp.constraints_per_interval)
            )
        )
        assert sol.success
        xs, us = nlp.unpack(sol.x)
        x, u_prev = xs[0, -1].copy(), us[0, -1].copy()
    raise AssertionError("unreachable")


@pytest.fixture(scope="module")
def fixed_timing(short):
    """C's horizon NLP, its task and the start state."""
    nlp = build_horizon_nlp(short.robot, short.drives, short.mppo)
    x0 = np.concatenate([start_pose(short, short.robot), np.zeros(nlp.n)])
    return nlp, FixedTiming(nlp, short.path, short.timing), x0


@pytest.fixture(scope="module")
def scaled_timing(short):
    """D's horizon NLP (s and sd as states), its task and the start state."""
    nlp = build_horizon_nlp(short.robot, short.drives, short.smppo, short.path)
    x0 = np.concatenate([start_pose(short, short.robot), np.zeros(nlp.n), [0.0, 0.0]])
    return nlp, ScaledTiming(nlp, short.path, short.smppo), x0


def test_the_kkt_matrix_in_its_fixed_pattern_is_the_newton_matrix(fixed_timing, rng):
    """The nonzeros scattered into the one pattern give [[W + diag(sigma), J'], [J, -diag(D)]]
    (upper triangle), W the Hessian of f + lam' g and J the Jacobian of g, as CasADi derives them."""
    nlp = fixed_timing[0]
    rti = RealTimeIteration(nlp)
    n, m = nlp.x.numel(), nlp.g.numel()
    w, p, lam = rng.uniform(-0.5, 0.5, n), rng.uniform(-0.5, 0.5, nlp.p.numel()), rng.uniform(-1, 1, m)
    sigma, diag_g = rng.uniform(0.1, 1.0, n), rng.uniform(1e-3, 1e-2, m)
    _, _, jac, hess = rti._terms(w, p, lam)
    upper = rti.kkt.matrix(hess, jac, sigma, diag_g).toarray()
    lam_s = ca.SX.sym("lam", m)
    plain = ca.Function(
        "plain", [nlp.x, nlp.p, lam_s], [ca.hessian(nlp.f + ca.dot(lam_s, nlp.g), nlp.x)[0], ca.jacobian(nlp.g, nlp.x)]
    )
    big_w, big_j = (np.asarray(ca.DM(v).full()) for v in plain(w, p, lam))
    full = np.block([[big_w + np.diag(sigma), big_j.T], [big_j, -np.diag(diag_g)]])
    assert np.allclose(upper, np.triu(upper))
    assert np.allclose(upper + np.triu(upper, 1).T, full, rtol=1e-12, atol=1e-12 * np.abs(full).max())


def test_newton_steps_converge_superlinearly_to_ipopts_optimum(fixed_timing):
    """From the loop's warm start, repeated Newton steps reach the KKT point IPOPT converges to
    at the same barrier parameter (``rti_mu``, 1e-6), the last steps shrinking faster than linearly (each
    ratio of consecutive steps smaller than the one before); one step already meets the
    constraints of the interval that is applied."""
    nlp, task, x0 = fixed_timing
    p, lbx, ubx, plan, lam_x, lam_g = _warm_step(nlp, task, x0)
    exact = IpoptSolver(nlp, {"tol": 1e-10, "mu_target": nlp.settings.rti_mu, "mu_strategy": "monotone"}).solve(
        plan, p, lbx, ubx, lam_x, lam_g
    )
    assert exact.success
    rti = RealTimeIteration(nlp)
    w, lam, z_l, z_u, iterations, violation = rti.newton(plan, p, lbx, ubx, lam_x, lam_g, max_iter=10, until_near=False)
    steps = np.array(rti.steps)
    assert iterations == 10 and steps[0] > 1e-4 and steps[-1] < 1e-8
    significant = steps[: np.argmax(steps < 1e-8) + 1][-4:]  # the last 4 down to the first below 1e-8
    ratios = significant[1:] / significant[:-1]
    assert np.all(np.diff(ratios) < 0.0) and ratios[-1] < 1e-2, steps
    assert np.abs(w - exact.x).max() < 1e-5 * max(1.0, np.abs(exact.x).max())
    assert violation.max() < 1e-8
    # stationarity of the Lagrangian: grad f + J' lam + z_u - z_l = 0
    grad_l = rti._terms(w, p, lam)[0]
    free = lbx < ubx
    assert np.abs((grad_l + z_u - z_l)[free]).max() < 1e-8
    one = RealTimeIteration(nlp)
    *_, first = one.newton(plan, p, lbx, ubx, lam_x, lam_g, max_iter=1)
    assert first[: nlp.constraints_per_interval].max() < nlp.settings.constr_viol_tol


def test_ipopts_plans_lie_on_the_central_path_of_the_newton_steps(short):
    """The real-time iterations' IPOPT stops at their Newton steps' barrier parameter (its
    mu_target is ``rti_mu``), so a fallback's plan is where the next Newton steps start from: a
    Newton step at rti_mu from IPOPT's own plan hardly moves it (measured 1.6e-6 at rti_mu =
    1e-4), from IPOPT's optimum at mu -> 0 (a plain IpoptSolver's) it moves 10^4 times as far
    (2.9e-2: the barrier problem's optimum is another point).  The barrier's price is what that
    optimum costs more, at most mu per bound (in the NLP's cost units), as for a convex problem
    (measured 0.67 J of a bound of 14.4 J)."""
    mu = 1e-4
    mppo = dataclasses.replace(short.mppo, rti_mu=mu)
    nlp = build_horizon_nlp(short.robot, short.drives, mppo)
    x0 = np.concatenate([start_pose(short, short.robot), np.zeros(nlp.n)])
    p, lbx, ubx, plan, lam_x, lam_g = _warm_step(nlp, FixedTiming(nlp, short.path, short.timing), x0)
    moved, costs = [], []
    for ipopt in (RealTimeIteration(nlp).ipopt, IpoptSolver(nlp)):  # (a plain IpoptSolver: mu -> 0)
        sol = ipopt.solve(plan, p, lbx, ubx, lam_x, lam_g)
        assert sol.success
        rti = RealTimeIteration(nlp)
        rti.newton(sol.x, p, lbx, ubx, sol.lam_x, sol.lam_g, max_iter=1, until_near=False)
        moved.append(rti.steps[0])
        costs.append(nlp.cost(sol.x, p))
    assert moved[0] < 1e-4 and moved[1] > 100.0 * moved[0], moved
    bounds = np.count_nonzero(np.isfinite(lbx) & (lbx < ubx)) + np.count_nonzero(np.isfinite(ubx) & (lbx < ubx))
    assert -1e-6 * abs(costs[1]) < costs[0] - costs[1] < mu * bounds / COST_SCALE, (costs, bounds)


@pytest.mark.parametrize("refine", [0, 6])
def test_a_refined_newton_step_solves_the_unregularised_kkt_system(fixed_timing, rng, refine, monkeypatch):
    """The step is solved with the factors of the regularised matrix (1e-8 on both diagonals,
    which QDLDL's pivot-free LDL' needs) and refined against the matrix without it: refined, it
    is the exact Newton step (residual ~1e-12 of the right-hand side); unrefined it is not
    (which made the iterates converge linearly, at a rate of ~0.1, docs/performance.md)."""
    monkeypatch.setattr(kkt_module, "RTI_REFINE", refine)
    nlp, task, x0 = fixed_timing
    p, lbx, ubx, plan, lam_x, lam_g = _warm_step(nlp, task, x0)
    rti = RealTimeIteration(nlp)
    n, m = nlp.x.numel(), nlp.g.numel()
    _, _, jac, hess = rti._terms(plan, p, lam_g)
    sigma = rng.uniform(1e-6, 1e-2, n)
    rhs = rng.uniform(-1.0, 1.0, n + m)
    step = rti.kkt.step(hess, jac, sigma + PRIMAL_REG, np.full(m, DUAL_REG), rhs)
    upper = rti.kkt.matrix(hess, jac, sigma, np.zeros(m))
    exact = upper + sp.triu(upper, k=1).T  # (the symmetric matrix from its stored upper triangle)
    residual = np.abs(exact @ step - rhs).max() / np.abs(rhs).max()
    if refine:
        assert residual < 1e-9
    else:
        assert residual > 1e-8  # (what the refinement is for: the test can tell the two apart)


def test_bound_multipliers_take_their_barrier_value_where_the_full_step_is_blocked():
    """A bound multiplier whose Newton step would take it below (1 - tau) of its value (a bound
    that was active and no longer is) is set to mu / its new slack; the others take their full
    step; unbounded variables have none."""
    z = np.array([2.0, 1e-3, 5.0, 0.0])
    dz = np.array([-1.0, -0.5, -4.99, 0.3])
    slack = np.array([1e-3, 2.0, 1e-2, 1.0])
    mask = np.array([True, True, True, False])
    out = rti_module._bound_multipliers(z, dz, slack, mask, 1e-6)
    assert out[0] == 1.0  # full step: 2 - 1 stays above 0.005 * 2
    assert out[1] == pytest.approx(1e-6 / 2.0)  # blocked: 1e-3 - 0.5 < 0
    assert out[2] == pytest.approx(1e-6 / 1e-2)  # blocked: 5 - 4.99 = 0.01 < (1 - 0.995) * 5
    assert out[3] == 0.0 and np.all(out[:3] > 0.0)


def test_an_applied_newton_step_is_stationary_to_the_dual_tolerance(short):
    """With ``rti_dual_tol``, a warm step is applied as Newton steps only once the Lagrangian's
    gradient grad f + J' lam - z_l + z_u is within the tolerance on all but the horizon's last
    RTI_DUAL_TAIL intervals (the part the constraints' check leaves out too), not only once the
    constraints are met: what keeps C's runs on IPOPT's (docs/performance.md)."""
    tol = 1e-5
    settings = dataclasses.replace(short.mppo, solver="rti", rti_max_iter=8, rti_dual_tol=tol)
    nlp = build_horizon_nlp(short.robot, short.drives, settings)
    task = FixedTiming(nlp, short.path, short.timing)
    x0 = np.concatenate([start_pose(short, short.robot), np.zeros(nlp.n)])
    p, lbx, ubx, plan, lam_x, lam_g = _warm_step(nlp, task, x0)
    rti = RealTimeIteration(nlp)
    sol = rti.solve(plan, p, lbx, ubx, lam_x, lam_g)
    assert sol.detail == RTI_STATUS and sol.iterations >= 1
    grad_l = rti._terms(sol.x, p, sol.lam_g)[0]
    head = nlp.x.numel() - RTI_DUAL_TAIL * nlp.per_interval
    assert np.abs((grad_l + sol.lam_x)[:head]).max() <= tol  # (lam_x = z_u - z_l)
    plain = RealTimeIteration(
        build_horizon_nlp(short.robot, short.drives, dataclasses.replace(settings, rti_dual_tol=0.0))
    )
    first = plain.solve(plan, p, lbx, ubx, lam_x, lam_g)  # the constraints alone: fewer Newton steps
    assert first.detail == RTI_STATUS and first.iterations <= sol.iterations


def test_the_time_scaled_steps_keep_the_path_parameter_going_forward(short, scaled_timing):
    """sMPPO (its one-sided rows s_j - s_{j-1} >= 0 get slacks in the Newton system): a run of
    real-time iterations moves s forward at every collocation point and keeps the feed in bounds.
    (How many steps are Newton steps depends on the path; on the reference 673 of D's 843 were,
    docs/performance.md.)"""
    nlp, _, x0 = scaled_timing
    task = ScaledTiming(nlp, short.path, short.smppo)  # (a task keeps state: a new one)
    task.max_steps = 40
    rti = RealTimeIteration(nlp)
    run = run_receding(nlp, rti, task, x0, label="smppo")
    assert len(run.states) == 40 and not run.stats.fallback_steps
    # every warm step: Newton steps, or IPOPT where they fell back
    assert run.stats.status[RTI_STATUS] + rti.fallbacks + rti.end_phase == 40 - 1
    s = np.concatenate([st[:, 2 * nlp.n] for st in run.states])
    sd = np.concatenate([st[:, 2 * nlp.n + 1] for st in run.states])
    assert np.all(np.diff(s) >= -1e-9) and s[-1] > 0.0
    lo, hi = nlp.extra_bounds[1]
    assert np.all(sd >= lo - 1e-9) and np.all(sd <= hi + 1e-9)


@pytest.fixture(scope="module")
def runs(short):
    """The short path with IPOPT and with real-time iterations (the default objective, E - dV)."""
    return (
        poseopt.run(dataclasses.replace(short, mppo=dataclasses.replace(short.mppo, solver="ipopt")), "mppo"),
        poseopt.run(dataclasses.replace(short, mppo=dataclasses.replace(short.mppo, solver="rti")), "mppo"),
    )


def test_a_run_of_real_time_iterations_holds_the_path_and_matches_ipopts_energy(short, runs):
    """A whole run with ``solver = "rti"``: the servo constraint at every collocation point, at
    rest at the end, every step applied (Newton steps, or IPOPT where they fell back), and the
    energy within 1 % of the run with IPOPT converged at every step."""
    ipopt, rti = (r.trajectory for r in runs)
    info = rti.info
    assert ipopt.info["solver"] == "ipopt"
    assert info["solver"] == "rti" and info["status"] == "ok" and info["at_rest"]
    # Newton steps but for the cold start and the end phase's first step (IPOPT's; its plan is then
    # followed, unsolved), and where they fell back
    assert info["fallback_steps"] == [] and info["rti_end_phase_steps"] == 1 and info["end_phase_followed_steps"] > 0
    ipopt_steps = 1 + info["rti_end_phase_steps"] + info["rti_fallbacks"]
    assert info["solver_status"][RTI_STATUS] == info["steps"] - ipopt_steps - info["end_phase_followed_steps"]
    assert info["solver_status"][RTI_STATUS] >= 0.3 * info["steps"]
    tcp = np.array([np.asarray(short.robot.forward_kinematics(q)).ravel() for q in rti.q])
    ref = short.path.position(rti.s)
    assert np.abs(tcp - ref).max() < 1e-8  # [m]: constr_viol_tol 1e-6 mm, as IPOPT's
    e_ipopt, e_rti = runs[0].summary()["energy_J"], runs[1].summary()["energy_J"]
    assert abs(e_rti / e_ipopt - 1.0) < 0.01


def test_an_unknown_solver_is_refused_naming_the_field(tmp_path):
    (tmp_path / "s.toml").write_text('base = "paper"\n[methods.mppo]\nsolver = "newton"\n')
    with pytest.raises(poseopt.ScenarioError, match=r"methods\.mppo\.solver.*ipopt.*rti"):
        poseopt.load_scenario(tmp_path / "s.toml")


class _StepCounting(FixedTiming):
    """C's task, counting the steps the loop asks for."""

    steps = -1

    def step(self, x, t0, u_prev, plan):
        self.steps = round(t0 / self.nlp.settings.h)
        return super().step(x, t0, u_prev, plan)


class _PartlyFeasiblePlanThenFailures(IpoptSolver):
    """IPOPT, except that step 2's plan says only its first two intervals meet the constraints (as
    a real-time iteration's plan may) and every solve of steps 3 and 4 fails."""

    def __init__(self, nlp, task) -> None:
        super().__init__(nlp)
        self.task = task

    def solve(self, guess, p, lbx, ubx, lam_x=None, lam_g=None):
        sol = super().solve(guess, p, lbx, ubx, lam_x, lam_g)
        if self.task.steps == 2:
            return dataclasses.replace(sol, feasible_intervals=2)
        if self.task.steps in (3, 4):
            return dataclasses.replace(sol, status=SolveStatus.FAILED, detail="Injected_Failure")
        return sol


def test_a_fallback_applies_only_the_intervals_of_the_last_plan_that_meet_the_constraints(short, fixed_timing):
    """Where steps fail, the loop applies the last plan's next intervals -- of a plan whose later
    intervals are a prediction off the path (``feasible_intervals``), only those that meet the
    constraints; after them the step's own best iterate is applied and flagged unconverged."""
    nlp, _, x0 = fixed_timing
    task = _StepCounting(nlp, short.path, short.timing)
    task.max_steps = 8
    run = run_receding(nlp, _PartlyFeasiblePlanThenFailures(nlp, task), task, x0)
    assert run.stats.fallback_steps == [3, 4] and run.stats.unconverged_steps == [4]
    assert len(run.states) == 8  # (an IPOPT plan, all feasible, would have been applied at step 4 too)


def test_a_plan_to_fall_back_on_is_firmed_up_to_a_feasible_one_holding_its_applied_interval(fixed_timing):
    """When the loop must fall back on a Newton-step plan whose later intervals are off the
    constraints, ``firm_up`` converges that plan's own NLP with IPOPT, its first interval (already
    applied) held: the same first interval to the last bit, every constraint of the horizon met,
    the bounds kept; an IPOPT plan, or any but the last applied plan, is left as it is."""
    nlp, task, x0 = fixed_timing
    p, lbx, ubx, plan, lam_x, lam_g = _warm_step(nlp, task, x0)
    # (one Newton step, applied once the constraints are met: its plan's last intervals are still off)
    rti = RealTimeIteration(dataclasses.replace(nlp, settings=dataclasses.replace(nlp.settings, rti_dual_tol=0.0)))
    rti.max_iter = 1
    sol = rti.solve(plan, p, lbx, ubx, lam_x, lam_g)
    assert sol.detail == RTI_STATUS and sol.feasible_intervals < nlp.N
    firm = rti.firm_up(sol)
    assert firm is not None and firm.success and firm.feasible_intervals is None and rti.firmed == 1
    held = nlp.per_interval
    assert np.array_equal(firm.x[:held], sol.x[:held])
    g = rti._g(firm.x, p)[0]
    assert np.abs(g - np.clip(g, nlp.lbg, nlp.ubg)).max() <= nlp.settings.constr_viol_tol
    assert np.all(firm.x >= lbx) and np.all(firm.x <= ubx)
    assert rti.firm_up(firm) is None  # not the plan the Newton steps gave


def test_a_plan_is_firmed_up_from_an_earlier_step_when_the_last_steps_nlp_fails(short, fixed_timing):
    """If IPOPT does not converge the last step's NLP, ``firm_up`` converges the one of the step
    before with both intervals applied since held, and shifts it to the last step: its first
    interval is the one applied there, exactly, and its first N - 1 intervals meet the last
    step's own constraints (its state, its path references) -- the last one, made up by the
    shift, does not count (``feasible_intervals`` N - 1)."""
    nlp, _, x0 = fixed_timing
    task = FixedTiming(nlp, short.path, short.timing)
    task.max_steps = 12
    rti = RealTimeIteration(nlp)
    run_receding(nlp, rti, task, x0)
    assert len(rti._history) >= 2  # (the last steps: Newton steps)
    plan, p, _, _ = rti._history[-1]
    plan.feasible_intervals = min(plan.feasible_intervals, nlp.N - 1)  # (so that there is something to firm up)
    earlier = rti._history[-2][0]
    converge = rti.ipopt.solve
    calls = []

    def first_fails(*args):
        calls.append(1)
        sol = converge(*args)
        return (
            dataclasses.replace(sol, status=SolveStatus.FAILED, detail="Injected_Failure") if len(calls) == 1 else sol
        )

    rti.ipopt.solve = first_fails
    firm = rti.firm_up(plan)
    assert len(calls) == 2 and firm is not None and firm.feasible_intervals == nlp.N - 1
    per = nlp.per_interval
    assert np.array_equal(firm.x[:per], plan.x[:per])
    assert not np.array_equal(firm.x[:per], earlier.x[:per])  # (shifted: not the earlier step's first interval)
    g = rti._g(firm.x, p)[0]
    rows = (nlp.N - 1) * nlp.constraints_per_interval
    assert np.abs(g - np.clip(g, nlp.lbg, nlp.ubg))[:rows].max() <= nlp.settings.constr_viol_tol


class _EndFixedAtStep(FixedTiming):
    """C's task, but as if a plan fixed the end time at step ``at`` (sMPPO's ``fixes_end``),
    recording the plans it is shown."""

    def __init__(self, nlp, path, timing, at: int) -> None:
        super().__init__(nlp, path, timing)
        self.at, self.shown = at, {}

    def fixes_end(self, x, plan):  # (asked before step(): steps is still the last step's)
        return self.steps + 1 == self.at

    def step(self, x, t0, u_prev, plan):
        self.steps = round(t0 / self.nlp.settings.h)
        self.shown[self.steps] = plan
        return super().step(x, t0, u_prev, plan)


def test_a_newton_plan_that_would_fix_the_end_is_converged_first(short, fixed_timing):
    """A plan's tail decides when sMPPO's end time is fixed, and a Newton step's tail is a
    prediction; so where the task says the next step's plan would fix it, the loop has IPOPT
    converge the last Newton step's NLP (``firm_up`` with ``converge``, which does so even where
    the plan meets the constraints already; its applied first interval held), and the task decides
    on that plan shifted -- a plan that meets every constraint of the last step's NLP."""
    nlp, _, x0 = fixed_timing
    task = _EndFixedAtStep(nlp, short.path, short.timing, at=8)
    task.max_steps = 9
    rti = RealTimeIteration(nlp)
    solved, firmed = {}, []
    solve, firm_up = rti.solve, rti.firm_up

    def recording_solve(guess, p, lbx, ubx, lam_x=None, lam_g=None):
        solved[task.steps] = (p, lbx, ubx, sol := solve(guess, p, lbx, ubx, lam_x, lam_g))
        return sol

    def recording_firm_up(plan, converge=False):
        firmed.append((plan, converge, sol := firm_up(plan, converge)))
        return sol

    rti.solve, rti.firm_up = recording_solve, recording_firm_up
    run = run_receding(nlp, rti, task, x0)
    p7, lbx7, ubx7, last = solved[7]
    assert last.detail == RTI_STATUS and last.feasible_intervals is not None  # a Newton step's plan
    assert len(firmed) == 1 and run.stats.end_checked == 1 and rti.firmed == 0
    plan, converge, firm = firmed[0]
    assert plan is last and converge and firm is not None and firm.success and firm.feasible_intervals is None
    per = nlp.per_interval
    assert np.array_equal(firm.x[:per], last.x[:per]) and np.array_equal(run.states[7][1:], nlp.unpack(last.x)[0][0])
    g = rti._g(firm.x, p7)[0]
    assert np.abs(g - np.clip(g, nlp.lbg, nlp.ubg)).max() <= nlp.settings.constr_viol_tol
    assert np.all(firm.x >= lbx7) and np.all(firm.x <= ubx7)
    assert np.array_equal(task.shown[8], nlp.shift(firm.x, keep=nlp.kept_end(firm.x), path_state=True))
    assert not np.allclose(firm.x, last.x, rtol=0.0, atol=1e-9)  # (the Newton plan was not converged yet)


def test_cs_inertia_correction_stays_on_where_the_plain_factors_inertia_was_wrong():
    """C on the reference's first 460 steps (11.5 s): from the step whose plain Newton steps
    stalled with more negative pivots than constraints on, every warm step's factorisation is
    inertia-corrected (solvers/kkt.py), instead of trying plain steps again at the next step
    whenever the correction needed no shift -- which then stalled again, and the step took its
    Newton steps twice (11 steps of these 460, 52 of the whole run, and 174 fallbacks on IPOPT
    against 39; measured with the correction switched off so).  Measured with it: once, at
    the switch."""
    sc = poseopt.load_scenario("paper")
    nlp = build_horizon_nlp(sc.robot, sc.drives, sc.mppo)
    task = FixedTiming(nlp, sc.path, sc.timing)
    task.max_steps = 460
    x0 = np.concatenate([start_pose(sc, sc.robot), np.zeros(nlp.n)])
    solver = RealTimeIteration(nlp)
    newton, solve, log = solver.newton, solver.solve, []

    def counted(*args, **kwargs):
        log[-1]["newton"] += 1
        return newton(*args, **kwargs)

    def logged(*args):
        log.append({"newton": 0})
        sol = solve(*args)
        log[-1]["inertia"] = solver.kkt.inertia
        return sol

    solver.newton, solver.solve = counted, logged
    run_receding(nlp, solver, task, x0, label="mppo")
    twice = [i for i, step in enumerate(log) if step["newton"] >= 2]
    assert 1 <= len(twice) <= 2  # (the switch, and a margin)
    assert all(step["inertia"] for step in log[twice[0] :])
