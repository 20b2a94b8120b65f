"""Method C, MPPO: one horizon of the optimal control problem (eq. 5.8-5.15) as an NLP.

The NLP is built here as an inspectable object (:class:`HorizonNLP`: variables, parameters,
cost, constraints, bounds, and how to pack, unpack and shift them), separately from the solver
(:class:`IpoptSolver`) and from the receding-horizon loop (``methods/receding.py``), so that
solvers and transcriptions can be swapped under it.

Per interval k = 0..N-1 of length h, on Radau points tau_1..tau_d (tau_d = 1):

- states X_k,j = [q, qd] at tau_j, j = 1..d; X_k,0 is the previous interval's X_{k-1,d} (so the
  continuity condition 5.12 holds by construction) and X_0,0 = x0, the measured state (5.11);
- torques: ``collocated`` -- one per collocation point (the Lagrange polynomial through them);
  ``paper`` -- one per interval, constant (eq. 5.8-5.14 exactly); the NLP's variables are the
  torques scaled by each joint's max effort (order one, like the states);
- collocation of the dynamics, eq. (5.9) in its implicit form, at every collocation point:
      sum_r C[r,j] q_r / h - qd_j = 0,
      (M(q_j) sum_r C[r,j] qd_r / h + k(q_j, qd_j) - g(q_j) - tau_j) / tau_max = 0;
- servo constraint p(s(t)) = h(q) (eq. 5.10): ``collocated`` at every collocation point,
  ``paper`` at the interval boundaries t_{k+1} (tau_d = 1) only;
- bounds on q, qd and tau at every collocation point (5.13-5.14);
- cost: the Radau quadrature of P_w (eq. 5.15/5.18), a small penalty on torque changes between
  consecutive torque values (against chatter), and a terminal cost c(x_N) standing for the rest
  of the task: holding power at the terminal pose times the remaining path time, minus the
  mechanical energy stored at the horizon's end (kinetic + potential).
"""
from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import casadi as ca
import numpy as np

from poseopt.errors import SolverError
from poseopt.interrupt import trap
from poseopt.methods.collocation import Collocation
from poseopt.methods.ik import differentiate
from poseopt.methods.receding import FixedTiming, HorizonTask, RecedingResult, run_receding
from poseopt.methods.structure import IntervalStructure, structured_derivatives
from poseopt.model import DriveModel, Robot
from poseopt.path import ReferencePath
from poseopt.scenario import MPPOSettings
from poseopt.trajectory import CollocationTrajectory, run_status

KEEP_END = 2  # shift = "insert": the horizon's last intervals that stay at its end (HorizonNLP.shift)
SERVO_SCALE = 1e3  # servo residuals in mm: IPOPT's tolerance then means micrometres
COST_SCALE = 1e-2  # [1/J]: the horizon's energy (tens to hundreds of J) to order one
PATH_ACCEL_SCALE = 1.0  # [m/s^2] sMPPO: the path acceleration sdd in the NLP is sdd / this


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
        per[-self.d:] = np.inf  # each interval's last d constraints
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

    def shift(self, w: np.ndarray, per: int | None = None, keep: int | None = None,
              path_state: bool = False) -> np.ndarray:
        """The next step's warm start from this step's ``w`` (primal values or multipliers, ``per``
        entries an interval): drop the first interval and fill the horizon's end.

        ``keep`` > 0 (``shift = "insert"``, the default; the loop passes :meth:`kept_end` of the
        plan, the same for its multipliers): the last ``keep`` intervals stay at the end and a copy
        of the interval before them is inserted.  A horizon's last intervals are shaped by its
        terminal cost (torques and speeds tapering off for the credit of what is stored at its end);
        one step later the optimum ends the same way one interval further on, while the interval
        that used to end the horizon now continues the motion.  Measured on the reference (20 warm
        steps re-solved, docs/performance.md): 11 -> 3-4 IPOPT iterations a step.  ``keep`` = 0
        (``"repeat"``, and ``"extend"``, which then replaces the copy): repeat the last interval.
        With ``path_state`` (primal values of sMPPO) the path parameter s of the inserted copy and
        of what follows it moves on by the copy's own travel, so that s keeps going forward.
        """
        per = per or self.per_interval
        keep = self._keep_end if keep is None else keep
        b = np.asarray(w, float).reshape(self.N, per)
        at = self.N - keep - 1  # the interval that is copied: the last one before the kept end
        out = np.vstack([b[1:at + 1], b[at:at + 1], b[at + 1:]])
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
        ``methods/structure.py``) and mapped over the horizon, instead of from the whole
        horizon's f and g: the same values (``test_the_solvers_derivative_functions_match_casadis_own``),
        derived and common subexpressions eliminated on 1/N of the expression graph.  Measured on
        the reference horizon (``benchmarks/setup_time.py --flat``): set-up 13.8 -> 0.54 s (C),
        28.3 -> 1.1 s (D).  With ``derivatives = "compiled"`` (the default) the interval's
        functions are C code (``methods/compiled.py``): the same values to the last bit, the
        Jacobian and Hessian 4.6x and 9.5x faster (C, through CasADi's buffers,
        ``benchmarks/setup_time.py``; :attr:`evaluation` says which it is).
        Without a structure (an NLP built elsewhere), from the whole f and g with ``ca.cse``.
        """
        return {name: fun for name, fun in self._derivatives[0].items() if name != "g"}

    @property
    def constraints(self) -> ca.Function:
        """(x, p) -> g, evaluated as :attr:`derivatives` are (compiled where they are)."""
        return self._derivatives[0]["g"]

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
        return {
            "g": ca.Function("nlp_g", [x, p], [g], opts),
            "grad_f": ca.Function("nlp_grad_f", [x, p], [f, ca.gradient(f, x)], opts),
            "jac_g": ca.Function("nlp_jac_g", [x, p], [g, ca.jacobian(g, x)], opts),
            "hess_lag": ca.Function("nlp_hess_l", [x, p, lam_f, lam_g],
                                    [ca.triu(ca.hessian(lam_f * f + ca.dot(lam_g, g), x)[0])], opts),
        }, "interpreted"

    # ------------------------------------------------------------------ per-step data
    def collocation_times(self, t0: float) -> np.ndarray:
        """(N, d) times of the collocation points of the horizon starting at t0."""
        k = np.arange(self.N)[:, None]
        return t0 + (k + self.colloc.tau[None, 1:]) * self.settings.h

    def parameters(self, x0: np.ndarray, references: np.ndarray | None, remaining: float, tau_prev: np.ndarray,
                   progress: float = 0.0, feed_reward: bool = True,
                   after_end: np.ndarray | None = None, path_done: np.ndarray | None = None) -> np.ndarray:
        """Parameter vector: x0, the references p(s(t_k,j)) (N, d, 2; none when time-scaled), hold
        time, credit, last control, which intervals lie after the task's end (``after_end``, see
        :meth:`after_end`; none by default), and (time-scaled) the intervals in which the path is
        done (``path_done``, (N,) 0/1: there s_j >= s_{j-1} is switched off, s = L and sd = 0 then
        follow from sdd = 0), the progress weight [J/m] and whether the feed is rewarded.  The
        stored-energy credit is on while the task goes on past the horizon (remaining > 0), or
        always with ``end_credit = "stored"``.

        The terminal pose's holding power counts for the path time remaining after the horizon,
        or at most ``terminal_hold_time`` when that is set (the time the robot would need to
        move to a better pose: a shorter horizon cannot see that it may still do so later).
        """
        hold = max(remaining, 0.0)  # remaining < 0: the horizon covers the task's end
        if self.settings.terminal_hold_time > 0.0:
            hold = min(hold, self.settings.terminal_hold_time)
        refs = [] if references is None else np.ravel(references)
        credit = remaining > 0.0
        if self.settings.end_credit == "stored":  # what is stored at the task's end counts as recovered: the
            # credit stays on, and after the end P_w counts (with the credit, creeping lower there earns nothing)
            credit, after_end = True, None
        after = np.zeros(self.N) if after_end is None else np.asarray(after_end, float)
        extra = []
        if self.n_extra:
            done = np.zeros(self.N) if path_done is None else np.asarray(path_done, float)
            extra = [*done, progress, float(feed_reward)]
        return np.concatenate([x0, refs, [hold, float(credit)], tau_prev, after, extra])

    def after_end(self, t0: float, rest_from: float) -> np.ndarray:
        """(N,) 1 for the intervals that start at or after ``rest_from`` (at rest at both ends), else 0;
        all 0 in the ``paper`` formulation, which gets no rest bounds (see :meth:`bounds`)."""
        if self.settings.formulation == "paper":
            return np.zeros(self.N)
        return self.starting_from(t0, rest_from)

    def starting_from(self, t0: float, time: float) -> np.ndarray:
        """(N,) 1 for the intervals of the horizon from t0 that start at or after ``time``, else 0."""
        return (t0 + np.arange(self.N) * self.settings.h >= time - 1e-12).astype(float)

    def bounds(self, t0: float, rest_from: float) -> tuple[np.ndarray, np.ndarray]:
        """lbx, ubx: joint ranges, speeds and efforts; qd = 0 at interval ends later than ``rest_from``.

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
        speeds = np.r_[n: 2 * n, 2 * n + 1: self.nx: 2]  # qd (and sd)
        for i in speeds:
            lo_x[at_rest, i] = 0.0
            hi_x[at_rest, i] = 0.0
        u_lim = np.concatenate([r.max_effort, [np.inf] * self.n_extra])  # sdd: limited by the torques only
        lo_u = np.tile(-u_lim, (self.N, self.n_torques, 1))
        hi_u = np.tile(u_lim, (self.N, self.n_torques, 1))
        return self.pack(lo_x, lo_u), self.pack(hi_x, hi_u)


def build_horizon_nlp(robot: Robot, drives: DriveModel, settings: MPPOSettings,
                      path: ReferencePath | None = None) -> HorizonNLP:
    """Transcribe one horizon of eq. (5.8)-(5.15) by Radau collocation (see the module doc).

    With a ``path`` (method D, sMPPO, eq. 6.1-6.10; ``settings`` a :class:`SMPPOSettings`) the
    path parameter becomes a collocated state: x = [q, qd, s, sd] with the path acceleration sdd
    as one more control (so s and sd are continuous), the servo constraint is p(s) = h(q) with
    p the path's B-spline, sd is bounded by the feed limits, the cost gains -lambda sd^2, and the
    terminal cost the progress term (L - s_N) x the progress weight.
    """
    scaled_time = path is not None
    n, d, big_n, h = robot.n, settings.degree, settings.horizon, settings.h
    n_extra = 1 if scaled_time else 0
    nx, nu = 2 * n + 2 * n_extra, n + n_extra
    colloc = Collocation(d, "radau")
    c_mat, b_w = colloc.C, colloc.B
    n_tau = d if settings.formulation == "collocated" else 1
    x0 = ca.SX.sym("x0", nx)
    refs = ca.SX.sym("refs", 2, 0 if scaled_time else big_n * d)  # p(s(t_k,j)), column k*d + j - 1
    remaining = ca.SX.sym("remaining")  # [s] how long the terminal pose counts as held (see parameters)
    credit = ca.SX.sym("credit")  # 1 while the task goes on past the horizon's end, else 0
    u_prev = ca.SX.sym("u_prev", nu)  # the control applied last, for the smoothing term
    after_end = ca.SX.sym("after_end", big_n)  # 1 for an interval after the task's end (at rest at both ends)
    progress = ca.SX.sym("progress", n_extra)  # [J/m] what each metre of path left is worth (sMPPO)
    feed_on = ca.SX.sym("feed_on", n_extra)  # 1 while the feed is rewarded, 0 once the end time is fixed
    path_done = ca.SX.sym("path_done", n_extra * big_n)  # 1 for an interval in which the path is done
    extra_scale = (PATH_ACCEL_SCALE,) if scaled_time else ()
    u_max = ca.DM(np.concatenate([robot.max_effort, extra_scale]))
    tau_max = ca.DM(robot.max_effort)
    mass_matrix, coriolis, gravity = robot.mass_matrix, robot.coriolis, robot.gravity
    power = drives.power
    p_of_s = path.casadi if scaled_time else None

    def interval(k_refs, after_k, done_k, feed, x_start, xs, scaled, last_u):
        """One interval's constraints, cost, drive energy and last control: its states ``xs`` and
        scaled controls ``scaled`` from ``x_start`` (the previous interval's last state) and
        ``last_u`` (its last control); ``k_refs`` its references (2, d), ``after_k`` / ``done_k``
        its after-the-end and path-done flags, ``feed`` feed_on."""
        us = [u_max * u for u in scaled]
        nodes = [x_start] + xs
        dyn_q, dyn_qd, dyn_s, servo, forward = [], [], [], [], []
        cost, energy = ca.SX(0), ca.SX(0)
        for j in range(1, d + 1):
            q_j, qd_j = nodes[j][:n], nodes[j][n:2 * n]
            x_dot = sum(c_mat[r, j] * nodes[r] for r in range(d + 1)) / h  # eq. (5.9), left side
            u_j = us[j - 1] if n_tau == d else us[0]
            tau_j = u_j[:n]
            dyn_q.append(x_dot[:n] - qd_j)
            dyn_qd.append((mass_matrix(q_j) @ x_dot[n:2 * n] + coriolis(q_j, qd_j) - gravity(q_j) - tau_j) / tau_max)
            if scaled_time:  # s' = sd, sd' = sdd (eq. 6.2 for the timing law)
                s_j, sd_j = nodes[j][2 * n], nodes[j][2 * n + 1]
                dyn_s.append(ca.vertcat(x_dot[2 * n] - sd_j, (x_dot[2 * n + 1] - u_j[n]) / PATH_ACCEL_SCALE))
                # s_j >= s_{j-1}: never back; off (1 m of slack) once the path is done, where s = L
                # follows from sdd = 0 and this would be an active constraint on a fixed value
                forward.append((s_j - nodes[j - 1][2 * n] + done_k) * SERVO_SCALE)
            if settings.formulation == "collocated" or j == d:
                target = p_of_s(s_j) if scaled_time else k_refs[:, j - 1]  # eq. (6.3) / (5.10)
                servo.append((robot.forward_kinematics(q_j) - target) * SERVO_SCALE)
            p_w, _, p_mech = power(tau_j, qd_j)
            energy += h * b_w[j - 1] * p_w
            # After the task's end only the losses count: there the robot holds at rest between
            # interval boundaries, and with P_w it could still earn by creeping lower within each
            # interval (seen: plans lowering the arm 10 J this way, while steps near the end failed)
            cost += h * b_w[j - 1] * (p_w - after_k * p_mech)
            if scaled_time:  # eq. (6.10), with the feed sd (see SMPPOSettings.feed_weight)
                cost -= h * b_w[j - 1] * settings.feed_weight * feed * sd_j**2
        for u in us:  # control changes between consecutive control values, against chatter
            cost += settings.torque_smoothing * ca.sumsqr((u - last_u) / u_max)
            last_u = u
        return dyn_q + dyn_qd + dyn_s + servo + forward, cost, energy, last_u

    def terminal_cost(x_end, hold, credit_on, worth):
        """c(x_N): the rest of the task as seen from the horizon's end state ``x_end``."""
        q_end, qd_end = x_end[:n], x_end[n:2 * n]
        terminal = ca.SX(0)
        if settings.terminal_cost in ("energy", "stored"):
            # Mechanical energy stored at the horizon's end can be fed back later (regeneration), so
            # it is credited -- but only while the task goes on: what is still stored when the task
            # ends is never recovered, so the last horizons see the true integral of P_w.
            terminal -= credit_on * (robot.kinetic_energy(q_end, qd_end) + robot.potential_energy(q_end))
        if settings.terminal_cost == "energy":
            g_end = gravity(q_end)
            holding = ca.sum1(ca.DM(drives.ka) / ca.DM(drives.gear) ** 2 * g_end**2)  # P_loss at rest, tau = -g
            terminal += hold * holding
        if scaled_time:  # what the path left after the horizon is worth: progress is rewarded
            terminal += worth * (path.length - x_end[2 * n])
        return terminal

    w, g, cost, energy = [], [], ca.SX(0), ca.SX(0)
    x_start = x0
    last_u = u_prev
    for k in range(big_n):
        xs = [ca.SX.sym(f"X_{k}_{j}", nx) for j in range(1, d + 1)]
        scaled = [ca.SX.sym(f"U_{k}_{j}", nu) for j in range(n_tau)]  # control / its scale
        w += xs + scaled
        k_refs = None if scaled_time else refs[:, k * d:(k + 1) * d]
        g_k, cost_k, energy_k, last_u = interval(k_refs, after_end[k], path_done[k] if scaled_time else 0,
                                                 feed_on, x_start, xs, scaled, last_u)
        g += g_k
        cost += cost_k
        energy += energy_k
        x_start = xs[-1]
    cost += terminal_cost(x_start, remaining, credit, progress)
    x_all = ca.vertcat(*w)
    p_parts = {"x0": x0, "refs": ca.vec(refs), "remaining": remaining, "credit": credit, "u_prev": u_prev,
               "after_end": after_end, "path_done": path_done, "progress": progress, "feed_on": feed_on}
    p_all = ca.vertcat(*p_parts.values())
    p_at = dict(zip(p_parts, np.cumsum([0] + [v.numel() for v in p_parts.values()])))  # where each part starts
    structure = _interval_structure(interval, terminal_cost, big_n, d, nx, nu, n_tau, n_extra, scaled_time,
                                    x_all.numel(), p_all.numel(), p_at, u_max)
    return HorizonNLP(
        robot=robot, drives=drives, settings=settings, colloc=colloc,
        x=x_all, p=p_all, f=cost * COST_SCALE, g=ca.vertcat(*g),
        energy=ca.Function("horizon_energy", [x_all, p_all], [energy]),
        structure=structure,
        n_torques=n_tau, n_extra=n_extra, extra_scale=extra_scale,
        extra_bounds=((0.0, path.length), (settings.feed_min, settings.feed_max)) if scaled_time else (),
    )


def _interval_structure(interval, terminal_cost, big_n: int, d: int, nx: int, nu: int, n_tau: int, n_extra: int,
                        scaled_time: bool, n_w: int, n_p: int, p_at: dict[str, int], u_max: ca.DM) -> IntervalStructure:
    """The horizon NLP as N copies of one interval's function and a terminal cost (see
    :class:`~poseopt.methods.structure.IntervalStructure`): the same expressions as the loop in
    :func:`build_horizon_nlp` builds for the whole horizon, on one interval's symbols, and where
    each interval finds its inputs in [x; p] (the layout of ``w`` there; ``p_at``: where each part
    of ``p_all`` starts)."""
    per = d * nx + n_tau * nu
    x_start, u_last, w_k = ca.SX.sym("x_start", nx), ca.SX.sym("u_last", nu), ca.SX.sym("w_k", per)
    xs = [w_k[j * nx:(j + 1) * nx] for j in range(d)]
    scaled = [w_k[d * nx + j * nu:d * nx + (j + 1) * nu] for j in range(n_tau)]
    k_refs = None if scaled_time else ca.SX.sym("refs_k", 2, d)
    after_k, done_k, feed = ca.SX.sym("after_k"), ca.SX.sym("done_k", n_extra), ca.SX.sym("feed_on", n_extra)
    # (u_last: the last control scaled, as the previous interval's variables are; p's u_prev is divided by u_max)
    g_k, cost_k, _, _ = interval(k_refs, after_k, done_k if scaled_time else 0, feed, x_start, xs, scaled,
                                 u_max * u_last)
    z = ca.vertcat(x_start, u_last, w_k)  # (ascending in x: the previous interval's last state, then its last control)
    q = ca.vertcat(ca.SX(0, 1) if k_refs is None else ca.vec(k_refs), after_k, done_k, feed)
    x_end, hold, credit_on, worth = ca.SX.sym("x_end", nx), ca.SX.sym("hold"), ca.SX.sym("credit"), ca.SX.sym("worth", n_extra)
    o_uprev, o_after, o_done, o_feed = p_at["u_prev"], p_at["after_end"], p_at["path_done"], p_at["feed_on"]
    k = np.arange(big_n)[:, None]
    z_index = np.hstack([
        np.where(k == 0, n_w + p_at["x0"] + np.arange(nx), (k - 1) * per + (d - 1) * nx + np.arange(nx)),  # x0 for k = 0
        np.where(k == 0, n_w + o_uprev + np.arange(nu), (k - 1) * per + d * nx + (n_tau - 1) * nu + np.arange(nu)),
        k * per + np.arange(per),
    ])
    q_index = np.hstack([
        np.zeros((big_n, 0), int) if scaled_time else p_at["refs"] + 2 * d * k + np.arange(2 * d),
        o_after + k,
        o_done + k if scaled_time else np.zeros((big_n, 0), int),
        np.full((big_n, n_extra), o_feed),
    ])
    return IntervalStructure(
        interval=ca.Function("interval", [z, q], [cost_k * COST_SCALE, ca.vertcat(*g_k)]),
        terminal=ca.Function("terminal", [x_end, ca.vertcat(hold, credit_on, worth)],
                             [terminal_cost(x_end, hold, credit_on, worth) * COST_SCALE]),
        z_index=z_index.astype(np.int64), q_index=q_index.astype(np.int64),
        end_index=((big_n - 1) * per + (d - 1) * nx + np.arange(nx)).astype(np.int64),
        terminal_q_index=np.r_[p_at["remaining"], p_at["credit"], p_at["progress"] + np.arange(n_extra)].astype(np.int64),
        p_scale=np.concatenate([np.ones(o_uprev), 1.0 / np.asarray(u_max).ravel(), np.ones(n_p - o_uprev - nu)]),
        n_x=n_w, n_p=n_p)


# ---------------------------------------------------------------------- the solver
@dataclass
class Solution:
    x: np.ndarray
    lam_x: np.ndarray
    lam_g: np.ndarray
    status: str
    success: bool
    iterations: int
    seconds: float
    stats: dict[str, Any] = field(default_factory=dict)
    barrier_retried: bool = False  # a warm solve with the monotone barrier failed and was redone with the adaptive one
    feasible_intervals: int | None = None  # leading intervals that meet the constraints (None: all; see rti.py)

    @property
    def applicable(self) -> bool:
        """Finite, and an iterate IPOPT ended on (not one it abandoned on a NaN of the NLP's functions)."""
        return bool(np.all(np.isfinite(self.x))) and self.status not in ABANDONED


SUCCESS = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
ABANDONED = ("Invalid_Number_Detected", "NonIpopt_Exception_Thrown", "Unrecoverable_Exception", "Internal_Error")


class IpoptSolver:
    """IPOPT on a :class:`HorizonNLP`: one instance for cold starts, one for warm starts (and one
    with the adaptive barrier update for the warm solves the monotone one fails; see :meth:`solve`)."""

    def __init__(self, nlp: HorizonNLP, options: dict[str, Any] | None = None, own_derivatives: bool = True) -> None:
        """``own_derivatives``: hand IPOPT the NLP's :attr:`HorizonNLP.derivatives` (False: let
        CasADi derive them itself, as before; for benchmarks/solver_configs.py)."""
        self.nlp = nlp
        self.own_derivatives = own_derivatives
        s = nlp.settings
        self.base = {
            "print_level": 0, "sb": "yes", "tol": s.tol, "constr_viol_tol": s.constr_viol_tol, "max_iter": s.max_iter,
            # the time caps in CPU time, not wall time: a step's result then does not depend on what
            # else shares the cores (seen: D under 2.5x overload, one warm solve over 5 s of wall time,
            # its cold retry, and the run ended elsewhere, E 802.8 against 638.9 J)
            "max_cpu_time": s.max_step_time, "mu_strategy": "adaptive",
            "bound_relax_factor": 1e-10,  # IPOPT relaxes bounds by 1e-8 by default: results then leave them
            # The constraint block of IPOPT's KKT system regularised at every iteration, not only when IPOPT
            # finds it singular: near the task's end (rest at the boundaries, servo constraints on a held
            # point) the constraint Jacobian is close to rank-deficient, and warm and cold starts there were
            # seen to stop with "Error_In_Step_Computation" (after "Slack too small") under every barrier
            # update tried; with it they converge (test_iteration_limit_of_one_is_recovered_by_the_cold_retry)
            "perturb_always_cd": "yes" if s.kkt_regularization == "always" else "no",
        }
        self.options = dict(options or {})  # given options win over the warm and cold defaults below
        self._solvers: dict[tuple[bool, str], ca.Function] = {}

    def _solver(self, warm: bool, barrier: str | None = None) -> ca.Function:
        """Warm starts (primal and dual from the shifted solution; IPOPT's barrier update
        ``barrier``, default the settings' ``warm_mu_strategy``) and cold starts (a larger budget:
        from a rough guess IPOPT creeps along a nearly flat, indefinite direction for hundreds of
        iterations before it converges)."""
        barrier = barrier or self.nlp.settings.warm_mu_strategy
        key = (warm, barrier if warm else "")
        if key not in self._solvers:
            opts = dict(self.base)
            if warm:
                opts.update({"warm_start_init_point": "yes", "warm_start_bound_push": 1e-9,
                             "warm_start_mult_bound_push": 1e-9, "mu_init": self.nlp.settings.warm_mu_init,
                             "mu_strategy": barrier})
            else:
                opts.update({"max_iter": self.nlp.settings.cold_max_iter,
                             "max_cpu_time": self.nlp.settings.cold_max_time})
            opts.update(self.options)
            problem = {"x": self.nlp.x, "p": self.nlp.p, "f": self.nlp.f, "g": self.nlp.g}
            # inputs_check off: CasADi counts fixed variables (lbx = ubx: rest, sMPPO's end) as equality
            # constraints and warns "NLP is overconstrained" where IPOPT just removes them; the
            # bounds are built here, consistent by construction
            self._solvers[key] = ca.nlpsol("mppo_horizon", "ipopt", problem,
                                           {"ipopt": opts, "print_time": False, "inputs_check": False,
                                            # the parameters' multipliers are never used: not computed
                                            # (CasADi's default does, ~4 ms a solve on the reference)
                                            "calc_lam_p": False,
                                            **(self.nlp.derivatives if self.own_derivatives else {})})
        return self._solvers[key]

    def solve(self, guess: np.ndarray, p: np.ndarray, lbx: np.ndarray, ubx: np.ndarray,
              lam_x: np.ndarray | None = None, lam_g: np.ndarray | None = None) -> Solution:
        """One solve.  A warm start with the monotone barrier update that fails is redone from the
        same start with IPOPT's adaptive update (which is slower -- ~24 instead of ~11 iterations a
        step on the reference -- but was seen to converge where the monotone one did not, near the
        task's end), before the loop falls back on a cold retry."""
        warm = lam_x is not None and lam_g is not None
        sol = self._solve(self._solver(warm), guess, p, lbx, ubx, lam_x, lam_g)
        if warm and not sol.success and self.nlp.settings.warm_mu_strategy == "monotone" \
                and "mu_strategy" not in self.options:
            again = self._solve(self._solver(True, "adaptive"), guess, p, lbx, ubx, lam_x, lam_g)
            again.iterations += sol.iterations
            again.seconds += sol.seconds
            again.barrier_retried = True
            return again
        return sol

    def _solve(self, solver: ca.Function, guess, p, lbx, ubx, lam_x, lam_g) -> Solution:
        args = {"x0": guess, "p": p, "lbx": lbx, "ubx": ubx, "lbg": self.nlp.lbg, "ubg": self.nlp.ubg}
        if lam_x is not None and lam_g is not None:
            args.update({"lam_x0": lam_x, "lam_g0": lam_g})
        started = time.perf_counter()
        out = solver(**args)
        seconds = time.perf_counter() - started
        stats = solver.stats()
        status = str(stats.get("return_status", "unknown"))
        x = np.asarray(out["x"]).ravel()
        return Solution(
            x=x, lam_x=np.asarray(out["lam_x"]).ravel(), lam_g=np.asarray(out["lam_g"]).ravel(),
            status=status, success=status in SUCCESS and bool(np.all(np.isfinite(x))),
            iterations=int(stats.get("iter_count", -1)), seconds=seconds,
            stats={k: float(v) for k, v in stats.items() if k.startswith("t_wall_nlp_")},  # [s] per NLP function
        )


# ---------------------------------------------------------------------- the method
def mppo(robot: Robot, drives: DriveModel, path, timing, q0: np.ndarray, settings: MPPOSettings,
         method: str = "mppo"):
    """Method C: receding-horizon MPPO along the reference timing law; a CollocationTrajectory."""
    started = time.perf_counter()
    nlp = build_horizon_nlp(robot, drives, settings)
    run = receding(nlp, FixedTiming(nlp, path, timing), np.concatenate([q0, np.zeros(robot.n)]), method)
    return assemble(nlp, run, timing.s, lambda t: timing.evaluate(t)[1], method, time.perf_counter() - started)


def horizon_solver(nlp: HorizonNLP):
    """The settings' solver for the loop's steps: IPOPT, or real-time iterations (IPOPT for cold starts)."""
    if nlp.settings.solver == "rti":
        from poseopt.methods.rti import RealTimeIteration  # (imports this module)
        return RealTimeIteration(nlp)
    return IpoptSolver(nlp)


def receding(nlp: HorizonNLP, task: HorizonTask, x0: np.ndarray, method: str) -> RecedingResult:
    """The settings' solver in the receding-horizon loop; an error if not even the first step could be applied."""
    solver = horizon_solver(nlp)
    run = run_receding(nlp, solver, task, x0, label=method)
    run.rti_fallbacks = getattr(solver, "fallbacks", 0)
    run.rti_end_phase = getattr(solver, "end_phase", 0)
    run.rti_firmed = getattr(solver, "firmed", 0)
    if not run.states:  # stopped before the first step was applied: nothing to keep
        if run.failed:
            raise SolverError(f"{method}: {run.failed}; nothing was saved")
        raise KeyboardInterrupt
    return run


def assemble(nlp: HorizonNLP, run, s_of_t, sd_of_t, method: str, solve_time: float):
    """Rows at t_0 and every collocation point of the applied intervals, with their polynomials.

    ``s_of_t``/``sd_of_t`` give the fixed timing law (C); None takes s and sd from the states (D).
    """
    n, d, h, col = nlp.n, nlp.d, nlp.settings.h, nlp.colloc
    states = np.array(run.states)  # (K, d+1, nx)
    torques = np.array(run.torques)[:, :, :n]  # (K, n_torques, n)
    k_count = len(states)
    times = [0.0]
    qdd0 = (col.state_derivative_weights(0.0)[0] @ states[0][:, n:2 * n]) / h
    tau0 = (col.control_weights(0.0)[0] @ torques[0]) if nlp.n_torques == d else torques[0, 0]
    rows, qdd, tau, weights = [states[0, 0]], [qdd0], [tau0], [0.0]
    for k in range(k_count):
        for j in range(1, d + 1):
            times.append((k + col.tau[j]) * h)
            rows.append(states[k, j])
            qdd.append(col.C[:, j] @ states[k][:, n:2 * n] / h)
            tau.append(torques[k, j - 1] if nlp.n_torques == d else torques[k, 0])
            weights.append(h * col.B[j - 1])
    x_rows = np.array(rows)
    q, qd = x_rows[:, :n], x_rows[:, n:2 * n]
    t = np.array(times)
    q_arr, qd_arr = q, qd
    energy_fd = _paper_energy(nlp, t[::d], q_arr[::d])
    end_speed = float(np.linalg.norm(np.asarray(nlp.robot.jacobian(q_arr[-1])) @ qd_arr[-1]))
    step_ms = 1e3 * np.array(run.step_seconds)
    info = {
        "status": run_status(run.interrupted, bool(run.fallback_steps or run.unconverged_steps)
                             or run.path_end_time is None, run.failed),
        "path_end_s": run.path_end_time,  # when the path was done (None: not within the run)
        **({"failure": run.failed} if run.failed else {}),
        **({"stopped": run.stopped} if run.stopped else {}),
        "solve_time_s": solve_time,
        "steps": k_count,
        "step_ms": _stats(step_ms),  # wall time of the solved steps
        **({"step_cpu_ms": _stats(1e3 * np.array(run.step_cpu_seconds))} if run.step_cpu_seconds else {}),
        "solver": nlp.settings.solver,  # "ipopt", or "rti": Newton steps on warm steps (IPOPT's where they fall back)
        "derivatives": nlp.evaluation,  # "compiled" (C code), "interpreted", or "interpreted (why not compiled)"
        # (per step: IPOPT's iterations, or with "rti" the Newton steps, plus IPOPT's where it fell back)
        "ipopt_iterations": {"median": float(np.median(run.iterations)), "max": int(max(run.iterations))},
        **({"rti_fallbacks": run.rti_fallbacks, "rti_end_phase_steps": run.rti_end_phase,
            "rti_firmed_plans": run.rti_firmed, "rti_end_checks": run.end_checked,
            "rti_max_iter": nlp.settings.rti_max_iter, "rti_dual_tol": nlp.settings.rti_dual_tol}
           if nlp.settings.solver == "rti" else {}),
        "end_phase_start": run.end_phase_start,  # {} if the run never got there
        "end_phase": nlp.settings.end_phase,  # "follow": its first converged plan applied as it is
        "end_phase_followed_steps": run.end_phase_followed,
        "end_phase_solve_s": run.end_phase_seconds,  # {"first_step", "all"} (timing: differs from run to run)
        "solver_status": dict(run.status),
        "retried_steps": run.retried,
        "barrier_retried_steps": run.barrier_retried,  # warm solves redone with IPOPT's adaptive barrier update
        "fallback_cold_starts": run.fallback_cold_starts,  # steps after a fallback, started cold only
        "infeasible_waited_steps": run.infeasible_waited,  # fallback steps unsolved after an infeasible one
        "rest_relaxed": run.rest_relaxed,  # times rest after the path was required later to stay feasible
        "fallback_steps": run.fallback_steps,
        "unconverged_steps": run.unconverged_steps,
        "at_rest": run.at_rest,
        "settle_time_s": run.settle_time,
        "tcp_speed_end_m_s": end_speed,
        "energy_paper_fd_J": energy_fd,
        "formulation": nlp.settings.formulation,
        "terminal_cost": nlp.settings.terminal_cost,
        "end_credit": nlp.settings.end_credit,
        "torque_smoothing": nlp.settings.torque_smoothing,
        "ipopt": {"tol": nlp.settings.tol, "constr_viol_tol": nlp.settings.constr_viol_tol,
                  "warm_mu_strategy": nlp.settings.warm_mu_strategy, "warm_mu_init": nlp.settings.warm_mu_init,
                  "kkt_regularization": nlp.settings.kkt_regularization},
        "h_s": h, "horizon": nlp.N, "degree": d,
    }
    if s_of_t is not None:
        s_rows, sd_rows = s_of_t(t), sd_of_t(t)
    else:  # sd as the rate of the s polynomials (= the sd state to the collocation equations' tolerance),
        s_rows = x_rows[:, 2 * n]  # which is also what a result read back from trajectory.csv gets
        sd_rows = col.rates(states[:, :, 2 * n], h, start=float(x_rows[0, 2 * n + 1]))
    return CollocationTrajectory(
        method=method, joint_names=nlp.robot.names, t=t, s=s_rows, sd=sd_rows, q=q_arr, qd=qd_arr,
        qdd=np.array(qdd), tau=np.array(tau), weights=np.array(weights), info=info,
        states=states, h=h, colloc=col, path_parameter=s_of_t,
    )


def _stats(ms: np.ndarray) -> dict[str, float]:
    """Median, p95 and max of step times [ms]."""
    return {"median": float(np.median(ms)), "p95": float(np.percentile(ms, 95)), "max": float(ms.max())}


def _paper_energy(nlp: HorizonNLP, t: np.ndarray, q: np.ndarray) -> float:
    """The paper's way of evaluating E: finite differences of q(t_k), inverse dynamics, trapezoid.

    Reported beside the quadrature of the applied torques only to show the difference: it is the
    energy of a different motion (the one the samples q(t_k) describe, not the one applied).
    """
    if len(t) < 4:
        return float("nan")
    qd, qdd = differentiate(q, t)
    tau = nlp.robot.inverse_dynamics(q, qd, qdd)
    return float(np.trapezoid(nlp.drives.evaluate(tau, qd)["P_w"], t))


def mppo_offline(robot: Robot, drives: DriveModel, path, timing, q0: np.ndarray, settings: MPPOSettings,
                 method: str = "mppo"):
    """Offline MPPO (``--horizon full``): the whole task as one NLP -- the optimum for this timing law.

    It is started from the receding-horizon solution (a cold start of the whole path was seen to
    stall in IPOPT's restoration phase), covers the same intervals (the path and the settling
    after it), has no terminal cost (nothing is left after it) and the same bounds and rest
    requirement.  Its summary reports both energies and E_mpc / E_full.
    """
    started = time.perf_counter()
    mpc = mppo(robot, drives, path, timing, q0, settings, method=method)
    if mpc.info["status"] == "interrupted":
        return mpc
    steps = len(mpc.states)
    # nothing after the task: no terminal cost, unless what is stored at its end counts (end_credit)
    end = "stored" if settings.end_credit == "stored" else "none"
    full = build_horizon_nlp(robot, drives, dataclasses.replace(settings, horizon=steps, terminal_cost=end))
    d, n = full.d, robot.n
    tau_rows = mpc.tau[1:].reshape(steps, d, n)
    guess = full.pack(mpc.states[:, 1:, :], tau_rows if full.n_torques == d else tau_rows[:, :1, :])
    x0 = mpc.states[0, 0]
    references = path.position(timing.s(full.collocation_times(0.0).ravel())).reshape(steps, d, 2)
    p = full.parameters(x0, references, -1.0, -np.asarray(robot.gravity(q0)).ravel())
    lbx, ubx = full.bounds(0.0, timing.duration + settings.rest_after)
    solver = IpoptSolver(full, {"max_iter": settings.cold_max_iter, "max_cpu_time": settings.cold_max_time})
    with trap() as ctrl_c, ctrl_c.abortable():
        if not ctrl_c.requested:  # (Ctrl-C since the receding loop ended: no offline solve)
            sol = solver.solve(guess, p, lbx, ubx)
    if ctrl_c.requested:  # keep the finished receding-horizon result, and say the offline solve was stopped
        mpc.info.update({"status": "interrupted", "horizon": "full (interrupted: receding-horizon result)"})
        return mpc
    xs, us = full.unpack(sol.x)
    run = RecedingResult()
    starts = np.vstack([x0[None, :], xs[:-1, -1]])
    run.states = [np.vstack([starts[k][None, :], xs[k]]) for k in range(steps)]
    run.torques = [us[k] for k in range(steps)]
    run.status[sol.status] += 1
    run.step_seconds, run.iterations = [sol.seconds], [sol.iterations]
    run.at_rest = bool(np.all(np.abs(xs[-1, -1, n:]) < 1e-6))
    run.settle_time = mpc.info["settle_time_s"]
    run.path_end_time = mpc.info["path_end_s"]  # the same timing law: done when the MPC run was
    if not sol.success:
        run.unconverged_steps = [0]
        run.fallback_steps = [0]
    trajectory = assemble(full, run, timing.s, lambda t: timing.evaluate(t)[1], method, time.perf_counter() - started)
    e_mpc = float(mpc.weights @ drives.evaluate(mpc.tau, mpc.qd)["P_w"])
    e_full = float(trajectory.weights @ drives.evaluate(trajectory.tau, trajectory.qd)["P_w"])
    trajectory.info.update({
        # the ratio only where it means something: E can be negative (a run that ends low)
        "horizon": "full", "energy_mpc_J": e_mpc, "energy_full_J": e_full,
        "E_mpc_over_E_full": e_mpc / e_full if e_full > 0.0 else None, "E_mpc_minus_E_full_J": e_mpc - e_full,
        "mpc_solver_status": mpc.info["solver_status"], "mpc_step_ms": mpc.info["step_ms"],
        "mpc_solve_time_s": mpc.info["solve_time_s"], "offline_solve_time_s": sol.seconds,
        "offline_iterations": sol.iterations,
    })
    return trajectory
