"""Checks made before any method runs: the start pose and the reachability of the path.

Both solve small bounded inverse-kinematics problems: find q within the joint ranges with
h(q) = p.  A projected Gauss-Newton iteration, warm-started from the previous path point, does
almost all of them; where it stalls, Gauss-Newton steps that hold the joints they would push past
a bound there, then SciPy's bounded least squares from several seeds, are tried before a point is
declared out of reach.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares

from poseopt.config.scenario import Scenario
from poseopt.errors import FeasibilityError
from poseopt.model.robot import Robot
from poseopt.path.timing import RampedFeed

TOL = 1e-9  # [m] residual below which a point counts as reached


def solve_pose(
    robot: Robot, target: np.ndarray, seed: np.ndarray, free: np.ndarray, tol: float = TOL
) -> tuple[np.ndarray, float]:
    """q within the joint ranges on the servo reference ``target`` (c(q, r) = 0: h(q) = p for a
    TCP task), moving only joints with ``free`` True.

    Returns the best pose found and its residual |c(q, r)| ([m] for a TCP task).
    """
    lower, upper = robot.lower, robot.upper
    task = robot.servo_jacobian
    start = q = np.clip(np.asarray(seed, float), lower, upper)
    for _ in range(30):  # projected Gauss-Newton
        c, jac = (np.asarray(x) for x in task(q, target))
        e = -c.ravel()
        if np.linalg.norm(e) < tol:
            return q, float(np.linalg.norm(e))
        q = q.copy()
        q[free] = np.clip(q[free] + np.linalg.lstsq(jac[:, free], e, rcond=None)[0], lower[free], upper[free])
    best_q, best_r = q, float(np.linalg.norm(np.asarray(task(q, target)[0])))
    if best_r < tol:
        return best_q, best_r
    # (the clipped least-norm step stalls where it runs a joint into its bound: the stage of
    # kr210-stage, whose metres are that step's cheapest motion, at its travel; SciPy's least
    # squares from the seeds below then took ~0.4 s a point, 334 s of CPU for its path)
    q_b, r_b = _gauss_newton_at_bounds(task, target, start, free, lower, upper, tol)
    if r_b < best_r:
        best_q, best_r = q_b, r_b
    if best_r < tol:
        return best_q, best_r
    rng = np.random.default_rng(0)
    seeds = [q[free], 0.5 * (lower + upper)[free]] + [rng.uniform(lower[free], upper[free]) for _ in range(8)]

    def residual(x: np.ndarray) -> np.ndarray:
        qq = q.copy()
        qq[free] = x
        return np.asarray(task(qq, target)[0]).ravel()

    def jacobian(x: np.ndarray) -> np.ndarray:
        qq = q.copy()
        qq[free] = x
        return np.asarray(task(qq, target)[1])[:, free]

    for x0 in seeds:
        x0 = np.clip(x0, lower[free] + 1e-12, upper[free] - 1e-12)
        fit = least_squares(
            residual, x0, jac=jacobian, bounds=(lower[free], upper[free]), xtol=1e-15, ftol=1e-15, gtol=1e-15
        )
        r = float(np.linalg.norm(fit.fun))
        if r < best_r:
            best_q, best_r = q.copy(), r
            best_q[free] = fit.x
        if best_r < tol:
            break
    return best_q, best_r


def _gauss_newton_at_bounds(task, target, q, free, lower, upper, tol, iterations: int = 30):
    """Gauss-Newton whose step keeps the joints it would push past a bound at that bound and
    solves again for the others (so the rest of the step still reduces the linearised residual);
    the pose and its residual."""
    r = np.inf
    for _ in range(iterations):
        c, jac = (np.asarray(x) for x in task(q, target))
        e = -c.ravel()
        r = float(np.linalg.norm(e))
        if r < tol:
            break
        step, movable = np.zeros(len(q)), free.copy()
        while movable.any():
            d = np.zeros(len(q))
            d[movable] = np.linalg.lstsq(jac[:, movable], e - jac @ step, rcond=None)[0]
            trial = q + step + d
            out = movable & ((trial < lower) | (trial > upper))
            if not out.any():
                step += d
                break
            step[out] = np.clip(trial, lower, upper)[out] - q[out]
            movable &= ~out
        q = np.clip(q + step, lower, upper)
    else:
        r = float(np.linalg.norm(np.asarray(task(q, target)[0])))
    return q, r


def _point(p: np.ndarray) -> str:
    return "(" + ", ".join(f"{v:.4f}" for v in p) + ")"


def _at_limits(robot: Robot, q: np.ndarray) -> str:
    parts = []
    for j, v in zip(robot.joints, q):
        if abs(v - j.lower) < 1e-6 * max(1.0, abs(j.lower)):
            parts.append(f"{j.name} at its lower limit {j.lower:g}")
        elif abs(v - j.upper) < 1e-6 * max(1.0, abs(j.upper)):
            parts.append(f"{j.name} at its upper limit {j.upper:g}")
    return ", ".join(parts) if parts else "no joint at a limit (outside the arm's reach)"


def start_pose(scenario: Scenario, robot: Robot) -> np.ndarray:
    """The common start pose: the ``[start] q`` joints as given, the others by IK to p(0)."""
    fixed = {name: v for name, v in scenario.start.items() if name in robot.names}
    free = np.array([name not in fixed for name in robot.names])
    seed = scenario.seed_pose(robot)
    for name, v in fixed.items():
        seed[robot.names.index(name)] = v
    p0 = scenario.path.position(0.0)
    q, r = solve_pose(robot, scenario.path.reference(0.0), seed, free)
    if r > TOL:
        given = ", ".join(f"{k} = {v:g}" for k, v in fixed.items()) or "no joint fixed"
        raise FeasibilityError(
            f"{scenario.source}: start.q: the path start p(0) = {_point(p0)} m is out of reach "
            f"with {given}: closest TCP {1e3 * r:.2f} mm away ({_at_limits(robot, q)})"
        )
    return q


def check_reachable(scenario: Scenario, robot: Robot, spacing: float = 0.01) -> None:
    """Every path point (every waypoint and every ``spacing`` of arc length) within reach."""
    path = scenario.path
    s = np.unique(
        np.concatenate([path.waypoint_s, np.linspace(0.0, path.length, int(np.ceil(path.length / spacing)) + 1)])
    )
    points, references = path.position(s), path.reference(s)
    q = start_pose(scenario, robot)
    free = np.ones(robot.n, bool)
    for i, (si, p, r_i) in enumerate(zip(s, points, references)):
        q, r = solve_pose(robot, r_i, q, free)
        if r > TOL:
            raise FeasibilityError(
                f"{scenario.source}: path: point {i} at s = {si:.3f} m, {_point(p)} m, is out of reach "
                f"of the {robot.n}-joint robot within its joint ranges: closest TCP {1e3 * r:.2f} mm away "
                f"({_at_limits(robot, q)})"
            )


def max_tcp_speed(scenario: Scenario, robot: Robot) -> float:
    """An upper bound of the TCP speed in any pose within the joint speed limits [m/s].

    |dh/dt| <= sum_i |J_i| |qd_i|: a prismatic joint moves the TCP at its own speed, a revolute
    joint at its speed times its lever arm, which is at most the sum of the link lengths (and the
    largest travel of the prismatic joints) between it and the TCP.  Joints the robot holds fixed
    (the locked hexapod of the 3-joint robot) add only their fixed offsets.
    """
    if scenario.chain is None:
        return _max_tcp_speed_3d(robot)
    joints = scenario.chain.joints
    moving = set(robot.names)
    total = 0.0
    for i, joint in enumerate(joints):
        if joint.name not in moving:
            continue
        if joint.kind == "prismatic":
            total += joint.max_speed
            continue
        lever = float(np.hypot(*scenario.chain.tcp))
        for k in joints[i + 1 :]:
            lever += float(np.hypot(*k.origin))
            if k.kind == "prismatic" and k.name in moving:
                lever += max(abs(k.lower), abs(k.upper))
        total += joint.max_speed * lever
    return total


def _max_tcp_speed_3d(robot: Robot) -> float:
    """:func:`max_tcp_speed` for a robot from URDF: a revolute joint's lever arm is at most the
    sum of the distances between the frames after it (each pair on one rigid link, so the same in
    every pose; at the zero pose), plus the travel of the prismatic joints after it."""
    q = np.clip(np.zeros(robot.n), robot.lower, robot.upper)
    points = robot.points(q)[0]  # base, each joint, flange, TCP
    steps = np.linalg.norm(np.diff(points, axis=0), axis=1)  # steps[i]: from point i to point i + 1
    total = 0.0
    for i, joint in enumerate(robot.joints):
        if joint.kind == "prismatic":
            total += joint.max_speed
            continue
        lever = float(steps[i + 1 :].sum())  # (point i + 1 is joint i's frame)
        lever += sum(max(abs(k.lower), abs(k.upper)) for k in robot.joints[i + 1 :] if k.kind == "prismatic")
        total += joint.max_speed * lever
    return total


def check_speed(scenario: Scenario, robot: Robot) -> None:
    """The feed the timing law demands is within what the joint speed limits allow in any pose.

    A necessary condition only (the bound of :func:`max_tcp_speed` holds for every pose), so it
    never rejects a feasible task; where it passes, MPPO still enforces the speed limits exactly.
    """
    v_max = max_tcp_speed(scenario, robot)
    timing = scenario.timing
    t = np.linspace(0.0, timing.duration, int(np.ceil(timing.duration / 1e-3)) + 1)
    s, sd, _ = timing.evaluate(t)
    over = np.nonzero(sd > v_max)[0]
    if len(over):
        i = int(over[0])
        p = scenario.path.position(s[i])
        if isinstance(timing, RampedFeed):  # the ramped law: its duration decides the feed
            t_min = scenario.path.length / v_max + timing.ramp
            field, fix = (
                "timing.duration",
                f"duration must be >= {t_min:.3g} s for this {scenario.path.length:.3g} m path",
            )
        else:
            field, fix = "timing", f"lower the program's feeds (or rapid_feed) to at most {v_max:.3g} m/s"
        raise FeasibilityError(
            f"{scenario.source}: {field}: the timing law moves the TCP at {sd[i]:.3g} m/s, faster "
            f"than the {robot.n}-joint robot's joint speed limits allow in any pose ({v_max:.3g} m/s), first at "
            f"t = {t[i]:.3f} s, s = {s[i]:.3f} m, {_point(p)} m: {fix}"
        )


def tcp_acceleration_warning(scenario: Scenario, robot: Robot) -> str:
    """A warning where the timing law demands more TCP acceleration than the last drives can give.

    Where the chain ends in world-frame prismatic joints (the XY hexapod) and the only body they
    carry is a point mass at the TCP (the platform), Newton's law for that mass alone is exact:
    tau_i = m * a_i' (p_tcp'' + g e_y) for each such joint, in every pose.  The timing law demands
    p'' = sd^2 p_ss(s) + sdd p_s(s), so |tau_i| <= max_effort_i bounds the curvature the TCP can
    follow at its feed.  Not an error: the collocation methods meet the path at their collocation
    points only, and sharp corners (blend_tolerance = 0) break this bound (see docs/reliability.md).
    """
    chain, moving = scenario.chain, set(robot.names)
    if chain is None:  # (a 3-D cell: the stage carries the spindle, not a point mass)
        return ""
    tail = []
    for joint in reversed(chain.joints):
        if joint.kind != "prismatic" or joint.axis_frame != "world" or joint.name not in moving:
            break
        tail.insert(0, joint)
    if not tail:
        return ""
    names = {j.name for j in tail}
    offsets_zero = all(j.origin == (0.0, 0.0) for j in tail[1:]) and tuple(chain.tcp) == (0.0, 0.0)
    carried = [b for b in chain.bodies if b.joint in names]
    if not offsets_zero or not carried or any(b.joint != tail[-1].name or tuple(b.com) != (0.0, 0.0) for b in carried):
        return ""
    mass = sum(b.mass for b in carried)
    path, timing = scenario.path, scenario.timing
    # every 10 um of path at the highest feed (unblended spline corners are ~0.1 mm)
    t = np.linspace(0.0, timing.duration, int(np.ceil(timing.duration * timing.feed / 1e-5)) + 1)
    s, sd, sdd = timing.evaluate(t)
    accel = sd[:, None] ** 2 * path.curvature_vector(s) + sdd[:, None] * path.tangent(s)  # p'' = sd^2 p_ss + sdd p_s
    worst = (0.0, 0, tail[0])
    for joint in tail:
        axis = np.asarray(joint.axis, float)
        force = mass * np.abs(accel @ axis + scenario.chain.gravity * axis[1])
        i = int(np.argmax(force))
        if force[i] / joint.max_effort > worst[0]:
            worst = (force[i] / joint.max_effort, i, joint)
    ratio, i, joint = worst
    if ratio <= 1.0:
        return ""
    radius = 1e3 / max(np.linalg.norm(path.curvature_vector(s[i])), 1e-300)
    return (
        f"the path demands {np.linalg.norm(accel[i]):.0f} m/s^2 at the TCP at s = {s[i]:.3f} m (radius {radius:.2f} mm "
        f"at the feed {sd[i]:.3g} m/s): {ratio:.1f} x what {joint.name}'s {joint.max_effort:g} N give the "
        f"{mass:g} kg it carries, so no motion follows the path exactly there; the collocation methods meet "
        f"it at their collocation points only (see max_error_dense_m)"
    )
