"""What a factorisation of one real-time-iteration KKT matrix costs, by sparse solver.

usage: python benchmarks/kkt_factorisation.py [--scenario kr210] [--steps 20] [--repeat 7]

Runs C's receding-horizon loop (real-time iterations, the default) for the first STEPS steps of
the scenario, keeps the KKT systems its inertia-corrected Newton steps factorised (or, where the
correction never switched on, its plain ones), and on the last of them times, in CPU time
(median of REPEAT), a factorisation by: QDLDL in METIS's nested-dissection order (what C's
real-time iterations use, ``solvers/ldl.py``); QDLDL by the qdldl binding, which orders by AMD
(what they used before, and D's still do); SciPy's SuperLU on the same AMD-ordered matrix in symmetric
mode (no row pivoting: U's diagonal is then LDL''s D, so it counts the inertia too); and, if
``pypardiso`` is installed (MKL; poseopt does not depend on it), MKL PARDISO for symmetric
indefinite matrices with its analysis done once.  Each line gives the negative pivots counted
(the inertia the correction needs: one per constraint) and the relative residual of a solve.
Run with one BLAS thread (``OMP_NUM_THREADS=1 MKL_NUM_THREADS=1``) for per-core figures.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import qdldl
import scipy.sparse as sp
import scipy.sparse.linalg as sla
from solver_configs import setup

from poseopt.mpc.loop import run_receding
from poseopt.solvers.ipopt import IpoptSolver
from poseopt.solvers.kkt import INERTIA_DUAL_REG, BarrierKKT
from poseopt.solvers.ldl import OrderedLDL
from poseopt.solvers.rti import RealTimeIteration


def _cpu_ms(call, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        started = time.process_time()
        call()
        times.append(time.process_time() - started)
    return 1e3 * float(np.median(times))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", default="kr210")
    parser.add_argument("--steps", type=int, default=20)
    parser.add_argument("--repeat", type=int, default=7)
    args = parser.parse_args()
    nlp, task, x0, options = setup("mppo", {}, args.scenario)
    task.max_steps = args.steps
    solver = RealTimeIteration(nlp, IpoptSolver(nlp, options))
    systems, step = [], BarrierKKT.step

    def recorded(kkt, hess, jac, sigma, diag_g, rhs):
        inertia = kkt.inertia
        out = step(kkt, hess, jac, sigma, diag_g, rhs)
        if out is not None:  # (with the shift the step's factorisation was accepted with)
            delta = kkt.last_delta if inertia else 0.0
            systems.append((inertia, delta, *(np.array(a, copy=True) for a in (hess, jac, sigma, diag_g, rhs))))
        return out

    BarrierKKT.step = recorded
    run_receding(nlp, solver, task, x0, label="mppo")
    BarrierKKT.step = step
    if not systems:
        raise SystemExit("no Newton step was taken in these steps")
    corrected = [s for s in systems if s[0]]
    inertia, delta, hess, jac, sigma, diag_g, rhs = (corrected or systems)[-1]
    kkt = solver.kkt
    dual = diag_g + (INERTIA_DUAL_REG if inertia and kkt.equalities_only else 0.0) * kkt.equality
    upper = kkt.matrix(hess, jac, sigma + delta, dual)
    full = (upper + sp.triu(upper, 1).T).tocsc()
    m = len(diag_g)
    print(
        f"{args.scenario}: KKT matrix of a {'corrected' if inertia else 'plain'} Newton step at step <= {args.steps}: "
        f"{upper.shape[0]} rows ({upper.shape[0] - m} variables, {m} constraints), {upper.nnz} nonzeros (upper)"
    )

    def report(name: str, ms: float, negative: int, x: np.ndarray, extra: str = "") -> None:
        residual = np.linalg.norm(full @ x - rhs) / np.linalg.norm(rhs)
        print(f"  {name:<34} {ms:7.1f} ms   negative pivots {negative} (m = {m})   residual {residual:.1e}{extra}")

    ordered = OrderedLDL(upper)
    ordered.factorise(upper.data)
    ms = _cpu_ms(lambda: ordered.factorise(upper.data), args.repeat)
    extra = f"   L: {ordered.factor_nonzeros} nonzeros"
    report("QDLDL, nested dissection (once)", ms, ordered.negative_pivots, ordered.solve(rhs), extra)

    try:
        factor = qdldl.Solver(upper, upper=True)
    except RuntimeError as error:  # (a zero pivot in its order)
        print(f"  {'QDLDL binding (AMD once)':<34} failed: {error}")
        n_rows = upper.shape[0]  # (its AMD order, from a diagonally dominant matrix of the pattern)
        diagonal = np.repeat(np.arange(n_rows), np.diff(upper.indptr)) == upper.indices
        dominant = sp.csc_matrix((np.where(diagonal, n_rows + 1.0, 1.0), upper.indices, upper.indptr))
        perm = qdldl.Solver(dominant, upper=True).factors()[2]
    else:
        ms = _cpu_ms(lambda: factor.update(upper, upper=True), args.repeat)
        lower, d, perm = factor.factors()
        extra = f"   L: {lower.nnz} nonzeros"
        report("QDLDL binding (AMD once)", ms, int(np.count_nonzero(d < 0)), factor.solve(rhs), extra)

    ordered = full[perm][:, perm].tocsc()
    options = {"permc_spec": "NATURAL", "diag_pivot_thresh": 0.0, "options": {"SymmetricMode": True}}
    lu = sla.splu(ordered, **options)
    ms = _cpu_ms(lambda: sla.splu(ordered, **options), args.repeat)
    x = np.empty_like(rhs)
    x[perm] = lu.solve(rhs[perm])
    report("SuperLU, symmetric mode, AMD order", ms, int(np.count_nonzero(lu.U.diagonal() < 0)), x)

    try:
        import pypardiso
    except ImportError:
        print("  MKL PARDISO: pypardiso not installed (pip install pypardiso)")
        return
    pardiso = pypardiso.PyPardisoSolver(mtype=-2)  # real symmetric indefinite
    triangle = sp.triu(full).tocsr()
    triangle.sort_indices()
    pardiso.set_phase(11)
    analysis = _cpu_ms(lambda: pardiso._call_pardiso(triangle, np.zeros_like(rhs)), 1)
    pardiso.set_phase(22)
    ms = _cpu_ms(lambda: pardiso._call_pardiso(triangle, np.zeros_like(rhs)), args.repeat)
    negative = int(pardiso.get_iparms()[23])
    pardiso.set_phase(33)
    report(
        "MKL PARDISO (analysis once)",
        ms,
        negative,
        pardiso._call_pardiso(triangle, rhs),
        f"   analysis {analysis:.1f} ms",
    )


if __name__ == "__main__":
    main()
