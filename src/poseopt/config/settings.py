"""The methods' settings, each declared once: default, unit, bounds, choices and meaning.

A setting is a dataclass field made by :func:`setting`; the scenario loader validates a TOML
table against the fields' metadata (``config/loader.py``), so a bound or a choice written here is
the one a scenario file is checked against, and ``docs/scenarios.md`` lists the same table.  The
algorithms take these frozen dataclasses and never read TOML themselves.

Choices that come from a registry (the solvers of ``solvers/registry.py``) name it
(``registry="solvers"``); the loader resolves the name.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

REQUIRED: Any = dataclasses.MISSING  # a setting without a default must be given


def setting(
    default: Any = REQUIRED,
    unit: str = "",
    *,
    gt: float | None = None,
    ge: float | None = None,
    le: float | None = None,
    choices: tuple[str, ...] | None = None,
    registry: str | None = None,
    doc: str = "",
) -> Any:
    """A settings field: its default (``REQUIRED``: none), unit, bounds (``gt``: >, ``ge``: >=,
    ``le``: <=), allowed strings (``choices``, or the name of the ``registry`` they come from) and
    a one-line meaning (``doc``)."""
    meta = {"unit": unit, "gt": gt, "ge": ge, "le": le, "choices": choices, "registry": registry, "doc": doc}
    if default is REQUIRED:
        return dataclasses.field(metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def settings_table(cls: type, base: type | None = None, registries: dict[str, tuple[str, ...]] | None = None) -> str:
    """A Markdown table of a settings class's declarations (key, default, unit, allowed, meaning),
    as docs/scenarios.md lists them; with ``base``, only the settings ``cls`` adds or redeclares;
    ``registries``: the choices of the settings that take theirs from a registry."""
    inherited = {f.name: f for f in dataclasses.fields(base)} if base else {}
    rows = ["| key | default | unit | allowed | meaning |", "|---|---|---|---|---|"]
    for f in dataclasses.fields(cls):
        if f.name in inherited and inherited[f.name].default == f.default:
            continue
        meta = f.metadata
        bounds = [f"{op} {meta[k]:g}" for k, op in (("gt", ">"), ("ge", ">="), ("le", "<=")) if meta.get(k) is not None]
        choices = meta.get("choices") or ((registries or {}).get(meta["registry"]) if meta.get("registry") else None)
        if f.type == "bool":
            choices = ("true", "false")
        allowed = (
            ", ".join(f"`{c}`" for c in choices) if isinstance(choices, tuple) else (choices or " and ".join(bounds))
        )
        default = (
            "(required)" if f.default is REQUIRED else f"`{_toml(f.default)}`" if f.default is not None else "unset"
        )
        rows.append(f"| `{f.name}` | {default} | {meta.get('unit', '')} | {allowed} | {meta.get('doc', '')} |")
    return "\n".join(rows)


def _toml(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, tuple):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    return f"{value:g}" if isinstance(value, float) else str(value)


@dataclass(frozen=True)
class IKSettings:
    """Method A, the iterative pseudo-inverse IK of eq. (4.4)."""

    dt: float = setting(0.001, "s", gt=0.0, doc="sample time (at most the task's duration)")
    alpha: float = setting(1.0, gt=0.0, le=1.0, doc="step size alpha_0 of eq. (4.4)")
    tol: float = setting(1e-10, "m", gt=0.0, doc="residual |e_k| that ends the iteration, eq. (4.5)")
    max_iter: int = setting(50, ge=1, le=10_000, doc="k_max, iterations per sample")


@dataclass(frozen=True)
class EnergyIKSettings:
    """Method B, the energy IK of eq. (4.15) (``ik/energy.py``)."""

    dt: float = setting(0.001, "s", gt=0.0, doc="sample time (at most the task's duration)")
    alpha: float = setting(1.0, gt=0.0, le=1.0, doc="step size alpha_0 of the primary task")
    k0: float = setting(2.0, "1/s", ge=0.0, doc="rate at which the pose relaxes towards the nullspace minimum of w")
    speed_fraction: float = setting(
        0.5, gt=0.0, le=1.0, doc="share of each joint's max speed the nullspace motion may use"
    )
    accel_time: float = setting(0.5, "s", gt=0.0, doc="time in which the nullspace speed may change by its cap")
    range_margin: float = setting(
        0.02, ge=0.0, le=0.45, doc="outer share of each joint range where a barrier pushes back"
    )
    tol: float = setting(1e-10, "m", gt=0.0, doc="residual that ends the iteration")
    max_iter: int = setting(50, ge=1, le=10_000, doc="iterations per sample")


@dataclass(frozen=True)
class MPPOSettings:
    """Method C, model predictive pose optimisation (eq. 5.8-5.15): the transcription, the
    horizon solver and the receding-horizon loop."""

    # the horizon NLP (ocp/)
    h: float = setting(0.025, "s", gt=0.0, le=1.0, doc="collocation interval")
    horizon: int = setting(65, ge=1, le=5000, doc="N_h, intervals per horizon")
    degree: int = setting(4, ge=1, le=9, doc="n_c, Lagrange polynomial degree on Radau points")
    formulation: str = setting(
        "collocated",
        choices=("collocated", "paper"),
        doc="a torque and the servo constraint at every collocation point, or eq. 5.8-5.14",
    )
    terminal_cost: str = setting(
        "energy",
        choices=("energy", "stored", "none"),
        doc="holding power x hold time - stored energy; the stored energy only; none",
    )
    terminal_hold_time: float = setting(
        2.0, "s", ge=0.0, doc="longest the terminal pose counts as held; 0: the remaining path time"
    )
    objective: str = setting(
        "spent",
        choices=("spent", "paper"),
        doc="minimise the energy spent, E - dV (what is stored at the task's end is not spent), "
        "or the paper's E (ending low earns what it regenerates)",
    )
    cyclic: bool = setting(
        False, doc="the task ends at rest in its start pose (a closed path), a cycle that can repeat"
    )
    torque_smoothing: float = setting(1e-3, "J", ge=0.0, doc="weight of sum ((tau_next - tau) / max_effort)^2")
    loss_floor: float = setting(
        10.0,
        "W",
        ge=0.0,
        doc="the cost counts each drive's copper loss at its max effort as at least this (E does not)",
    )
    derivatives: str = setting(
        "compiled",
        choices=("compiled", "interpreted"),
        doc="one interval's derivatives as C code (where a C compiler is found) or interpreted",
    )
    # the receding-horizon loop (mpc/)
    rest_after: float = setting(
        0.0, "s", ge=0.0, doc="joints at rest at the interval ends this long after the path's end"
    )
    settle_limit: float = setting(2.0, "s", ge=0.0, doc="longest the run goes on after the path's end to come to rest")
    shift: str = setting(
        "insert",
        choices=("insert", "repeat", "extend"),
        doc="the warm start's new interval: inserted before the last two, the last repeated, or extended",
    )
    end_phase_start: str = setting(
        "best",
        choices=("best", "warm"),
        doc="the end phase's first step: the better of a warm and a cold solve, or warm only",
    )
    end_phase_margin: float = setting(
        1.0,
        "J",
        ge=0.0,
        doc="the end phase's cold plan is kept only where its cost is lower than the warm one's by more than this",
    )
    end_phase: str = setting(
        "follow", choices=("follow", "resolve"), doc="after that step: follow its plan to the end, or solve every step"
    )
    infeasible_retry_every: int = setting(
        4, "steps", ge=1, le=1000, doc="after an infeasible step, solve again only every this many steps"
    )
    # the horizon solver (solvers/)
    solver: str = setting(
        "rti", registry="solvers", doc="warm steps by real-time iterations (IPOPT where they fall back) or by IPOPT"
    )
    tol: float = setting(1e-5, gt=0.0, doc="IPOPT's overall (scaled) tolerance")
    constr_viol_tol: float = setting(
        1e-6, gt=0.0, doc="constraint tolerance: servo residual in mm, dynamics per max effort"
    )
    max_iter: int = setting(200, ge=1, le=100_000, doc="IPOPT iterations per warm step")
    max_step_time: float = setting(
        600.0, "s", gt=0.0, doc="IPOPT's CPU time per warm step: a safety net (a step is limited by max_iter)"
    )
    cold_max_iter: int = setting(3000, ge=1, le=1_000_000, doc="IPOPT iterations for a cold start")
    cold_max_time: float = setting(
        1800.0, "s", gt=0.0, doc="IPOPT's CPU time for a cold start: a safety net (limited by cold_max_iter)"
    )
    warm_mu_strategy: str = setting(
        "monotone", choices=("monotone", "adaptive"), doc="IPOPT's barrier update on warm starts"
    )
    warm_mu_init: float = setting(
        1e-6, gt=0.0, le=1.0, doc="IPOPT's first barrier parameter on warm starts (with solver = rti: at least rti_mu)"
    )
    kkt_regularization: str = setting(
        "always", choices=("always", "as-needed"), doc="IPOPT's constraint-block regularisation (perturb_always_cd)"
    )
    rti_max_iter: int = setting(5, ge=1, le=100, doc="real-time iterations: Newton steps per warm step at most")
    rti_dual_tol: float = setting(
        1e-4, ge=0.0, doc="real-time iterations: largest stationarity residual of an applied step; 0: unchecked"
    )
    rti_mu: float = setting(
        1e-6,
        gt=0.0,
        le=1e-2,
        doc="real-time iterations: the barrier parameter of their Newton steps, where their IPOPT solves stop too",
    )


# D's own defaults of these, unless [methods.mppo] sets either (then both are C's for D too)
SMPPO_OWN_DEFAULTS = ("rti_max_iter", "rti_dual_tol")


@dataclass(frozen=True)
class SMPPOSettings(MPPOSettings):
    """Method D, sMPPO (eq. 6.1-6.10): MPPO with the timing law s(t) optimised too.

    ``[methods.smppo]`` starts from ``[methods.mppo]``'s values, but for SMPPO_OWN_DEFAULTS, plus
    the time scaling below.
    """

    feed_weight: float = setting(400.0, "W s^2/m^2", ge=0.0, doc="lambda of eq. (6.10), on the feed sd^2")
    feed_min: float = setting(0.0, "m/s", ge=0.0, doc="lower bound on the feed sd")
    feed_max: float = setting(0.4, "m/s", gt=0.0, doc="upper bound on the feed sd (above feed_min)")
    progress_weight: float | None = setting(
        None,
        "J/m",
        ge=0.0,
        doc="what each metre of path left after the horizon costs; "
        "unset: the holding power at the current pose / feed_max",
    )
    max_duration: float | None = setting(
        None,
        "s",
        gt=0.0,
        doc="the run stops (and says so) if the path is not done by then; "
        "unset: twice the longer of the duration and L / feed_max",
    )
    stall_time: float = setting(
        3.0, "s", gt=0.0, doc="a feed below 1 mm/s this long, short of the path's end, stops the run"
    )
    finish: str = setting(
        "free",
        choices=("free", "duration"),
        doc='"free": the paper\'s D, its feed reward decides when the path is done; '
        '"duration": done by [timing] duration, with the least energy',
    )
    rti_max_iter: int = setting(2, ge=1, le=100, doc="real-time iterations: Newton steps per warm step at most")
    rti_dual_tol: float = setting(
        0.0, ge=0.0, doc="real-time iterations: largest stationarity residual of an applied step; 0: unchecked"
    )


__all__ = [
    "REQUIRED",
    "SMPPO_OWN_DEFAULTS",
    "EnergyIKSettings",
    "IKSettings",
    "MPPOSettings",
    "SMPPOSettings",
    "settings_table",
    "setting",
]
