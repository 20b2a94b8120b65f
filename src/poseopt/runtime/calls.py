"""CasADi functions called on NumPy arrays through their buffers.

``fun(*args)`` converts every argument to a DM and every output back (``np.asarray``): tens of
microseconds a call, which the per-sample IK loops (45,001 samples, several calls each) pay many
times over, and for the real-time iterations' Jacobian and Hessian (10^5 nonzeros) ~3 ms a
Newton step.  ``Function.buffer()`` evaluates in place
on memory the caller owns; these wrappers copy the arguments in and the outputs out.
"""

from __future__ import annotations

import casadi as ca
import numpy as np


class BufferedCall:
    """``fun`` evaluated in its own buffers; each call returns copies of the outputs' nonzeros."""

    def __init__(self, fun: ca.Function) -> None:
        self.fun = fun
        self._buffer, self._call = fun.buffer()
        self._args = [np.zeros(fun.nnz_in(i)) for i in range(fun.n_in())]
        self._res = [np.zeros(fun.nnz_out(i)) for i in range(fun.n_out())]
        for i, a in enumerate(self._args):
            self._buffer.set_arg(i, memoryview(a))
        for i, r in enumerate(self._res):
            self._buffer.set_res(i, memoryview(r))

    def __call__(self, *args: np.ndarray | float) -> list[np.ndarray]:
        if len(args) != len(self._args):
            raise TypeError(f"{self.fun.name()} takes {len(self._args)} arguments, got {len(args)}")
        for a, v in zip(self._args, args):
            a[:] = np.ravel(v, order="F")  # (the nonzeros of a dense input, column by column)
        self._call()
        return [r.copy() for r in self._res]


class DenseCall(BufferedCall):
    """An SX function with dense inputs; each call returns its outputs as dense arrays of the
    outputs' shapes (as ``np.asarray`` of the DM outputs gives them), structural zeros filled in."""

    def __init__(self, fun: ca.Function) -> None:
        inputs = fun.sx_in()
        if any(not x.is_dense() for x in inputs):
            raise ValueError(f"{fun.name()}: DenseCall needs dense inputs")
        dense = ca.Function(fun.name(), inputs, [ca.densify(y) for y in fun.call(inputs)])
        super().__init__(dense)
        self._shapes = [dense.size_out(i) for i in range(dense.n_out())]

    def __call__(self, *args: np.ndarray | float) -> list[np.ndarray]:
        return [r.reshape(shape, order="F") for r, shape in zip(super().__call__(*args), self._shapes)]
