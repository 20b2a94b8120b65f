"""A sweep file: a scenario, methods and axes of scenario fields; every combination a case.

```toml
scenario = "cell.toml"            # a built-in name or a scenario file (relative to this file)
methods = ["mppo", "smppo"]
[axes]
"timing.duration" = [20.0, 30.0, 45.0]
"methods.smppo.finish" = ["duration"]

[[group]]                         # more cases: its own methods (default: the sweep's) and axes
methods = ["smppo"]
axes = { "methods.smppo.feed_weight" = [100.0, 400.0, 1600.0] }
```

Each case is a scenario file of its own, written into its folder: ``base`` the sweep's scenario,
and the case's values of the axes as the tables their dotted names say.  An axis of a method's
settings that another method does not read (``methods.smppo.*`` for C) does not multiply that
method's cases, and a case that two groups give is run once.  Every axis value is checked by
loading the scenario with it before anything runs, so a bad one is one line naming the sweep
file and the axis.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import tomli_w

from poseopt.config.files import BUILTIN
from poseopt.errors import ScenarioError
from poseopt.methods.registry import METHODS
from poseopt.path.sources import PATH_SOURCES

FILE_FIELDS = {f"path.{s.key}" for s in PATH_SOURCES.values() if s.file}  # values relative to the sweep file


@dataclass(frozen=True)
class Case:
    """One run of one method on one variant of the scenario."""

    name: str  # its folder under DIR/cases
    method: str
    values: dict[str, Any]  # axis (dotted name) -> value, as the sweep file writes it
    data: dict[str, Any]  # the case's scenario file (base + the values as tables)


@dataclass(frozen=True)
class Group:
    """Every combination of its axes' values, for each of its methods."""

    methods: tuple[str, ...]
    axes: dict[str, list[Any]]
    where: str = "axes"  # its table in the sweep file


@dataclass(frozen=True)
class Sweep:
    source: str  # the sweep file
    scenario: str  # the base: a built-in name or an absolute path
    groups: tuple[Group, ...]

    @property
    def axes(self) -> dict[str, list[Any]]:
        """Every axis of every group, in the order written, with all its values."""
        out: dict[str, list[Any]] = {}
        for group in self.groups:
            for name, values in group.axes.items():
                out.setdefault(name, []).extend(v for v in values if v not in out.get(name, []))
        return out

    def cases(self) -> list[Case]:
        out: list[Case] = []
        seen = set()
        for group in self.groups:
            names = list(group.axes)
            for combo in itertools.product(*(group.axes[n] for n in names)):
                for method in group.methods:
                    values = {n: v for n, v in zip(names, combo) if METHODS[method].reads(n)}
                    key = json.dumps([method, values], sort_keys=True, default=str)
                    if key in seen:
                        continue
                    seen.add(key)
                    data = case_data(self.scenario, values, Path(self.source).parent)
                    name = f"{len(out):03d}-{method}-{hashlib.sha256(key.encode()).hexdigest()[:8]}"
                    out.append(Case(name, method, values, {"name": name, **data}))
        return out


def case_data(scenario: str, values: dict[str, Any], folder: Path) -> dict[str, Any]:
    """The scenario file of a case: ``base`` and the values nested by their dotted names."""
    data: dict[str, Any] = {"base": scenario}
    for name, value in values.items():
        if name in FILE_FIELDS and isinstance(value, str):
            value = str((folder / value).resolve())
        table = data
        *parents, key = name.split(".")
        for part in parents:
            table = table.setdefault(part, {})
        table[key] = value
    return data


def write_case_file(data: dict[str, Any], path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(tomli_w.dumps(data))


def read_sweep(path: str | Path) -> Sweep:
    """Read and check a sweep file; every problem is a one-line :class:`ScenarioError`."""
    file = Path(path)
    name = str(file)
    try:
        data = tomllib.loads(file.read_bytes().decode("utf-8"))
    except FileNotFoundError:
        raise ScenarioError(name, "", "no such sweep file") from None
    except (OSError, UnicodeDecodeError) as err:
        raise ScenarioError(name, "", f"cannot read as a UTF-8 TOML file ({err})") from None
    except tomllib.TOMLDecodeError as err:
        raise ScenarioError(name, "", f"malformed TOML: {err}") from None
    unknown = sorted(set(data) - {"scenario", "methods", "axes", "group"})
    if unknown:
        raise ScenarioError(name, unknown[0], "unknown key (allowed: scenario, methods, axes, group)")
    scenario = data.get("scenario")
    if not isinstance(scenario, str):
        raise ScenarioError(
            name, "scenario", f"must be a built-in name ({', '.join(BUILTIN)}) or a file, got {scenario!r}"
        )
    if scenario not in BUILTIN:
        target = (file.parent / scenario).resolve()
        if not target.is_file():
            raise ScenarioError(name, "scenario", f"no such scenario file {scenario!r} (relative to the sweep file)")
        scenario = str(target)
    methods = _methods(name, "methods", data.get("methods"))
    extra = data.get("group", [])
    if not isinstance(extra, list) or not all(isinstance(g, dict) for g in extra):
        raise ScenarioError(name, "group", "must be tables [[group]] with methods and axes")
    groups = []
    if "axes" in data or not extra:
        groups.append(Group(methods, _axes(name, "axes", data.get("axes", {}))))
    for i, table in enumerate(extra):
        where = f"group[{i}]"
        unknown = sorted(set(table) - {"methods", "axes"})
        if unknown:
            raise ScenarioError(name, f"{where}.{unknown[0]}", "unknown key (allowed: methods, axes)")
        if "axes" not in table:
            raise ScenarioError(name, f"{where}.axes", "missing: a group is its axes (and methods)")
        group_methods = _methods(name, f"{where}.methods", table["methods"]) if "methods" in table else methods
        groups.append(Group(group_methods, _axes(name, f"{where}.axes", table["axes"]), f"{where}.axes"))
    return Sweep(name, scenario, tuple(groups))


def _methods(name: str, where: str, methods: Any) -> tuple[str, ...]:
    if not isinstance(methods, list) or not methods or any(m not in METHODS for m in methods):
        raise ScenarioError(name, where, f"must be a non-empty list of {', '.join(METHODS)}, got {methods!r}")
    if len(set(methods)) != len(methods):
        raise ScenarioError(name, where, f"lists a method twice: {methods!r}")
    return tuple(methods)


def _axes(name: str, where: str, axes: Any) -> dict[str, list[Any]]:
    if not isinstance(axes, dict):
        raise ScenarioError(name, where, f"must be a table of dotted field names, got {axes!r}")
    for axis, values in axes.items():
        if not isinstance(values, list) or not values:
            raise ScenarioError(name, f'{where}."{axis}"', f"must be a non-empty list of values, got {values!r}")
    return dict(axes)


def check_axes(sweep: Sweep, folder: Path) -> None:
    """Load the scenario with each axis value alone: a bad value is one line naming the axis."""
    from poseopt.config.loader import load_scenario

    for group, axis, value in ((g, a, v) for g in sweep.groups for a, vs in g.axes.items() for v in vs):
        case = folder / "check.toml"
        write_case_file(case_data(sweep.scenario, {axis: value}, Path(sweep.source).parent), case)
        try:
            load_scenario(case)
        except ScenarioError as err:
            where = err.field if err.file == str(case) else f"{err.file}: {err.field}"
            raise ScenarioError(
                sweep.source, f'{group.where}."{axis}"', f"the value {value!r}: {where}: {err.message}"
            ) from None
        finally:
            case.unlink(missing_ok=True)


__all__ = ["Case", "Group", "Sweep", "case_data", "check_axes", "read_sweep", "write_case_file"]
