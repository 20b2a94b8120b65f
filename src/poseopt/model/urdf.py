"""A machining cell as one URDF: a linear track, a serial arm from its URDF, an optional
translational XYZ stage at the flange (the paper's hexapod in 3-D) and a tool with its TCP.

:func:`compose_urdf` writes the composed robot, which every 3-D result keeps as ``robot.urdf``:

    world --track (prismatic)--> carriage --mount (fixed)--> the arm's base link ... its flange
    link --(fixed)--> flange [--(fixed)--> stage_base --stage_x--> --stage_y--> --stage_z-->
    stage_platform] --(fixed)--> spindle --(fixed)--> tcp

(the spindle link is given a shape to be drawn by, two cylinders: ``_tool_visuals``).

(a fixed joint is named after its child link: ``tcp_fixed``; a link and a joint of one name are
two frames of that name in Pinocchio).

The ``flange`` frame's z axis points out of the flange (``flange_rpy`` turns the arm's flange link
into it: KUKA's ``tool0`` in the ROS-Industrial URDFs has x out of the flange, not z); the
``tcp`` frame's z axis is the tool axis.  The arm joints' ``limit`` tags get the efforts poseopt
enforces (a URDF often gives none, or 0); everything else of the arm is kept as written.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field

import numpy as np

from poseopt.errors import ScenarioError

Vec3 = tuple[float, float, float]
CUTTER_RADIUS = 0.01  # [m] the cutter as drawn (the tool's shape is for the figures only)


@dataclass(frozen=True)
class Limits:
    lower: float  # [m] or [rad]
    upper: float
    max_speed: float  # [m/s] or [rad/s]
    max_effort: float  # [N] or [N m]


@dataclass(frozen=True)
class Body:
    mass: float  # [kg]
    com: Vec3 = (0.0, 0.0, 0.0)  # [m] in its link's frame
    inertia: Vec3 = (0.0, 0.0, 0.0)  # [kg m^2] principal moments about the centre of mass


@dataclass(frozen=True)
class Track:
    """The linear track: a prismatic joint in the world frame carrying the arm's base."""

    limits: Limits
    carriage: Body
    axis: Vec3 = (1.0, 0.0, 0.0)
    name: str = "track"


@dataclass(frozen=True)
class Stage:
    """A translational XYZ stage between flange and tool, axes along the flange frame's."""

    travel: float = 0.05  # [m] each axis within +-travel
    max_speed: float = 0.5  # [m/s]
    max_effort: float = 3000.0  # [N]
    base: Body = Body(20.0)  # rides on the flange
    platform: Body = Body(30.0)  # rides on the last axis, carries the tool
    names: tuple[str, str, str] = ("stage_x", "stage_y", "stage_z")


@dataclass(frozen=True)
class Tool:
    body: Body  # in the flange (or stage platform) frame
    tcp: Vec3  # [m] the TCP in that frame; the tool axis is its z axis


@dataclass(frozen=True)
class Cell:
    arm_urdf: str  # the arm's URDF text
    flange_link: str  # the arm's last link (the flange)
    efforts: dict[str, float]  # [N m] effort limit of each moving arm joint
    tool: Tool
    track: Track | None = None
    stage: Stage | None = None
    mount: Vec3 = (0.0, 0.0, 0.0)  # [m] the arm's base on the carriage (or in the world)
    mount_rpy: Vec3 = (0.0, 0.0, 0.0)  # [rad]
    flange_rpy: Vec3 = (0.0, 0.0, 0.0)  # [rad] the flange frame in the flange link's
    source: str = "arm.urdf"  # for messages
    overrides: dict[str, Body] = field(default_factory=dict)  # link name -> its mass and inertia
    folder: str = ""  # where the arm's mesh files are looked for (model/meshes.py): its URDF's folder


def _xyz(v) -> str:
    return " ".join(repr(float(x)) for x in v)


def _link(robot: ET.Element, name: str, body: Body | None = None) -> ET.Element:
    link = ET.SubElement(robot, "link", name=name)
    if body is not None and body.mass > 0:
        _inertial(link, body)
    return link


def _inertial(link: ET.Element, body: Body) -> None:
    inertial = ET.SubElement(link, "inertial")
    ET.SubElement(inertial, "origin", xyz=_xyz(body.com), rpy="0 0 0")
    ET.SubElement(inertial, "mass", value=repr(float(body.mass)))
    ixx, iyy, izz = (repr(float(i)) for i in body.inertia)
    ET.SubElement(inertial, "inertia", ixx=ixx, iyy=iyy, izz=izz, ixy="0", ixz="0", iyz="0")


def _cylinder(link: ET.Element, radius: float, length: float, centre: Vec3) -> None:
    visual = ET.SubElement(link, "visual")
    ET.SubElement(visual, "origin", xyz=_xyz(centre), rpy="0 0 0")
    ET.SubElement(ET.SubElement(visual, "geometry"), "cylinder", radius=repr(radius), length=repr(length))


def _tool_visuals(link: ET.Element, tool: Tool) -> None:
    """The tool's shape, for the figures only (its dynamics are ``tool.body``): the spindle as the
    solid cylinder along the tool axis with the body's centre of mass and moment about that axis
    (length 2 z_com, radius sqrt(2 I_zz / m)), and the cutter as a thin cylinder (CUTTER_RADIUS)
    from the spindle's end to the TCP."""
    body, (x, y, z) = tool.body, tool.body.com
    end = 0.0
    if body.mass > 0 and body.inertia[2] > 0 and z > 0:
        end = 2.0 * z
        _cylinder(link, math.sqrt(2.0 * body.inertia[2] / body.mass), end, (x, y, z))
    tx, ty, tz = tool.tcp
    if tz > end:
        _cylinder(link, CUTTER_RADIUS, tz - end, (tx, ty, 0.5 * (tz + end)))


def _joint(robot, name, kind, parent, child, xyz=(0, 0, 0), rpy=(0, 0, 0), axis=None, limits=None) -> None:
    joint = ET.SubElement(robot, "joint", name=name, type=kind)
    ET.SubElement(joint, "origin", xyz=_xyz(xyz), rpy=_xyz(rpy))
    ET.SubElement(joint, "parent", link=parent)
    ET.SubElement(joint, "child", link=child)
    if axis is not None:
        ET.SubElement(joint, "axis", xyz=_xyz(axis))
    if limits is not None:
        ET.SubElement(
            joint,
            "limit",
            lower=repr(float(limits.lower)),
            upper=repr(float(limits.upper)),
            velocity=repr(float(limits.max_speed)),
            effort=repr(float(limits.max_effort)),
        )


def arm_root(cell: Cell) -> tuple[ET.Element, str, str]:
    """The arm's parsed URDF (links named as the cell's renamed), its root link (the one no
    joint has as child) and its flange link."""
    try:
        arm = ET.fromstring(cell.arm_urdf)
    except ET.ParseError as err:
        raise ScenarioError(cell.source, "", f"not a URDF (XML: {err})") from None
    _rename_clashes(arm)
    links = [link.get("name") for link in arm.findall("link")]
    children = {j.find("child").get("link") for j in arm.findall("joint")}
    roots = [name for name in links if name not in children]
    if len(roots) != 1:
        raise ScenarioError(cell.source, "", f"a URDF needs exactly one root link, found {roots}")
    flange = "arm_" + cell.flange_link if cell.flange_link in OWN_LINKS else cell.flange_link
    if flange not in links:
        raise ScenarioError(cell.source, "flange", f"no link {cell.flange_link!r} (links: {', '.join(links)})")
    return arm, roots[0], flange


OWN_LINKS = ("world", "carriage", "flange", "stage_base", "stage_platform", "spindle", "tcp")


def _rename_clashes(arm: ET.Element) -> None:
    """An arm link named as one of the cell's (a URDF's own ``world``, ``flange``) becomes ``arm_``..."""
    clash = {link.get("name") for link in arm.findall("link")} & set(OWN_LINKS)
    for link in arm.findall("link"):
        if link.get("name") in clash:
            link.set("name", "arm_" + link.get("name"))
    for joint in arm.findall("joint"):
        for end in (joint.find("parent"), joint.find("child")):
            if end is not None and end.get("link") in clash:
                end.set("link", "arm_" + end.get("link"))


def compose_urdf(cell: Cell) -> str:
    """The composed robot's URDF text (see the module's docstring)."""
    arm, root, flange = arm_root(cell)
    robot = ET.Element("robot", name=f"poseopt_{arm.get('name', 'arm')}")
    _link(robot, "world")
    base = "world"
    if cell.track is not None:
        t = cell.track
        _link(robot, "carriage", t.carriage)
        _joint(robot, t.name, "prismatic", "world", "carriage", axis=t.axis, limits=t.limits)
        base = "carriage"
    _joint(robot, "mount", "fixed", base, root, xyz=cell.mount, rpy=cell.mount_rpy)
    for element in arm:
        if element.tag == "link":
            body = cell.overrides.get(element.get("name"))
            if body is not None:
                for old in element.findall("inertial"):
                    element.remove(old)
                _inertial(element, body)
        if element.tag == "joint" and element.get("type") not in ("revolute", "continuous", "prismatic", "fixed"):
            raise ScenarioError(
                cell.source,
                element.get("name", "joint"),
                f"joint type {element.get('type')!r} is not supported (revolute, continuous, prismatic, fixed)",
            )
        if element.tag == "joint" and element.get("type") in ("revolute", "continuous", "prismatic"):
            name = element.get("name")
            if name not in cell.efforts:
                raise ScenarioError(cell.source, name, "no effort limit for this joint (the URDF gives none)")
            limit = element.find("limit")
            if limit is None:
                limit = ET.SubElement(element, "limit")
            limit.set("effort", repr(float(cell.efforts[name])))
        if element.tag in ("link", "joint"):
            robot.append(element)
    _link(robot, "flange")
    _joint(robot, "flange_fixed", "fixed", flange, "flange", rpy=cell.flange_rpy)
    carrier = "flange"
    if cell.stage is not None:
        s = cell.stage
        _link(robot, "stage_base", s.base)
        _joint(robot, "stage_base_fixed", "fixed", "flange", "stage_base")
        parent = "stage_base"
        for i, name in enumerate(s.names):
            child = "stage_platform" if i == 2 else f"{name}_slide"
            _link(robot, child, s.platform if i == 2 else None)
            axis = tuple(1.0 if k == i else 0.0 for k in range(3))
            _joint(
                robot,
                name,
                "prismatic",
                parent,
                child,
                axis=axis,
                limits=Limits(-s.travel, s.travel, s.max_speed, s.max_effort),
            )
            parent = child
        carrier = parent
    _tool_visuals(_link(robot, "spindle", cell.tool.body), cell.tool)
    _joint(robot, "spindle_fixed", "fixed", carrier, "spindle")
    _link(robot, "tcp")
    _joint(robot, "tcp_fixed", "fixed", "spindle", "tcp", xyz=cell.tool.tcp)
    ET.indent(robot)
    return ET.tostring(robot, encoding="unicode") + "\n"


def moving_joints(urdf: str) -> list[tuple[str, str, Limits]]:
    """(name, "prismatic" | "revolute", limits) of every moving joint, in the URDF's order."""
    out = []
    for joint in ET.fromstring(urdf).findall("joint"):
        kind = joint.get("type")
        if kind not in ("revolute", "continuous", "prismatic"):
            continue
        lim = joint.find("limit")
        attrs = lim.attrib if lim is not None else {}
        if kind == "continuous":
            lower, upper = -np.inf, np.inf
        else:
            lower, upper = float(attrs.get("lower", "-inf")), float(attrs.get("upper", "inf"))
        speed, effort = float(attrs.get("velocity", "inf")), float(attrs.get("effort", "0"))
        out.append(
            (joint.get("name"), "prismatic" if kind == "prismatic" else "revolute", Limits(lower, upper, speed, effort))
        )
    return out


__all__ = ["Body", "Cell", "Limits", "Stage", "Tool", "Track", "compose_urdf", "moving_joints"]
