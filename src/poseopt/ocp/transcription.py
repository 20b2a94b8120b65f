"""The transcription: one horizon of eq. (5.8)-(5.15) (and, with a path, 6.1-6.10) by Radau
collocation into a :class:`~poseopt.ocp.horizon_nlp.HorizonNLP`.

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

import casadi as ca
import numpy as np

from poseopt.config.settings import MPPOSettings
from poseopt.model.drives import DriveModel
from poseopt.model.robot import Robot
from poseopt.ocp.collocation import Collocation
from poseopt.ocp.horizon_nlp import COST_SCALE, PATH_ACCEL_SCALE, SERVO_SCALE, HorizonNLP
from poseopt.ocp.structure import IntervalStructure
from poseopt.path.spline import ReferencePath


def loss_floor_weights(drives: DriveModel, max_effort: np.ndarray, floor: float) -> np.ndarray:
    """Per joint, w_i of the term w_i tau_i^2 that the cost adds to P_w (``MPPOSettings.loss_floor``).

    With K_a = 1e-5 on every joint (the reference drives), the KR210's 3.3 N m spindle axis a6
    loses 1e-4 W at its max effort against a2's 1.4 kW: its motion costs nothing the cost can
    see, so the plans swung it through its whole range at full speed and rounding decided where
    (C: 28 rad of travel over the path).  A drive whose copper loss at its max effort,
    K_a tau_max^2 / K_g^2, is below ``floor`` [W] is costed as losing ``floor`` there:
    w_i = (floor - that loss) / tau_max^2; 0 for the drives that lose more (every one of the
    planar reference's).  The energy E is the drives' own, without it.
    """
    full_loss = drives.loss_coefficients * max_effort**2
    return np.maximum(floor - full_loss, 0.0) / max_effort**2


def build_horizon_nlp(
    robot: Robot, drives: DriveModel, settings: MPPOSettings, path: ReferencePath | None = None
) -> HorizonNLP:
    """Transcribe one horizon of eq. (5.8)-(5.15) by Radau collocation (see the module doc).

    With a ``path`` (method D, sMPPO, eq. 6.1-6.10; ``settings`` a :class:`SMPPOSettings`) the
    path parameter becomes a collocated state: x = [q, qd, s, sd] with the path acceleration sdd
    as one more control (so s and sd are continuous), the servo constraint is p(s) = h(q) with
    p the path's B-spline, sd is bounded by the feed limits, the cost gains -lambda sd^2, and the
    terminal cost the progress term (L - s_N) x the progress weight.

    Args:
        robot: the robot model (its task coordinates fix the servo constraint's size).
        drives: its drives (P_w, eq. 4.12 / 5.18).
        settings: the horizon's length, degree, formulation, objective and cost terms.
        path: the path, for a time-scaled horizon (D); None for C, whose references are parameters.

    Returns:
        The NLP with its variables, parameters, cost, constraints, layout and derivatives; no
        solver is built (``solvers/``).
    """
    scaled_time = path is not None
    n, d, big_n, h = robot.n, settings.degree, settings.horizon, settings.h
    n_extra = 1 if scaled_time else 0
    nx, nu = 2 * n + 2 * n_extra, n + n_extra
    colloc = Collocation(d, "radau")
    c_mat, b_w = colloc.C, colloc.B
    n_tau = d if settings.formulation == "collocated" else 1
    x0 = ca.SX.sym("x0", nx)
    refs = ca.SX.sym("refs", robot.reference_dim, 0 if scaled_time else big_n * d)  # r(s(t_k,j)), column k*d + j - 1
    remaining = ca.SX.sym("remaining")  # [s] how long the terminal pose counts as held (see parameters)
    credit = ca.SX.sym("credit")  # 1 while the task goes on past the horizon's end, else 0
    u_prev = ca.SX.sym("u_prev", nu)  # the control applied last, for the smoothing term
    after_end = ca.SX.sym("after_end", big_n)  # 1 for an interval after the task's end (at rest at both ends)
    progress = ca.SX.sym("progress", n_extra)  # [J/m] what each metre of path left is worth (sMPPO)
    feed_on = ca.SX.sym("feed_on", n_extra)  # 1 while the feed is rewarded, 0 once the end time is fixed
    path_done = ca.SX.sym("path_done", n_extra * big_n)  # 1 for an interval in which the path is done
    n_cyc = 1 if settings.cyclic else 0
    back = ca.SX.sym("back", n_cyc)  # [1/s^3] cyclic: 12 / T^3, T the task's time left after the horizon
    home = ca.SX.sym("home", n * n_cyc)  # cyclic: the start pose the task ends in
    extra_scale = (PATH_ACCEL_SCALE,) if scaled_time else ()
    u_max = ca.DM(np.concatenate([robot.max_effort, extra_scale]))
    tau_max = ca.DM(robot.max_effort)
    floor = loss_floor_weights(drives, robot.max_effort, settings.loss_floor)
    floor_w = ca.DM(floor) if floor.any() else None  # (none: no drive below the floor)
    mass_matrix, coriolis, gravity = robot.mass_matrix, robot.coriolis, robot.gravity
    power = drives.power
    r_of_s = path.casadi if scaled_time else None  # the servo reference r(s)
    servo_c = robot.servo_function

    def interval(k_refs, after_k, done_k, feed, x_start, xs, scaled, last_u):
        """One interval's constraints, cost, drive energy and last control: its states ``xs`` and
        scaled controls ``scaled`` from ``x_start`` (the previous interval's last state) and
        ``last_u`` (its last control); ``k_refs`` its references (reference_dim, d), ``after_k`` / ``done_k``
        its after-the-end and path-done flags, ``feed`` feed_on."""
        us = [u_max * u for u in scaled]
        nodes = [x_start] + xs
        dyn_q, dyn_qd, dyn_s, servo, forward = [], [], [], [], []
        cost, energy = ca.SX(0), ca.SX(0)
        for j in range(1, d + 1):
            q_j, qd_j = nodes[j][:n], nodes[j][n : 2 * n]
            x_dot = sum(c_mat[r, j] * nodes[r] for r in range(d + 1)) / h  # eq. (5.9), left side
            u_j = us[j - 1] if n_tau == d else us[0]
            tau_j = u_j[:n]
            dyn_q.append(x_dot[:n] - qd_j)
            dyn_qd.append((mass_matrix(q_j) @ x_dot[n : 2 * n] + coriolis(q_j, qd_j) - gravity(q_j) - tau_j) / tau_max)
            if scaled_time:  # s' = sd, sd' = sdd (eq. 6.2 for the timing law)
                s_j, sd_j = nodes[j][2 * n], nodes[j][2 * n + 1]
                dyn_s.append(ca.vertcat(x_dot[2 * n] - sd_j, (x_dot[2 * n + 1] - u_j[n]) / PATH_ACCEL_SCALE))
                # s_j >= s_{j-1}: never back; off (1 m of slack) once the path is done, where s = L
                # follows from sdd = 0 and this would be an active constraint on a fixed value
                forward.append((s_j - nodes[j - 1][2 * n] + done_k) * SERVO_SCALE)
            if settings.formulation == "collocated" or j == d:
                target = r_of_s(s_j) if scaled_time else k_refs[:, j - 1]  # eq. (6.3) / (5.10)
                servo.append(servo_c(q_j, target) * SERVO_SCALE)
            p_w, _, p_mech = power(tau_j, qd_j)
            energy += h * b_w[j - 1] * p_w
            # After the task's end only the losses count: there the robot holds at rest between
            # interval boundaries, and with P_w it could still earn by creeping lower within each
            # interval (seen: plans lowering the arm 10 J this way, while steps near the end failed)
            cost += h * b_w[j - 1] * (p_w - after_k * p_mech)
            if floor_w is not None:  # (see loss_floor_weights; the cost only, not the energy)
                cost += h * b_w[j - 1] * ca.dot(floor_w, tau_j**2)
            if scaled_time:  # eq. (6.10), with the feed sd (see SMPPOSettings.feed_weight)
                cost -= h * b_w[j - 1] * settings.feed_weight * feed * sd_j**2
        for u in us:  # control changes between consecutive control values, against chatter
            cost += settings.torque_smoothing * ca.sumsqr((u - last_u) / u_max)
            last_u = u
        return dyn_q + dyn_qd + dyn_s + servo + forward, cost, energy, last_u

    def terminal_cost(x_end, hold, credit_on, worth, back_w, home_q):
        """c(x_N): the rest of the task as seen from the horizon's end state ``x_end``."""
        q_end, qd_end = x_end[:n], x_end[n : 2 * n]
        terminal = ca.SX(0)
        if settings.terminal_cost in ("energy", "stored"):
            # Mechanical energy stored at the horizon's end can be fed back later (regeneration), so
            # it is credited -- but only while the task goes on: what is still stored when the task
            # ends is never recovered, so the last horizons see the true integral of P_w.
            terminal -= credit_on * (robot.kinetic_energy(q_end, qd_end) + robot.potential_energy(q_end))
        if settings.terminal_cost == "energy":
            g_end = gravity(q_end)
            holding = ca.sum1(ca.DM(drives.loss_coefficients) * g_end**2)  # P_loss at rest, tau = -g
            terminal += hold * holding
        if scaled_time:  # what the path left after the horizon is worth: progress is rewarded
            terminal += worth * (path.length - x_end[2 * n])
        if settings.cyclic:  # the way back to the start pose in the time T left: each joint's least copper
            # loss of a rest-to-rest move by dq in T against its own inertia, Ka (M dq)^2 12 / T^3
            # (min of the integral of a^2 is 12 dq^2 / T^3), so that the plans turn back in time
            push = mass_matrix(q_end) @ (q_end - home_q)
            terminal += back_w * ca.sum1(ca.DM(drives.loss_coefficients) * push**2)
        return terminal

    w, g, cost, energy = [], [], ca.SX(0), ca.SX(0)
    x_start = x0
    last_u = u_prev
    for k in range(big_n):
        xs = [ca.SX.sym(f"X_{k}_{j}", nx) for j in range(1, d + 1)]
        scaled = [ca.SX.sym(f"U_{k}_{j}", nu) for j in range(n_tau)]  # control / its scale
        w += xs + scaled
        k_refs = None if scaled_time else refs[:, k * d : (k + 1) * d]
        g_k, cost_k, energy_k, last_u = interval(
            k_refs, after_end[k], path_done[k] if scaled_time else 0, feed_on, x_start, xs, scaled, last_u
        )
        g += g_k
        cost += cost_k
        energy += energy_k
        x_start = xs[-1]
    cost += terminal_cost(x_start, remaining, credit, progress, back, home)
    x_all = ca.vertcat(*w)
    p_parts = {
        "x0": x0,
        "refs": ca.vec(refs),
        "remaining": remaining,
        "credit": credit,
        "u_prev": u_prev,
        "after_end": after_end,
        "path_done": path_done,
        "progress": progress,
        "feed_on": feed_on,
        "back": back,
        "home": home,
    }
    p_all = ca.vertcat(*p_parts.values())
    p_at = dict(zip(p_parts, np.cumsum([0] + [v.numel() for v in p_parts.values()])))  # where each part starts
    structure = _interval_structure(
        interval,
        terminal_cost,
        big_n,
        d,
        nx,
        nu,
        n_tau,
        n_extra,
        scaled_time,
        x_all.numel(),
        p_all.numel(),
        p_at,
        u_max,
        robot.reference_dim,
    )
    return HorizonNLP(
        robot=robot,
        drives=drives,
        settings=settings,
        colloc=colloc,
        x=x_all,
        p=p_all,
        f=cost * COST_SCALE,
        g=ca.vertcat(*g),
        energy=ca.Function("horizon_energy", [x_all, p_all], [energy]),
        structure=structure,
        n_torques=n_tau,
        n_extra=n_extra,
        extra_scale=extra_scale,
        extra_bounds=((0.0, path.length), (settings.feed_min, settings.feed_max)) if scaled_time else (),
    )


def _interval_structure(
    interval,
    terminal_cost,
    big_n: int,
    d: int,
    nx: int,
    nu: int,
    n_tau: int,
    n_extra: int,
    scaled_time: bool,
    n_w: int,
    n_p: int,
    p_at: dict[str, int],
    u_max: ca.DM,
    reference_dim: int,
) -> IntervalStructure:
    """The horizon NLP as N copies of one interval's function and a terminal cost (see
    :class:`~poseopt.methods.structure.IntervalStructure`): the same expressions as the loop in
    :func:`build_horizon_nlp` builds for the whole horizon, on one interval's symbols, and where
    each interval finds its inputs in [x; p] (the layout of ``w`` there; ``p_at``: where each part
    of ``p_all`` starts)."""
    per = d * nx + n_tau * nu
    x_start, u_last, w_k = ca.SX.sym("x_start", nx), ca.SX.sym("u_last", nu), ca.SX.sym("w_k", per)
    xs = [w_k[j * nx : (j + 1) * nx] for j in range(d)]
    scaled = [w_k[d * nx + j * nu : d * nx + (j + 1) * nu] for j in range(n_tau)]
    k_refs = None if scaled_time else ca.SX.sym("refs_k", reference_dim, d)
    after_k, done_k, feed = ca.SX.sym("after_k"), ca.SX.sym("done_k", n_extra), ca.SX.sym("feed_on", n_extra)
    # (u_last: the last control scaled, as the previous interval's variables are; p's u_prev is divided by u_max)
    g_k, cost_k, _, _ = interval(
        k_refs, after_k, done_k if scaled_time else 0, feed, x_start, xs, scaled, u_max * u_last
    )
    z = ca.vertcat(x_start, u_last, w_k)  # (ascending in x: the previous interval's last state, then its last control)
    q = ca.vertcat(ca.SX(0, 1) if k_refs is None else ca.vec(k_refs), after_k, done_k, feed)
    n_cyc = p_at["home"] - p_at["back"]
    x_end, hold, credit_on, worth, back_w, home_q = (
        ca.SX.sym("x_end", nx),
        ca.SX.sym("hold"),
        ca.SX.sym("credit"),
        ca.SX.sym("worth", n_extra),
        ca.SX.sym("back", n_cyc),
        ca.SX.sym("home", n_p - p_at["home"]),
    )
    o_uprev, o_after, o_done, o_feed = p_at["u_prev"], p_at["after_end"], p_at["path_done"], p_at["feed_on"]
    k = np.arange(big_n)[:, None]
    z_index = np.hstack(
        [
            np.where(
                k == 0, n_w + p_at["x0"] + np.arange(nx), (k - 1) * per + (d - 1) * nx + np.arange(nx)
            ),  # x0 for k = 0
            np.where(k == 0, n_w + o_uprev + np.arange(nu), (k - 1) * per + d * nx + (n_tau - 1) * nu + np.arange(nu)),
            k * per + np.arange(per),
        ]
    )
    q_index = np.hstack(
        [
            np.zeros((big_n, 0), int)
            if scaled_time
            else p_at["refs"] + reference_dim * d * k + np.arange(reference_dim * d),
            o_after + k,
            o_done + k if scaled_time else np.zeros((big_n, 0), int),
            np.full((big_n, n_extra), o_feed),
        ]
    )
    return IntervalStructure(
        interval=ca.Function("interval", [z, q], [cost_k * COST_SCALE, ca.vertcat(*g_k)]),
        terminal=ca.Function(
            "terminal",
            [x_end, ca.vertcat(hold, credit_on, worth, back_w, home_q)],
            [terminal_cost(x_end, hold, credit_on, worth, back_w, home_q) * COST_SCALE],
        ),
        z_index=z_index.astype(np.int64),
        q_index=q_index.astype(np.int64),
        end_index=((big_n - 1) * per + (d - 1) * nx + np.arange(nx)).astype(np.int64),
        terminal_q_index=np.r_[
            p_at["remaining"], p_at["credit"], p_at["progress"] + np.arange(n_extra), p_at["back"] : n_p
        ].astype(np.int64),
        p_scale=np.concatenate([np.ones(o_uprev), 1.0 / np.asarray(u_max).ravel(), np.ones(n_p - o_uprev - nu)]),
        n_x=n_w,
        n_p=n_p,
    )


__all__ = ["build_horizon_nlp"]
