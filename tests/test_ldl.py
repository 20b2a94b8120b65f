"""The LDL' factors of the real-time iterations' KKT systems (solvers/ldl.py): QDLDL's pivot-free
factorisation in METIS's nested-dissection order, checked against independent computations."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import qdldl
import scipy.sparse as sp
import scipy.sparse.linalg as sla

from poseopt.solvers.ldl import AmdLDL, OrderedLDL, nested_dissection


def _kkt(rng: np.random.Generator, stages: int = 30, n: int = 6, m: int = 4, eps: float = 1e-4) -> sp.csc_matrix:
    """A stage-structured quasi-definite KKT matrix [[H, J'], [J, -eps I]] (H positive definite,
    J coupling each stage to the next, as collocation's continuity rows do), as its upper triangle.
    (A pivot-free LDL' of such a matrix loses about eps_machine / eps of accuracy: with the 1e-8
    of the real-time iterations' regularisation they refine each step; here eps is larger.)"""
    blocks = [rng.normal(size=(n, n)) for _ in range(stages)]
    hess = sp.block_diag([b @ b.T + n * np.eye(n) for b in blocks])
    rows = []
    for k in range(stages):
        row = sp.lil_matrix((m, stages * n))
        row[:, k * n : (k + 1) * n] = rng.normal(size=(m, n))
        if k + 1 < stages:
            row[:, (k + 1) * n : (k + 2) * n] = rng.normal(size=(m, n))
        rows.append(row)
    jac = sp.vstack(rows)
    full = sp.bmat([[hess, jac.T], [jac, -eps * sp.eye(stages * m)]])
    upper = sp.triu(full, format="csc")
    upper.sort_indices()
    return upper


def _symmetric(upper: sp.csc_matrix) -> sp.csc_matrix:
    return (upper + sp.triu(upper, 1).T).tocsc()


@pytest.mark.parametrize("kind", [OrderedLDL, AmdLDL])
def test_the_factors_solve_the_system_and_count_its_inertia(rng, kind):
    upper = _kkt(rng)
    ldl = kind(upper)
    assert ldl.factorise(upper.data)
    full = _symmetric(upper)
    rhs = rng.normal(size=upper.shape[0])
    x = ldl.solve(rhs)
    assert np.abs(full @ x - rhs).max() <= 1e-9 * np.abs(rhs).max()
    assert np.allclose(x, sla.spsolve(full, rhs), rtol=1e-8, atol=1e-10)  # SuperLU, with pivoting
    eigenvalues = np.linalg.eigvalsh(full.toarray())
    assert ldl.negative_pivots == int(np.count_nonzero(eigenvalues < 0.0)) == 30 * 4  # one a constraint


def test_new_values_in_the_same_pattern_are_factorised_again(rng):
    upper = _kkt(rng)
    ldl = OrderedLDL(upper)
    for scale in (1.0, 3.0):
        values = upper.data * scale
        assert ldl.factorise(values)
        matrix = sp.csc_matrix((values, upper.indices, upper.indptr), shape=upper.shape)
        rhs = rng.normal(size=upper.shape[0])
        reference = qdldl.Solver(matrix, upper=True).solve(rhs)  # the qdldl binding's own (AMD) order
        assert np.allclose(ldl.solve(rhs), reference, rtol=1e-8, atol=1e-10)


def test_a_shifted_hessian_block_changes_the_inertia_counted():
    """[[h, 1], [1, -1e-8]] has one negative eigenvalue for h > -1e8 (its determinant negative)
    and two below: the count follows Sylvester's law of inertia as a shift moves h."""
    for h, negative in ((2.0, 1), (-2.0, 1), (-2e8, 2)):
        upper = sp.csc_matrix(np.array([[h, 1.0], [0.0, -1e-8]]))
        ldl = OrderedLDL(upper)
        assert ldl.factorise(upper.data)
        full = _symmetric(upper).toarray()
        assert ldl.negative_pivots == int(np.count_nonzero(np.linalg.eigvalsh(full) < 0.0)) == negative


@pytest.mark.parametrize("kind", [OrderedLDL, AmdLDL])
def test_a_zero_pivot_is_reported_not_divided_by(kind):
    upper = sp.csc_matrix((np.array([0.0, 1.0, 1.0]), np.array([0, 0, 1]), np.array([0, 1, 3])), shape=(2, 2))
    ldl = kind(upper)
    assert not ldl.factorise(upper.data)


def test_the_order_is_a_permutation_fixed_by_the_pattern(rng):
    upper = _kkt(rng, stages=60)
    order = nested_dissection(upper)
    assert np.array_equal(np.sort(order), np.arange(upper.shape[0]))
    assert np.array_equal(nested_dissection(upper), order)  # (METIS's seed is fixed)
    values = rng.normal(size=upper.nnz)  # (other values: the order is the pattern's)
    assert np.array_equal(nested_dissection(sp.csc_matrix((values, upper.indices, upper.indptr))), order)


def test_a_ctrl_c_during_a_factorisation_stays_a_keyboard_interrupt():
    """ctypes turns an exception raised in a Python argument converter (numpy's ndpointer) into
    ctypes.ArgumentError -- a Ctrl-C landing there became a traceback and exit code 1 instead of
    the loop's interrupt (exit 130).  QDLDL's functions therefore take plain addresses, whose
    conversion runs no Python code."""
    import ctypes

    from poseopt.solvers.ldl import _qdldl_c

    class Converter:
        @classmethod
        def from_param(cls, value):
            raise KeyboardInterrupt

    absolute = ctypes.CDLL(None).abs
    absolute.argtypes, absolute.restype = [Converter], ctypes.c_int
    with pytest.raises(ctypes.ArgumentError, match="KeyboardInterrupt"):
        absolute(1)
    lib = _qdldl_c()
    for function in (lib.QDLDL_etree, lib.QDLDL_factor, lib.QDLDL_solve):
        assert set(function.argtypes) <= {ctypes.c_int64, ctypes.c_void_p}


def test_without_qdldls_c_functions_c_factorises_in_amd_order_and_says_so(monkeypatch):
    """Where the installed qdldl does not export its C functions (or METIS is missing), C's KKT
    systems are factorised by the binding (AMD) instead -- the same Newton step -- and the
    summary's ``kkt_order`` says why."""
    import poseopt
    from poseopt.ocp.transcription import build_horizon_nlp
    from poseopt.solvers import ldl
    from poseopt.solvers.kkt import BarrierKKT

    sc = poseopt.load_scenario("paper")
    nlp = build_horizon_nlp(sc.robot, sc.drives, dataclasses.replace(sc.mppo, horizon=4, derivatives="interpreted"))
    equality = nlp.lbg == nlp.ubg
    ordered = BarrierKKT(nlp, equality)
    assert ordered.order == "nested dissection" and isinstance(ordered.factor, OrderedLDL)

    def missing():
        raise ImportError("no QDLDL_factor here")

    monkeypatch.setattr(ldl, "_qdldl_c", missing)
    fallback = BarrierKKT(nlp, equality)
    assert fallback.order == "amd (no QDLDL_factor here)" and isinstance(fallback.factor, AmdLDL)
    rng = np.random.default_rng(5)
    n, m = nlp.x.numel(), nlp.g.numel()
    hess = rng.normal(size=len(ordered.at["hess"]))
    jac = rng.normal(size=len(ordered.at["jac"]))
    sigma, diag_g, rhs = np.full(n, 1e3), np.full(m, 1e-2), rng.normal(size=n + m)
    steps = [kkt.step(hess, jac, sigma, diag_g, rhs) for kkt in (ordered, fallback)]
    assert np.allclose(steps[0], steps[1], rtol=1e-8, atol=1e-10 * np.abs(steps[0]).max())
