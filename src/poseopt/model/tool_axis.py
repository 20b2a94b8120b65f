"""The machining task in 3-D: the TCP on p(s) and the tool axis along a(s), the rotation about
the tool axis free -- five constraints on a robot whose task coordinates are (TCP, tool axis)
(``model/spatial.py``).

With b1, b2 two unit vectors orthogonal to a (and to each other), the residual is

    c(q, r) = [ p_tcp(q) - p ;  b1' z(q) ;  b2' z(q) ],   r = (p, b1, b2)          (5,)

z the tool axis: zero exactly where the TCP is on p and z is parallel to a (the same direction,
z' a > 0, is the branch the pose starts on).  Its Jacobian has five rows, and a robot of n joints
keeps n - 5 free directions (the track and the rotation about the tool axis for a 6-axis arm on a
track).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from poseopt.model.robot import Robot

TASK_ROWS = 5


def axis_basis(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(a, b1, b2): the unit tool axis and two unit vectors completing a right-handed frame.
    b1 is the world axis least parallel to a, made orthogonal to it (Gram-Schmidt): a piecewise
    constant choice, so along a path the basis turns with a and jumps only where another world
    axis becomes the least parallel one (the residual's zero set is the same either side)."""
    a = np.asarray(axis, float)
    norm = np.linalg.norm(a)
    if not np.isfinite(norm) or norm < 1e-12:
        raise ValueError(f"a tool axis needs a direction, got {axis!r}")
    a = a / norm
    e = np.eye(3)[int(np.argmin(np.abs(a)))]
    b1 = e - (e @ a) * a
    b1 /= np.linalg.norm(b1)
    return a, b1, np.cross(a, b1)


def tool_servo(forward_kinematics: ca.Function, n: int, x_axis: ca.Function | None = None) -> ca.Function:
    """(q, r) -> c(q, r), the residual above with r = (p, b1, b2) (9,): the servo constraint of
    the tool task (eq. 5.5 in 3-D), for h(q) = (TCP, tool axis).  With ``x_axis`` (q -> the TCP
    frame's x axis) a sixth row b2' x(q) fixes the rotation about the tool axis too (``[task]
    orientation = "full"``): x(q) is then +-b1(s), the side the start pose is on."""
    q, r = ca.SX.sym("q", n), ca.SX.sym("r", 9)
    h = forward_kinematics(q)
    rows = [h[:3] - r[:3], ca.dot(r[3:6], h[3:]), ca.dot(r[6:9], h[3:])]
    if x_axis is not None:
        rows.append(ca.dot(r[6:9], x_axis(q)))
    return ca.Function("tool_servo", [q, r], [ca.vertcat(*rows)], ["q", "r"], ["c"])


def tool_reference(position: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """r = (p, b1, b2) of one TCP position and tool axis (the basis of :func:`axis_basis`)."""
    _, b1, b2 = axis_basis(axis)
    return np.concatenate([np.asarray(position, float), b1, b2])


def solve_pose(
    robot: Robot, position: np.ndarray, axis: np.ndarray, q0: np.ndarray, tol: float = 1e-10, max_iter: int = 50
) -> tuple[np.ndarray, float]:
    """A pose with the TCP at ``position`` and the tool axis along ``axis``, from ``q0`` by
    Gauss-Newton steps q += J^+ (-c) (the minimum-norm step, eq. 4.4 with the 5-row task):
    (q, |c|).  Joint limits are not enforced here."""
    task = robot.servo_jacobian
    r = tool_reference(position, axis)
    q = np.asarray(q0, float).copy()
    for _ in range(max_iter):
        c, jac = (np.asarray(x) for x in task(q, r))
        c = c.ravel()
        if np.linalg.norm(c) < tol:
            break
        q = q - np.linalg.pinv(jac) @ c
    c = np.asarray(task(q, r)[0]).ravel()
    return q, float(np.linalg.norm(c))


__all__ = ["TASK_ROWS", "axis_basis", "solve_pose", "tool_reference", "tool_servo"]
