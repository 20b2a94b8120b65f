"""The exceptions poseopt raises on purpose.

Every error a user can cause carries enough context for a one-line message: the file, the
field and what is allowed.  The CLI prints ``str(error)`` and exits with the error's code (2 for
bad input, 1 for a solver failure).
"""

from __future__ import annotations


class PoseoptError(Exception):
    """Base class of every error poseopt raises on purpose."""

    exit_code = 2


class ScenarioError(PoseoptError):
    """A scenario or waypoint file is malformed or out of range."""

    def __init__(self, file: str, field: str, message: str) -> None:
        self.file, self.field, self.message = file, field, message
        where = f"{file}: {field}" if field else file
        super().__init__(f"{where}: {message}")


class FeasibilityError(PoseoptError):
    """The task cannot be done by the robot (unreachable point, joint limits, ...)."""


class SolverError(PoseoptError):
    """A numerical method failed; the message says with which status and what was saved.

    Exit code 1: not the user's input (2), but not a result either."""

    exit_code = 1
