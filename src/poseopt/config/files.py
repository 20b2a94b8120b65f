"""Scenario files: read TOML, follow ``base`` chains, merge, and remember which file each value
came from (so that errors name the right file)."""

from __future__ import annotations

import copy
import tomllib
from importlib import resources
from pathlib import Path

from poseopt.errors import ScenarioError
from poseopt.path.sources import PATH_SOURCES

BUILTIN = ("paper", "kr210", "kr210-stage")  # the built-in scenarios (src/poseopt/scenarios/NAME.toml)


class Origin:
    """Which file each dotted key came from."""

    def __init__(self) -> None:
        self.files: dict[str, str] = {}

    def record(self, data: dict, label: str, prefix: str = "") -> None:
        for key, value in data.items():
            dotted = f"{prefix}{key}"
            self.files[dotted] = label
            if isinstance(value, dict):
                self.record(value, label, dotted + ".")

    def update(self, other: Origin) -> None:
        self.files.update(other.files)

    def file(self, dotted: str) -> str:
        """The file the key ``dotted`` (or the nearest table above it) came from."""
        while dotted:
            if dotted in self.files:
                return self.files[dotted]
            dotted = dotted.rpartition(".")[0]
        return next(iter(self.files.values()), "scenario")


def builtin_label(name: str) -> str:
    return f"{name} (built-in)"


def load_chain(ref: str, seen: tuple[str, ...] = ()) -> tuple[dict, Origin]:
    """Read one file (a built-in name or a path) and, recursively, its ``base``; merged, with
    provenance.  Files named by a path source (``[path] waypoints``) are made relative to the
    file that names them.

    Raises:
        ScenarioError: a missing or unreadable file, malformed TOML, a bad or cyclic ``base``.
    """
    if ref in BUILTIN:
        label, folder = builtin_label(ref), None
        text = resources.files("poseopt.scenarios").joinpath(f"{ref}.toml").read_text()
    else:
        path = Path(ref)
        label = str(path)
        if not path.exists():
            known = ", ".join(BUILTIN)
            raise ScenarioError(label, "", f"no such file, and not a built-in scenario ({known})")
        try:
            text = path.read_bytes().decode("utf-8")
        except (OSError, UnicodeDecodeError) as err:
            raise ScenarioError(label, "", f"cannot read as a UTF-8 TOML file ({err})") from None
        folder = path.parent
    if label in seen:
        raise ScenarioError(label, "base", "scenario bases form a cycle")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ScenarioError(label, "", f"malformed TOML: {err}") from None
    robot_table = data.get("robot")
    if isinstance(robot_table, dict) and folder is not None:
        for key in ("urdf", "meshes"):  # a 3-D arm's URDF and its meshes' folder, relative to this file
            if isinstance(robot_table.get(key), str):
                robot_table[key] = str(folder / robot_table[key])
    path_table = data.get("path")
    if isinstance(path_table, dict) and folder is not None:
        for source in PATH_SOURCES.values():
            if source.file and isinstance(path_table.get(source.key), str):
                path_table[source.key] = str(folder / path_table[source.key])  # relative to this file
    base = data.pop("base", None)
    own = Origin()
    own.record(data, label)
    if base is None:
        return data, own
    if not isinstance(base, str):
        raise ScenarioError(label, "base", f"must be a scenario name or a TOML path, got {base!r}")
    base_ref = base if base in BUILTIN or folder is None else str(folder / base)
    merged, origin = load_chain(base_ref, seen + (label,))
    merge(merged, data)
    origin.update(own)
    return merged, origin


def merge(into: dict, over: dict) -> None:
    """Deep-merge ``over`` into ``into``: tables merge key by key, other values replace.  A path
    source set in ``over`` that differs from the base's replaces the whole ``[path]`` table (the
    base's options were for its source: a G-code part gets its own default blend tolerance, not
    the reference's); a G-code program also drops the base's ``[timing]`` (its default law is the
    program's own feed, not the base's 45 s), and another ``[timing] law`` drops the base's options
    of its law."""
    if isinstance(over.get("path"), dict) and isinstance(into.get("path"), dict):
        chosen = {s.key for s in PATH_SOURCES.values() if s.key in over["path"]}
        if chosen and chosen != {s.key for s in PATH_SOURCES.values() if s.key in into["path"]}:
            into["path"].clear()  # another source: the base's options were its source's
            if "gcode" in chosen:  # a program brings its own feeds: the base's timing law was for its path
                into.pop("timing", None)
    timing, base_timing = over.get("timing"), into.get("timing")
    if isinstance(timing, dict) and isinstance(base_timing, dict) and "law" in timing:
        if timing["law"] != base_timing.get("law", "ramped"):
            base_timing.clear()  # another timing law: the base's keys were the options of its own
    for key, value in over.items():
        if isinstance(value, dict) and isinstance(into.get(key), dict):
            merge(into[key], value)
        else:
            into[key] = copy.deepcopy(value)


__all__ = ["BUILTIN", "Origin", "builtin_label", "load_chain", "merge"]
