"""Load a scenario: TOML files merged onto their bases (``config/files.py``), validated into a
:class:`~poseopt.config.scenario.Scenario`.

Every problem is a one-line :class:`~poseopt.errors.ScenarioError` naming the file the offending
value came from, the dotted field and what is allowed.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import numpy as np

from poseopt.config.cell import is_cell, read_cell
from poseopt.config.files import BUILTIN, Origin, builtin_label, load_chain
from poseopt.config.scenario import Scenario
from poseopt.config.settings import SMPPO_OWN_DEFAULTS, EnergyIKSettings, IKSettings, MPPOSettings, SMPPOSettings
from poseopt.config.tables import Table, read_settings
from poseopt.model.cells import CellSpec
from poseopt.model.drives import DriveModel
from poseopt.model.planar import BodySpec, ChainSpec, JointSpec
from poseopt.model.urdf import moving_joints
from poseopt.path.sources import PATH_SOURCES
from poseopt.path.spline import ReferencePath
from poseopt.path.timing import TIMING_LAWS, TimingLaw
from poseopt.path.tool_path import Frame, ToolPath, read_tool_path
from poseopt.solvers.registry import SOLVERS

REGISTRIES = {"solvers": tuple(SOLVERS)}  # the registries settings take their choices from


def load_scenario(name_or_path: str | Path) -> Scenario:
    """A built-in scenario by name, or a TOML file by path, merged onto its bases and validated.

    Raises:
        ScenarioError: anything wrong with the files or their values (one line: file, field, what is allowed).
    """
    ref = str(name_or_path)
    data, origin = load_chain(ref)
    label = builtin_label(ref) if ref in BUILTIN else ref
    if origin.file("name") != label:  # a derived file is named after itself, not its base
        data["name"] = Path(ref).stem
        origin.files["name"] = label
    return _validate(data, origin, label)


def _validate(data: dict, origin: Origin, label: str) -> Scenario:
    top = Table(data, "", origin)
    name = top.string("name", "scenario")
    description = top.string("description", "")
    robot = top.table("robot")
    cell = read_cell(robot) if is_cell(robot) else None
    task = top.table("task", required=False)
    if cell is not None:
        cell = dataclasses.replace(cell, orientation=task.string("orientation", "axis", choices=("axis", "full")))
    elif task.has("orientation"):
        task.fail("orientation", "is for a 3-D robot ([robot] cell or urdf); a planar robot's task is its TCP")
    task.done()
    chain = _chain(robot) if cell is None else None
    joints = _joint_ranges(chain, cell)
    drives = _drives(top.table("drives"), list(joints))
    path, path_spec = _path(top.table("path"), spatial=cell is not None)
    timing, timing_spec = _timing(top.table("timing", required=False), path)
    start = _start(top.table("start", required=False), joints)
    methods = top.table("methods", required=False)
    duration = {"le": timing.duration}  # a sample time longer than the task samples nothing
    table = methods.table("ik", required=False)
    ik = read_settings(IKSettings, table, bounds={"dt": duration})
    table.done()
    table = methods.table("energy-ik", required=False)
    energy_ik = read_settings(EnergyIKSettings, table, bounds={"dt": duration})
    table.done()
    table = methods.table("mppo", required=False)
    mppo = read_settings(MPPOSettings, table, registries=REGISTRIES)
    set_in_mppo = any(table.has(k) for k in SMPPO_OWN_DEFAULTS)
    _check_cyclic(table, mppo, path)
    table.done()
    table = methods.table("smppo", required=False)
    smppo = _smppo(table, mppo, path.length, timing.duration, set_in_mppo)
    _check_cyclic(table, smppo, path)  # (where it is [methods.mppo]'s, that table's check has passed)
    table.done()
    methods.done()
    top.done()
    return Scenario(
        name=name,
        description=description,
        source=label,
        chain=chain,
        drives=drives,
        path=path,
        timing=timing,
        start=start,
        path_spec=path_spec,
        timing_spec=timing_spec,
        ik=ik,
        energy_ik=energy_ik,
        mppo=mppo,
        smppo=smppo,
        data=data,
        cell=cell,
    )


def _smppo(table: Table, mppo: MPPOSettings, length: float, duration: float, set_in_mppo: bool) -> SMPPOSettings:
    """``[methods.smppo]``: MPPO's settings as ``[methods.mppo]`` gives them (D's own defaults of
    SMPPO_OWN_DEFAULTS unless that table sets either), plus the time scaling."""
    own = SMPPOSettings
    base = dataclasses.replace(mppo, **({} if set_in_mppo else {k: getattr(own, k) for k in SMPPO_OWN_DEFAULTS}))
    settings = read_settings(SMPPOSettings, table, base, registries=REGISTRIES)
    if settings.feed_max <= settings.feed_min:
        table.fail("feed_max", f"must be > feed_min = {settings.feed_min:g} m/s, got {settings.feed_max:g}")
    shortest = length / settings.feed_max  # [s] the path at the highest feed
    if settings.finish == "duration" and duration < shortest:
        table.fail("finish", f'"duration" needs timing.duration >= L / feed_max = {shortest:.3g} s, got {duration:g}')
    if settings.max_duration is None:
        settings = dataclasses.replace(settings, max_duration=2 * max(duration, shortest))
    elif settings.max_duration < shortest:
        table.fail(
            "max_duration", f"must be >= the path at the highest feed, {shortest:.3g} s, got {settings.max_duration:g}"
        )
    return settings


CLOSED_TOL = 1e-6  # [m] a path whose end is this close to its start is closed


def _check_cyclic(table: Table, settings: MPPOSettings, path: ReferencePath) -> None:
    """``cyclic``: the task ends at rest in its start pose, so the path must end where it starts,
    and the formulation must come to rest (the paper's does not)."""
    if not settings.cyclic:
        return
    gap = float(np.linalg.norm(path.position(path.length) - path.position(0.0)))
    if gap > CLOSED_TOL:
        table.fail(
            "cyclic",
            f"needs a closed path (one that ends where it starts), but this one ends {gap:.4g} m from its start",
        )
    if settings.formulation == "paper":
        table.fail("cyclic", 'needs formulation = "collocated": the paper\'s formulation never comes to rest')


def _chain(robot: Table) -> ChainSpec:
    gravity = robot.number("gravity", 9.81, ge=0.0, unit="m/s^2")
    tcp = robot.vector("tcp", (0.0, 0.0))
    joints_table = robot.table("joints")
    if not joints_table.data:
        joints_table.fail("", "needs at least one joint")
    joints = []
    for name in joints_table.data:
        j = joints_table.table(name)
        kind = j.string("type", choices=("revolute", "prismatic"))
        unit, speed_unit, effort_unit = ("m", "m/s", "N") if kind == "prismatic" else ("rad", "rad/s", "N m")
        lower, upper = j.interval("range", unit)
        axis, axis_frame = (1.0, 0.0), "world"
        if kind == "prismatic":
            axis = j.vector("axis", unit="-")
            if abs(math.hypot(*axis) - 1.0) > 1e-6:
                j.fail("axis", f"must be a unit vector, got [{axis[0]:g}, {axis[1]:g}]")
            axis_frame = j.string("axis_frame", "world", choices=("world", "local"))
        joints.append(
            JointSpec(
                name=name,
                kind=kind,
                origin=j.vector("origin", (0.0, 0.0)),
                lower=lower,
                upper=upper,
                max_speed=j.number("max_speed", gt=0.0, unit=speed_unit),
                max_effort=j.number("max_effort", gt=0.0, unit=effort_unit),
                axis=axis,
                axis_frame=axis_frame,
            )
        )
        j.done()
    names = [j.name for j in joints]
    for i, j in enumerate(joints):  # a revolute joint needs a link of non-zero length after it
        if j.kind != "revolute":
            continue
        nxt = joints[i + 1].origin if i + 1 < len(joints) else tcp
        where = f"joints.{names[i + 1]}.origin" if i + 1 < len(joints) else "tcp"
        if math.hypot(*nxt) <= 0.0:
            robot.fail(where, f"link length after revolute joint {j.name!r} must be > 0 m, got 0")
    bodies_table = robot.table("bodies")
    if not bodies_table.data:
        bodies_table.fail("", "needs at least one body")
    bodies = []
    for name in bodies_table.data:
        b = bodies_table.table(name)
        joint = b.string("joint", choices=tuple(names) + ("base",))
        bodies.append(
            BodySpec(
                name=name,
                joint=None if joint == "base" else joint,
                mass=b.number("mass", gt=0.0, unit="kg"),
                com=b.vector("com", (0.0, 0.0)),
                inertia=b.number("inertia", 0.0, ge=0.0, unit="kg m^2"),
            )
        )
        b.done()
    additional = robot.get("additional_joints", [], required=False)
    if not isinstance(additional, list) or any(a not in names for a in additional):
        robot.fail("additional_joints", f"must be a list of joint names from {names}, got {additional!r}")
    if len(names) - len(additional) < 2:
        robot.fail("additional_joints", "the robot without them needs at least 2 joints for a planar TCP task")
    robot.done()
    return ChainSpec(tuple(joints), tuple(bodies), tcp=tcp, gravity=gravity, additional_joints=tuple(additional))


def _joint_ranges(chain: ChainSpec | None, cell: CellSpec | None) -> dict[str, tuple[float, float]]:
    """Every joint's range, by name in the robot's order."""
    if cell is not None:
        return {name: (lim.lower, lim.upper) for name, _, lim in moving_joints(cell.urdf)}
    return {j.name: (j.lower, j.upper) for j in chain.joints}


def _drives(table: Table, names: list[str]) -> DriveModel:
    def per_joint(key: str, default: float, *, gt: float | None = None, ge: float | None = None) -> tuple:
        value = table.get(key, default)
        if isinstance(value, dict):
            sub = Table(value, f"{table.path}.{key}", table.origin)
            base = sub.number("default", default, gt=gt, ge=ge)
            out = tuple(sub.number(n, base, gt=gt, ge=ge) for n in names)
            sub.done()
            return out
        return (table.check_number(key, value, gt=gt, ge=ge),) * len(names)

    drives = DriveModel(
        ka=per_joint("ka", 1e-5, ge=0.0), kb=per_joint("kb", 1.0, ge=0.0), gear=per_joint("gear", 1.0, gt=0.0)
    )
    table.done()
    return drives


def _path(table: Table, spatial: bool = False) -> tuple[ReferencePath | ToolPath, dict[str, Any]]:
    """The path of the one source ``[path]`` selects (``path/sources.py``), with its options; for a
    3-D cell laid into the workpiece frame ``[path] frame`` (a ToolPath: a 3-D waypoint CSV as it
    is, a planar path in the frame's x-y plane, the tool axis the frame's -z)."""
    frame = _frame(table) if spatial else None
    if not spatial and table.has("frame"):
        table.fail("frame", "places a path for a 3-D robot ([robot] cell or urdf); this robot is planar")
    chosen = [s for s in PATH_SOURCES.values() if table.has(s.key)]
    if len(chosen) > 1:
        table.fail(
            chosen[0].key,
            f"set one of {' or '.join(f'path.{s.key}' for s in chosen)}, "
            f"not {'both' if len(chosen) == 2 else 'several'}",
        )
    if not chosen:
        table.fail("", f"needs one of {', '.join(s.key for s in PATH_SOURCES.values())}")
    source = chosen[0]
    value = table.string(source.key, choices=source.choices)
    if source.file and not Path(value).is_file():  # (the file's own problems are the reader's: it names the line)
        what = "a folder" if Path(value).is_dir() else "no such file"
        table.fail(source.key, f"must name {source.what}, got {value!r}: {what}")
    options = read_settings(source.options, table)
    table.done()
    spec = {source.key: value, **dataclasses.asdict(options)}
    if frame is None:
        return source.build(value, options), spec
    spec["frame"] = {"origin": list(frame.origin), "rpy": list(frame.rpy)}
    if source.key == "waypoints" and _header(value)[:3] == ["x", "y", "z"]:
        if options.blend_tolerance > 0.0:
            table.fail("blend_tolerance", "blends planar corners; a 3-D waypoint CSV is splined as given (0)")
        return read_tool_path(Path(value), frame), spec
    return ToolPath.in_frame(source.build(value, options), frame), spec


def _frame(table: Table) -> Frame:
    """``[path] frame = { origin = [x, y, z], rpy = [roll, pitch, yaw] }``, the workpiece frame in the world."""
    sub = table.table("frame", required=False)
    frame = Frame(sub.vector("origin", (0.0, 0.0, 0.0), n=3), sub.vector("rpy", (0.0, 0.0, 0.0), n=3, unit="rad"))
    sub.done()
    return frame


def _header(file: str) -> list[str]:
    """The first line of a CSV, split at commas and stripped (empty where it cannot be read)."""
    try:
        with open(file, encoding="utf-8") as f:
            return [c.strip().lower() for c in f.readline().split(",")]
    except (OSError, UnicodeDecodeError):
        return []


def _timing(table: Table, path: ReferencePath) -> tuple[TimingLaw, dict[str, Any]]:
    """The timing law ``[timing] law`` selects (``path/timing.py``, default "ramped"), with its options."""
    default = "feed" if path.layout is not None and path.layout.kind == "gcode" else "ramped"
    law = table.string("law", default, choices=tuple(TIMING_LAWS))
    options = read_settings(TIMING_LAWS[law], table)
    problem = options.problem(path) if hasattr(options, "problem") else None
    if problem is not None:
        table.fail(*problem)
    table.done()
    return options.build(path), {"law": law, **dataclasses.asdict(options)}


def _start(table: Table, joints: dict[str, tuple[float, float]]) -> dict[str, float]:
    q = table.get("q", {}, required=False)
    sub = Table(q, f"{table.path}.q", table.origin)
    fixed = {}
    for name, (lower, upper) in joints.items():
        if sub.has(name):
            fixed[name] = sub.number(name)
            if not lower <= fixed[name] <= upper:
                sub.fail(name, f"must be within the joint range [{lower:g}, {upper:g}], got {fixed[name]:g}")
    sub.done()
    table.done()
    return fixed


__all__ = ["REGISTRIES", "load_scenario"]
