"""What every horizon solver gives the receding-horizon loop: a :class:`Solution` with a
:class:`SolveStatus`, through the :class:`HorizonSolver` protocol (``solvers/registry.py`` lists
the implementations; the settings' ``solver`` choices come from it)."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

if TYPE_CHECKING:
    from poseopt.ocp.horizon_nlp import HorizonNLP


class SolveStatus(Enum):
    """How a solve ended, as the loop needs to know it."""

    CONVERGED = "converged"  # the NLP solved to the solver's tolerance
    NEWTON_STEP = "newton step"  # real-time iterations: Newton steps near enough to the optimum to apply
    INFEASIBLE = "infeasible"  # the solver found the NLP (locally) infeasible
    FAILED = "failed"  # no solution (an iteration or time limit, ...); the last iterate may be applied
    ABANDONED = "abandoned"  # no usable iterate (a NaN of the NLP's functions, an exception)


@dataclass
class Solution:
    """One solve's primal and dual values and how it ended.

    ``detail`` is the solver's own word for it (IPOPT's return status, ``RTI_Step``), which the
    run's summary counts (``solver_status``).
    """

    x: np.ndarray
    lam_x: np.ndarray
    lam_g: np.ndarray
    status: SolveStatus
    detail: str
    iterations: int
    seconds: float
    stats: dict[str, Any] = field(default_factory=dict)
    barrier_retried: bool = False  # a warm solve with IPOPT's monotone barrier failed and was redone adaptively
    feasible_intervals: int | None = None  # leading intervals that meet the constraints (None: all; see rti.py)

    @property
    def success(self) -> bool:
        """A plan to apply and to warm-start from."""
        return self.status in (SolveStatus.CONVERGED, SolveStatus.NEWTON_STEP)

    @property
    def applicable(self) -> bool:
        """Finite, and an iterate the solver ended on (not one it abandoned)."""
        return self.status is not SolveStatus.ABANDONED and bool(np.all(np.isfinite(self.x)))


class HorizonSolver(Protocol):
    """A solver of a :class:`~poseopt.ocp.horizon_nlp.HorizonNLP` for the receding-horizon loop."""

    nlp: HorizonNLP

    def solve(
        self,
        guess: np.ndarray,
        p: np.ndarray,
        lbx: np.ndarray,
        ubx: np.ndarray,
        lam_x: np.ndarray | None = None,
        lam_g: np.ndarray | None = None,
    ) -> Solution:
        """One step's solve: warm-started from ``guess`` and the multipliers where given, else cold."""
        ...

    def polish(
        self, guess: np.ndarray, p: np.ndarray, lbx: np.ndarray, ubx: np.ndarray, lam_x: np.ndarray, lam_g: np.ndarray
    ) -> Solution:
        """A converged solve (IPOPT's) from an unconverged point and its multipliers."""
        ...

    def firm_up(self, plan: Solution, converge: bool = False) -> Solution | None:
        """A plan the loop is about to fall back on (or, with ``converge``, to decide something
        by its tail) replaced by a converged one; None where there is nothing to firm up."""
        ...

    def counters(self) -> dict[str, int]:
        """The solver's own counts for the run's summary (empty for IPOPT)."""
        ...


__all__ = ["HorizonSolver", "SolveStatus", "Solution"]
