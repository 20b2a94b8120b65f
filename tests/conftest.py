from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import poseopt
from poseopt.scenario import Scenario

SHORT_PATH = "x,y\n1.40,0.70\n1.55,0.70\n1.70,0.70\n1.70,0.85\n1.70,1.00\n"


@pytest.fixture(scope="session")
def paper() -> Scenario:
    return poseopt.load_scenario("paper")


@pytest.fixture(scope="session")
def robot5(paper):
    return paper.robot


@pytest.fixture(scope="session")
def robot3(paper):
    return paper.reduced_robot


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261212)


def random_q(robot, rng, n: int = 10) -> np.ndarray:
    return rng.uniform(robot.lower, robot.upper, size=(n, robot.n))


@pytest.fixture
def short_scenario(tmp_path: Path) -> Path:
    """A few-second scenario on a short L-shaped path, for quick end-to-end runs."""
    (tmp_path / "short.csv").write_text(SHORT_PATH)
    (tmp_path / "short.toml").write_text(
        'base = "paper"\nname = "short"\n[path]\nwaypoints = "short.csv"\n'
        "[timing]\nduration = 4.0\nramp = 0.5\n[methods.ik]\ndt = 0.01\n[methods.energy-ik]\ndt = 0.01\n"
        "[methods.mppo]\nhorizon = 8\nh = 0.05\ndegree = 3\n"
    )
    return tmp_path / "short.toml"
