"""poseopt: energy-optimal joint trajectories for redundant machining robots.

After "Model predictive pose optimization for energy efficient robotic machining".
"""

__version__ = "0.5.7"

from poseopt.api import Result, run  # noqa: E402
from poseopt.config.loader import load_scenario  # noqa: E402
from poseopt.config.scenario import Scenario  # noqa: E402
from poseopt.errors import FeasibilityError, PoseoptError, ScenarioError, SolverError  # noqa: E402
from poseopt.report.files import write_result  # noqa: E402

__all__ = [
    "FeasibilityError",
    "PoseoptError",
    "Result",
    "Scenario",
    "ScenarioError",
    "SolverError",
    "__version__",
    "load_scenario",
    "run",
    "write_result",
]
