"""C's real-time iterations on the KR210 at its own horizon (65 x 25 ms, degree 4).  Without the
loss floor (``loss_floor = 0``: the cost of eq. 5.18 alone, in which a6's drive loses 1e-4 W at
its max effort) the KKT matrices of its plain Newton steps have the wrong inertia, and the steps
are taken with the inertia correction instead of falling back on IPOPT (solvers/rti.py,
solvers/kkt.py); with the floor the first warm steps' plain steps are applied (a6's spin, the
negative curvature, costs something; on the whole path the correction still switches on later)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import KR210_ARC, kr210_arc

import poseopt
from poseopt.feasibility import start_pose
from poseopt.mpc.fixed_timing import FixedTiming
from poseopt.mpc.loop import run_receding
from poseopt.ocp.transcription import build_horizon_nlp
from poseopt.solvers.ipopt import IpoptSolver
from poseopt.solvers.kkt import BarrierKKT
from poseopt.solvers.rti import RTI_STATUS, RealTimeIteration

STEPS = 6  # the cold start and five warm steps


def _first_steps(folder, floor: str):
    """C's first STEPS steps on the tests' KR210 arc at kr210's own horizon, with the negative
    pivots each plain factorisation counted and the shift each corrected one was accepted at."""
    kr210_arc(folder)  # (its path file)
    # the arc with kr210's horizon for C (its derivatives interpreted: nothing to compile first)
    own = KR210_ARC.format(extra="").split("[methods.mppo]")[0] + '[methods.mppo]\nderivatives = "interpreted"\n'
    own += floor
    (folder / "own.toml").write_text(own)
    sc = poseopt.load_scenario(folder / "own.toml")
    nlp = build_horizon_nlp(sc.robot, sc.drives, sc.mppo)
    task = FixedTiming(nlp, sc.path, sc.timing)
    task.max_steps = STEPS
    x0 = np.concatenate([start_pose(sc, sc.robot), np.zeros(nlp.n)])
    solver = RealTimeIteration(nlp)
    counts, shifts, factorise = [], [], BarrierKKT._factorise

    def recorded(kkt, base, diag_g):
        inertia = kkt.inertia
        delta = factorise(kkt, base, diag_g)
        if delta is not None:
            (shifts if inertia else counts).append((kkt.factor.negative_pivots, len(diag_g), delta))
        return delta

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(BarrierKKT, "_factorise", recorded)
        run = run_receding(nlp, solver, task, x0, label="mppo")
    return nlp, sc, solver, run, counts, shifts


@pytest.fixture(scope="module")
def first_steps(tmp_path_factory):
    """Without the loss floor."""
    return _first_steps(tmp_path_factory.mktemp("kr210_rti"), "loss_floor = 0.0\n")


def test_the_plain_factors_count_more_negative_pivots_than_constraints(first_steps):
    """W + Sigma is not positive definite on the constraints' nullspace at the KR210's warm starts
    (but the first, measured): more negative pivots than constraints (Sylvester's law of inertia
    on the LDL' factors; 3 to 8 more)."""
    *_, counts, _ = first_steps
    wrong = [negative > m for negative, m, _ in counts]
    assert len(counts) >= 3 and sum(wrong) >= len(counts) - 1


def test_the_warm_steps_are_newton_steps_with_the_inertia_corrected(first_steps):
    """The warm steps are applied from inertia-corrected Newton steps, each factorised at a shift
    that gives one negative pivot a constraint (none where none is needed): at most two of the five fall back on IPOPT
    (measured: the first, whose plain factors' inertia was right; with the plain steps' wrong
    inertia left uncorrected they stall, and all five fell back).  (The physics of C's runs on
    this arc: tests/test_robots_3d.py.)"""
    _, _, solver, run, _, shifts = first_steps
    assert len(run.states) == STEPS and solver.fallbacks <= 2
    assert run.stats.status[RTI_STATUS] >= STEPS - 3
    assert all(negative == m for negative, m, _ in shifts) and max(delta for *_, delta in shifts) > 0.0


def test_with_the_loss_floor_the_warm_steps_are_plain_newton_steps(tmp_path):
    """With the loss floor (the default) the same warm steps are applied from plain Newton steps:
    the inertia correction is never switched on, and at most one of the five falls back."""
    _, _, solver, run, counts, shifts = _first_steps(tmp_path, "")
    assert len(run.states) == STEPS and solver.fallbacks <= 1 and not shifts and not solver.kkt.inertia
    assert run.stats.status[RTI_STATUS] >= STEPS - 2 and len(counts) >= STEPS - 1


def test_on_the_stage_the_newton_steps_at_its_barrier_parameter_spend_what_ipopt_does(tmp_path):
    """kr210-stage's C (its rti_mu = 1e-4, where the stage's travel bounds settle; at 1e-6 they
    did not on the whole path, docs/performance.md) on the tests' arc, the first 20 steps: the
    warm steps are Newton steps, and the energy spent, E - dV, is within 1 % of IPOPT's
    converged at every step at mu -> 0 (measured 0.006 %; over the whole arc 0.10 %)."""
    kr210_arc(tmp_path)
    text = KR210_ARC.format(extra="").replace('base = "kr210"', 'base = "kr210-stage"')
    spent = {}
    for solver in ("rti", "ipopt"):
        (tmp_path / f"{solver}.toml").write_text(text + f'solver = "{solver}"\n')
        sc = poseopt.load_scenario(tmp_path / f"{solver}.toml")
        assert sc.mppo.rti_mu == 1e-4 and sc.robot.n == 10
        nlp = build_horizon_nlp(sc.robot, sc.drives, sc.mppo)
        task = FixedTiming(nlp, sc.path, sc.timing)
        task.max_steps = 20
        x0 = np.concatenate([start_pose(sc, sc.robot), np.zeros(nlp.n)])
        run = run_receding(nlp, RealTimeIteration(nlp) if solver == "rti" else IpoptSolver(nlp), task, x0, label="mppo")
        assert len(run.states) == 20
        if solver == "rti":
            assert run.stats.status[RTI_STATUS] >= 15
        potential = nlp.robot.potential_energy
        d_v = float(potential(run.states[-1][-1][: nlp.n])) - float(potential(x0[: nlp.n]))
        spent[solver] = sum(run.applied_energy) - d_v
    assert abs(spent["rti"] / spent["ipopt"] - 1.0) < 1e-2, spent
