"""LDL' factors of a symmetric quasi-definite matrix of one fixed sparsity pattern, in a
nested-dissection order: METIS's ordering of the pattern's graph (``pymetis``), found once, and
QDLDL's pivot-free numeric factorisation for each new set of values.

The qdldl Python binding always orders by AMD; on the KR210's 10,400-row KKT matrix AMD's factor
has 615k nonzeros where METIS's nested dissection has 359k, and the factorisation takes a third of
the time (``benchmarks/kkt_factorisation.py``).  So the numeric work is QDLDL's own C functions
(``QDLDL_etree``, ``QDLDL_factor``, ``QDLDL_solve`` of its public header, which the qdldl wheel's
extension module exports), called on the matrix permuted here.  Pivot-free, the factors depend
on the values and the order only, and the order on the pattern only (METIS's seed is fixed), not
on the machine."""

from __future__ import annotations

import ctypes
import functools

import numpy as np
import qdldl
import scipy.sparse as sp

METIS_SEED = 7  # METIS's random seed for the ordering (fixed: the order, so the rounding, is the pattern's alone)

_INT = np.int64  # QDLDL_int of the qdldl wheel (built with 64-bit integers: its AMD is amd_l)


@functools.cache
def _qdldl_c() -> ctypes.CDLL:
    """QDLDL's C functions from the qdldl extension module, checked on a 2 x 2 matrix (a wheel
    built with other integer types would not give its known factors)."""
    try:
        lib = ctypes.CDLL(qdldl.__file__)
    except OSError as error:  # (a platform whose extension modules ctypes cannot load)
        raise ImportError(f"the installed qdldl ({qdldl.__file__}) cannot be loaded by ctypes: {error}") from error
    # the arrays are passed as addresses (``_address``): a converter written in Python
    # (numpy's ndpointer) would run Python code inside the call's argument conversion, where a
    # Ctrl-C's KeyboardInterrupt comes out as ctypes.ArgumentError instead
    n, pointer = ctypes.c_int64, ctypes.c_void_p
    try:
        lib.QDLDL_etree.argtypes = [n] + [pointer] * 5
        lib.QDLDL_factor.argtypes = [n] + [pointer] * 13
        lib.QDLDL_solve.argtypes = [n] + [pointer] * 5
    except AttributeError as error:  # (a qdldl build that does not export them)
        raise ImportError(f"the installed qdldl ({qdldl.__file__}) does not export QDLDL's C functions") from error
    lib.QDLDL_etree.restype = ctypes.c_int64
    lib.QDLDL_factor.restype = ctypes.c_int64
    lib.QDLDL_solve.restype = None
    check = _Factors(lib, sp.csc_matrix(np.array([[4.0, 2.0], [0.0, -3.0]])))  # [[4, 2], [2, -3]] = L D L'
    if not (check.factorise(check.pattern.data) and np.allclose(check.d, [4.0, -4.0]) and check.lx[0] == 0.5):
        raise ImportError(f"the installed qdldl ({qdldl.__file__}) has QDLDL's C functions with other types")
    return lib


def _address(array: np.ndarray, dtype) -> int:
    """The address of a C-contiguous array of ``dtype`` (checked: QDLDL reads and writes it)."""
    if array.dtype != dtype or not array.flags.c_contiguous:
        raise TypeError(f"QDLDL needs a contiguous {np.dtype(dtype).name} array, not {array.dtype}")
    return array.ctypes.data


class _Factors:
    """QDLDL's symbolic factorisation of an upper-triangular CSC pattern (in its final order) and
    the arrays its numeric factorisation fills (kept for the factors' life: QDLDL gets their
    addresses)."""

    def __init__(self, lib: ctypes.CDLL, upper: sp.csc_matrix) -> None:
        self.lib, self.pattern = lib, upper
        self.n = n = upper.shape[0]
        self.ap = np.ascontiguousarray(upper.indptr, dtype=_INT)
        self.ai = np.ascontiguousarray(upper.indices, dtype=_INT)
        self.lnz, self.etree = np.zeros(n, _INT), np.zeros(n, _INT)
        work = np.zeros(n, _INT)
        nnz = lib.QDLDL_etree(n, *(_address(a, _INT) for a in (self.ap, self.ai, work, self.lnz, self.etree)))
        if nnz < 0:
            raise ValueError("the pattern is not upper triangular with a full diagonal")
        self.nnz = int(nnz)
        self.lp, self.li, self.lx = np.zeros(n + 1, _INT), np.zeros(max(nnz, 1), _INT), np.zeros(max(nnz, 1))
        self.d, self.dinv = np.zeros(n), np.zeros(n)
        self._work = (np.zeros(n, np.uint8), np.zeros(3 * n, _INT), np.zeros(n))
        real, int_ = np.float64, _INT
        self._pattern_at = (_address(self.ap, int_), _address(self.ai, int_))
        self._factors_at = (
            *(_address(a, int_) for a in (self.lp, self.li)),
            *(_address(a, real) for a in (self.lx, self.d, self.dinv)),
            *(_address(a, int_) for a in (self.lnz, self.etree)),
            _address(self._work[0], np.uint8),
            _address(self._work[1], int_),
            _address(self._work[2], real),
        )
        self._solve_at = (
            *(_address(a, int_) for a in (self.lp, self.li)),
            _address(self.lx, real),
            _address(self.dinv, real),
        )

    def factorise(self, values: np.ndarray) -> bool:
        """L D L' of the matrix with these nonzeros (in the pattern's order); False at a zero pivot."""
        values = np.ascontiguousarray(values, dtype=np.float64)
        positive = self.lib.QDLDL_factor(self.n, *self._pattern_at, _address(values, np.float64), *self._factors_at)
        return positive >= 0

    def solve(self, x: np.ndarray) -> np.ndarray:
        """x overwritten with the solution of L D L' y = x."""
        self.lib.QDLDL_solve(self.n, *self._solve_at, _address(x, np.float64))
        return x


def nested_dissection(upper: sp.csc_matrix) -> np.ndarray:
    """METIS's nested-dissection order of a symmetric pattern given by its upper triangle: entry i
    is the row of the matrix that comes i-th."""
    import pymetis

    n = upper.shape[0]
    graph = sp.triu(upper, 1, format="csr")
    graph = (graph + graph.T).tocsr()
    graph.sort_indices()
    if graph.nnz == 0:
        return np.arange(n)
    adjacency = pymetis.CSRAdjacency(adj_starts=graph.indptr, adjacent=graph.indices)
    order, _ = pymetis.nested_dissection(adjacency, options=pymetis.Options(seed=METIS_SEED))
    return np.asarray(order, dtype=np.int64)


class OrderedLDL:
    """LDL' of a symmetric quasi-definite matrix whose upper triangle has the nonzeros of
    ``pattern`` (CSC, sorted, the diagonal included), ordered once by nested dissection:
    :meth:`factorise` with each new set of nonzeros, then :meth:`solve` and :attr:`negative_pivots`."""

    def __init__(self, pattern: sp.csc_matrix) -> None:
        n = pattern.shape[0]
        self.order = nested_dissection(pattern)
        position = np.empty(n, np.int64)
        position[self.order] = np.arange(n)
        cols = np.repeat(np.arange(n), np.diff(pattern.indptr))
        new_r, new_c = position[pattern.indices], position[cols]
        new_r, new_c = np.minimum(new_r, new_c), np.maximum(new_r, new_c)  # (still the upper triangle)
        self._gather = np.lexsort((new_r, new_c))  # nonzero k of the permuted matrix is the pattern's _gather[k]
        indptr = np.concatenate([[0], np.cumsum(np.bincount(new_c, minlength=n))])
        permuted = sp.csc_matrix((np.ones(len(new_r)), new_r[self._gather], indptr), shape=(n, n))
        self._factors = _Factors(_qdldl_c(), permuted)

    @property
    def factor_nonzeros(self) -> int:
        """Nonzeros of L below its unit diagonal."""
        return self._factors.nnz

    def factorise(self, data: np.ndarray) -> bool:
        """Factorise the matrix whose upper triangle's nonzeros are ``data`` (in the pattern's
        order); False where a pivot is exactly zero (the matrix is not quasi-definite)."""
        return self._factors.factorise(data[self._gather])

    @property
    def negative_pivots(self) -> int:
        """Negative entries of D: the matrix's negative eigenvalues (Sylvester's law of inertia)."""
        return int(np.count_nonzero(self._factors.d < 0.0))

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """x with K x = rhs, from the last factors."""
        x = self._factors.solve(np.array(rhs[self.order], dtype=np.float64))
        out = np.empty_like(x)
        out[self.order] = x
        return out


class AmdLDL:
    """The same interface on the qdldl binding's own solver (its AMD order, found at the first
    factorisation): sMPPO's KKT systems (see ``BarrierKKT``)."""

    def __init__(self, pattern: sp.csc_matrix) -> None:
        self.pattern = pattern
        self._solver: qdldl.Solver | None = None

    def factorise(self, data: np.ndarray) -> bool:
        matrix = sp.csc_matrix((data, self.pattern.indices, self.pattern.indptr), shape=self.pattern.shape)
        try:
            if self._solver is None:
                self._solver = qdldl.Solver(matrix, upper=True)
            else:
                self._solver.update(matrix, upper=True)
        except RuntimeError:  # "Input matrix is not quasi-definite" (a zero pivot)
            self._solver = None
            return False
        return True

    @property
    def negative_pivots(self) -> int:
        return int(np.count_nonzero(self._solver.factors()[1] < 0.0))

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        return self._solver.solve(rhs)


__all__ = ["METIS_SEED", "AmdLDL", "OrderedLDL", "nested_dissection"]
