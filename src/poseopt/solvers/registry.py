"""The horizon solvers by name: the ``solver`` setting's choices and how the loop gets one."""

from __future__ import annotations

from poseopt.ocp.horizon_nlp import HorizonNLP
from poseopt.solvers.base import HorizonSolver
from poseopt.solvers.ipopt import SUCCESS, IpoptSolver
from poseopt.solvers.rti import RTI_STATUS, RealTimeIteration

SOLVERS: dict[str, type] = {
    "ipopt": IpoptSolver,  # every warm step converged by IPOPT
    "rti": RealTimeIteration,  # real-time iterations on warm steps, IPOPT where they fall back (the default)
}
OK_DETAILS = (*SUCCESS, RTI_STATUS)  # the solvers' words for a step that found its plan


def horizon_solver(nlp: HorizonNLP) -> HorizonSolver:
    """The solver the NLP's settings name."""
    return SOLVERS[nlp.settings.solver](nlp)


__all__ = ["OK_DETAILS", "SOLVERS", "horizon_solver"]
