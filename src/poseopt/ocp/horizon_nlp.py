"""One horizon of the optimal control problem (eq. 5.8-5.15, 6.1-6.10) as an inspectable NLP.

:class:`HorizonNLP` holds the variables, parameters, cost, constraints and their derivatives,
and knows its layout: how to pack, unpack and shift a plan, its bounds and its parameters.  It is
built by ``ocp/transcription.py`` and solved elsewhere (``solvers/``), so that the math can be
inspected and tested before any solver runs.

Units in the NLP: the torques scaled by each joint's max effort (order one, like the states),
servo residuals in mm (SERVO_SCALE), the cost in 1/100 J (COST_SCALE).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np

from poseopt.config.settings import MPPOSettings
from poseopt.model.drives import DriveModel
from poseopt.model.robot import Robot
from poseopt.ocp.collocation import Collocation
from poseopt.ocp.structure import IntervalStructure, newton_terms, structured_derivatives

KEEP_END = 2  # shift = "insert": the horizon's last intervals that stay at its end (HorizonNLP.shift)
SERVO_SCALE = 1e3  # servo residuals in mm: IPOPT's tolerance then means micrometres
COST_SCALE = 1e-2  # [1/J]: the horizon's energy (tens to hundreds of J) to order one
PATH_ACCEL_SCALE = 1.0  # [m/s^2] sMPPO: the path acceleration sdd in the NLP is sdd / this
# [rad/s], [m/s] |qd| at the rest required from the end time on (C's and D's), within the loop's
# REST_SPEED (a run that ends in it is at rest), not qd = 0: IPOPT removes variables fixed by
# their bounds, and on the KR210 D's NLPs with every joint's qd fixed at a boundary (the end time
# at the horizon's end, s = L and sd = 0 there too, which stay fixed: the step is the end phase's,
# IPOPT's) stopped at the iteration limit or with "Error_In_Step_Computation" after 200-3000
# iterations under every option tried (monotone barrier, no scaling, fixed variables relaxed or
# made constraints, the constraint block regularised or not); one joint's qd freed: still failed;
# all freed: 22 iterations; with the box 31 (at rest within 2.4e-7).  C's failed so too (its end
# phase on the tests' KR210 arc: 400 warm, then 3000 cold iterations, 170 s, before one converged)
REST_BOX = 5e-7


def held_at_rest(lbx: np.ndarray, ubx: np.ndarray) -> bool:
    """Whether these bounds require rest somewhere (the end phase): a variable fixed by its bounds
    or held to the rest box (see REST_BOX)."""
    return bool(np.any(ubx - lbx <= 2.0 * REST_BOX))


@dataclass
class HorizonNLP:
    """One horizon's NLP: ``min f(x; p) s.t. lbg <= g(x; p) <= ubg, lbx <= x <= ubx``."""

    robot: Robot
    drives: DriveModel
    settings: MPPOSettings
    colloc: Collocation
    x: ca.SX  # decision variables, interval-major
    p: ca.SX  # parameters: x0, references, remaining time, stored-energy credit, previous torque
    f: ca.SX  # cost (scaled by COST_SCALE)
    g: ca.SX  # constraints, interval-major, all equalities
    energy: ca.Function  # (x, p) -> the horizon's drive energy (quadrature of P_w) [J]
    n_torques: int  # control values per interval: d (collocated) or 1 (paper)
    n_extra: int = 0  # 1 for sMPPO: the states s, sd after [q, qd], and the control sdd
    extra_scale: tuple[float, ...] = ()  # the extra controls' scale in the NLP's variables
    extra_bounds: tuple[tuple[float, float], ...] = ()  # sMPPO: (0, L) for s, the feed limits for sd
    structure: IntervalStructure | None = None  # f and g as N copies of one interval's function (derivatives)

    # ------------------------------------------------------------------ layout
    @property
    def n(self) -> int:
        return self.robot.n

    @property
    def N(self) -> int:  # noqa: N802
        return self.settings.horizon

    @property
    def d(self) -> int:
        return self.colloc.degree

    @property
    def nx(self) -> int:
        """State size at a collocation point: [q, qd] (+ the extra states)."""
        return 2 * self.n + 2 * self.n_extra

    @property
    def nu(self) -> int:
        """Control size: the torques (+ the extra controls)."""
        return self.n + self.n_extra

    @property
    def u_scale(self) -> np.ndarray:
        """Each control's scale: the NLP's variables are the controls divided by it (order one)."""
        return np.concatenate([self.robot.max_effort, self.extra_scale])

    @property
    def per_interval(self) -> int:
        return self.d * self.nx + self.n_torques * self.nu

    @property
    def constraints_per_interval(self) -> int:
        return self.g.numel() // self.N

    @property
    def lbg(self) -> np.ndarray:
        return np.zeros(self.g.numel())

    @property
    def ubg(self) -> np.ndarray:
        """0 for the equalities; +inf for sMPPO's s_j - s_{j-1} >= 0 (s never goes back at the points)."""
        if not self.n_extra:
            return np.zeros(self.g.numel())
        per = np.zeros(self.constraints_per_interval)
        per[-self.d :] = np.inf  # each interval's last d constraints
        return np.tile(per, self.N)

    def unpack(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(X: (N, d, nx) collocation states, U: (N, n_torques, nu) controls: torques in N m / N, ...)."""
        blocks = np.asarray(w, float).reshape(self.N, self.per_interval)
        xs = blocks[:, : self.d * self.nx].reshape(self.N, self.d, self.nx)
        us = blocks[:, self.d * self.nx :].reshape(self.N, self.n_torques, self.nu) * self.u_scale
        return xs, us

    def pack(self, xs: np.ndarray, us: np.ndarray) -> np.ndarray:
        """The NLP vector of states and (physical) controls: the inverse of :meth:`unpack`."""
        scaled = np.asarray(us, float) / self.u_scale
        return np.concatenate([xs.reshape(self.N, -1), scaled.reshape(self.N, -1)], axis=1).ravel()

    def kept_end(self, w: np.ndarray) -> int:
        """How many of the converged plan ``w``'s last intervals the next warm start keeps at the
        horizon's end (see :meth:`shift`): ``KEEP_END`` with ``shift = "insert"``, else 0 (repeat the
        last interval); 0 also for a time-scaled plan whose path parameter would pass the path's end
        L when moved on: such a plan reaches the end within its horizon and ends at rest there, so
        it has no tapering end to keep (and the inserted copy would have to be clipped at L)."""
        keep = self._keep_end
        if keep and self.n_extra:
            b = np.asarray(w, float).reshape(self.N, self.per_interval)
            i_s, travel = self._copy_travel(b, keep)
            if b[-1, i_s[-1]] + travel >= self.extra_bounds[0][1]:
                return 0
        return keep

    @property
    def _keep_end(self) -> int:
        """The intervals kept at the end by the settings' ``shift``: KEEP_END for "insert", else 0."""
        return min(KEEP_END, self.N - 1) if self.settings.shift == "insert" else 0

    def _copy_travel(self, b: np.ndarray, keep: int) -> tuple[np.ndarray, float]:
        """sMPPO: the indices of s in an interval's block of primal values, and how far s moves
        along the interval :meth:`shift` copies (the one before the last ``keep``) of the plan ``b``
        (N, per_interval)."""
        i_s = np.arange(self.d) * self.nx + 2 * self.n  # s at each collocation point of a block
        at = self.N - keep - 1
        start = b[at - 1, i_s[-1]] if at >= 1 else b[at, i_s[0]]
        return i_s, float(b[at, i_s[-1]] - start)

    def shift(
        self, w: np.ndarray, per: int | None = None, keep: int | None = None, path_state: bool = False
    ) -> np.ndarray:
        """The next step's warm start from this step's ``w`` (primal values or multipliers, ``per``
        entries an interval): drop the first interval and fill the horizon's end.

        ``keep`` > 0 (``shift = "insert"``, the default; the loop passes :meth:`kept_end` of the
        plan, the same for its multipliers): the last ``keep`` intervals stay at the end and a copy
        of the interval before them is inserted.  A horizon's last intervals are shaped by its
        terminal cost (torques and speeds tapering off for the credit of what is stored at its end);
        one step later the optimum ends the same way one interval further on, while the interval
        that used to end the horizon now continues the motion (on the reference: 3-4 IPOPT
        iterations a warm step instead of 11).  ``keep`` = 0
        (``"repeat"``, and ``"extend"``, which then replaces the copy): repeat the last interval.
        With ``path_state`` (primal values of sMPPO) the path parameter s of the inserted copy and
        of what follows it moves on by the copy's own travel, so that s keeps going forward.
        """
        per = per or self.per_interval
        keep = self._keep_end if keep is None else keep
        b = np.asarray(w, float).reshape(self.N, per)
        at = self.N - keep - 1  # the interval that is copied: the last one before the kept end
        out = np.vstack([b[1 : at + 1], b[at : at + 1], b[at + 1 :]])
        if path_state and self.n_extra and keep:
            i_s, travel = self._copy_travel(b, keep)
            out[at:, i_s] = np.minimum(out[at:, i_s] + travel, self.extra_bounds[0][1])
            # (below L after one shift of a plan kept_end allows; the guard is for repeated shifts)
        return out.ravel()

    @cached_property
    def _cost(self) -> ca.Function:
        return ca.Function("nlp_cost", [self.x, self.p], [self.f / COST_SCALE])

    def cost(self, w: np.ndarray, p: np.ndarray) -> float:
        """The NLP's objective at ``w`` in J (the horizon's energy and its terms, unscaled)."""
        return float(self._cost(w, p))

    # ------------------------------------------------------------------ derivatives
    @property
    def derivatives(self) -> dict[str, ca.Function]:
        """The NLP's first and second derivatives as CasADi functions in the form nlpsol takes them
        (``grad_f``: (x, p) -> (f, grad f); ``jac_g``: (x, p) -> (g, dg/dx); ``hess_lag``:
        (x, p, lam_f, lam_g) -> the upper triangle of the Hessian of lam_f f + lam_g' g).

        Derived once for one interval and its terminal cost (:attr:`structure`,
        ``ocp/structure.py``) and mapped over the horizon, instead of from the whole
        horizon's f and g: the same values (``test_the_solvers_derivative_functions_match_casadis_own``),
        derived and common subexpressions eliminated on 1/N of the expression graph (a set-up of
        about half a second on the reference horizon instead of 14-28 s).  With ``derivatives =
        "compiled"`` (the default) the interval's functions are C code (``ocp/compiled.py``): the
        same values to the last bit, the Jacobian and Hessian several times faster
        (``benchmarks/setup_time.py``; :attr:`evaluation` says which it is).
        Without a structure (an NLP built elsewhere), from the whole f and g with ``ca.cse``.
        """
        return {name: self._derivatives[0][name] for name in ("grad_f", "jac_g", "hess_lag")}

    @property
    def constraints(self) -> ca.Function:
        """(x, p) -> g, evaluated as :attr:`derivatives` are (compiled where they are)."""
        return self._derivatives[0]["g"]

    @property
    def newton_functions(self) -> tuple[ca.Function, ca.Function]:
        """The real-time iterations' two (``solvers/rti.py``), evaluated as :attr:`derivatives`
        are: (x, p, lam_g) -> (the Lagrangian's gradient grad f + J' lam_g, g, the nonzeros of
        dg/dx and of the upper triangle of the Hessian of f + lam_g' g), the same values as
        :attr:`derivatives` give, for a Newton step; and (x, p, lam_g) -> (the Lagrangian's
        gradient, g), to check a step's stationarity (by reverse mode: ~1/3 of the Jacobian's cost)."""
        functions = self._derivatives[0]
        return functions["newton_terms"], functions["stationarity"]

    @property
    def evaluation(self) -> str:
        """How :attr:`derivatives` are evaluated: "compiled" (C code, compiled now or loaded from
        the cache), "interpreted", or "interpreted (why not compiled)"."""
        return self._derivatives[1]

    @cached_property
    def _derivatives(self) -> tuple[dict[str, ca.Function], str]:
        if self.structure is not None:
            return structured_derivatives(self.structure, compiled=self.settings.derivatives == "compiled")
        x, p = self.x, self.p
        f, g = ca.cse(self.f), ca.cse(self.g)
        lam_f, lam_g = ca.SX.sym("lam_f"), ca.SX.sym("lam_g", g.numel())
        opts = {"cse": True}
        lagrangian = f + ca.dot(lam_g, g)
        functions = {
            "g": ca.Function("nlp_g", [x, p], [g], opts),
            "grad_f": ca.Function("nlp_grad_f", [x, p], [f, ca.gradient(f, x)], opts),
            "jac_g": ca.Function("nlp_jac_g", [x, p], [g, ca.jacobian(g, x)], opts),
            "hess_lag": ca.Function(
                "nlp_hess_l", [x, p, lam_f, lam_g], [ca.triu(ca.hessian(lam_f * f + ca.dot(lam_g, g), x)[0])], opts
            ),
            "stationarity": ca.Function("rti_stationarity", [x, p, lam_g], [ca.gradient(lagrangian, x), g], opts),
        }
        return {**functions, "newton_terms": newton_terms(functions, x.numel(), p.numel(), g.numel())}, "interpreted"

    # ------------------------------------------------------------------ per-step data
    def collocation_times(self, t0: float) -> np.ndarray:
        """(N, d) times of the collocation points of the horizon starting at t0."""
        k = np.arange(self.N)[:, None]
        return t0 + (k + self.colloc.tau[None, 1:]) * self.settings.h

    def parameters(
        self,
        x0: np.ndarray,
        references: np.ndarray | None,
        remaining: float,
        tau_prev: np.ndarray,
        progress: float = 0.0,
        feed_reward: bool = True,
        after_end: np.ndarray | None = None,
        path_done: np.ndarray | None = None,
        home: np.ndarray | None = None,
        return_time: float | None = None,
    ) -> np.ndarray:
        """Parameter vector: x0, the references r(s(t_k,j)) (N, d, reference_dim; none when time-scaled), hold
        time, credit, last control, which intervals lie after the task's end (``after_end``, see
        :meth:`after_end`; none by default), and (time-scaled) the intervals in which the path is
        done (``path_done``, (N,) 0/1: there s_j >= s_{j-1} is switched off, s = L and sd = 0 then
        follow from sdd = 0), the progress weight [J/m] and whether the feed is rewarded.  The
        stored-energy credit is on while the task goes on past the horizon (remaining > 0), or
        always with ``objective = "spent"`` (the default).

        The terminal pose's holding power counts for the path time remaining after the horizon,
        or at most ``terminal_hold_time`` when that is set (the time the robot would need to
        move to a better pose: a shorter horizon cannot see that it may still do so later).
        With ``cyclic``, ``home`` is the start pose the task ends in, and the way back to it from
        the horizon's end is weighted by 12 / T^3 for the time T = ``return_time`` it has (at least
        one interval; None: not weighted, e.g. once the horizon reaches the task's end, where the
        bounds hold the robot in its start pose).
        """
        hold = max(remaining, 0.0)  # remaining < 0: the horizon covers the task's end
        if self.settings.terminal_hold_time > 0.0:
            hold = min(hold, self.settings.terminal_hold_time)
        refs = [] if references is None else np.ravel(references)
        credit = remaining > 0.0
        if self.settings.objective == "spent":  # E - dV: what is stored at the task's end is not spent, so
            # the credit stays on, and after the end P_w counts (with the credit, creeping lower there earns nothing)
            credit, after_end = True, None
        after = np.zeros(self.N) if after_end is None else np.asarray(after_end, float)
        extra = []
        if self.n_extra:
            done = np.zeros(self.N) if path_done is None else np.asarray(path_done, float)
            extra = [*done, progress, float(feed_reward)]
        cycle = []
        if self.settings.cyclic:
            weighted = return_time is not None and return_time > 0.0
            back = 12.0 / max(return_time, self.settings.h) ** 3 if weighted else 0.0
            cycle = [back, *np.asarray(home, float)]
        return np.concatenate([x0, refs, [hold, float(credit)], tau_prev, after, extra, cycle])

    def after_end(self, t0: float, rest_from: float) -> np.ndarray:
        """(N,) 1 for the intervals that start at or after ``rest_from`` (at rest at both ends), else 0;
        all 0 in the ``paper`` formulation, which gets no rest bounds (see :meth:`bounds`)."""
        if self.settings.formulation == "paper":
            return np.zeros(self.N)
        return self.starting_from(t0, rest_from)

    def starting_from(self, t0: float, time: float) -> np.ndarray:
        """(N,) 1 for the intervals of the horizon from t0 that start at or after ``time``, else 0."""
        return (t0 + np.arange(self.N) * self.settings.h >= time - 1e-12).astype(float)

    def bounds(self, t0: float, rest_from: float, end_pose: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """lbx, ubx: joint ranges, speeds and efforts; at interval ends later than ``rest_from`` the
        joints at rest, |qd| <= REST_BOX (and sd = 0), and there q = ``end_pose`` where one is given
        (``cyclic``: the task ends in its start pose).

        Rest is required at the interval boundaries only: at every collocation point it would
        make q constant, and the servo constraints on the held end point linearly dependent.
        The ``paper`` formulation gets no rest bounds: its servo constraint at the boundaries
        fixes the hexapod's velocity by v_{k+1} = 2 (p_{k+1} - p_k) / h - v_k, which alternates
        for ever once the TCP holds still, so rest would make every later step infeasible.
        """
        r, n = self.robot, self.n
        extra_lo, extra_hi = [lo for lo, _ in self.extra_bounds], [hi for _, hi in self.extra_bounds]
        lo_x = np.tile(np.concatenate([r.lower, -r.max_speed, extra_lo]), (self.N, self.d, 1))
        hi_x = np.tile(np.concatenate([r.upper, r.max_speed, extra_hi]), (self.N, self.d, 1))
        at_rest = self.collocation_times(t0) >= rest_from - 1e-12
        at_rest[:, :-1] = False  # boundaries (tau_d = 1) only
        if self.settings.formulation == "paper":
            at_rest[:] = False
        speeds = np.r_[n : 2 * n, 2 * n + 1 : self.nx : 2]  # qd (and sd)
        for i in speeds:
            box = REST_BOX if i < 2 * n else 0.0
            lo_x[at_rest, i] = 0.0 - box  # (+0.0 for sd, not -0.0)
            hi_x[at_rest, i] = box
        if end_pose is not None:
            lo_x[at_rest, :n] = hi_x[at_rest, :n] = end_pose
        u_lim = np.concatenate([r.max_effort, [np.inf] * self.n_extra])  # sdd: limited by the torques only
        lo_u = np.tile(-u_lim, (self.N, self.n_torques, 1))
        hi_u = np.tile(u_lim, (self.N, self.n_torques, 1))
        return self.pack(lo_x, lo_u), self.pack(hi_x, hi_u)


__all__ = ["COST_SCALE", "KEEP_END", "PATH_ACCEL_SCALE", "SERVO_SCALE", "REST_BOX", "HorizonNLP", "held_at_rest"]
