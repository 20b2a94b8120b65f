"""The barrier KKT system of the real-time iterations (:mod:`poseopt.solvers.rti`) in one fixed
sparsity pattern: assembled from the nonzeros of the NLP's derivative functions, factorised by
QDLDL (C's in a nested-dissection order found once, :mod:`poseopt.solvers.ldl`), with IPOPT's
inertia correction once switched on, and each Newton step refined against the matrix without its
regularisation."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from poseopt.ocp.horizon_nlp import HorizonNLP
from poseopt.ocp.structure import coordinates
from poseopt.solvers.ldl import AmdLDL, OrderedLDL

PRIMAL_REG = 1e-8  # delta: keeps the Hessian block quasi-definite where W + Sigma is singular
DUAL_REG = 1e-8  # eps: the equalities' diagonal entry (near-dependent servo constraints at rest)
RTI_REFINE = 6  # iterative refinement rounds of each Newton step against the unregularised KKT matrix, at most ...
REFINED = 1e-10  # ... until its residual is within this of the right-hand side's (each round gains ~1e-2)
INERTIA_FIRST = 1e-4  # the first primal shift of the inertia correction (IPOPT's first_hessian_perturbation)
INERTIA_GROWTH = 8.0  # its growth per try (IPOPT's perturb_inc_fact)
INERTIA_MAX = 1e20  # beyond it the step is IPOPT's (IPOPT's max_hessian_perturbation)
INERTIA_DUAL_REG = 1e-6  # the equalities' diagonal in the factorisation while the inertia correction is on
INERTIA_MIN = 3e-6  # the smallest shift tried once one was needed (IPOPT: min_hessian_perturbation, 1e-20)


def kkt_pattern(nlp: HorizonNLP) -> tuple[sp.csc_matrix, dict[str, np.ndarray]]:
    """The upper triangle of the KKT matrix as one fixed pattern, and where in its nonzeros the
    Hessian's, the Jacobian's (transposed) and the two diagonals' entries go."""
    n, m = nlp.x.numel(), nlp.g.numel()
    h_rows, h_cols = coordinates(nlp.derivatives["hess_lag"].sparsity_out(0))
    j_rows, j_cols = coordinates(nlp.derivatives["jac_g"].sparsity_out(1))
    parts = {
        "hess": (h_rows, h_cols),
        "diag_x": (np.arange(n), np.arange(n)),
        "jac": (j_cols, n + j_rows),
        "diag_g": (n + np.arange(m), n + np.arange(m)),
    }
    rows = np.concatenate([r for r, _ in parts.values()])
    cols = np.concatenate([c for _, c in parts.values()])
    pattern = sp.csc_matrix((np.ones(len(rows)), (rows, cols)), shape=(n + m, n + m))
    pattern.sum_duplicates()
    pattern.sort_indices()
    # position of entry (r, c) in the pattern's nonzeros, which run column by column and down
    # each column: the key c * size + r of every nonzero is ascending, so a search finds it
    size = n + m
    keys = np.repeat(np.arange(size, dtype=np.int64), np.diff(pattern.indptr)) * size + pattern.indices
    return pattern, {name: np.searchsorted(keys, np.asarray(c, np.int64) * size + r) for name, (r, c) in parts.items()}


class BarrierKKT:
    """[[W + Sigma + delta I, J'], [J, -D]] of a horizon NLP: its pattern, its LDL' factors (kept
    from step to step: the ordering is the pattern's) and the inertia correction's state."""

    def __init__(self, nlp: HorizonNLP, equality: np.ndarray) -> None:
        self.equality = equality  # the rows of g that are equalities (D = eps there)
        self.equalities_only = bool(np.all(equality))  # C's NLP (D's has one-sided rows): see _factorise
        self.pattern, self.at = kkt_pattern(nlp)
        self._base = np.empty(self.pattern.nnz)  # the KKT matrix as the step gives it (sigma, diag_g)
        self._data = np.empty(self.pattern.nnz)  # ... as factorised (regularised, shifted)
        # C's factors in nested-dissection order (a third of AMD's work on the KR210: 10 against
        # 27 ms); D's by the qdldl binding itself (AMD).  (Other rounding changes D: on the
        # last 1.2 m of the reference at full feed its inertia correction -- and with it up to
        # CORRECTED_MAX_ITER Newton steps a step -- is switched on only by one solve of the
        # binding's whose residual runs away (to 1e11 ... 1e17); in any other order, or the
        # same AMD order with sorted columns, it is not, 29 steps instead of 8 fall back on IPOPT
        # and D stops short of the end: tests/test_smppo.py.  Not fixed yet.)
        # (where QDLDL's C functions or METIS are not to be had, C's too by the binding, and the
        # summary's ``kkt_order`` says why: the same kind of results, each step slower)
        self.factor: OrderedLDL | AmdLDL = AmdLDL(self.pattern)
        self.order = "amd"  # the factorisation's order of elimination [kkt_order]
        if self.equalities_only:
            try:
                self.factor, self.order = OrderedLDL(self.pattern), "nested dissection"
            except ImportError as error:
                self.order = f"amd ({error})"
        self.last_delta = 0.0  # the inertia correction's last primal shift (the next one starts at a third of it)
        self.inertia = False  # whether the factorisation checks the inertia (on once plain steps diverged)
        self.plain_inertia_wrong = False  # the last plain factorisation had not one negative pivot a constraint

    def matrix(
        self, hess: np.ndarray, jac: np.ndarray, sigma: np.ndarray, diag_g: np.ndarray, data: np.ndarray | None = None
    ) -> sp.csc_matrix:
        """The upper triangle of [[W + diag(sigma), J'], [J, -diag(diag_g)]] in the fixed pattern,
        from the nonzeros of W's upper triangle and of J (as the NLP's derivative functions give them)."""
        data = np.empty(self.pattern.nnz) if data is None else data
        data[:] = 0.0  # (the four parts' positions are disjoint but for the Hessian's diagonal)
        data[self.at["hess"]] = hess
        data[self.at["diag_x"]] += sigma
        data[self.at["jac"]] = jac
        data[self.at["diag_g"]] = -diag_g
        return sp.csc_matrix((data, self.pattern.indices, self.pattern.indptr), shape=self.pattern.shape)

    def step(self, hess, jac, sigma, diag_g, rhs) -> np.ndarray | None:
        """The Newton step (None if the KKT matrix could not be factorised): solved with the
        regularised matrix's factors, then refined (up to RTI_REFINE rounds, until the residual is
        REFINED of the right-hand side's) against the matrix without the regularisation, so that
        it is the exact Newton step (of the inertia-corrected matrix, where :meth:`_factorise`
        corrected it).  Without the refinement the regularisation (1e-8 on both diagonals, which
        QDLDL's pivot-free LDL' needs) left residuals of up to 8 % of the right-hand side on the
        reference's warm steps, and the iterates converged linearly, at a rate of ~0.1, instead of
        quadratically."""
        base = self.matrix(hess, jac, sigma, diag_g, self._base)
        delta = self._factorise(base.data, diag_g)
        if delta is None:
            return None
        step = self.factor.solve(rhs)
        if RTI_REFINE:  # the matrix without regularisation: sigma - PRIMAL_REG + delta, D = 0 for the equalities
            exact = sp.csc_matrix((base.data.copy(), base.indices, base.indptr), shape=base.shape)
            exact.data[self.at["diag_x"]] += delta - PRIMAL_REG
            exact.data[self.at["diag_g"]] += diag_g * self.equality
            diagonal, exact_t = exact.diagonal(), exact.T  # (U' once: a new matrix object each time)

            def residual(x: np.ndarray) -> np.ndarray:  # (the upper triangle stored: K x = U x + U' x - diag(U) x)
                return rhs - (exact @ x + exact_t @ x - diagonal * x)

            r = residual(step)
            target = REFINED * np.abs(rhs).max()
            for _ in range(RTI_REFINE):
                if np.abs(r).max() <= target:
                    break
                refined = step + self.factor.solve(r)
                r_refined = residual(refined)
                if not np.abs(r_refined).max() < np.abs(r).max():  # (a singular exact matrix: keep the better)
                    break
                step, r = refined, r_refined
        return step if np.all(np.isfinite(step)) else None

    def _factorise(self, base: np.ndarray, diag_g: np.ndarray) -> float | None:
        """LDL' of the KKT matrix (``base``: its upper triangle's nonzeros, :meth:`matrix`'s, with
        the step's sigma and diag_g; QDLDL, no pivoting, in the pattern's nested-dissection order
        found once); the primal shift delta_w of the inertia correction (0.0: none), or None if it could
        not be factorised.  Plain until Newton steps diverge, or on C's NLP stall with more
        negative pivots than constraints (``RealTimeIteration._inertia_wrong``), then with IPOPT's
        inertia correction while it is needed (``inertia``):

        A Newton step is a descent step only where the KKT matrix has n positive and m negative
        pivots (W + Sigma positive definite on the constraints' nullspace); else (the KR210's
        dynamics, whose Hessian of the Lagrangian is indefinite away from the last optimum: plain
        steps from the shifted plan ran to violations of 1e3 and multipliers of 1e20) the Hessian
        block is shifted by delta_w I, from INERTIA_FIRST up by INERTIA_GROWTH until the inertia
        is right, as IPOPT does -- where the last factorisation needed a shift, a third of it is
        tried first (on the KR210 nearly every step needs one: 2.5 factorisations an iteration
        from 0, 1.5 so, still ~1.5 with the two settings below).  (D's steps on the planar reference
        hardly ever diverge: its results are those of the plain steps, which it was measured and
        tested with; checking the inertia at every step made D stop short of the end of a path
        left at full feed.)  D's feed reward -lambda sd^2 makes
        its Hessian indefinite along the feed by design and a shift damps that very decision, so
        D's corrected steps are applied only once stationary to the rti module's
        CORRECTED_DUAL_TOL.

        With the correction on, C's factorisation puts INERTIA_DUAL_REG (1e-6) on the equalities'
        diagonal (the refinement is against the matrix without it, so the step is still the Newton
        step of the shifted matrix).  At DUAL_REG (1e-8) the pivot-free factors miscounted the
        inertia on the KR210: a dense eigen-decomposition of warm steps' KKT matrices found one
        negative eigenvalue too many -- the reduced Hessian's, -1.8e-6, along the rotation about
        the tool axis spinning up towards the horizon's end (a6 alone; its spin costs next to
        nothing) -- which a shift of ~2e-6 removes, while QDLDL met exact zero pivots at shifts up
        to 1e-4 or counted one negative pivot too many up to 6e-4.  The shift then grew to 1e-3 ...
        4e-2 and damped every flat direction of the plan (the track's, a6's): 3 to 5 Newton steps
        a step on most of the path.  `python benchmarks/step_breakdown.py --scenario kr210 --steps
        700`, the median step: 133.0 ms at 1e-8, 60.8 ms at 1e-6, 52.7 at 1e-5, 54.1 at 1e-4; but at
        1e-5 C on the short KR210 arc of the tests (10 intervals of 50 ms) fell back on IPOPT at 8
        of 46 steps (1 at 1e-8, 1e-7 and 1e-6) and spent 2.9 % more, so 1e-6.  Where that
        regularisation alone gives the right inertia (no shift) and the plain factors' was wrong,
        the correction stays on: switched off, C's next step stalled on the plain factors and took
        its Newton steps again corrected (``RealTimeIteration._inertia_wrong``).  On the planar
        reference C's correction is then on from its first such step for the rest of the run
        (1406 of 1737 warm steps; off, as in poseopt 0.5.4: 174 fallbacks on IPOPT against 39,
        1.4-1.7x the CPU time in the loop, the same energy to 2e-5).  The first shift
        tried, a third of the last one, is at least INERTIA_MIN = 3e-6: below ~1e-6 the matrix is
        singular to rounding along that direction and the counts go wrong, off by one or by
        thousands (the first 300 steps at the default horizon: 221 of 632 factorisations; on a
        horizon of 33 intervals of 50 ms, where the shifts had decayed to 1e-30, 359 of 1140 in
        400 steps; with the floor 65 of 475 and 54 of 795).  Both settings are C's: on D's NLP
        (its one-sided rows s_j >= s_{j-1}, the feed reward indefinite by design) the dual
        regularisation (1e-5) made more corrected steps fall back on IPOPT (the short planar path
        done by 4 s: 47 of 73 against 25, and 0.8 % more energy, more than C's), so D keeps
        IPOPT's plain scheme.

        A zero pivot (seen on sMPPO, where the one-sided rows' entries reach 1e8 and
        a 1e-8 regularisation is lost to rounding) is met as IPOPT meets a singular system: both
        diagonal blocks regularised more, by 1e-6, then 1e-4."""
        tuned = self.inertia and self.equalities_only  # (INERTIA_DUAL_REG and INERTIA_MIN: C's)
        dual_reg = INERTIA_DUAL_REG if tuned else 0.0
        least = INERTIA_MIN if tuned else 0.0
        for extra in (0.0, 1e-6, 1e-4):
            delta = max(self.last_delta / 3.0, least) if self.inertia and self.last_delta > 0.0 else 0.0
            while True:
                self._data[:] = (
                    base  # (+ extra + delta on the Hessian's diagonal, - extra - dual_reg on the equalities')
                )
                self._data[self.at["diag_x"]] += extra + delta
                self._data[self.at["diag_g"]] -= (extra + dual_reg) * self.equality
                if not self.factor.factorise(self._data):  # a zero pivot: not quasi-definite
                    break
                if not self.inertia:
                    if self.equalities_only:  # (RealTimeIteration._inertia_wrong: C's)
                        self.plain_inertia_wrong = self.factor.negative_pivots != len(diag_g)
                    return 0.0
                if self.factor.negative_pivots == len(diag_g):
                    self.last_delta = delta
                    # no shift needed: plain steps again from the next one -- but for C's where the
                    # plain factors' inertia was wrong, which the dual regularisation alone mended
                    self.inertia = delta > 0.0 or (tuned and self.plain_inertia_wrong)
                    return delta
                delta = max(INERTIA_FIRST, self.last_delta / 3.0) if delta == 0.0 else INERTIA_GROWTH * delta
                if delta > INERTIA_MAX:
                    return None
        return None


__all__ = ["DUAL_REG", "INERTIA_DUAL_REG", "INERTIA_MIN", "PRIMAL_REG", "BarrierKKT", "kkt_pattern"]
