"""Method C (MPPO) on a short path with a small horizon: the physics of the collocation result."""

from __future__ import annotations

import dataclasses
import json

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import poseopt
from poseopt.feasibility import start_pose
from poseopt.mpc.fixed_timing import FixedTiming
from poseopt.mpc.guesses import holding_torques
from poseopt.mpc.loop import choose_end_phase_plan, run_receding
from poseopt.ocp import compiled as compiled_module
from poseopt.ocp.collocation import Collocation
from poseopt.ocp.horizon_nlp import COST_SCALE, held_at_rest
from poseopt.ocp.transcription import build_horizon_nlp
from poseopt.solvers.base import SolveStatus
from poseopt.solvers.ipopt import RETRY_BOUND_PUSH, IpoptSolver
from poseopt.solvers.rti import RTI_STATUS

SETTINGS = {"horizon": 8, "h": 0.05, "degree": 3}


def _horizon_nlp(short, method: str, **changes):
    """C's (``method`` "mppo") or D's ("smppo", at SETTINGS) horizon NLP of the short scenario,
    with the settings ``changes``."""
    robot = short.robot
    if method == "smppo":
        settings = dataclasses.replace(short.smppo, **{**SETTINGS, **changes})
        return build_horizon_nlp(robot, short.drives_for(robot), settings, short.path)
    return build_horizon_nlp(robot, short.drives_for(robot), dataclasses.replace(short.mppo, **changes))


@pytest.mark.parametrize("degree", [1, 2, 3, 4, 5])
def test_collocation_differentiates_and_integrates_polynomials_exactly(degree):
    col = Collocation(degree)
    poly = np.polynomial.Polynomial(np.arange(1.0, degree + 2))  # degree d: represented exactly
    values = poly(col.tau)
    assert np.allclose(values @ col.C, poly.deriv()(col.tau), atol=1e-10)
    assert np.isclose(values @ col.D, poly(1.0))
    q2 = np.polynomial.Polynomial(np.arange(1.0, 2 * degree))  # degree 2d - 2: Radau quadrature exact
    assert np.isclose(col.B @ q2(col.tau[1:]), q2.integ()(1.0) - q2.integ()(0.0))
    assert col.tau[-1] == pytest.approx(1.0)


@pytest.fixture(scope="module")
def short(tmp_path_factory):
    folder = tmp_path_factory.mktemp("mppo")
    (folder / "p.csv").write_text("x,y\n1.40,0.70\n1.55,0.70\n1.70,0.70\n1.70,0.85\n1.70,1.00\n")
    (folder / "s.toml").write_text(
        'base = "paper"\n[path]\nwaypoints = "p.csv"\n[timing]\nduration = 3.0\nramp = 0.5\n'
        "[methods.energy-ik]\ndt = 0.005\n"
    )
    sc = poseopt.load_scenario(folder / "s.toml")
    return dataclasses.replace(sc, mppo=dataclasses.replace(sc.mppo, **SETTINGS))


@pytest.fixture(scope="module")
def collocated(short):
    return poseopt.run(short, "mppo")


@pytest.fixture(scope="module")
def paper_form(short):
    return poseopt.run(dataclasses.replace(short, mppo=dataclasses.replace(short.mppo, formulation="paper")), "mppo")


def test_nlp_derivatives_match_finite_differences(short, rng):
    robot = short.robot
    nlp = build_horizon_nlp(robot, short.drives_for(robot), dataclasses.replace(short.mppo, horizon=2))
    jac = ca.Function("nlp_jacobian", [nlp.x, nlp.p], [ca.jacobian(nlp.g, nlp.x), ca.gradient(nlp.f, nlp.x)])
    g = ca.Function("nlp_g", [nlp.x, nlp.p], [nlp.g, nlp.f])
    lbx, ubx = nlp.bounds(0.0, 1e9)
    x = rng.uniform(np.maximum(lbx, -1.0), np.minimum(ubx, 1.0))
    p = rng.uniform(-1.0, 1.0, nlp.p.numel())
    jg, gf = (np.asarray(v) for v in jac(x, p))
    eps = 1e-6
    for i in rng.choice(len(x), 12, replace=False):
        e = np.zeros_like(x)
        e[i] = eps
        (g1, f1), (g0, f0) = (tuple(np.asarray(v).ravel() for v in g(x + s * e, p)) for s in (1, -1))
        assert np.allclose(jg[:, i], (g1 - g0) / (2 * eps), rtol=1e-5, atol=1e-5)
        assert np.isclose(gf.ravel()[i], (f1[0] - f0[0]) / (2 * eps), rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize(
    "method, formulation, horizon",
    [("mppo", "collocated", 3), ("mppo", "paper", 3), ("mppo", "collocated", 1), ("smppo", "collocated", 3)],
)
def test_the_solvers_derivative_functions_match_casadis_own(short, rng, method, formulation, horizon):
    """HorizonNLP.derivatives (one interval's derivatives mapped over the horizon, handed to IPOPT
    and the real-time iterations; and g as they evaluate it) against CasADi's derivatives of the whole
    horizon's plain f and g, and the Hessian's symmetry of the Lagrangian's curvature: the upper triangle mirrored must
    equal the full Hessian.  Random x, p and multipliers, so every coupling between intervals (the
    start state, the last control in the smoothing term, u_prev scaled) and the terminal cost count."""
    own = {} if method == "smppo" else {"formulation": formulation}  # (D has one formulation)
    nlp = _horizon_nlp(short, method, horizon=horizon, **own)
    assert nlp.structure is not None
    lbx, ubx = nlp.bounds(0.0, 1e9)
    x = rng.uniform(np.maximum(lbx, -1.0), np.minimum(ubx, 1.0))
    p = rng.uniform(-1.0, 1.0, nlp.p.numel())
    lam_f, lam_g = 0.7, rng.uniform(-1.0, 1.0, nlp.g.numel())
    lam = ca.SX.sym("lam", nlp.g.numel())
    plain = ca.Function(
        "plain",
        [nlp.x, nlp.p, lam],
        [
            nlp.f,
            ca.gradient(nlp.f, nlp.x),
            nlp.g,
            ca.jacobian(nlp.g, nlp.x),
            ca.hessian(lam_f * nlp.f + ca.dot(lam, nlp.g), nlp.x)[0],
        ],
    )
    f0, grad0, g0, jac0, hess0 = (np.asarray(ca.DM(v).full()) for v in plain(x, p, lam_g))
    fns = nlp.derivatives
    f1, grad1 = (np.asarray(ca.DM(v).full()) for v in fns["grad_f"](x, p))
    g1, jac1 = (np.asarray(ca.DM(v).full()) for v in fns["jac_g"](x, p))
    assert np.allclose(np.asarray(nlp.constraints(x, p)), g0, rtol=1e-12, atol=1e-12 * max(1.0, np.abs(g0).max()))
    upper = np.asarray(ca.DM(fns["hess_lag"](x, p, lam_f, lam_g)).full())
    assert np.allclose(upper, np.triu(upper))  # the upper triangle only, as IPOPT's interface expects
    hess1 = upper + upper.T - np.diag(np.diag(upper))
    for a, b in ((f1, f0), (grad1, grad0), (g1, g0), (jac1, jac0), (hess1, hess0)):
        assert a.shape == b.shape
        assert np.allclose(a, b, rtol=1e-12, atol=1e-12 * max(1.0, np.abs(b).max()))
    assert np.abs(hess0).max() > 0.0 and np.allclose(hess0, hess0.T, atol=1e-12 * np.abs(hess0).max())
    # the couplings are there: the last control of interval 0 meets interval 1's first (smoothing term)
    if horizon > 1:
        per, u_last = nlp.per_interval, nlp.d * nlp.nx + (nlp.n_torques - 1) * nlp.nu
        assert np.abs(hess0[u_last:per, per + nlp.d * nlp.nx : per + nlp.d * nlp.nx + nlp.nu]).max() > 0.0


@pytest.mark.parametrize("structured", [True, False])
@pytest.mark.parametrize("method", ["mppo", "smppo"])
def test_the_real_time_iterations_functions_match_casadis_own(short, rng, method, structured):
    """HorizonNLP.newton_functions -- a Newton step's terms (the Lagrangian's gradient, g, the
    Jacobian's and the Hessian's nonzeros, lam_f = 1) and the stationarity check's (the gradient,
    by reverse mode, and g) -- against CasADi's derivatives of the whole horizon's plain f and g,
    from the interval structure and, for an NLP without one, from the whole f and g."""
    nlp = _horizon_nlp(short, method, horizon=3)
    if not structured:
        nlp = dataclasses.replace(nlp, structure=None)
    assert (nlp.structure is not None) == structured
    lbx, ubx = nlp.bounds(0.0, 1e9)
    x = rng.uniform(np.maximum(lbx, -1.0), np.minimum(ubx, 1.0))
    p, lam_g = rng.uniform(-1.0, 1.0, nlp.p.numel()), rng.uniform(-1.0, 1.0, nlp.g.numel())
    lam = ca.SX.sym("lam", nlp.g.numel())
    lagrangian = nlp.f + ca.dot(lam, nlp.g)
    plain = ca.Function(
        "plain", [nlp.x, nlp.p, lam], [ca.gradient(lagrangian, nlp.x), nlp.g, ca.jacobian(nlp.g, nlp.x)]
    )
    out = plain(x, p, lam_g)
    grad0, g0 = (np.asarray(ca.DM(v).full()).ravel() for v in out[:2])
    jac0 = np.asarray(ca.DM(out[2]).full())
    hessian = ca.Function("hessian", [nlp.x, nlp.p, lam], [ca.hessian(lagrangian, nlp.x)[0]])
    hess0 = np.asarray(ca.DM(hessian(x, p, lam_g)).full())
    terms, stationarity = nlp.newton_functions
    grad1, g1, jac_nz, hess_nz = (np.asarray(ca.DM(v).full()).ravel() for v in terms(x, p, lam_g))
    grad2, g2 = (np.asarray(ca.DM(v).full()).ravel() for v in stationarity(x, p, lam_g))
    jac_sp = nlp.derivatives["jac_g"].sparsity_out(1)
    hess_sp = nlp.derivatives["hess_lag"].sparsity_out(0)
    jac1 = np.asarray(ca.DM(jac_sp, jac_nz).full())
    upper = np.asarray(ca.DM(hess_sp, hess_nz).full())
    hess1 = upper + upper.T - np.diag(np.diag(upper))

    def close(a, b):
        return a.shape == b.shape and np.allclose(a, b, rtol=1e-12, atol=1e-12 * max(1.0, np.abs(b).max()))

    assert np.abs(grad0).max() > 0.0 and np.abs(hess0).max() > 0.0
    assert close(grad1, grad0) and close(grad2, grad0)
    assert close(g1, g0) and close(g2, g0)
    assert close(jac1, jac0) and close(hess1, hess0)


@pytest.mark.parametrize("method", ["mppo", "smppo"])
def test_compiled_derivatives_equal_the_interpreted_ones_bit_for_bit(short, rng, tmp_path, monkeypatch, method):
    """derivatives = "compiled" (one interval's functions as C code, methods/compiled.py) against
    "interpreted" (CasADi's interpreter): the same operations in the same order, so the same
    doubles, not just close ones; a second NLP loads the library from the cache folder instead
    of compiling; and with a failing C compiler, or none, the NLP is interpreted and says why."""
    monkeypatch.setenv("POSEOPT_CACHE", str(tmp_path / "cache"))

    def nlp_with(derivatives: str):
        return _horizon_nlp(short, method, horizon=3, derivatives=derivatives)

    compiled, interpreted = nlp_with("compiled"), nlp_with("interpreted")
    assert compiled.evaluation == "compiled" and interpreted.evaluation == "interpreted"
    assert len(list((tmp_path / "cache").glob("*.so"))) == 1
    lbx, ubx = compiled.bounds(0.0, 1e9)
    for _ in range(3):
        x = rng.uniform(np.maximum(lbx, -1.0), np.minimum(ubx, 1.0))
        p, lam_g = rng.uniform(-1.0, 1.0, compiled.p.numel()), rng.uniform(-1.0, 1.0, compiled.g.numel())
        for name, args in (("g", (x, p)), ("grad_f", (x, p)), ("jac_g", (x, p)), ("hess_lag", (x, p, 0.7, lam_g))):
            ours, theirs = (
                (nlp.constraints if name == "g" else nlp.derivatives[name])(*args) for nlp in (compiled, interpreted)
            )
            for a, b in zip(*((v,) if isinstance(v, ca.DM) else v for v in (ours, theirs))):
                assert a.sparsity() == b.sparsity()
                assert np.array_equal(np.asarray(a.nonzeros()), np.asarray(b.nonzeros()))
                assert np.abs(np.asarray(b.nonzeros())).max() > 0.0
        # the real-time iterations' two (their stationarity check by its own compiled function)
        for which in range(2):
            ours, theirs = (nlp.newton_functions[which](x, p, lam_g) for nlp in (compiled, interpreted))
            for a, b in zip(ours, theirs):
                assert np.array_equal(np.asarray(a.nonzeros()), np.asarray(b.nonzeros()))

    def no_compiler(*args, **kwargs):
        raise AssertionError("compiled again")

    real_run = compiled_module.subprocess.run
    monkeypatch.setattr(compiled_module.subprocess, "run", no_compiler)
    assert nlp_with("compiled").evaluation == "compiled"  # (loaded from the cache: not compiled again)
    monkeypatch.setattr(compiled_module.subprocess, "run", real_run)
    monkeypatch.setenv("POSEOPT_CACHE", str(tmp_path / "failing"))
    monkeypatch.setenv("CC", "false")  # a compiler that fails
    assert nlp_with("compiled").evaluation == "interpreted (false failed: exit code 1)"
    assert not list((tmp_path / "failing").glob("*.so"))
    monkeypatch.setenv("PATH", str(tmp_path / "empty"))  # no cc, no gcc
    monkeypatch.delenv("CC", raising=False)
    monkeypatch.setenv("POSEOPT_CACHE", str(tmp_path / "other"))
    fallback = nlp_with("compiled")
    assert fallback.evaluation == "interpreted (no C compiler found (cc, gcc or $CC))"
    x = rng.uniform(np.maximum(lbx, -1.0), np.minimum(ubx, 1.0))
    assert np.array_equal(
        np.asarray(fallback.derivatives["jac_g"](x, p)[1].nonzeros()),
        np.asarray(interpreted.derivatives["jac_g"](x, p)[1].nonzeros()),
    )


def test_every_step_converged(collocated, paper_form):
    for r in (collocated, paper_form):
        info = r.trajectory.info
        assert set(info["solver_status"]) <= {"Solve_Succeeded", "Solved_To_Acceptable_Level", RTI_STATUS}
        assert info["fallback_steps"] == []


def test_servo_constraint_holds_at_every_collocation_point(collocated):
    ev = collocated.evaluation
    assert ev.error.max() < 1e-8


def test_paper_servo_constraint_holds_at_every_boundary(paper_form):
    d = paper_form.trajectory.info["degree"]
    ev = paper_form.evaluation
    assert ev.error[::d].max() < 1e-8  # row 0 and every interval's end (tau_d = 1)


def test_collocated_robot_at_rest_at_the_end(collocated):
    tr = collocated.trajectory
    assert tr.info["at_rest"] and np.abs(tr.qd[-1]).max() < 1e-6
    assert tr.t[-1] == pytest.approx(3.0, abs=1e-9)  # stopped by T: the limits allow it here


def test_paper_formulation_bounces_and_leaves_the_path_between_boundaries(collocated, paper_form):
    """The flaw the spec records: the hexapod's velocity alternates and never comes to rest."""
    assert not paper_form.trajectory.info["at_rest"]
    assert paper_form.trajectory.info["tcp_speed_end_m_s"] > 1e-3
    assert paper_form.evaluation.rmse_dense_m > 10 * collocated.evaluation.rmse_dense_m
    assert paper_form.evaluation.max_error_dense_m > 3 * collocated.evaluation.max_error_dense_m


@pytest.mark.parametrize("which", ["collocated", "paper_form"])
def test_forward_simulation_reproduces_each_interval(which, request):
    """Integrating eq. (2.1) over each applied interval from its start state with its torque
    (the Lagrange polynomial through the collocated values, or the constant) reaches its end state."""
    result = request.getfixturevalue(which)
    tr, robot = result.trajectory, result.robot
    n, h, col = robot.n, tr.h, tr.colloc
    fd = robot.forward_dynamics_function
    d = col.degree
    worst_tcp, worst_state = 0.0, 0.0
    torques = tr.tau[1:].reshape(len(tr.states), d, n)
    for k in range(0, len(tr.states), 3):
        states = tr.states[k]
        if tr.info["formulation"] == "collocated":

            def tau_of(tau_unit, u=torques[k]):
                return col.control_weights(tau_unit)[0] @ u
        else:

            def tau_of(tau_unit, u=torques[k][0]):
                return u

        def rhs(t, x):
            return np.concatenate([x[n:], np.asarray(fd(x[:n], x[n:], tau_of(t / h))).ravel()])

        sol = solve_ivp(rhs, (0.0, h), states[0], method="DOP853", rtol=1e-11, atol=1e-12)
        end = sol.y[:, -1]
        worst_state = max(worst_state, np.abs(end - states[-1]).max())
        tcp = np.asarray(robot.forward_kinematics(end[:n])).ravel()
        worst_tcp = max(worst_tcp, np.linalg.norm(tcp - np.asarray(robot.forward_kinematics(states[-1, :n])).ravel()))
    assert worst_tcp < 1e-5  # well below the path accuracy of a machining robot (0.01 mm)
    assert worst_state < 1e-3


def test_bounds_hold(collocated, paper_form):
    assert collocated.evaluation.limit_violations == {}
    assert paper_form.evaluation.limit_violations == {}


def test_mppo_uses_less_energy_than_energy_ik(short, collocated):
    b = poseopt.run(short, "energy-ik")
    assert collocated.evaluation.energy_J < b.evaluation.energy_J
    assert collocated.evaluation.energy_loss_J < b.evaluation.energy_loss_J


def test_energy_is_the_quadrature_of_applied_power(collocated):
    """summary energy = sum of h b_j P_w over the collocation points; P_w = P_loss + P_mech."""
    tr, ev = collocated.trajectory, collocated.evaluation
    power = collocated.drives.evaluate(tr.tau, tr.qd)
    assert np.isclose(tr.weights @ power["P_w"], ev.energy_J)
    assert np.isclose(tr.weights.sum(), tr.duration)
    assert np.isclose(ev.energy_mech_J, ev.energy_potential_change_J, rtol=1e-3, atol=0.5)  # rest to rest


class _FailingSolver(IpoptSolver):
    """IPOPT, except that the solves of the chosen steps report a failure."""

    def __init__(self, nlp, fail_calls):
        super().__init__(nlp)
        self.calls, self.fail_calls = 0, set(fail_calls)
        self.warm: list[bool] = []  # per call: warm-started (with multipliers) or cold

    def solve(self, guess, p, lbx, ubx, lam_x=None, lam_g=None):
        sol = super().solve(guess, p, lbx, ubx, lam_x, lam_g)
        self.calls += 1
        self.warm.append(lam_x is not None)
        if self.calls in self.fail_calls:
            return dataclasses.replace(sol, status=SolveStatus.FAILED, detail="Injected_Failure")
        return sol


def test_failed_step_is_retried_then_falls_back_and_is_counted(short):
    robot = short.robot
    nlp = build_horizon_nlp(robot, short.drives_for(robot), short.mppo)
    solver = _FailingSolver(nlp, fail_calls={4, 5})  # step 3: the warm solve and its cold retry fail
    q0 = start_pose(short, robot)
    run = run_receding(nlp, solver, FixedTiming(nlp, short.path, short.timing), np.concatenate([q0, np.zeros(robot.n)]))
    assert (
        run.stats.status["Injected_Failure"] == 1 and run.stats.retried >= 1
    )  # step 3's (a later warm solve may need one too)
    assert run.stats.fallback_steps == [3] and run.stats.unconverged_steps == []
    # calls: step 0 cold, steps 1-3 warm, step 3's cold retry, then step 4 -- after the fallback --
    # from a cold start only (the warm start would be the plan that just failed), then warm again
    assert solver.warm[:7] == [False, True, True, True, False, False, True] and run.stats.fallback_cold_starts == 1
    for before, after in zip(run.states[:-1], run.states[1:]):  # applied intervals join up
        assert np.allclose(before[-1], after[0])
    assert run.at_rest


class _MonotoneFails(IpoptSolver):
    """IPOPT, except that every warm solve with the monotone barrier update reports a failure."""

    def _solve(self, solver, *args):
        sol = super()._solve(solver, *args)
        if any(solver is fun for key, fun in self._solvers.items() if key[:2] == (True, "monotone")):
            return dataclasses.replace(sol, status=SolveStatus.FAILED, detail="Injected_Failure")
        return sol


def test_a_failed_monotone_warm_solve_is_redone_with_the_adaptive_barrier(short):
    """Each failed monotone warm solve is redone from the same start with IPOPT's adaptive update,
    its variables and multipliers moved RETRY_BOUND_PUSH inside their bounds, before any cold
    retry: the run is then exactly the run with the adaptive update and that push throughout."""
    robot = short.robot
    x0 = np.concatenate([start_pose(short, robot), np.zeros(robot.n)])
    runs = []
    pushed = {"warm_start_bound_push": RETRY_BOUND_PUSH, "warm_start_mult_bound_push": RETRY_BOUND_PUSH}
    for barrier, solver_class, options in (("monotone", _MonotoneFails, None), ("adaptive", IpoptSolver, pushed)):
        settings = dataclasses.replace(short.mppo, warm_mu_strategy=barrier)
        nlp = build_horizon_nlp(robot, short.drives_for(robot), settings)
        task = FixedTiming(nlp, short.path, short.timing)
        task.max_steps = 12
        runs.append(run_receding(nlp, solver_class(nlp, options), task, x0))
    redone, adaptive = runs
    assert (
        redone.stats.barrier_retried == 11 and adaptive.stats.barrier_retried == 0
    )  # every warm step (all but the first)
    assert (
        redone.stats.retried == 0
        and redone.stats.fallback_steps == []
        and set(redone.stats.status) == {"Solve_Succeeded"}
    )
    assert np.array_equal(np.array(redone.states), np.array(adaptive.states))
    assert np.array_equal(np.array(redone.torques), np.array(adaptive.torques))
    assert all(a > b for a, b in zip(redone.stats.iterations[1:], adaptive.stats.iterations[1:]))  # both solves counted


class _StepFailsWarm(IpoptSolver):
    """IPOPT, except that both warm solves of the ``step``-th solve (monotone and its adaptive
    retry) report a failure: the loop then retries the step from a cold guess."""

    def __init__(self, nlp, step):
        super().__init__(nlp)
        self.calls, self.step, self.failing = 0, step, False

    def solve(self, guess, p, lbx, ubx, lam_x=None, lam_g=None):
        self.calls += 1
        self.failing = self.calls == self.step and lam_x is not None
        return super().solve(guess, p, lbx, ubx, lam_x, lam_g)

    def _solve(self, solver, *args):
        sol = super()._solve(solver, *args)
        return dataclasses.replace(sol, status=SolveStatus.FAILED, detail="Injected_Failure") if self.failing else sol


def test_a_barrier_retry_is_counted_when_its_step_is_then_retried_cold(short):
    """barrier_retried_steps counts a warm solve redone with the adaptive update also where that
    failed too and the step's solution came from the cold retry."""
    robot = short.robot
    nlp = build_horizon_nlp(robot, short.drives_for(robot), short.mppo)
    task = FixedTiming(nlp, short.path, short.timing)
    task.max_steps = 6
    solver = _StepFailsWarm(nlp, step=4)
    run = run_receding(nlp, solver, task, np.concatenate([start_pose(short, robot), np.zeros(robot.n)]))
    assert run.stats.retried == 1 and run.stats.barrier_retried == 1
    assert run.stats.fallback_steps == [] and set(run.stats.status) == {"Solve_Succeeded"}


class _RestTooSoon(IpoptSolver):
    """IPOPT, except that every solve reports infeasible while rest is required before ``until``."""

    def __init__(self, nlp, task, until):
        super().__init__(nlp)
        self.task, self.until = task, until

    def solve(self, *args, **kwargs):
        sol = super().solve(*args, **kwargs)
        rest_in_horizon = self.task.rest_from <= self.task.current + self.nlp.N * self.nlp.settings.h
        if rest_in_horizon and self.task.rest_from < self.until:
            return dataclasses.replace(sol, status=SolveStatus.INFEASIBLE, detail="Infeasible_Problem_Detected")
        return sol


class _TrackedTiming(FixedTiming):
    def step(self, x, t0, u_prev, plan):
        self.current = t0
        return super().step(x, t0, u_prev, plan)


class _InfeasibleStretch(IpoptSolver):
    """IPOPT, except that every solve of the chosen steps reports the NLP infeasible."""

    def __init__(self, nlp, task, steps):
        super().__init__(nlp)
        self.task, self.steps, self.solved_at = task, set(steps), []

    def solve(self, *args, **kwargs):
        sol = super().solve(*args, **kwargs)
        step = round(self.task.current / self.nlp.settings.h)
        self.solved_at.append(step)
        if step in self.steps:
            return dataclasses.replace(sol, status=SolveStatus.INFEASIBLE, detail="Infeasible_Problem_Detected")
        return sol


def test_an_infeasible_stretch_is_solved_again_only_every_few_steps(short):
    """infeasible_retry_every = 4: after a step found infeasible while a fallback plan is applied,
    the loop applies the plan's next intervals unsolved and solves again at every 4th of them, or
    sooner where the plan (8 intervals here) would run short.  Steps 4-7 infeasible: solved at 4
    (warm, then cold), not at 5 and 6, at 7 (the plan's margin), at 8 (feasible again); with 1,
    at every step -- and both runs apply the same intervals."""
    robot = short.robot
    x0 = np.concatenate([start_pose(short, robot), np.zeros(robot.n)])
    runs, solved = [], []
    for every in (1, 4):
        nlp = build_horizon_nlp(
            robot, short.drives_for(robot), dataclasses.replace(short.mppo, infeasible_retry_every=every)
        )
        task = _TrackedTiming(nlp, short.path, short.timing)
        task.max_steps = 12
        solver = _InfeasibleStretch(nlp, task, range(4, 8))
        runs.append(run_receding(nlp, solver, task, x0))
        solved.append(sorted(set(solver.solved_at)))
    every_step, waiting = runs
    assert every_step.stats.fallback_steps == waiting.stats.fallback_steps == [4, 5, 6, 7]
    assert every_step.stats.unconverged_steps == waiting.stats.unconverged_steps == []
    assert (every_step.stats.infeasible_waited, waiting.stats.infeasible_waited) == (0, 2)
    assert solved == [list(range(12)), [0, 1, 2, 3, 4, 7, 8, 9, 10, 11]]
    assert (
        every_step.stats.status["Infeasible_Problem_Detected"],
        waiting.stats.status["Infeasible_Problem_Detected"],
    ) == (4, 2)
    assert np.array_equal(np.array(every_step.states), np.array(waiting.states))
    for before, after in zip(waiting.states[:-1], waiting.states[1:]):  # applied intervals join up
        assert np.allclose(before[-1], after[0])


def test_rest_at_the_end_is_required_later_where_it_is_infeasible(short):
    """'Stop it by T where the limits allow, otherwise let it settle': the loop moves the rest
    requirement later (a quarter horizon at a time) instead of falling back, and says so."""
    robot = short.robot
    nlp = build_horizon_nlp(robot, short.drives_for(robot), short.mppo)
    task = _TrackedTiming(nlp, short.path, short.timing)
    end = short.timing.duration
    run = run_receding(
        nlp,
        _RestTooSoon(nlp, task, until=end + 0.25),
        task,
        np.concatenate([start_pose(short, robot), np.zeros(robot.n)]),
    )
    quarter = 0.25 * nlp.N * short.mppo.h
    assert run.stats.rest_relaxed == int(np.ceil(0.25 / quarter)) and task.rest_from == pytest.approx(end + 0.3)
    assert run.stats.fallback_steps == [] and run.at_rest and run.settle_time >= 0.25
    assert task.relax(0.0) is False  # rest beyond that horizon: nothing to relax


def test_offline_optimum_from_several_starts_is_no_worse_than_the_receding_horizon(short, capsys, tmp_path):
    """--horizon full: the whole task as one NLP from each start (the receding plan, IK, the start
    pose held); the best converged one is the result.  Same constraints as the receding horizon,
    whose plan is one of the starts, so the best spends no more than the receding run (up to the
    tiny smoothing term), in the objective's own measure E - dV; every start is reported."""
    from poseopt.cli import main

    f = tmp_path / "s.toml"
    f.write_text(f'base = "{short.source}"\n[methods.mppo]\nhorizon = 8\nh = 0.05\ndegree = 3\n')
    assert main(["run", str(f), "--method", "mppo", "--horizon", "full", "--out", str(tmp_path / "full")]) == 0
    out = capsys.readouterr().out
    assert "receding horizon against the best whole-task solution" in out
    s = json.loads((tmp_path / "full" / "summary.json").read_text())
    starts = {row["start"]: row for row in s["offline_starts"]}
    assert s["horizon"] == "full" and list(starts) == ["receding", "ik", "held"]
    converged = [k for k, row in starts.items() if row["status"] in ("Solve_Succeeded", "Solved_To_Acceptable_Level")]
    assert "receding" in converged and s["offline_best_start"] in converged
    best = starts[s["offline_best_start"]]
    assert best["cost_J"] == min(starts[k]["cost_J"] for k in converged)
    assert s["energy_spent_full_J"] == pytest.approx(best["energy_spent_J"])
    assert s["energy_spent_full_J"] <= s["energy_spent_mpc_J"] + 1e-3 and s["spent_mpc_minus_spent_full_J"] >= -1e-3
    assert s["energy_J"] == pytest.approx(s["energy_full_J"])
    assert s["energy_J"] - s["energy_potential_change_J"] == pytest.approx(s["energy_spent_full_J"])
    assert s["status"] == "ok" and s["path_end_s"] == pytest.approx(short.timing.duration)
    assert s["max_error_m"] < 1e-8 and s["at_rest"]


def test_full_horizon_refused_for_ik_methods():
    with pytest.raises(poseopt.PoseoptError, match="--horizon full needs"):
        poseopt.run(poseopt.load_scenario("paper"), "ik", horizon="full")


@pytest.mark.parametrize("formulation", ["collocated", "paper"])
def test_extended_shift_puts_the_new_last_interval_on_the_path(short, formulation):
    """``shift = "extend"``: the shifted plan's new last interval moves on at its start velocity, is
    pulled onto its references by IK within the joint ranges, and gets the torques of that motion
    (qd constant, so tau = c(q, qd) - g(q); ``paper``: at the interval's end): its servo residual
    and its velocity-dynamics residual are then zero, where the repeated copy stands still while
    the reference moves on."""
    from poseopt.ik.common import IKTerms
    from poseopt.ocp.horizon_nlp import SERVO_SCALE

    settings = dataclasses.replace(short.mppo, formulation=formulation)
    nlp = build_horizon_nlp(short.robot, short.drives, settings)
    task = FixedTiming(nlp, short.path, short.timing)
    terms = IKTerms(short.robot)
    x0 = np.concatenate([start_pose(short, short.robot), np.zeros(short.robot.n)])
    t0 = 1.0  # mid-path, at the constant feed
    plan = nlp.shift(task.cold_guess(terms, x0, t0 - settings.h))
    p, lbx, ubx = task.step(x0, t0, np.zeros(short.robot.n), plan)
    g = ca.Function("g", [nlp.x, nlp.p], [nlp.g])
    per, n, d = nlp.constraints_per_interval, nlp.n, nlp.d
    servo_rows = slice(2 * n * d, per)

    def last_rows(w):
        rows = np.asarray(g(w, p)).ravel()[-per:]
        return rows[n * d : 2 * n * d], rows[servo_rows] / SERVO_SCALE

    _, servo_repeat = last_rows(plan)
    dyn_qd, servo = last_rows(task.extend(terms, plan, t0))
    assert np.abs(servo_repeat).max() > 1e-3  # the copy: about one interval of path behind
    assert np.abs(servo).max() < 1e-9
    if formulation == "paper":  # one torque per interval: the motion's torque at its end point only
        dyn_qd = dyn_qd[-n:]
    assert np.abs(dyn_qd).max() < 1e-9
    last = slice(-nlp.per_interval, None)  # the new interval's variables
    extended = task.extend(terms, plan, t0)[last]
    assert np.all(extended >= lbx[last] - 1e-12) and np.all(extended <= ubx[last] + 1e-12)


def test_after_the_tasks_end_only_the_losses_count(short, rng):
    """With the paper's objective E, intervals after the task's end (rest at both their boundaries)
    count P_loss only: f(after_end = e_k) - f(0) is minus the Radau quadrature of P_mech over
    interval k.  With P_w there, a plan could still earn by creeping lower between rest boundaries
    (seen on the reference end: 10 J over a horizon, and steps near the end time failing).  (With
    the energy spent, E - dV, the credit of what is stored stays on instead: creeping earns nothing.)"""
    from poseopt.ik.common import IKTerms
    from poseopt.ocp.horizon_nlp import COST_SCALE

    paper = dataclasses.replace(short.mppo, objective="paper")
    settings = dataclasses.replace(paper, torque_smoothing=0.0, terminal_cost="none")
    nlp = build_horizon_nlp(short.robot, short.drives, settings)
    f = ca.Function("f", [nlp.x, nlp.p], [nlp.f / COST_SCALE])
    x = rng.uniform(-0.5, 0.5, nlp.x.numel())
    task = FixedTiming(nlp, short.path, short.timing)
    q0 = start_pose(short, short.robot)
    p0 = task.step(np.concatenate([q0, np.zeros(short.robot.n)]), 0.0, np.zeros(short.robot.n), None)[0]
    xs, us = nlp.unpack(x)
    n, k = nlp.n, 3
    mech = sum(
        settings.h * nlp.colloc.B[j] * float(short.drives.power(us[k, j], xs[k, j, n : 2 * n])[2]) for j in range(nlp.d)
    )
    after = 2 * n + 2 * nlp.N * nlp.d + 2 + n  # x0, references, hold, credit, last control: then after_end
    assert np.all(p0[after : after + nlp.N] == 0.0)
    p1 = p0.copy()
    p1[after + k] = 1.0
    assert float(f(x, p1) - f(x, p0)) == pytest.approx(-mech, rel=1e-9, abs=1e-9)
    # One horizon from rest at the path's end, the task ending two intervals later.
    sc_end = short.timing.duration
    q_end = poseopt.run(short, "ik").trajectory.q[-1]  # rail and arm; the hexapod centred
    x_end = np.concatenate([q_end, np.zeros(short.robot.n - len(q_end) + n)])
    nlp = build_horizon_nlp(short.robot, short.drives, paper)
    task = FixedTiming(nlp, short.path, short.timing)
    task.rest_from = sc_end + 2 * short.mppo.h
    u = task.rest_control(x_end)
    p, lbx, ubx = task.step(x_end, sc_end, u, None)
    assert nlp.after_end(sc_end, task.rest_from).tolist() == [0, 0] + [1] * (nlp.N - 2)
    solver, terms = IpoptSolver(nlp), IKTerms(short.robot)
    V = lambda q: float(short.robot.potential_energy(q))  # noqa: E731
    drop = {}
    for label, params in [("losses", p), ("P_w", nlp.parameters(x_end, task._references(sc_end), -1.0, u))]:
        sol = solver.solve(task.cold_guess(terms, x_end, sc_end), params, lbx, ubx)
        assert sol.success
        plan = nlp.unpack(sol.x)[0]
        drop[label] = V(plan[-1, -1, :n]) - V(plan[1, -1, :n])  # potential energy change after the end
    assert drop["P_w"] < -10.0  # the loophole: creeping lower between rest boundaries
    assert abs(drop["losses"]) < 1.0


def test_with_the_energy_spent_as_objective_ending_low_earns_nothing(short):
    """``objective = "spent"`` (the default): what is stored at the task's end is not spent, so the
    last horizons minimise E - dV.  One horizon from rest at the path's end, the task ending two
    intervals later: with the paper's E the plan drops the arm to regenerate before the rest time
    (E counts it); with E - dV it does not."""
    from poseopt.ik.common import IKTerms

    q_end = poseopt.run(short, "ik").trajectory.q[-1]  # rail and arm; the hexapod centred
    n = short.robot.n
    x_end = np.concatenate([q_end, np.zeros(n - len(q_end) + n)])
    t_end = short.timing.duration
    V = lambda q: float(short.robot.potential_energy(q))  # noqa: E731
    ends = {}
    assert short.mppo.objective == "spent"
    for objective in ("paper", "spent"):
        nlp = build_horizon_nlp(short.robot, short.drives, dataclasses.replace(short.mppo, objective=objective))
        task = FixedTiming(nlp, short.path, short.timing)
        task.rest_from = t_end + 2 * short.mppo.h
        p, lbx, ubx = task.step(x_end, t_end, task.rest_control(x_end), None)
        credit_on, after = p[2 * n + 2 * nlp.N * nlp.d + 1], p[2 * n + 2 * nlp.N * nlp.d + 2 + n :]
        assert credit_on == (objective == "spent") and after.any() == (objective == "paper")
        sol = IpoptSolver(nlp).solve(task.cold_guess(IKTerms(short.robot), x_end, t_end), p, lbx, ubx)
        assert sol.success, (objective, sol.detail)
        ends[objective] = V(nlp.unpack(sol.x)[0][1, -1, :n]) - V(x_end[:n])  # dV up to the rest time
    assert ends["paper"] < -50.0  # regenerating: the arm dropped within 0.1 s
    assert ends["spent"] > -5.0


def test_insert_shift_keeps_the_horizons_ending_and_lands_nearer_the_next_optimum(short):
    """``shift = "insert"``: the next warm start is [w_1 .. w_{N-3}, w_{N-3}, w_{N-2}, w_{N-1}] (the
    horizon's last two intervals, shaped by the terminal cost, stay at its end), the same for the
    multipliers; and it lies nearer the next step's optimum than repeating the last interval,
    where it differs most: over the horizon's last intervals."""
    from poseopt.ik.common import IKTerms
    from poseopt.ocp.horizon_nlp import KEEP_END

    settings = short.mppo
    assert settings.shift == "insert" and KEEP_END == 2
    nlp = build_horizon_nlp(short.robot, short.drives, settings)
    big_n, per = nlp.N, nlp.per_interval
    w = np.arange(big_n * per, dtype=float)
    b = w.reshape(big_n, per)
    expected = np.vstack([b[1 : big_n - 2], b[big_n - 3], b[big_n - 2 :]])
    assert np.array_equal(nlp.shift(w).reshape(big_n, per), expected)
    repeat = build_horizon_nlp(short.robot, short.drives, dataclasses.replace(settings, shift="repeat"))
    assert np.array_equal(repeat.shift(w).reshape(big_n, per), np.vstack([b[1:], b[-1:]]))
    # on the path: a converged step at t0, then the next step's optimum
    task, solver, terms = FixedTiming(nlp, short.path, short.timing), IpoptSolver(nlp), IKTerms(short.robot)
    h, n = settings.h, nlp.n
    x = np.concatenate([start_pose(short, short.robot), np.zeros(n)])
    u_prev = task.rest_control(x)
    sol = None
    for step in range(6):  # to mid-motion, as the loop does it
        p, lbx, ubx = task.step(x, step * h, u_prev, None)
        sol = (
            solver.solve(task.cold_guess(terms, x, 0.0), p, lbx, ubx)
            if sol is None
            else solver.solve(
                nlp.shift(sol.x),
                p,
                lbx,
                ubx,
                nlp.shift(sol.lam_x),
                nlp.shift(sol.lam_g, per=nlp.constraints_per_interval),
            )
        )
        assert sol.success
        xs, us = nlp.unpack(sol.x)
        x, u_prev = xs[0, -1].copy(), us[0, -1].copy()
    p, lbx, ubx = task.step(x, 6 * h, u_prev, None)
    nxt = solver.solve(
        nlp.shift(sol.x), p, lbx, ubx, nlp.shift(sol.lam_x), nlp.shift(sol.lam_g, per=nlp.constraints_per_interval)
    )
    assert nxt.success
    tail = slice(-3 * per, None)
    insert_gap = np.abs(nlp.shift(sol.x) - nxt.x)[tail].max()
    repeat_gap = np.abs(repeat.shift(sol.x) - nxt.x)[tail].max()
    assert insert_gap < 0.5 * repeat_gap


class _Recording(IpoptSolver):
    """IPOPT, keeping every solve's arguments and solution."""

    def __init__(self, nlp) -> None:
        super().__init__(nlp)
        self.solves: list = []

    def solve(self, guess, p, lbx, ubx, lam_x=None, lam_g=None):
        sol = super().solve(guess, p, lbx, ubx, lam_x, lam_g)
        self.solves.append(((p, lbx, ubx, lam_x is not None), sol))
        return sol


def test_the_end_phase_keeps_the_cold_plan_only_where_it_is_cheaper_by_more_than_the_margin():
    """choose_end_phase_plan: two nearly equal local optima are not chosen between by rounding."""
    margin = 1.0  # [J]
    assert choose_end_phase_plan(-100.0, -101.5, margin) == "cold"  # cheaper by more than the margin
    assert choose_end_phase_plan(-100.0, -100.5, margin) == "warm"  # by less: the warm plan stays
    assert choose_end_phase_plan(-100.0, -100.0 - margin, margin) == "warm"  # (exactly the margin: warm)
    assert choose_end_phase_plan(None, -50.0, margin) == "cold"  # the warm solve did not converge
    assert choose_end_phase_plan(-100.0, None, margin) == "warm"  # nor did the cold one
    assert choose_end_phase_plan(-100.0, -100.5, 0.0) == "cold"  # margin 0: the cheaper


@pytest.mark.parametrize("start", ["best", "warm"])
def test_the_end_phase_starts_from_the_warm_or_a_cold_plan_by_their_costs(short, start):
    """The end phase's first step (the first whose bounds require rest) is solved warm and, with
    ``end_phase_start = "best"``, from a cold start too; the record holds both plans' costs (the
    NLP's objective, evaluated here by CasADi from f itself), the one kept is choose_end_phase_plan's
    with the settings' margin, and its first interval is the one applied; with ``"warm"`` no cold
    solve is made for the choice."""
    settings = dataclasses.replace(short.mppo, end_phase_start=start, end_phase="resolve")
    nlp = build_horizon_nlp(short.robot, short.drives, settings)
    solver = _Recording(nlp)
    q0 = start_pose(short, short.robot)
    run = run_receding(nlp, solver, FixedTiming(nlp, short.path, short.timing), np.concatenate([q0, np.zeros(nlp.n)]))
    first = next(i for i, ((_, lbx, ubx, warm), _) in enumerate(solver.solves) if warm and held_at_rest(lbx, ubx))
    (p, lbx, ubx, _), warm_sol = solver.solves[first]
    record = run.stats.end_phase_start
    step = round(record["t_s"] / settings.h)
    _, before_lbx, before_ubx, _ = solver.solves[first - 1][0]
    assert not held_at_rest(before_lbx, before_ubx)  # (the step before: no rest required yet)
    applied = run.states[step][1:]
    cost = ca.Function("f", [nlp.x, nlp.p], [nlp.f])
    assert warm_sol.success
    if start == "warm":
        assert record == {"t_s": record["t_s"], "kept": "warm"}
        assert np.array_equal(applied, nlp.unpack(warm_sol.x)[0][0])
        return
    (p_cold, _, _, warm_flag), cold_sol = solver.solves[first + 1]
    assert not warm_flag and np.array_equal(p_cold, p) and cold_sol.success
    costs = {"warm": float(cost(warm_sol.x, p)) / COST_SCALE, "cold": float(cost(cold_sol.x, p)) / COST_SCALE}
    assert record["warm_cost_J"] == pytest.approx(costs["warm"], rel=1e-12)
    assert record["cold_cost_J"] == pytest.approx(costs["cold"], rel=1e-12)
    kept = choose_end_phase_plan(costs["warm"], costs["cold"], settings.end_phase_margin)
    assert record["kept"] == kept
    assert np.array_equal(applied, nlp.unpack((warm_sol if kept == "warm" else cold_sol).x)[0][0])


def test_end_phase_follow_applies_its_plan_which_every_later_step_would_accept(short):
    """``end_phase = "follow"``: after the end phase's first converged plan (whose horizon ends
    where rest is required: the whole rest of the task) no step is solved; the intervals applied
    are that plan's, one after the other, and the run ends at rest.  Each later step's NLP (its
    parameters and bounds, as the task gives them) is met by the rest of the plan followed by rest
    in its end pose, to the solver's tolerance: re-solving adds nothing the task asks for (only
    intervals after the required rest); and the energy spent is no more than that of the run that
    re-solves every step (which weighs the end pose's holding more than the task does), to 0.02 %
    (measured: 0.012 % more, where each re-solve's rest at the interval ends may drift within
    REST_BOX; 0.004 % less with qd = 0 there)."""
    settings = dataclasses.replace(short.mppo, end_phase="follow")
    nlp = build_horizon_nlp(short.robot, short.drives, settings)
    solver = _Recording(nlp)
    q0 = start_pose(short, short.robot)
    x0 = np.concatenate([q0, np.zeros(nlp.n)])
    task = FixedTiming(nlp, short.path, short.timing)
    run = run_receding(nlp, solver, task, x0)
    step = round(run.stats.end_phase_start["t_s"] / settings.h)
    end_solves = [(p, sol) for (p, lbx, ubx, _), sol in solver.solves if held_at_rest(lbx, ubx)]
    assert len({p[: nlp.nx].tobytes() for p, _ in end_solves}) == 1  # all at the end phase's first step
    plan = end_solves[0 if run.stats.end_phase_start["kept"] == "warm" else 1][1]
    xs, us = nlp.unpack(plan.x)
    followed = len(run.states) - step - 1
    assert run.stats.end_phase_followed == followed > 0
    for k in range(followed + 1):  # bit for bit the plan's intervals
        assert np.array_equal(run.states[step + k][1:], xs[k]) and np.array_equal(run.torques[step + k], us[k])
    assert run.at_rest and run.path_end_time == pytest.approx(short.timing.duration)
    g = ca.Function("g", [nlp.x, nlp.p], [nlp.g])
    at_rest = xs[-1, -1]  # the plan's end: rest in the end pose, held by tau = -g(q)
    hold = holding_torques(nlp, np.tile(at_rest[: nlp.n], (1, nlp.d, 1)))
    for k in range(1, followed + 1):  # what step + k would have been asked: the rest of the plan, then rest
        tail = nlp.pack(
            np.concatenate([xs[k:], np.tile(at_rest, (k, nlp.d, 1))]),
            np.concatenate([us[k:], np.tile(hold, (k, 1, 1))]),
        )
        x_k = run.states[step + k][0]
        u_prev = run.torques[step + k - 1][-1]
        p, lbx, ubx = task.step(x_k, (step + k) * settings.h, u_prev, tail)
        residual = np.asarray(g(tail, p)).ravel()
        violation = np.maximum(nlp.lbg - residual, residual - nlp.ubg).max()
        assert violation < 10 * settings.constr_viol_tol
        assert np.all(tail >= lbx - 1e-6) and np.all(tail <= ubx + 1e-6)
    resolving = build_horizon_nlp(short.robot, short.drives, dataclasses.replace(settings, end_phase="resolve"))
    resolved = run_receding(resolving, IpoptSolver(resolving), FixedTiming(resolving, short.path, short.timing), x0)

    def spent(r):
        return sum(r.applied_energy) - float(
            short.robot.potential_energy(r.states[-1][-1, : nlp.n]) - short.robot.potential_energy(q0)
        )

    assert spent(run) <= spent(resolved) * (1.0 + 2e-4)  # (each re-solve's rest may drift within REST_BOX)
