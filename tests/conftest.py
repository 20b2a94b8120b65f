from __future__ import annotations

import contextlib
import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

import poseopt
from poseopt.config.scenario import Scenario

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


def write_short_scenario(folder: Path) -> Path:
    """A few-second scenario on a short L-shaped path, for quick end-to-end runs."""
    (folder / "short.csv").write_text(SHORT_PATH)
    (folder / "short.toml").write_text(
        'base = "paper"\nname = "short"\n[path]\nwaypoints = "short.csv"\n'
        "[timing]\nduration = 4.0\nramp = 0.5\n[methods.ik]\ndt = 0.01\n[methods.energy-ik]\ndt = 0.01\n"
        "[methods.mppo]\nhorizon = 8\nh = 0.05\ndegree = 3\n"
    )
    return folder / "short.toml"


def short_kr210(dt: float) -> str:
    """The kr210 scenario on its ISO path shrunk to a 0.3 m cube, 12 s, A and B sampled every
    ``dt`` [s]: a 3-D task the IK methods do in seconds."""
    return (
        'base = "kr210"\n[path]\ncube_edge = 0.3\n[timing]\nduration = 12.0\n'
        f"[methods.ik]\ndt = {dt}\n[methods.energy-ik]\ndt = {dt}\n"
    )


@pytest.fixture
def short_scenario(tmp_path: Path) -> Path:
    return write_short_scenario(tmp_path)


@dataclass(frozen=True)
class Compared:
    root: Path  # holds short.toml, short.csv and the compare output folder out/
    printed: str  # what compare printed

    @property
    def scenario(self) -> Path:
        return self.root / "short.toml"

    @property
    def out(self) -> Path:
        return self.root / "out"


@pytest.fixture(scope="session")
def compared(tmp_path_factory) -> Compared:
    """One ``poseopt compare`` of the short scenario, shared by every test that reads its output."""
    from poseopt.cli import main

    root = tmp_path_factory.mktemp("compared")
    write_short_scenario(root)
    buffer = io.StringIO()
    with contextlib.redirect_stdout(buffer):
        # two methods at a time, each in a process of its own (the side-by-side path)
        assert main(["compare", str(root / "short.toml"), "--out", str(root / "out"), "--jobs", "2"]) == 0
    return Compared(root, buffer.getvalue())


KR210_ARC = """
base = "kr210"
[path]
waypoints = "arc.csv"
frame = {{ origin = [1.8, 2.2, 1.5], rpy = [1.5707963267948966, 0.0, 0.0] }}
[timing]
duration = 2.5
ramp = 0.5
[methods.mppo]
horizon = 10
h = 0.05
degree = 3
derivatives = "interpreted"
{extra}
"""


def kr210_arc(folder: Path, extra: str = "") -> Scenario:
    """A quarter circle of 0.1 m radius in the test plane, 2.5 s: a task C and D do in seconds."""
    angles = np.linspace(0.0, np.pi / 2, 21)
    rows = ["x,y,z"] + [f"{0.1 * np.sin(a):.9f},{0.1 * (1 - np.cos(a)):.9f},0" for a in angles]
    (folder / "arc.csv").write_text("\n".join(rows) + "\n")
    (folder / "arc.toml").write_text(KR210_ARC.format(extra=extra))
    return poseopt.load_scenario(folder / "arc.toml")
