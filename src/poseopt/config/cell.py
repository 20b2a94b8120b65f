"""``[robot]`` of a 3-D cell: a built-in cell (``cell = "kr210"``) or an arm from its URDF
(``urdf = "arm.urdf"``) on a linear track, with a tool and optionally an XYZ stage
(``model/urdf.py`` composes them).  Every problem is a one-line ScenarioError naming the field.

    [robot]
    cell = "kr210"             # or: urdf = "my_arm.urdf" and flange = "tool0"
    meshes = "."               # with urdf: the folder its mesh files are looked up below (default: the URDF's)
    stage = false              # the XYZ stage between flange and tool (the paper's hexapod in 3-D)
    gravity = 9.81             # [m/s^2] along -z
    flange_rpy = [0, 0, 0]     # [rad] the flange frame (z out of the flange) in the flange link's
    mount = [0, 0, 0]          # [m] the arm's base on the carriage;  mount_rpy [rad]
    [robot.efforts]            # [N m] each arm joint's effort limit (default: the URDF's, where > 0)
    [robot.track]              # range [m], max_speed [m/s], max_effort [N], mass [kg] of the carriage
    [robot.tool]               # mass [kg], com [m], inertia [kg m^2] (principal) and tcp [m] in the flange frame
    [robot.links.NAME]         # mass [kg], com [m], inertia [kg m^2] (principal): override a URDF link's
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

from poseopt.config.tables import Table
from poseopt.errors import ScenarioError
from poseopt.model.cells import CellSpec, kr210_cell
from poseopt.model.urdf import Body, Cell, Limits, Stage, Tool, Track, moving_joints

CELLS = ("kr210",)  # the built-in cells


def is_cell(robot: Table) -> bool:
    """Whether ``[robot]`` describes a 3-D cell (else the planar chain of ``[robot.joints]``)."""
    return robot.has("cell") or robot.has("urdf")


def read_cell(robot: Table) -> CellSpec:
    if robot.has("cell") and robot.has("urdf"):
        robot.fail("urdf", "set robot.cell (a built-in cell) or robot.urdf (your arm), not both")
    gravity = robot.number("gravity", 9.81, ge=0.0, unit="m/s^2")
    stage = Stage() if robot.boolean("stage", False) else None
    cell_name = ""
    if robot.has("cell"):
        cell_name = robot.string("cell", choices=CELLS)
        preset = kr210_cell({}, stage=stage is not None)
        urdf, source, flange = preset.arm_urdf, preset.source, preset.flange_link
        track_default, tool_default = preset.track, preset.tool
        mount, mount_rpy, flange_rpy = preset.mount, preset.mount_rpy, preset.flange_rpy
        folder = preset.folder
    else:
        source = robot.string("urdf")
        try:
            urdf = Path(source).read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as err:
            robot.fail("urdf", f"must name a readable URDF file, got {source!r}: {err.strerror or err}")
        try:
            links = [link.get("name") for link in ET.fromstring(urdf).findall("link")]
        except ET.ParseError as err:
            raise ScenarioError(source, "", f"malformed URDF (XML): {err}") from None
        flange = robot.string("flange", choices=tuple(links))
        # (a folder that is not there is no error: a result's scenario.toml names the original URDF's
        # folder, which another machine lacks; `validate` says how many links' shapes were found)
        folder = robot.string("meshes", str(Path(source).resolve().parent))
        track_default, tool_default = None, None
        mount = robot.vector("mount", (0.0, 0.0, 0.0), n=3)
        mount_rpy = robot.vector("mount_rpy", (0.0, 0.0, 0.0), n=3, unit="rad")
        flange_rpy = robot.vector("flange_rpy", (0.0, 0.0, 0.0), n=3, unit="rad")
    joints = moving_joints(urdf)
    given = {name: lim.max_effort for name, _, lim in joints if lim.max_effort > 0.0}
    efforts = _efforts(robot.table("efforts", required=False), [name for name, _, _ in joints], given)
    track = _track(robot.table("track", required=False), track_default)
    tool = _tool(robot.table("tool", required=tool_default is None), tool_default)
    overrides = _links(robot.table("links", required=False), urdf)
    robot.done()
    cell = Cell(
        urdf,
        flange,
        efforts,
        tool,
        track,
        stage,
        mount,
        mount_rpy,
        flange_rpy,
        source=source,
        overrides=overrides,
        folder=folder,
    )
    return CellSpec(cell, gravity, cell_name)


def _efforts(table: Table, joints: list[str], given: dict[str, float]) -> dict[str, float]:
    """Each arm joint's effort limit: as the table sets it, else the URDF's (where it gives one > 0)."""
    out = {}
    for name in joints:
        if not table.has(name) and name not in given:
            table.fail(name, "needs an effort limit [N m] > 0: the URDF gives none for this joint")
        out[name] = table.number(name, given.get(name), gt=0.0, unit="N m")
    table.done()
    return out


def _track(table: Table, default: Track | None) -> Track | None:
    if not table.data and default is None:
        return None
    base = default or Track(Limits(0.0, 1.0, 1.0, 1.0), Body(1.0))
    lim = base.limits
    lower, upper = table.interval("range", "m") if table.has("range") or default is None else (lim.lower, lim.upper)
    limits = Limits(
        lower,
        upper,
        table.number("max_speed", lim.max_speed if default else None, gt=0.0, unit="m/s"),
        table.number("max_effort", lim.max_effort if default else None, gt=0.0, unit="N"),
    )
    carriage = Body(table.number("mass", base.carriage.mass if default else None, gt=0.0, unit="kg"))
    axis = table.vector("axis", base.axis, n=3, unit="-")
    table.done()
    return Track(limits, carriage, axis)


def _tool(table: Table, default: Tool | None) -> Tool:
    base = default or Tool(Body(1.0), (0.0, 0.0, 0.0))
    body = Body(
        table.number("mass", base.body.mass if default else None, gt=0.0, unit="kg"),
        table.vector("com", base.body.com, n=3),
        table.vector("inertia", base.body.inertia, n=3, unit="kg m^2"),
    )
    tcp = table.vector("tcp", base.tcp if default else None, n=3)
    table.done()
    return Tool(body, tcp)


def _links(table: Table, urdf: str) -> dict[str, Body]:
    if not table.data:
        return {}
    names = {link.get("name") for link in ET.fromstring(urdf).findall("link")}
    out = {}
    for name in table.data:
        if name not in names:
            table.fail(name, f"no such link in the arm's URDF ({', '.join(sorted(names))})")
        link = table.table(name)
        out[name] = Body(
            link.number("mass", gt=0.0, unit="kg"),
            link.vector("com", (0.0, 0.0, 0.0), n=3),
            link.vector("inertia", (0.0, 0.0, 0.0), n=3, unit="kg m^2"),
        )
        link.done()
    table.done()
    return out


def cell_data(spec: CellSpec, urdf_file: str | None = None) -> dict:
    """``[robot]`` as TOML data that loads back into the same cell (``urdf_file``: the name the
    arm's URDF is written under beside it)."""
    cell = spec.cell
    out: dict = {"cell": spec.name} if spec.name else {"urdf": urdf_file or cell.source, "flange": cell.flange_link}
    if not spec.name:
        out.update({"mount": cell.mount, "mount_rpy": cell.mount_rpy, "flange_rpy": cell.flange_rpy})
        out["meshes"] = cell.folder  # (the URDF's own folder: its copy beside a result has no meshes)
    out.update({"stage": cell.stage is not None, "gravity": spec.gravity, "efforts": dict(cell.efforts)})
    if cell.track is not None:
        lim = cell.track.limits
        out["track"] = {
            "range": [lim.lower, lim.upper],
            "max_speed": lim.max_speed,
            "max_effort": lim.max_effort,
            "mass": cell.track.carriage.mass,
            "axis": cell.track.axis,
        }
    body = cell.tool.body
    out["tool"] = {"mass": body.mass, "com": body.com, "inertia": body.inertia, "tcp": cell.tool.tcp}
    if cell.overrides:
        out["links"] = {k: {"mass": b.mass, "com": b.com, "inertia": b.inertia} for k, b in cell.overrides.items()}
    return out


__all__ = ["CELLS", "cell_data", "is_cell", "read_cell"]
