"""A scenario written back as TOML: every field, defaults included (``scenario.toml`` in every
result folder; ``poseopt run DIR/scenario.toml ...`` reproduces the result)."""

from __future__ import annotations

import dataclasses
from typing import Any

import tomli_w

from poseopt.config.cell import cell_data
from poseopt.config.scenario import Scenario


def _plain(value: Any) -> Any:
    """TOML's types: tuples as lists, tables as dicts, None left out (TOML has no null)."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items() if v is not None}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


def scenario_data(scenario: Scenario, files: dict[str, str] | None = None) -> dict[str, Any]:
    """The scenario as TOML data that loads back into the same scenario.  ``files`` maps the path
    source's file (``[path] waypoints``) to the name it is written under (a copy beside the TOML)."""
    drives, names = scenario.drives, scenario.joint_names
    path = {k: (files or {}).get(v, v) if isinstance(v, str) else v for k, v in scenario.path_spec.items()}
    settings = {"ik": scenario.ik, "energy-ik": scenario.energy_ik, "mppo": scenario.mppo, "smppo": scenario.smppo}
    task = {}
    if scenario.cell is not None:
        robot = cell_data(scenario.cell, (files or {}).get(scenario.cell.cell.source))
        task = {"task": {"orientation": scenario.cell.orientation}}
    else:
        robot = _chain_data(scenario.chain)
    return _plain(
        {
            "name": scenario.name,
            "description": scenario.description,
            "robot": robot,
            **task,
            "drives": {k: dict(zip(names, getattr(drives, k), strict=True)) for k in ("ka", "kb", "gear")},
            "path": path,
            "timing": dict(scenario.timing_spec),
            "start": {"q": dict(scenario.start)},
            "methods": {name: dataclasses.asdict(s) for name, s in settings.items()},
        }
    )


def _chain_data(chain) -> dict[str, Any]:
    """``[robot]`` of the planar chain."""
    joints = {}
    for j in chain.joints:
        joint: dict[str, Any] = {
            "type": j.kind,
            "origin": j.origin,
            "range": [j.lower, j.upper],
            "max_speed": j.max_speed,
            "max_effort": j.max_effort,
        }
        if j.kind == "prismatic":
            joint.update({"axis": j.axis, "axis_frame": j.axis_frame})
        joints[j.name] = joint
    bodies = {
        b.name: {"joint": b.joint or "base", "mass": b.mass, "com": b.com, "inertia": b.inertia} for b in chain.bodies
    }
    return {
        "gravity": chain.gravity,
        "tcp": chain.tcp,
        "additional_joints": chain.additional_joints,
        "joints": joints,
        "bodies": bodies,
    }


def scenario_toml(scenario: Scenario, files: dict[str, str] | None = None) -> str:
    """:func:`scenario_data` as TOML text, with a header saying what it is."""
    head = (
        f"# The merged scenario {scenario.name!r} (from {scenario.source}), every field with its value as "
        "it applied.\n# `poseopt run scenario.toml --method METHOD --out DIR` reproduces the result.\n"
    )
    return head + tomli_w.dumps(scenario_data(scenario, files))


__all__ = ["scenario_data", "scenario_toml"]
