"""TOML tables validated into typed values: getters that raise one-line errors naming the file,
the dotted field and what is allowed, and :func:`read_settings`, which checks a table against a
settings class's declarations (``config/settings.py``)."""

from __future__ import annotations

import dataclasses
import math
import typing
from collections.abc import Mapping
from typing import Any

from poseopt.config.files import Origin
from poseopt.errors import ScenarioError


class Table:
    """A TOML table being validated: typed getters that raise one-line errors, unknown-key check."""

    def __init__(self, data: Any, path: str, origin: Origin) -> None:
        self.path, self.origin = path, origin
        if not isinstance(data, dict):
            self.fail("", f"must be a table, got {kind(data)}")
        self.data: dict = data
        self.used: set[str] = set()

    def fail(self, key: str, message: str) -> typing.NoReturn:
        dotted = f"{self.path}.{key}" if self.path and key else (self.path or key)
        raise ScenarioError(self.origin.file(dotted), dotted, message)

    def has(self, key: str) -> bool:
        return key in self.data

    def get(self, key: str, default: Any = None, required: bool = True) -> Any:
        self.used.add(key)
        if key not in self.data:
            if required and default is None:
                self.fail(key, "missing")
            return default
        return self.data[key]

    def number(
        self,
        key: str,
        default: float | None = None,
        *,
        gt: float | None = None,
        ge: float | None = None,
        le: float | None = None,
        unit: str = "",
    ) -> float:
        value = self.get(key, default)
        return self.check_number(key, value, gt=gt, ge=ge, le=le, unit=unit)

    def check_number(
        self,
        key: str,
        value: Any,
        *,
        gt: float | None = None,
        ge: float | None = None,
        le: float | None = None,
        unit: str = "",
    ) -> float:
        bounds = allowed(gt, ge, le, unit)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(key, f"must be a number{bounds}, got {kind(value)}")
        if not math.isfinite(value):
            self.fail(key, f"must be a finite number{bounds}, got {value}")
        if (
            (gt is not None and not value > gt)
            or (ge is not None and not value >= ge)
            or (le is not None and not value <= le)
        ):
            self.fail(key, f"must be{bounds}, got {value:g}")
        return float(value)

    def integer(self, key: str, default: int | None, *, ge: float | None, le: float | None = None) -> int:
        value = self.get(key, default)
        if isinstance(value, bool) or not isinstance(value, int):
            self.fail(key, f"must be an integer{allowed(None, ge, le, '')}, got {kind(value)}")
        return int(self.check_number(key, value, ge=ge, le=le))

    def string(self, key: str, default: str | None = None, choices: tuple[str, ...] | None = None) -> str:
        value = self.get(key, default)
        if not isinstance(value, str):
            self.fail(key, f"must be a string, got {kind(value)}")
        if choices is not None and value not in choices:
            self.fail(key, f"must be one of {', '.join(map(repr, choices))}, got {value!r}")
        return value

    def boolean(self, key: str, default: bool | None = None) -> bool:
        value = self.get(key, default)
        if not isinstance(value, bool):
            self.fail(key, f"must be true or false, got {kind(value)}")
        return value

    def vector(self, key: str, default: tuple | None = None, n: int = 2, unit: str = "m") -> tuple[float, ...]:
        value = self.get(key, default)
        if not isinstance(value, (list, tuple)) or len(value) != n:
            self.fail(key, f"must be a list of {n} numbers [{unit}], got {kind(value)}")
        return tuple(self.check_number(key, v, unit=unit) for v in value)

    def interval(self, key: str, unit: str) -> tuple[float, float]:
        lo, hi = self.vector(key, unit=unit)
        if not lo < hi:
            self.fail(key, f"must be [lower, upper] with lower < upper, got [{lo:g}, {hi:g}]")
        return lo, hi

    def table(self, key: str, required: bool = True) -> Table:
        value = self.get(key, {} if not required else None, required=required)
        return Table(value, f"{self.path}.{key}" if self.path else key, self.origin)

    def done(self) -> None:
        """Refuse keys no getter asked for."""
        unknown = [k for k in self.data if k not in self.used]
        if unknown:
            names = ", ".join(sorted(self.used)) or "none"
            self.fail(unknown[0], f"unknown key (allowed here: {names})")


def kind(value: Any) -> str:
    """What a value is, for error messages."""
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list):
        return f"a list of {len(value)}"
    if isinstance(value, str):
        return f"the string {value!r}"
    return f"{type(value).__name__} {value!r}"


def allowed(gt: float | None, ge: float | None, le: float | None, unit: str) -> str:
    """The allowed range, for error messages (" > 0 s", " >= 1 and <= 9", " [m]")."""
    parts = []
    if gt is not None:
        parts.append(f"> {gt:g}")
    if ge is not None:
        parts.append(f">= {ge:g}")
    if le is not None:
        parts.append(f"<= {le:g}")
    text = " and ".join(parts)
    unit = f" {unit}" if unit and text else (f" [{unit}]" if unit else "")
    return f" {text}{unit}" if text else unit


def read_settings(
    cls: type,
    table: Table,
    defaults: Any = None,
    *,
    registries: Mapping[str, tuple[str, ...]] | None = None,
    bounds: Mapping[str, Mapping[str, float]] | None = None,
    **given: Any,
) -> Any:
    """An instance of the settings class ``cls`` from ``table``: every field checked against its
    declaration (type, bounds, choices), defaulting to ``defaults``' value (an instance of a base
    class) or else the declared default.

    Args:
        registries: the allowed values of fields whose choices come from a registry, by name.
        bounds: extra bounds per field (``{"dt": {"le": duration}}``), tightening the declared ones.
        given: values set by the caller (not read from the table).
    """
    hints = typing.get_type_hints(cls)
    registries, bounds = registries or {}, bounds or {}
    values: dict[str, Any] = dict(given)
    for f in dataclasses.fields(cls):
        if f.name in values:
            continue
        meta = {**f.metadata, **bounds.get(f.name, {})}
        if defaults is not None and hasattr(defaults, f.name):
            default = getattr(defaults, f.name)
        else:
            default = None if f.default is dataclasses.MISSING else f.default
        hint, unit = hints[f.name], meta.get("unit", "")
        limits = {k: meta.get(k) for k in ("gt", "ge", "le")}
        optional = type(None) in typing.get_args(hint)
        if optional:
            hint = next(a for a in typing.get_args(hint) if a is not type(None))
            if table.get(f.name, None, required=False) is None:
                values[f.name] = default
                continue
        if hint is float:
            values[f.name] = table.number(f.name, default, unit=unit, **limits)
        elif hint is int:
            values[f.name] = table.integer(f.name, default, ge=limits["ge"], le=limits["le"])
        elif hint is bool:
            values[f.name] = table.boolean(f.name, default)
        elif hint is str:
            choices = meta.get("choices") or (registries[meta["registry"]] if meta.get("registry") else None)
            values[f.name] = table.string(f.name, default, choices=choices)
        elif typing.get_origin(hint) is tuple:
            values[f.name] = table.vector(f.name, default, n=len(typing.get_args(hint)), unit=unit or "-")
        else:  # pragma: no cover - a declaration this reader does not know
            raise TypeError(f"{cls.__name__}.{f.name}: unsupported setting type {hint}")
    return cls(**values)


__all__ = ["Table", "allowed", "kind", "read_settings"]
