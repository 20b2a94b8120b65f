"""What the receding-horizon loop asks of a task: the timing law fixed (C, ``fixed_timing.py``)
or optimised (D, ``scaled_timing.py``)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol

import numpy as np

if TYPE_CHECKING:
    from poseopt.ik.common import IKTerms
    from poseopt.ocp.horizon_nlp import HorizonNLP


class HorizonTask(Protocol):
    """One task for :class:`~poseopt.mpc.loop.RecedingHorizon`."""

    max_steps: int

    def step(
        self, x: np.ndarray, t0: float, u_prev: np.ndarray, plan: np.ndarray | None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The NLP's parameters and bounds (p, lbx, ubx) for the horizon from t0 in state x."""
        ...

    def cold_guess(self, terms: IKTerms, x: np.ndarray, t0: float) -> np.ndarray:
        """A guess for the horizon from t0 without a previous plan."""
        ...

    def extend(self, terms: IKTerms, plan: np.ndarray, t0: float) -> np.ndarray:
        """The shifted plan with its new last interval on the path (``shift = "extend"``)."""
        ...

    def relax(self, t0: float) -> bool:
        """Loosen what made this step infeasible (rest required later), if anything."""
        ...

    def path_done(self, x: np.ndarray, t: float) -> bool: ...

    def ends_within(self, t0: float) -> bool:
        """Whether the task's end -- rest required -- lies within the horizon from t0 (as
        :meth:`step` last set it up): the end phase."""
        ...

    def fixes_end(self, x: np.ndarray, plan: np.ndarray) -> bool:
        """Whether :meth:`step` with this plan fixes the end time (a plan's tail decides it)."""
        ...

    def rest_control(self, x: np.ndarray) -> np.ndarray:
        """The control that holds the robot at rest in state x."""
        ...

    def speeds(self, x: np.ndarray) -> np.ndarray:
        """Everything that must be zero at rest."""
        ...

    def applied(self, states: np.ndarray, controls: np.ndarray, t: float) -> str:
        """Told of every applied interval; a reason to stop the run early, or ""."""
        ...


def interval_energy(nlp: HorizonNLP, states: np.ndarray, controls: np.ndarray, part: int = 0) -> float:
    """Radau quadrature over one interval, with the torques applied, of P_w (``part`` 0; 1: P_loss, 2: P_mech)."""
    n, d = nlp.n, nlp.d
    total = 0.0
    for j in range(1, d + 1):
        tau = controls[j - 1] if nlp.n_torques == d else controls[0]
        total += nlp.settings.h * nlp.colloc.B[j - 1] * float(nlp.drives.power(tau[:n], states[j, n : 2 * n])[part])
    return total


__all__ = ["HorizonTask", "interval_energy"]
