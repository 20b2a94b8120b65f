"""One warm receding-horizon step as a single SQP step: what a real-time iteration would cost.

usage: python benchmarks/qp_step.py [--method mppo|smppo] [--steps K] [--shift repeat|insert]

Runs the first K steps (default 20) of the reference task with the default IPOPT solver and
takes the last warm step's NLP: its guess (the previous solution shifted), parameters, bounds and
IPOPT's converged solution x* with its multipliers.  From the guess it then measures

1. IPOPT, warm-started as in the loop (the reference: its iterations and time);
2. one Gauss-Newton QP step, H = the cost's Hessian in the controls (the drive losses and the
   torque smoothing: constant and positive definite) + 1e-6 I, solved by each QP solver CasADi
   ships that takes a general sparse QP (PIQP, OSQP, CasADi's own ipqp);
3. one Newton step on the KKT system with the exact Hessian of the Lagrangian (at IPOPT's
   multipliers) and the bounds active at x* held as equalities (the active set a warm start
   would guess), factorised by SciPy's SuperLU.

For each: the wall time, the largest constraint residual after the step (before: the shifted
guess's), and the distance to x*.  Nothing here is used by poseopt; it records why the real-time
iteration is not built yet (docs/performance.md).
"""

from __future__ import annotations

import argparse
import time

import casadi as ca
import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from solver_configs import recording, setup

from poseopt.mpc.loop import run_receding
from poseopt.solvers.ipopt import IpoptSolver


def _csc(m) -> sp.csc_matrix:
    m = ca.DM(m)
    rows, cols = m.sparsity().get_triplet()
    return sp.csc_matrix((np.array(m.nonzeros()), (rows, cols)), shape=m.shape)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--method", choices=("mppo", "smppo"), default="mppo")
    parser.add_argument("--steps", type=int, default=20)
    parser.add_argument(
        "--shift",
        choices=("repeat", "insert"),
        default="repeat",
        help="the loop's warm start (default: repeat, which docs/performance.md's table was measured with; "
        "poseopt's default is insert)",
    )
    args = parser.parse_args()
    nlp, task, x0, _ = setup(args.method, {"shift": args.shift})
    task.max_steps = args.steps
    solver = IpoptSolver(nlp)
    solves = recording(solver)
    run_receding(nlp, solver, task, x0, label=args.method)
    warm = [(call, sol) for call, sol in solves if call[4] is not None]
    (guess, p, lbx, ubx, lam_x, lam_g), ref = warm[-1]
    x_star = ref.x
    x, par = nlp.x, nlp.p
    lam = ca.SX.sym("lam", nlp.g.numel())
    parts = ca.Function(
        "parts",
        [x, par, lam],
        [ca.gradient(nlp.f, x), nlp.g, ca.jacobian(nlp.g, x), ca.hessian(nlp.f + ca.dot(lam, nlp.g), x)[0]],
    )
    residual = ca.Function("g", [x, par], [nlp.g])
    lbg, ubg = nlp.lbg, nlp.ubg

    def report(name: str, seconds: float, x_new: np.ndarray, note: str = "") -> None:
        g_new = np.asarray(residual(x_new, p)).ravel()
        viol = np.maximum(np.maximum(lbg - g_new, g_new - ubg), 0.0).max()
        bound = max(0.0, float(np.max(lbx - x_new)), float(np.max(x_new - ubx)))
        print(
            f"  {name:<34} {1e3 * seconds:8.1f} ms  residual {viol:9.2e}  bound violation {bound:8.1e}"
            f"  |x - x*| {np.abs(x_new - x_star).max():8.2e}  {note}",
            flush=True,
        )

    g0 = np.asarray(residual(guess, p)).ravel()
    print(
        f"{args.method}: warm step {len(warm)} of the reference task; {nlp.x.numel()} variables, "
        f"{nlp.g.numel()} constraints; the shifted guess: residual {np.abs(g0).max():.2e}, "
        f"|guess - x*| {np.abs(guess - x_star).max():.2e}"
    )
    again = min((solver.solve(guess, p, lbx, ubx, lam_x, lam_g) for _ in range(3)), key=lambda s: s.seconds)
    report("IPOPT, warm (the loop's solve)", again.seconds, again.x, f"{again.iterations} iterations, {again.status}")

    # 2. Gauss-Newton QP: the cost's curvature in the controls only
    controls = np.zeros(nlp.x.numel(), bool)
    controls.reshape(nlp.N, nlp.per_interval)[:, nlp.d * nlp.nx :] = True
    idx = np.flatnonzero(controls)
    hess_u = ca.Function("hess_u", [x, par], [ca.hessian(nlp.f, x[idx.tolist()])[0]])
    h_gn = np.zeros((nlp.x.numel(),) * 2)
    h_gn[np.ix_(idx, idx)] = np.asarray(hess_u(guess, p))
    h_gn = ca.sparsify(ca.DM(h_gn + 1e-6 * np.eye(nlp.x.numel())))
    grad, g, jac, _ = (ca.DM(v) for v in parts(guess, p, lam_g))
    qp_data = {"h": h_gn, "g": grad, "a": jac, "lba": lbg - g, "uba": ubg - g, "lbx": lbx - guess, "ubx": ubx - guess}
    for plugin, opts in (
        ("piqp", {"piqp": {"verbose": False}}),
        ("osqp", {"osqp": {"eps_abs": 1e-8, "eps_rel": 1e-8, "max_iter": 4000, "verbose": False}}),
        ("ipqp", {"print_iter": False, "print_header": False, "print_info": False}),
    ):
        qp = ca.conic(plugin, plugin, {"h": h_gn.sparsity(), "a": jac.sparsity()}, {**opts, "error_on_fail": False})
        started = time.perf_counter()
        out = qp(**qp_data)
        seconds = time.perf_counter() - started
        report(
            f"Gauss-Newton QP step, {plugin}",
            seconds,
            guess + np.asarray(out["x"]).ravel(),
            str(qp.stats().get("return_status")),
        )

    # 3. Newton step on the KKT system, exact Hessian, active set of x* as equalities
    started = time.perf_counter()
    grad, g, jac, hess = parts(guess, p, lam_g)
    evaluated = time.perf_counter()
    jac, hess = _csc(jac), _csc(hess)
    grad, g = np.asarray(grad).ravel(), np.asarray(g).ravel()
    active = np.flatnonzero(np.abs(ref.lam_x) > 1e-8)
    fixed = sp.identity(nlp.x.numel(), format="csr")[active]
    at = np.where(ref.lam_x[active] > 0, ubx[active], lbx[active]) - guess[active]
    a = sp.vstack([jac, fixed]).tocsc()
    kkt = sp.bmat([[hess, a.T], [a, -1e-10 * sp.identity(a.shape[0])]], format="csc")
    rhs = -np.concatenate([grad, g, -at])
    assembled = time.perf_counter()
    step = spla.splu(kkt).solve(rhs)[: nlp.x.numel()]
    done = time.perf_counter()
    report(
        "Newton-KKT step, SuperLU",
        done - started,
        guess + step,
        f"evaluation {1e3 * (evaluated - started):.1f} ms, assembly {1e3 * (assembled - evaluated):.1f} ms, "
        f"factorisation and solve {1e3 * (done - assembled):.1f} ms ({kkt.shape[0]} rows, {len(active)} active bounds)",
    )


if __name__ == "__main__":
    main()
