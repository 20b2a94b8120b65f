"""The energy really spent as the objective, cyclic tasks, and results that a 1e-9 change of an
input does not move: C and D on short paths."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from conftest import SHORT_PATH

import poseopt
from poseopt.feasibility import start_pose

CLOSED_PATH = "x,y\n1.50,0.80\n1.70,0.80\n1.70,1.00\n1.50,1.00\n1.50,0.80\n"  # a 0.2 m square, back to its start


@pytest.fixture(scope="module")
def closed(tmp_path_factory) -> Path:
    """A cyclic scenario on a closed path: the task ends in its start pose (a 1 s horizon)."""
    folder = tmp_path_factory.mktemp("cyclic")
    (folder / "square.csv").write_text(CLOSED_PATH)
    (folder / "cyclic.toml").write_text(
        'base = "paper"\n[path]\nwaypoints = "square.csv"\n[timing]\nduration = 3.0\nramp = 0.5\n'
        "[methods.mppo]\ncyclic = true\nhorizon = 20\nh = 0.05\ndegree = 3\n"
    )
    return folder / "cyclic.toml"


@pytest.mark.parametrize("method", ["mppo", "smppo"])
def test_a_cyclic_task_ends_at_rest_in_its_start_pose(closed, method):
    """``cyclic = true``: the last state is the start pose at rest, so dV = 0 and E is the energy
    spent; the path is followed to the end (the servo constraint at every collocation point) and
    the run needed no fallback; D finishes the path first, then goes back."""
    r = poseopt.run(poseopt.load_scenario(closed), method)
    tr, ev, info = r.trajectory, r.evaluation, r.trajectory.info
    q0 = start_pose(r.scenario, r.robot)
    assert info["cyclic"] and info["status"] == "ok" and info["at_rest"] and info["fallback_steps"] == []
    assert np.abs(tr.q[-1] - q0).max() < 1e-8 and np.abs(tr.qd[-1]).max() < 1e-6
    assert abs(ev.energy_potential_change_J) < 1e-6
    assert ev.error.max() < 1e-8 and ev.limit_violations == {}
    assert info["path_end_s"] is not None and info["path_end_s"] <= tr.duration


def test_cyclic_needs_a_closed_path(tmp_path, capsys):
    from poseopt.cli import main

    (tmp_path / "open.csv").write_text("x,y\n1.50,0.80\n1.70,0.80\n1.70,1.00\n")
    (tmp_path / "s.toml").write_text('base = "paper"\n[path]\nwaypoints = "open.csv"\n[methods.mppo]\ncyclic = true\n')
    assert main(["validate", str(tmp_path / "s.toml")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "methods.mppo.cyclic: needs a closed path" in err and "0.2828 m" in err


@pytest.fixture(scope="module")
def short(tmp_path_factory):
    folder = tmp_path_factory.mktemp("robust")
    (folder / "p.csv").write_text(SHORT_PATH)
    (folder / "s.toml").write_text(
        'base = "paper"\n[path]\nwaypoints = "p.csv"\n[timing]\nduration = 3.0\nramp = 0.5\n'
        "[methods.mppo]\nhorizon = 8\nh = 0.05\ndegree = 3\n"
    )
    return poseopt.load_scenario(folder / "s.toml")


def _spent(result) -> float:
    ev = result.evaluation
    return ev.energy_J - ev.energy_potential_change_J


def _perturbed(sc, what: str):
    """The scenario with one input changed by a relative 1e-9 (the rail's start by 1e-9 m)."""
    if what == "mass":
        bodies = tuple(
            dataclasses.replace(b, mass=b.mass * (1 + 1e-9)) if b.name == "cart" else b for b in sc.chain.bodies
        )
        return dataclasses.replace(sc, chain=dataclasses.replace(sc.chain, bodies=bodies))  # (its robot rebuilt)
    return dataclasses.replace(sc, start={**sc.start, "rail": sc.start["rail"] + 1e-9})


@pytest.mark.parametrize("method", ["mppo", "smppo"])
def test_a_1e_9_change_of_an_input_moves_the_energy_spent_by_less_than_a_percent(short, method):
    """The cart's mass times (1 + 1e-9), or the rail's start moved by 1e-9 m: E - dV, the objective
    and the headline, moves by less than 1 % (a local optimum that flipped on rounding would move
    it by tens of percent), and the run's path duration by less than one interval."""
    base = poseopt.run(short, method)
    for what in ("mass", "start"):
        other = poseopt.run(_perturbed(short, what), method)
        assert _spent(other) != _spent(base), what  # (the input did change the run)
        assert abs(_spent(other) - _spent(base)) < 0.01 * abs(_spent(base)), what
        assert abs(other.trajectory.duration - base.trajectory.duration) <= short.mppo.h + 1e-9, what
