"""The symbolic robot model every method and the evaluation use.

A :class:`Robot` holds CasADi functions of the joint coordinates q (and velocities qd) in the
paper's sign convention, eq. (2.1):

    M(q) qdd + k(q, qd) = g(q) + tau

so ``g`` is the generalised gravitational *force* (g = -dV/dq) and the inverse dynamics are
tau = M qdd + k - g.  Nothing downstream knows how the model was built.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np


@dataclass(frozen=True)
class Joint:
    """One actuated joint: its name, kind and limits (SI units: m, rad, N, N·m)."""

    name: str
    kind: str  # "prismatic" or "revolute"
    lower: float  # [m] or [rad]
    upper: float
    max_speed: float  # [m/s] or [rad/s]
    max_effort: float  # [N] or [N·m]


@dataclass(frozen=True)
class Robot:
    """Kinematics and dynamics of a robot as CasADi functions.

    Functions take column vectors; the numeric helpers below take and return NumPy arrays,
    one row per sample where they accept batches.
    """

    joints: tuple[Joint, ...]
    forward_kinematics: ca.Function  # q -> the task coordinates h(q), (task_dim,)   eq. (2.3)
    jacobian: ca.Function  # q -> J(q) = dh/dq, (task_dim, n)                       eq. (2.4)
    mass_matrix: ca.Function  # q -> M(q), (n, n)                       eq. (2.1)
    coriolis: ca.Function  # (q, qd) -> k(q, qd), (n,)                  eq. (2.1)
    gravity: ca.Function  # q -> g(q) = -dV/dq, (n,)                    eq. (2.1)
    potential_energy: ca.Function  # q -> V(q)
    kinetic_energy: ca.Function  # (q, qd) -> T = qd' M qd / 2          eq. (4.14)
    key_points: ca.Function  # q -> (space dimension, m) points to draw: base, each joint (and a
    #                          prismatic joint's moved end, '<name>_end'), flange, TCP
    key_point_names: tuple[str, ...]
    task_names: tuple[str, ...]  # the task coordinates h(q) gives, e.g. ("x", "y") for a planar TCP position
    locked: tuple[tuple[str, float], ...] = ()  # joints of the full chain held fixed here
    servo: ca.Function | None = None  # (q, r) -> c(q, r), zero on the path's reference r(s); None: h(q) - r

    @cached_property
    def servo_function(self) -> ca.Function:
        """(q, r) -> the servo residual c(q, r), zero where the robot is on the reference r = r(s)
        (the path's ``reference(s)``), eq. (5.5): h(q) - p(s) where the task is the TCP position; the
        tool task's five rows where it is the TCP and the tool axis (``model/tool_axis.py``)."""
        if self.servo is not None:
            return self.servo
        q, r = ca.SX.sym("q", self.n), ca.SX.sym("r", self.task_dim)
        return ca.Function("servo", [q, r], [self.forward_kinematics(q) - r], ["q", "r"], ["c"])

    @cached_property
    def servo_jacobian(self) -> ca.Function:
        """(q, r) -> (c(q, r), dc/dq): the servo residual and its Jacobian (J of eq. 2.4 for a TCP task)."""
        q, r = ca.SX.sym("q", self.n), ca.SX.sym("r", self.reference_dim)
        c = self.servo_function(q, r)
        return ca.Function("servo_jacobian", [q, r], [c, ca.jacobian(c, q)], ["q", "r"], ["c", "J"])

    @property
    def reference_dim(self) -> int:
        """How many numbers the reference r(s) of one sample has (the TCP position: task_dim)."""
        return self.servo_function.size1_in(1)

    @property
    def servo_rows(self) -> int:
        """How many constraints the servo residual has (the task's degrees of freedom)."""
        return self.servo_function.size1_out(0)

    # ----------------------------------------------------------------- plain facts
    @property
    def n(self) -> int:
        return len(self.joints)

    @property
    def names(self) -> list[str]:
        return [j.name for j in self.joints]

    @property
    def task_dim(self) -> int:
        """How many task coordinates the servo constraint p(s) = h(q) fixes."""
        return len(self.task_names)

    @property
    def lower(self) -> np.ndarray:
        return np.array([j.lower for j in self.joints])

    @property
    def upper(self) -> np.ndarray:
        return np.array([j.upper for j in self.joints])

    @property
    def max_speed(self) -> np.ndarray:
        return np.array([j.max_speed for j in self.joints])

    @property
    def max_effort(self) -> np.ndarray:
        return np.array([j.max_effort for j in self.joints])

    # ----------------------------------------------------------------- dynamics
    @cached_property
    def inverse_dynamics_function(self) -> ca.Function:
        """(q, qd, qdd) -> tau = M qdd + k - g, eq. (2.1) solved for tau."""
        q, qd, qdd = (ca.SX.sym(x, self.n) for x in ("q", "qd", "qdd"))
        tau = self.mass_matrix(q) @ qdd + self.coriolis(q, qd) - self.gravity(q)
        return ca.Function("inverse_dynamics", [q, qd, qdd], [tau], ["q", "qd", "qdd"], ["tau"])

    @cached_property
    def forward_dynamics_function(self) -> ca.Function:
        """(q, qd, tau) -> qdd = M^-1 (g + tau - k), eq. (2.1) solved for qdd."""
        q, qd, tau = (ca.SX.sym(x, self.n) for x in ("q", "qd", "tau"))
        rhs = self.gravity(q) + tau - self.coriolis(q, qd)
        qdd = ca.solve(self.mass_matrix(q), rhs)
        return ca.Function("forward_dynamics", [q, qd, tau], [qdd], ["q", "qd", "tau"], ["qdd"])

    def inverse_dynamics(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """Joint torques for a batch of states, rows are samples."""
        return _batch(self.inverse_dynamics_function, q, qd, qdd)

    def forward_dynamics(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Joint accelerations for a batch of states and torques, rows are samples."""
        return _batch(self.forward_dynamics_function, q, qd, tau)

    # ----------------------------------------------------------------- batches
    def tcp(self, q: np.ndarray) -> np.ndarray:
        """Task coordinates h(q) (the TCP position) for a batch of poses, (N, task_dim)."""
        return _batch(self.forward_kinematics, q)

    def potential(self, q: np.ndarray) -> np.ndarray:
        """Potential energy V(q) for a batch of poses, (N,)."""
        return _batch(self.potential_energy, q)[:, 0]

    def points(self, q: np.ndarray) -> np.ndarray:
        """Key points for drawing, (N, m, space dimension) in the order of ``key_point_names``."""
        q2 = np.atleast_2d(np.asarray(q, float))
        out = np.asarray(self.key_points.map(q2.shape[0])(q2.T))  # (dimension, m*N)
        m = len(self.key_point_names)
        return out.T.reshape(q2.shape[0], m, self.key_points.size1_out(0))

    def point(self, name: str, q: np.ndarray) -> np.ndarray:
        """One named key point (e.g. ``"flange"``) for a batch of poses, (N, space dimension)."""
        return self.points(q)[:, self.key_point_names.index(name), :]


def _batch(f: ca.Function, *args: np.ndarray) -> np.ndarray:
    """Evaluate ``f`` on rows of the arguments; returns (N, rows of f's first output)."""
    rows = [np.atleast_2d(np.asarray(a, float)) for a in args]
    n_samples = rows[0].shape[0]
    out = f.map(n_samples)(*[r.T for r in rows])
    return np.asarray(out).T.reshape(n_samples, -1)
