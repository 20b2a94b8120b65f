"""What a receding-horizon run applied, and its typed statistics."""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

import numpy as np


@dataclass
class RunStats:
    """Counts and times of a run's solves, for its summary (summary.json keys in brackets)."""

    status: Counter = field(default_factory=Counter)  # the solver's word for how each solved step ended [solver_status]
    retried: int = 0  # warm solves that failed and were retried from a cold guess [retried_steps]
    fallback_steps: list[int] = field(default_factory=list)  # steps that applied a fallback plan [fallback_steps]
    unconverged_steps: list[int] = field(default_factory=list)  # ... an unconverged iterate [unconverged_steps]
    step_seconds: list[float] = field(default_factory=list)  # wall time of each solved step [step_ms]
    step_cpu_seconds: list[float] = field(default_factory=list)  # its CPU time (not changed by sharing the cores)
    iterations: list[int] = field(default_factory=list)  # the solver's iterations of each solved step
    rest_relaxed: int = 0  # times the rest requirement was moved later to stay feasible [rest_relaxed]
    barrier_retried: int = 0  # steps with a warm solve redone with IPOPT's adaptive barrier [barrier_retried_steps]
    fallback_cold_starts: int = 0  # steps after a fallback, solved from a cold guess only [fallback_cold_starts]
    infeasible_waited: int = 0  # fallback steps applied unsolved after an infeasible step [infeasible_waited_steps]
    end_checked: int = 0  # Newton-step plans converged before they fixed the end time (sMPPO) [rti_end_checks]
    end_phase_followed: int = 0  # steps that applied the end phase's plan without a solve [end_phase_followed_steps]
    end_phase_start: dict = field(default_factory=dict)  # the end phase's first step: when, both costs, which kept
    end_phase_seconds: dict = field(default_factory=dict)  # [s] the end phase's solves: its first step's, all
    # the solver's own counts (real-time iterations'), and its KKT factorisation's order
    solver: dict[str, int | str] = field(default_factory=dict)


@dataclass
class RecedingRun:
    """What the loop applied, interval by interval, and how the run ended."""

    states: list[np.ndarray] = field(default_factory=list)  # (d+1, nx) per applied interval: its start, then the points
    torques: list[np.ndarray] = field(default_factory=list)  # (n_torques, nu) per applied interval
    applied_energy: list[float] = field(default_factory=list)  # [J] each applied interval's drive energy
    path_end_time: float | None = None  # [s] when the path was done (None: not within the run)
    at_rest: bool = False
    settle_time: float = 0.0  # [s] after the path's end until at rest (or the settle limit)
    interrupted: bool = False  # Ctrl-C: the loop stopped after the last applied step
    failed: str = ""  # why the loop stopped with nothing sane to apply
    stopped: str = ""  # why the task ended the run early (the path not done), or ""
    stats: RunStats = field(default_factory=RunStats)


__all__ = ["RecedingRun", "RunStats"]
