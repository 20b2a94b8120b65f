"""A horizon NLP's derivatives from one interval's: f(x; p) = sum_k f_k(z_k; q_k) + c(x_N; q_T),
g = [g_0; ...; g_{N-1}] with g_k = g_k(z_k; q_k).

Interval k sees z_k = [its start state; the last control before it; its own variables] and its
parameters q_k; its start state and last control are the previous interval's last state and
control (for k = 0 the parameters x0 and u_prev, the latter scaled as the controls are).  The
interval's gradient, Jacobian and the Hessian of its Lagrangian are derived once on its own
symbols (a graph 1/N of the horizon's, common subexpressions eliminated), evaluated for all N
intervals by ``Function.map`` and placed in the horizon's matrices:

- g's Jacobian: the rows of g_k are interval k's, so every nonzero comes from one interval: its
  nonzeros are a permutation of the mapped ones (entries in parameters dropped);
- f's gradient and the Lagrangian's Hessian: z_k overlaps interval k-1's variables (its last
  state and control), so the entries there are sums over two intervals (and the terminal cost):
  a constant 0/1 matrix times the mapped values.  z_k's entries are in ascending order of the
  variables they stand for, so the upper triangle of each interval's Hessian lands in the upper
  triangle of the horizon's.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from poseopt.ocp.compiled import compile_functions


@dataclass(frozen=True)
class IntervalStructure:
    interval: ca.Function  # (z_k, q_k) -> (f_k, g_k)
    terminal: ca.Function  # (x_N, q_T) -> c(x_N)
    z_index: np.ndarray  # (N, nz): where z_k's entries are in [x; p]
    q_index: np.ndarray  # (N, nq): where q_k's entries are in p
    end_index: np.ndarray  # (nx,): where x_N is in x
    terminal_q_index: np.ndarray  # where q_T's entries are in p
    p_scale: np.ndarray  # p scaled by this before z_0 takes from it (z_k's last control is a scaled variable)
    n_x: int
    n_p: int


def coordinates(sparsity: ca.Sparsity) -> tuple[np.ndarray, np.ndarray]:
    """Row and column of each nonzero of a CasADi sparsity pattern (column-major, CasADi's order)."""
    rows = np.asarray(sparsity.row(), np.int64)
    cols = np.repeat(np.arange(sparsity.size2(), dtype=np.int64), np.diff(np.asarray(sparsity.colind())))
    return rows, cols


def _csc(rows: np.ndarray, cols: np.ndarray, shape: tuple[int, int]) -> tuple[ca.Sparsity, np.ndarray]:
    """The pattern of the (row, col) entries (duplicates once) and, for each entry, its nonzero's index."""
    keys = cols * shape[0] + rows
    unique, where = np.unique(keys, return_inverse=True)  # ascending: column-major order
    u_rows, u_cols = unique % shape[0], unique // shape[0]
    colind = np.concatenate([[0], np.cumsum(np.bincount(u_cols, minlength=shape[1]))])
    return ca.Sparsity(shape[0], shape[1], colind.tolist(), u_rows.tolist()), where


def _scatter(targets: np.ndarray, n_out: int) -> ca.DM:
    """The 0/1 matrix (n_out, len(targets)) that adds entry i of a vector into ``targets[i]`` (none where < 0)."""
    keep = np.flatnonzero(targets >= 0)
    sparsity, _ = _csc(targets[keep], keep, (n_out, len(targets)))
    return ca.DM(sparsity, 1.0)


def structured_derivatives(s: IntervalStructure, compiled: bool = False) -> tuple[dict[str, ca.Function], str]:
    """``grad_f``, ``jac_g``, ``hess_lag`` of the horizon (the signatures nlpsol takes) and ``g``
    ((x, p) -> g) from ``s``; and how they are evaluated: "interpreted" (CasADi's SX interpreter, the mapped intervals
    expanded into one flat algorithm each), or with ``compiled`` the interval's functions as C
    code (``ocp/compiled.py``; "compiled", the horizon an MX graph over them),
    or "interpreted (...why not compiled)"."""
    big_n, nz = s.z_index.shape
    n_x = s.n_x
    z_sym, q_sym = s.interval.sx_in()
    f_k, g_k = (ca.cse(e) for e in s.interval.call([z_sym, q_sym]))  # (shared terms once: M(q), g(q) at each point)
    m = g_k.numel()
    lam_f, lam_k = ca.SX.sym("lam_f"), ca.SX.sym("lam_g", m)
    opts = {"cse": True}
    local_g = ca.Function("interval_g", [z_sym, q_sym], [g_k], opts)
    local_grad = ca.Function("interval_grad_f", [z_sym, q_sym], [f_k, ca.gradient(f_k, z_sym)], opts)
    local_jac = ca.Function("interval_jac_g", [z_sym, q_sym], [g_k, ca.jacobian(g_k, z_sym)], opts)
    local_hess = ca.Function(
        "interval_hess_l",
        [z_sym, q_sym, lam_f, lam_k],
        [ca.triu(ca.hessian(lam_f * f_k + ca.dot(lam_k, g_k), z_sym)[0])],
        opts,
    )
    # after a real-time iteration's step (solvers/rti.py): the Lagrangian's gradient by reverse
    # mode (35k instructions on the KR210's interval, against its Jacobian's 84k); lam_f = 1 built
    # in, not an input set to 1, which expanding folds in: the interpreted values would then differ
    # from the compiled ones in the last bit
    lagrangian = f_k + ca.dot(lam_k, g_k)
    local_grad_lag = ca.Function(
        "interval_grad_lag", [z_sym, q_sym, lam_k], [ca.gradient(lagrangian, z_sym), g_k], opts
    )
    x_end, q_t = s.terminal.sx_in()
    c = ca.cse(s.terminal.call([x_end, q_t])[0])
    end_grad = ca.Function("terminal_grad", [x_end, q_t], [c, ca.gradient(c, x_end)], opts)
    end_hess = ca.Function("terminal_hess", [x_end, q_t, lam_f], [ca.triu(ca.hessian(lam_f * c, x_end)[0])], opts)

    how = "interpreted"
    if compiled:  # as C code; the horizon's functions then an MX graph over them (not expandable)
        built, why = compile_functions(
            [local_g, local_grad, local_jac, local_hess, end_grad, end_hess, local_grad_lag],
            "poseopt_interval",
        )
        if built is None:
            how = f"interpreted ({why})"
        else:
            (local_g, local_grad, local_jac, local_hess, end_grad, end_hess, local_grad_lag) = built
            how = why

    # where each local entry goes in the horizon's (-1: a parameter, dropped)
    z_var = np.where(s.z_index < n_x, s.z_index, -1)  # (N, nz)
    j_rows, j_cols = coordinates(local_jac.sparsity_out(1))
    g_rows = (np.arange(big_n)[:, None] * m + j_rows).ravel()
    g_cols = z_var[:, j_cols].ravel()
    kept = np.flatnonzero(g_cols >= 0)
    jac_sparsity, at = _csc(g_rows[kept], g_cols[kept], (big_n * m, n_x))
    jac_take = np.empty(len(kept), np.int64)
    jac_take[at] = kept  # (one local entry per nonzero: the rows are one interval's)
    grad_scatter = _scatter(np.concatenate([z_var.ravel(), s.end_index]), n_x)
    h_rows, h_cols = coordinates(local_hess.sparsity_out(0))
    e_rows, e_cols = coordinates(end_hess.sparsity_out(0))
    rows = np.concatenate([z_var[:, h_rows].ravel(), s.end_index[e_rows]])
    cols = np.concatenate([z_var[:, h_cols].ravel(), s.end_index[e_cols]])
    valid = (rows >= 0) & (cols >= 0)
    assert np.all(rows[valid] <= cols[valid])  # (z_k ascending: upper triangle to upper triangle)
    hess_sparsity, at = _csc(rows[valid], cols[valid], (n_x, n_x))
    targets = np.full(len(rows), -1, np.int64)
    targets[valid] = at
    hess_scatter = _scatter(targets, hess_sparsity.nnz())

    x, p = ca.MX.sym("x", n_x), ca.MX.sym("p", s.n_p)
    xp = ca.vertcat(x, p * ca.DM(s.p_scale))
    z = ca.reshape(xp[s.z_index.ravel().tolist()], nz, big_n)  # column k: z_k
    q = ca.reshape(p[s.q_index.ravel().tolist()], s.q_index.shape[1], big_n)
    xe, qe = x[s.end_index.tolist()], p[s.terminal_q_index.tolist()]
    f_all, grad_all = local_grad.map(big_n)(z, q)
    f_end, grad_end = end_grad(xe, qe)
    f = ca.sum2(f_all) + f_end
    grad = ca.densify(ca.mtimes(grad_scatter, ca.vertcat(ca.vec(grad_all), grad_end)))
    g_all, jac_all = local_jac.map(big_n)(z, q)
    jac = ca.MX(jac_sparsity, jac_all.nz[:][jac_take.tolist()])
    lam_f_mx, lam_g_mx = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", big_n * m)
    hess_all = local_hess.map(big_n)(z, q, ca.repmat(lam_f_mx, 1, big_n), ca.reshape(lam_g_mx, m, big_n))
    hess_end = end_hess(xe, qe, lam_f_mx)
    hess_nz = ca.mtimes(hess_scatter, ca.vertcat(hess_all.nz[:], hess_end.nz[:]))
    # after a real-time iteration's step (lam_f = 1): the Lagrangian's gradient and g
    lag_all, lag_g = local_grad_lag.map(big_n)(z, q, ca.reshape(lam_g_mx, m, big_n))
    grad_lag = ca.densify(ca.mtimes(grad_scatter, ca.vertcat(ca.vec(lag_all), grad_end)))
    functions = {
        "g": ca.Function("nlp_g", [x, p], [ca.vec(local_g.map(big_n)(z, q))]),  # (the real-time iterations')
        "grad_f": ca.Function("nlp_grad_f", [x, p], [f, grad]),
        "jac_g": ca.Function("nlp_jac_g", [x, p], [ca.vec(g_all), jac]),
        "hess_lag": ca.Function("nlp_hess_l", [x, p, lam_f_mx, lam_g_mx], [ca.MX(hess_sparsity, hess_nz)]),
        "stationarity": ca.Function("rti_stationarity", [x, p, lam_g_mx], [grad_lag, ca.vec(lag_g)]),
    }
    if how.startswith("interpreted"):
        # expanded to SX: the map's N calls inlined, one flat algorithm each (as fast as the whole
        # horizon's own: C's Jacobian 0.79 ms a call expanded, 1.49 ms as the MX graph)
        functions = {name: fun.expand() for name, fun in functions.items()}
    return {**functions, "newton_terms": newton_terms(functions, n_x, s.n_p, big_n * m)}, how


def newton_terms(functions: dict[str, ca.Function], n_x: int, n_p: int, n_g: int) -> ca.Function:
    """A real-time iteration's terms of one Newton step in one call, (x, p, lam_g) -> (grad f +
    J' lam_g, g, the nonzeros of J = dg/dx, those of the upper triangle of the Hessian of f +
    lam_g' g): an MX graph over ``functions``' grad_f, jac_g and hess_lag (the values they give;
    one function of the interval's Jacobian and Hessian, their common terms once, was slower:
    10.3 against 8.8 ms on the KR210's horizon)."""
    x, p, lam = ca.MX.sym("w", n_x), ca.MX.sym("p", n_p), ca.MX.sym("lam", n_g)
    grad_f, (g, jac) = functions["grad_f"](x, p)[1], functions["jac_g"](x, p)
    hess = functions["hess_lag"](x, p, 1.0, lam)
    return ca.Function("rti_terms", [x, p, lam], [grad_f + ca.mtimes(jac.T, lam), g, jac.nz[:], hess.nz[:]])
