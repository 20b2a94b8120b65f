"""Scenario files: load TOML, merge onto a base scenario, validate into typed objects.

A scenario names a built-in scenario (``"paper"``) or a TOML file.  A file may start with
``base = "paper"`` (or the path of another TOML file) and then lists only what it changes:
tables merge key by key, values replace.  Every problem is a one-line :class:`ScenarioError`
naming the file the offending value came from, the dotted field and what is allowed.
"""
from __future__ import annotations

import copy
import dataclasses
import hashlib
import json
import math
import tomllib
from dataclasses import dataclass, field
from functools import cached_property
from importlib import resources
from pathlib import Path
from typing import Any

from poseopt.errors import ScenarioError
from poseopt.model import BodySpec, ChainSpec, DriveModel, JointSpec, Robot, build_robot, reduced_robot
from poseopt.path import RampedFeed, ReferencePath, iso9283_waypoints, read_waypoints

BUILTIN = ("paper",)
_REFERENCE_KEYS = ("reference", "spacing", "center", "cube_edge")


# --------------------------------------------------------------------------- typed settings
@dataclass(frozen=True)
class IKSettings:
    """Method A, the iterative pseudo-inverse IK of eq. (4.4)."""

    dt: float = 0.001  # [s] sample time
    alpha: float = 1.0  # step size alpha_0 in (0, 1]
    tol: float = 1e-10  # [m] residual that ends the iteration
    max_iter: int = 50  # k_max per sample


@dataclass(frozen=True)
class EnergyIKSettings:
    """Method B, the energy IK of eq. (4.15) (see methods/ik.py for the step)."""

    dt: float = 0.001  # [s] sample time
    alpha: float = 1.0  # step size alpha_0 of the primary task, in (0, 1]
    k0: float = 2.0  # [1/s] rate at which the pose relaxes towards the nullspace minimum of w
    speed_fraction: float = 0.5  # nullspace motion uses at most this share of each joint's max speed
    accel_time: float = 0.5  # [s] nullspace speed may change by speed_fraction*max_speed per accel_time
    range_margin: float = 0.02  # share of each joint range kept clear of the limits by the nullspace motion
    tol: float = 1e-10  # [m]
    max_iter: int = 50


@dataclass(frozen=True)
class MPPOSettings:
    """Method C, model predictive pose optimisation (eq. 5.8-5.15)."""

    h: float = 0.025  # [s] collocation interval
    horizon: int = 65  # N_h intervals
    degree: int = 4  # n_c, Lagrange polynomial degree on Radau points
    formulation: str = "collocated"  # "collocated" (a torque per collocation point) | "paper" (eq. 5.8-5.14)
    terminal_cost: str = "energy"  # "energy": holding power x hold time - stored energy; "stored"; "none"
    terminal_hold_time: float = 2.0  # [s] longest the terminal pose counts as held; 0: the remaining path time
    end_credit: str = "none"  # energy stored at the task's end: "none" (E, the paper's objective) | "stored"
    # (counted as recovered: the credit stays on to the end, the run minimises E - dV)
    torque_smoothing: float = 1e-3  # [J] weight of sum ((tau_next - tau) / max_effort)^2
    rest_after: float = 0.0  # [s] after the path's end, joints must be at rest from this delay on
    settle_limit: float = 2.0  # [s] longest the run may go on after the path's end to come to rest
    tol: float = 1e-5  # IPOPT's (overall, scaled) tolerance; 1e-6: ~15 iterations a step instead of ~11 (docs/performance.md)
    constr_viol_tol: float = 1e-6  # IPOPT's tolerance on the constraints: servo residual in mm, dynamics / max effort
    max_iter: int = 200  # IPOPT iterations per step
    max_step_time: float = 30.0  # [s] IPOPT's CPU time per step (CPU: independent of the machine's load)
    cold_max_iter: int = 3000  # IPOPT iterations for a cold start (the first step, retries)
    cold_max_time: float = 300.0  # [s] IPOPT's CPU time for a cold start
    shift: str = "insert"  # warm start's new interval: "insert" before the horizon's ending | "repeat" the last one
    # | "extend" (the repeated one moved on, on the path); see HorizonNLP.shift
    warm_mu_strategy: str = "monotone"  # IPOPT's barrier update on warm starts: "adaptive" | "monotone" (docs/performance.md)
    warm_mu_init: float = 1e-6  # IPOPT's first barrier parameter on warm starts
    kkt_regularization: str = "always"  # IPOPT's constraint-block regularisation: "always" (perturb_always_cd) | "as-needed"
    solver: str = "rti"  # warm steps: "rti" (real-time iterations, methods/rti.py; IPOPT where they fall
    # back, for cold starts and the end phase) | "ipopt" (every warm step converged by IPOPT to tol)
    rti_max_iter: int = 5  # "rti": Newton steps per warm step at most (then IPOPT, if not near enough)
    rti_dual_tol: float = 1e-4  # "rti": a step is applied only once its stationarity residual is <= this
    # (max |grad f + J'lam - z_l + z_u| in the NLP's units: the cost in 1/100 J, the constraints
    # as scaled for IPOPT; but for the horizon's last 8 intervals; 0: the constraints alone decide)
    end_phase_start: str = "best"  # the end phase's first step: "best" of its warm and a cold solve | "warm" only
    end_phase: str = "follow"  # after it: "follow" its plan (the whole rest of the task) | "resolve" every step
    infeasible_retry_every: int = 4  # [steps] after a step found infeasible while a fallback plan is
    # applied, solve again only every this many steps (1: every step); the plan's intervals meanwhile
    derivatives: str = "compiled"  # the NLP's derivatives: "compiled" (one interval's as C code, where a C
    # compiler is found, else interpreted; methods/compiled.py) | "interpreted" (CasADi's interpreter); the same values


@dataclass(frozen=True)
class SMPPOSettings(MPPOSettings):
    """Method D, sMPPO (eq. 6.1-6.10): MPPO with the timing law s(t) optimised too.

    Every MPPO setting applies (``[methods.smppo]`` starts from ``[methods.mppo]``'s values, but
    for ``rti_max_iter`` and ``rti_dual_tol``, whose defaults are D's own unless ``[methods.mppo]``
    sets either; and the time caps per step, at most D's), plus:
    """

    feed_weight: float = 400.0  # [W s^2/m^2] lambda of eq. (6.10), on the feed sd^2 (not s^2)
    feed_min: float = 0.0  # [m/s] bounds on the feed sd (spec: 0 <= sd <= 0.4 m/s)
    feed_max: float = 0.4
    progress_weight: float | None = None  # [J/m] each metre of path left after the horizon; None:
    #                                       the holding power at the current pose / feed_max
    max_duration: float = 90.0  # [s] the run stops (and says so) if the path is not done by then;
    #                             default: twice the longer of the reference duration and L / feed_max
    max_step_time: float = 5.0  # [s] IPOPT's CPU time per step (a step that stalls falls back, as in C)
    stall_time: float = 3.0  # [s] a feed below 1 mm/s this long, short of the path's end, stops the run
    cold_max_time: float = 30.0  # [s] a cold retry's CPU time (a stalling step was seen to take minutes)
    # D's own defaults for these two, unless [methods.mppo] sets either or [methods.smppo] sets them:
    # Newton steps applied once the constraints are met, no stationarity check (D's runs did not
    # drift without it: within 0.11 % of IPOPT's energy in every reference run, at 22 instead of
    # 52 ms a step; docs/performance.md)
    rti_max_iter: int = 2
    rti_dual_tol: float = 0.0


@dataclass(frozen=True)
class Scenario:
    """A validated scenario: the robot, drives, path, timing law and method settings."""

    name: str
    description: str
    source: str  # the file it was read from, or "built-in"
    chain: ChainSpec
    drives: DriveModel  # one entry per joint of the full chain
    path: ReferencePath
    timing: RampedFeed
    start: dict[str, float]  # joints fixed at the start pose
    ik: IKSettings
    energy_ik: EnergyIKSettings
    mppo: MPPOSettings
    smppo: SMPPOSettings
    data: dict[str, Any] = field(repr=False, compare=False)  # the merged TOML, for reports

    @cached_property
    def robot(self) -> Robot:
        """The full robot (5 joints on the reference scenario)."""
        return build_robot(self.chain)

    @cached_property
    def reduced_robot(self) -> Robot:
        """The robot without its additional kinematics (3 joints on the reference scenario)."""
        return reduced_robot(self.chain)

    def drives_for(self, robot: Robot) -> DriveModel:
        """The drive model of the joints ``robot`` has."""
        return self.drives.subset([self.chain.names.index(n) for n in robot.names])

    @property
    def digest(self) -> str:
        """A hash of the merged scenario data (and the waypoints) and of the methods' settings as
        they apply, defaults included, stable across runs: a result computed with other defaults
        (another version's) is not the same result."""
        settings = repr((self.ik, self.energy_ik, self.mppo, self.smppo))
        text = json.dumps(self.data, sort_keys=True, default=str) + repr(self.path.waypoints.tobytes()) + settings
        return hashlib.sha256(text.encode()).hexdigest()[:16]


def _mppo_settings(c: _Table, m: MPPOSettings, cls: type = MPPOSettings, **extra: Any) -> Any:
    """The MPPO settings of a ``[methods.mppo]``-like table, each defaulting to ``m``'s."""
    return cls(
        h=c.number("h", m.h, gt=0.0, le=1.0, unit="s"),
        horizon=c.integer("horizon", m.horizon, ge=1, le=5000),
        degree=c.integer("degree", m.degree, ge=1, le=9),
        formulation=c.string("formulation", m.formulation, choices=("collocated", "paper")),
        terminal_cost=c.string("terminal_cost", m.terminal_cost, choices=("energy", "stored", "none")),
        terminal_hold_time=c.number("terminal_hold_time", m.terminal_hold_time, ge=0.0, unit="s"),
        end_credit=c.string("end_credit", m.end_credit, choices=("none", "stored")),
        torque_smoothing=c.number("torque_smoothing", m.torque_smoothing, ge=0.0, unit="J"),
        rest_after=c.number("rest_after", m.rest_after, ge=0.0, unit="s"),
        settle_limit=c.number("settle_limit", m.settle_limit, ge=0.0, unit="s"),
        tol=c.number("tol", m.tol, gt=0.0),
        constr_viol_tol=c.number("constr_viol_tol", m.constr_viol_tol, gt=0.0),
        max_iter=c.integer("max_iter", m.max_iter, ge=1, le=100_000),
        max_step_time=c.number("max_step_time", m.max_step_time, gt=0.0, unit="s"),
        cold_max_iter=c.integer("cold_max_iter", m.cold_max_iter, ge=1, le=1_000_000),
        cold_max_time=c.number("cold_max_time", m.cold_max_time, gt=0.0, unit="s"),
        shift=c.string("shift", m.shift, choices=("insert", "repeat", "extend")),
        warm_mu_strategy=c.string("warm_mu_strategy", m.warm_mu_strategy, choices=("monotone", "adaptive")),
        warm_mu_init=c.number("warm_mu_init", m.warm_mu_init, gt=0.0, le=1.0),
        kkt_regularization=c.string("kkt_regularization", m.kkt_regularization, choices=("always", "as-needed")),
        solver=c.string("solver", m.solver, choices=("ipopt", "rti")),
        rti_max_iter=c.integer("rti_max_iter", m.rti_max_iter, ge=1, le=100),
        rti_dual_tol=c.number("rti_dual_tol", m.rti_dual_tol, ge=0.0),
        end_phase_start=c.string("end_phase_start", m.end_phase_start, choices=("best", "warm")),
        end_phase=c.string("end_phase", m.end_phase, choices=("follow", "resolve")),
        derivatives=c.string("derivatives", m.derivatives, choices=("compiled", "interpreted")),
        infeasible_retry_every=c.integer("infeasible_retry_every", m.infeasible_retry_every, ge=1, le=1000),
        **extra,
    )


OWN_DEFAULTS = ("rti_max_iter", "rti_dual_tol")  # D's own defaults unless [methods.mppo] sets either


def _smppo_settings(c: _Table, mppo: MPPOSettings, length: float, duration: float,
                    set_in_mppo: frozenset[str] = frozenset()) -> SMPPOSettings:
    """``[methods.smppo]``: MPPO's settings (as ``[methods.mppo]`` gives them; ``set_in_mppo``:
    the keys that table sets) plus the time scaling."""
    d = SMPPOSettings
    feed_min = c.number("feed_min", d.feed_min, ge=0.0, unit="m/s")
    feed_max = c.number("feed_max", d.feed_max, gt=0.0, unit="m/s")
    if feed_max <= feed_min:
        c.fail("feed_max", f"must be > feed_min = {feed_min:g} m/s, got {feed_max:g}")
    progress = c.get("progress_weight", None, required=False)
    if progress is not None:
        progress = c.number("progress_weight", ge=0.0, unit="J/m")
    max_duration = c.number("max_duration", 2 * max(duration, length / feed_max), gt=0.0, unit="s")
    if max_duration < length / feed_max:
        c.fail("max_duration", f"must be >= the path at the highest feed, {length / feed_max:.3g} s, got {max_duration:g}")
    base = dataclasses.replace(mppo, max_step_time=min(mppo.max_step_time, d.max_step_time),
                               cold_max_time=min(mppo.cold_max_time, d.cold_max_time),
                               **({k: getattr(d, k) for k in OWN_DEFAULTS} if not set_in_mppo else {}))
    # (the two as a pair: a [methods.mppo] that sets either sets both for D)
    return _mppo_settings(c, base, SMPPOSettings, feed_weight=c.number("feed_weight", d.feed_weight, ge=0.0,
                                                                       unit="W s^2/m^2"),
                          feed_min=feed_min, feed_max=feed_max, progress_weight=progress, max_duration=max_duration,
                          stall_time=c.number("stall_time", d.stall_time, gt=0.0, unit="s"))


# --------------------------------------------------------------------------- loading
def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load a built-in scenario by name or a TOML file by path, merged and validated."""
    ref = str(name_or_path)
    data, origin = _load_chain(ref, seen=())
    label = f"{ref} (built-in)" if ref in BUILTIN else ref
    if origin.file("name") != label:  # a derived file is named after itself, not its base
        data["name"] = Path(ref).stem
        origin.files["name"] = label
    return _validate(data, origin, label)


def _builtin_text(name: str) -> str:
    return resources.files("poseopt.scenarios").joinpath(f"{name}.toml").read_text()


def _load_chain(ref: str, seen: tuple[str, ...]) -> tuple[dict, _Origin]:
    """Read one file (built-in or path), and recursively its ``base``; merge with provenance."""
    if ref in BUILTIN:
        label, text, folder = f"{ref} (built-in)", _builtin_text(ref), None
    else:
        path = Path(ref)
        label = str(path)
        if not path.exists():
            known = ", ".join(BUILTIN)
            raise ScenarioError(label, "", f"no such file, and not a built-in scenario ({known})")
        try:
            raw = path.read_bytes()
            text = raw.decode("utf-8")
        except (OSError, UnicodeDecodeError) as err:
            raise ScenarioError(label, "", f"cannot read as a UTF-8 TOML file ({err})") from None
        folder = path.parent
    if label in seen:
        raise ScenarioError(label, "base", "scenario bases form a cycle")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ScenarioError(label, "", f"malformed TOML: {err}") from None
    waypoints = data.get("path", {}).get("waypoints") if isinstance(data.get("path"), dict) else None
    if isinstance(waypoints, str) and folder is not None:
        data["path"]["waypoints"] = str(folder / waypoints)  # relative to the TOML file
    base = data.pop("base", None)
    own = _Origin()
    own.record(data, label)
    if base is None:
        return data, own
    if not isinstance(base, str):
        raise ScenarioError(label, "base", f"must be a scenario name or a TOML path, got {base!r}")
    base_ref = base if base in BUILTIN or folder is None else str(folder / base)
    merged, origin = _load_chain(base_ref, seen + (label,))
    _merge(merged, data)
    origin.update(own)
    return merged, origin


def _merge(into: dict, over: dict) -> None:
    """Deep-merge ``over`` into ``into``: tables merge key by key, other values replace."""
    if "path" in over and isinstance(over["path"], dict) and isinstance(into.get("path"), dict):
        # A user path replaces the built-in reference path and vice versa.
        if "waypoints" in over["path"]:
            for key in _REFERENCE_KEYS:
                into["path"].pop(key, None)
        if "reference" in over["path"]:
            into["path"].pop("waypoints", None)
    for key, value in over.items():
        if isinstance(value, dict) and isinstance(into.get(key), dict):
            _merge(into[key], value)
        else:
            into[key] = copy.deepcopy(value)


class _Origin:
    """Which file each dotted key came from, so errors name the right file."""

    def __init__(self) -> None:
        self.files: dict[str, str] = {}

    def record(self, data: dict, label: str, prefix: str = "") -> None:
        for key, value in data.items():
            dotted = f"{prefix}{key}"
            self.files[dotted] = label
            if isinstance(value, dict):
                self.record(value, label, dotted + ".")

    def update(self, other: _Origin) -> None:
        self.files.update(other.files)

    def file(self, dotted: str) -> str:
        while dotted:
            if dotted in self.files:
                return self.files[dotted]
            dotted = dotted.rpartition(".")[0]
        return next(iter(self.files.values()), "scenario")


# --------------------------------------------------------------------------- validation helpers
class _Table:
    """A TOML table being validated: typed getters that raise one-line errors, unknown-key check."""

    def __init__(self, data: Any, path: str, origin: _Origin) -> None:
        self.path, self.origin = path, origin
        if not isinstance(data, dict):
            self.fail("", f"must be a table, got {_kind(data)}")
        self.data: dict = data
        self.used: set[str] = set()

    def fail(self, key: str, message: str) -> None:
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

    def number(self, key: str, default: float | None = None, *, gt: float | None = None,
               ge: float | None = None, le: float | None = None, unit: str = "") -> float:
        value = self.get(key, default)
        return self.check_number(key, value, gt=gt, ge=ge, le=le, unit=unit)

    def check_number(self, key: str, value: Any, *, gt: float | None = None, ge: float | None = None,
                     le: float | None = None, unit: str = "") -> float:
        allowed = _allowed(gt, ge, le, unit)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(key, f"must be a number{allowed}, got {_kind(value)}")
        if not math.isfinite(value):
            self.fail(key, f"must be a finite number{allowed}, got {value}")
        if (gt is not None and not value > gt) or (ge is not None and not value >= ge) or (
            le is not None and not value <= le
        ):
            self.fail(key, f"must be{allowed}, got {value:g}")
        return float(value)

    def integer(self, key: str, default: int, *, ge: int, le: int | None = None) -> int:
        value = self.get(key, default)
        if isinstance(value, bool) or not isinstance(value, int):
            self.fail(key, f"must be an integer{_allowed(None, ge, le, '')}, got {_kind(value)}")
        return int(self.check_number(key, value, ge=ge, le=le))

    def string(self, key: str, default: str | None = None, choices: tuple[str, ...] | None = None) -> str:
        value = self.get(key, default)
        if not isinstance(value, str):
            self.fail(key, f"must be a string, got {_kind(value)}")
        if choices is not None and value not in choices:
            self.fail(key, f"must be one of {', '.join(map(repr, choices))}, got {value!r}")
        return value

    def vector(self, key: str, default: tuple | None = None, n: int = 2, unit: str = "m") -> tuple[float, ...]:
        value = self.get(key, default)
        if not isinstance(value, (list, tuple)) or len(value) != n:
            self.fail(key, f"must be a list of {n} numbers [{unit}], got {_kind(value)}")
        return tuple(self.check_number(key, v, unit=unit) for v in value)

    def interval(self, key: str, unit: str) -> tuple[float, float]:
        lo, hi = self.vector(key, unit=unit)
        if not lo < hi:
            self.fail(key, f"must be [lower, upper] with lower < upper, got [{lo:g}, {hi:g}]")
        return lo, hi

    def table(self, key: str, required: bool = True) -> _Table:
        value = self.get(key, {} if not required else None, required=required)
        return _Table(value, f"{self.path}.{key}" if self.path else key, self.origin)

    def done(self) -> None:
        unknown = [k for k in self.data if k not in self.used]
        if unknown:
            allowed = ", ".join(sorted(self.used)) or "none"
            self.fail(unknown[0], f"unknown key (allowed here: {allowed})")


def _kind(value: Any) -> str:
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list):
        return f"a list of {len(value)}"
    if isinstance(value, str):
        return f"the string {value!r}"
    return f"{type(value).__name__} {value!r}"


def _allowed(gt: float | None, ge: float | None, le: float | None, unit: str) -> str:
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


# --------------------------------------------------------------------------- validation
def _validate(data: dict, origin: _Origin, label: str) -> Scenario:
    top = _Table(data, "", origin)
    name = top.string("name", "scenario")
    description = top.string("description", "")
    chain = _chain(top.table("robot"))
    drives = _drives(top.table("drives"), chain)
    path = _path(top.table("path"))
    timing_table = top.table("timing")
    duration = timing_table.number("duration", gt=0.0, unit="s")
    ramp = timing_table.number("ramp", 1.0, gt=0.0, unit="s")
    if duration < 2 * ramp:
        timing_table.fail("duration", f"must be >= 2 ramps = {2 * ramp:g} s, got {duration:g}")
    timing_table.done()
    start = _start(top.table("start", required=False), chain)
    methods = top.table("methods", required=False)
    ik_table = methods.table("ik", required=False)
    ik = IKSettings(
        dt=ik_table.number("dt", IKSettings.dt, gt=0.0, le=duration, unit="s"),
        alpha=ik_table.number("alpha", IKSettings.alpha, gt=0.0, le=1.0),
        tol=ik_table.number("tol", IKSettings.tol, gt=0.0, unit="m"),
        max_iter=ik_table.integer("max_iter", IKSettings.max_iter, ge=1, le=10_000),
    )
    ik_table.done()
    b = methods.table("energy-ik", required=False)
    d = EnergyIKSettings
    energy_ik = EnergyIKSettings(
        dt=b.number("dt", d.dt, gt=0.0, le=duration, unit="s"),
        alpha=b.number("alpha", d.alpha, gt=0.0, le=1.0),
        k0=b.number("k0", d.k0, ge=0.0, unit="1/s"),
        speed_fraction=b.number("speed_fraction", d.speed_fraction, gt=0.0, le=1.0),
        accel_time=b.number("accel_time", d.accel_time, gt=0.0, unit="s"),
        range_margin=b.number("range_margin", d.range_margin, ge=0.0, le=0.45),
        tol=b.number("tol", d.tol, gt=0.0, unit="m"),
        max_iter=b.integer("max_iter", d.max_iter, ge=1, le=10_000),
    )
    b.done()
    c = methods.table("mppo", required=False)
    mppo = _mppo_settings(c, MPPOSettings())
    set_in_mppo = frozenset(k for k in OWN_DEFAULTS if c.has(k))
    c.done()
    c = methods.table("smppo", required=False)
    smppo = _smppo_settings(c, mppo, path.length, duration, set_in_mppo)
    c.done()
    methods.done()
    top.done()
    return Scenario(
        name=name,
        description=description,
        source=label,
        chain=chain,
        drives=drives,
        path=path,
        timing=RampedFeed(length=path.length, duration=duration, ramp=ramp),
        start=start,
        ik=ik,
        energy_ik=energy_ik,
        mppo=mppo,
        smppo=smppo,
        data=data,
    )


def _chain(robot: _Table) -> ChainSpec:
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
                name=name, kind=kind, origin=j.vector("origin", (0.0, 0.0)), lower=lower, upper=upper,
                max_speed=j.number("max_speed", gt=0.0, unit=speed_unit),
                max_effort=j.number("max_effort", gt=0.0, unit=effort_unit),
                axis=axis, axis_frame=axis_frame,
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
                name=name, joint=None if joint == "base" else joint,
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


def _drives(table: _Table, chain: ChainSpec) -> DriveModel:
    def per_joint(key: str, default: float, *, gt: float | None = None, ge: float | None = None) -> tuple:
        value = table.get(key, default)
        if isinstance(value, dict):
            sub = _Table(value, f"{table.path}.{key}", table.origin)
            base = sub.number("default", default, gt=gt, ge=ge)
            out = tuple(sub.number(n, base, gt=gt, ge=ge) for n in chain.names)
            sub.done()
            return out
        return (table.check_number(key, value, gt=gt, ge=ge),) * len(chain.joints)

    drives = DriveModel(ka=per_joint("ka", 1e-5, ge=0.0), kb=per_joint("kb", 1.0, ge=0.0),
                        gear=per_joint("gear", 1.0, gt=0.0))
    table.done()
    return drives


def _path(table: _Table) -> ReferencePath:
    if table.has("waypoints") and table.has("reference"):
        table.fail("waypoints", "set either path.waypoints or path.reference, not both")
    if table.has("waypoints"):
        file = table.string("waypoints")
        if not Path(file).is_file():  # (the file's own problems are read_waypoints', naming it and the line)
            what = "a folder" if Path(file).is_dir() else "no such file"
            table.fail("waypoints", f"must name a waypoint CSV file (header x,y), got {file!r}: {what}")
        points = read_waypoints(Path(file))
        source = file
    else:
        table.string("reference", choices=("iso9283",))
        spacing = table.number("spacing", 0.01, gt=0.0, le=1.0, unit="m")
        center = table.vector("center", (1.8, 1.0))
        edge = table.number("cube_edge", 1.0, gt=0.0, unit="m")
        points = iso9283_waypoints(center, edge, spacing)
        source = "iso9283"
    table.done()
    return ReferencePath.from_waypoints(points, source=source)


def _start(table: _Table, chain: ChainSpec) -> dict[str, float]:
    q = table.get("q", {}, required=False)
    sub = _Table(q, f"{table.path}.q", table.origin)
    fixed = {}
    for j in chain.joints:
        if sub.has(j.name):
            fixed[j.name] = sub.number(j.name)
            if not j.lower <= fixed[j.name] <= j.upper:
                sub.fail(j.name, f"must be within the joint range [{j.lower:g}, {j.upper:g}], got {fixed[j.name]:g}")
    sub.done()
    table.done()
    return fixed
