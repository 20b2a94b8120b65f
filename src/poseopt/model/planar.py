"""Planar serial chains: joints, rigid bodies and point masses in the vertical x-y plane.

A chain is a list of joints in order from the base.  Each joint sits at ``origin`` in the frame
of the joint before it (the world frame for the first joint) and then moves its own frame:

- ``revolute``: rotates the frame counter-clockwise by q [rad];
- ``prismatic``: translates the frame by q·axis [m], ``axis`` given in the world frame
  (``axis_frame = "world"``, e.g. the rail and the hexapod of the paper) or in the joint's own
  frame (``"local"``).

Bodies ride on a joint's frame: mass, centre of mass in that frame and rotational inertia about
the centre of mass (zero for a point mass).  The dynamics come from the Lagrangian
L = T - V with T = sum(m |v_c|^2 + I w^2)/2 and V = sum(m g y_c), giving eq. (2.1):
M = sum(m Jc' Jc + I Jw' Jw), g = -dV/dq and k = (dM/dq · qd) qd - d(qd' M qd / 2)/dq.

Locking joints (held at a fixed value) turns the rest into a smaller robot with the same bodies:
the 3-joint robot of the paper is the 5-joint one with the hexapod locked at its centre, which
lumps the hexapod base and platform into one point mass at the flange, as the spec requires.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca

from poseopt.model.robot import Joint, Robot


@dataclass(frozen=True)
class JointSpec:
    """One joint of the chain (see the module docstring for the frame convention)."""

    name: str
    kind: str  # "revolute" | "prismatic"
    origin: tuple[float, float]  # [m] in the previous joint's frame
    lower: float
    upper: float
    max_speed: float
    max_effort: float
    axis: tuple[float, float] = (1.0, 0.0)  # prismatic only, unit vector
    axis_frame: str = "world"  # prismatic only: "world" | "local"


@dataclass(frozen=True)
class BodySpec:
    """A rigid body or point mass riding on a joint's frame (``joint=None``: the base)."""

    name: str
    joint: str | None
    mass: float  # [kg]
    com: tuple[float, float] = (0.0, 0.0)  # [m] in the joint's frame
    inertia: float = 0.0  # [kg m^2] about the centre of mass


@dataclass(frozen=True)
class ChainSpec:
    """A whole planar robot: joints in chain order, bodies, TCP and gravity."""

    joints: tuple[JointSpec, ...]
    bodies: tuple[BodySpec, ...]
    tcp: tuple[float, float] = (0.0, 0.0)  # [m] in the last joint's frame
    gravity: float = 9.81  # [m/s^2] along -y
    additional_joints: tuple[str, ...] = field(default=())  # the hexapod: locked for A and B

    @property
    def names(self) -> list[str]:
        return [j.name for j in self.joints]


PLANE = ("x", "y")  # the task: the TCP position in the vertical x-y plane


def _rot(theta: ca.SX) -> ca.SX:
    c, s = ca.cos(theta), ca.sin(theta)
    return ca.vertcat(ca.horzcat(c, -s), ca.horzcat(s, c))


def build_robot(chain: ChainSpec, locked: dict[str, float] | None = None) -> Robot:
    """Build the symbolic :class:`Robot` of a chain, holding the ``locked`` joints fixed."""
    locked = dict(locked or {})
    unknown = set(locked) - set(chain.names)
    if unknown:
        raise ValueError(f"cannot lock unknown joints {sorted(unknown)}")
    free = [j for j in chain.joints if j.name not in locked]
    q = ca.SX.sym("q", len(free))
    qd = ca.SX.sym("qd", len(free))
    coordinate = {j.name: q[i] for i, j in enumerate(free)}
    coordinate.update({name: ca.SX(value) for name, value in locked.items()})

    # Frames along the chain: position (2x1) and angle of each joint's frame.
    pos, ang = ca.SX.zeros(2, 1), ca.SX(0)
    frames: dict[str | None, tuple[ca.SX, ca.SX]] = {None: (pos, ang)}
    points, point_names = [pos], ["base"]
    for j in chain.joints:
        pos = pos + _rot(ang) @ ca.DM(j.origin)
        points.append(pos)
        point_names.append(j.name)
        qj = coordinate[j.name]
        if j.kind == "revolute":
            ang = ang + qj
        else:
            axis = ca.DM(j.axis)
            pos = pos + qj * (axis if j.axis_frame == "world" else _rot(ang) @ axis)
            points.append(pos)  # where the prismatic joint has moved its frame (the cart)
            point_names.append(f"{j.name}_end")
        frames[j.name] = (pos, ang)
    tcp = pos + _rot(ang) @ ca.DM(chain.tcp)
    if chain.additional_joints:  # the flange: where the additional kinematics are mounted
        points.append(points[point_names.index(chain.additional_joints[0])])
        point_names.append("flange")
    points.append(tcp)
    point_names.append("tcp")

    # Lagrangian dynamics of the bodies.
    mass_matrix = ca.SX.zeros(len(free), len(free))
    potential = ca.SX(0)
    for b in chain.bodies:
        frame_pos, frame_ang = frames[b.joint]
        c = frame_pos + _rot(frame_ang) @ ca.DM(b.com)
        jc = ca.jacobian(c, q)
        jw = ca.jacobian(frame_ang, q)
        mass_matrix += b.mass * (jc.T @ jc) + b.inertia * (jw.T @ jw)
        potential += b.mass * chain.gravity * c[1]
    gravity = -ca.gradient(potential, q)  # generalised gravitational force, eq. (2.1)
    kinetic = 0.5 * qd.T @ mass_matrix @ qd  # eq. (4.14)
    coriolis = ca.jacobian(mass_matrix @ qd, q) @ qd - ca.gradient(kinetic, q)

    joints = tuple(Joint(j.name, j.kind, j.lower, j.upper, j.max_speed, j.max_effort) for j in free)
    return Robot(
        joints=joints,
        forward_kinematics=ca.Function("h", [q], [tcp], ["q"], ["tcp"]),
        jacobian=ca.Function("J", [q], [ca.jacobian(tcp, q)], ["q"], ["J"]),
        mass_matrix=ca.Function("M", [q], [mass_matrix], ["q"], ["M"]),
        coriolis=ca.Function("k", [q, qd], [coriolis], ["q", "qd"], ["k"]),
        gravity=ca.Function("g", [q], [gravity], ["q"], ["g"]),
        potential_energy=ca.Function("V", [q], [potential], ["q"], ["V"]),
        kinetic_energy=ca.Function("T", [q, qd], [kinetic], ["q", "qd"], ["T"]),
        key_points=ca.Function("key_points", [q], [ca.horzcat(*points)], ["q"], ["points"]),
        key_point_names=tuple(point_names),
        task_names=PLANE,
        locked=tuple(locked.items()),
    )


def reduced_robot(chain: ChainSpec) -> Robot:
    """The robot without its additional kinematics (the hexapod locked at its centre, 0)."""
    return build_robot(chain, locked={name: 0.0 for name in chain.additional_joints})
