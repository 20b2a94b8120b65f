"""A robot in 3-D from its URDF: the symbolic :class:`~poseopt.model.robot.Robot` of a composed
cell (``model/urdf.py``), its rigid-body dynamics from adam-robotics (CasADi functions of the
URDF's tree; a fixed base is H = I with zero base velocity).

The task coordinates h(q) are the TCP position and the tool axis, the z axis of the ``tcp``
frame, both in the world frame: (x, y, z, axis_x, axis_y, axis_z); the task layer turns them into
the five constraints of a tool path, the rotation about the tool axis free (the robot's servo
residual, ``model/tool_axis.py``).  Signs as in
eq. (2.1), M qdd + k = g + tau: adam's gravity term G = dV/dq is -g, its bias force
C qd + G gives k = bias - G.  V is m g z_c of the whole robot (a constant more or less does not
matter).  Joints not listed as free are held at 0 (the stage of the robot without it).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import casadi as ca
import numpy as np

from poseopt.model.robot import Joint, Robot
from poseopt.model.tool_axis import tool_servo
from poseopt.model.urdf import moving_joints

TASK_3D = ("x", "y", "z", "axis_x", "axis_y", "axis_z")


def _prismatic_motion_subspace() -> None:
    """adam-robotics 0.5.0 builds a prismatic joint's motion subspace from three (3,) zero
    vectors, a 12-row "6-vector" (any prismatic joint fails with a shape mismatch): the subspace
    is (axis, 0, 0, 0).  Replaced here until a release fixes it; the tests check the result
    against Pinocchio."""
    from adam.model.std_factories.std_joint import StdJoint

    if getattr(StdJoint, "_poseopt_prismatic", False):
        return
    original = StdJoint.motion_subspace

    def motion_subspace(self):
        if self.type != "prismatic":
            return original(self)
        zero = self.math.zeros(1)
        return self.math.vertcat(self.axis[0], self.axis[1], self.axis[2], zero, zero, zero)

    StdJoint.motion_subspace = motion_subspace
    StdJoint._poseopt_prismatic = True


def spatial_robot(urdf: str, gravity: float = 9.81, locked: tuple[str, ...] = (), orientation: str = "axis") -> Robot:
    """The :class:`Robot` of a composed URDF (its ``tcp`` frame the task), gravity along -z,
    the ``locked`` joints held at 0; its servo residual the tool task's five rows (``orientation
    = "axis"``: the rotation about the tool axis free) or six (``"full"``)."""
    from adam import Representations
    from adam.casadi import KinDynComputations

    _prismatic_motion_subspace()
    specs = [(name, kind, lim) for name, kind, lim in moving_joints(urdf) if name not in locked]
    names = [name for name, _, _ in specs]
    kd = KinDynComputations(urdf, names, gravity=np.array([0.0, 0.0, -gravity, 0.0, 0.0, 0.0]))
    kd.set_frame_velocity_representation(Representations.MIXED_REPRESENTATION)
    n = len(names)
    q, qd = ca.SX.sym("q", n), ca.SX.sym("qd", n)
    base, zero = ca.SX.eye(4), ca.SX.zeros(6)
    mass_matrix = kd.mass_matrix(base, q)[6:, 6:]
    weight = kd.gravity_term(base, q)[6:]  # G = dV/dq
    bias = kd.bias_force(base, q, zero, qd)[6:]  # C qd + G
    pose = kd.forward_kinematics("tcp", base, q)
    task = ca.vertcat(pose[:3, 3], pose[:3, 2])
    potential = kd.get_total_mass() * gravity * kd.CoM_position(base, q)[2]
    kinetic = 0.5 * qd.T @ mass_matrix @ qd  # eq. (4.14)

    child = {j.get("name"): j.find("child").get("link") for j in ET.fromstring(urdf).findall("joint")}
    frames = [child[name] for name in names]
    points = [kd.forward_kinematics(frame, base, q)[:3, 3] for frame in ("world", *frames, "flange", "tcp")]
    joints = tuple(Joint(name, kind, lim.lower, lim.upper, lim.max_speed, lim.max_effort) for name, kind, lim in specs)
    forward_kinematics = ca.Function("h", [q], [task], ["q"], ["tcp"])
    x_axis = ca.Function("x_axis", [q], [pose[:3, 0]], ["q"], ["x"])
    return Robot(
        joints=joints,
        forward_kinematics=forward_kinematics,
        jacobian=ca.Function("J", [q], [ca.jacobian(task, q)], ["q"], ["J"]),
        mass_matrix=ca.Function("M", [q], [mass_matrix], ["q"], ["M"]),
        coriolis=ca.Function("k", [q, qd], [bias - weight], ["q", "qd"], ["k"]),
        gravity=ca.Function("g", [q], [-weight], ["q"], ["g"]),
        potential_energy=ca.Function("V", [q], [potential], ["q"], ["V"]),
        kinetic_energy=ca.Function("T", [q, qd], [kinetic], ["q", "qd"], ["T"]),
        key_points=ca.Function("key_points", [q], [ca.horzcat(*points)], ["q"], ["points"]),
        key_point_names=("base", *names, "flange", "tcp"),
        task_names=TASK_3D,
        locked=tuple((name, 0.0) for name in locked),
        servo=tool_servo(forward_kinematics, n, x_axis if orientation == "full" else None),
    )


__all__ = ["TASK_3D", "spatial_robot"]
