"""Method D, sMPPO, on the short path: faster than the reference timing law, feed within its
bounds, on the path at every collocation point, at rest at the end, and lambda doing what it says."""

from __future__ import annotations

import dataclasses
import importlib

import casadi as ca
import numpy as np
import pytest

import poseopt
from poseopt.cli import main
from poseopt.feasibility import start_pose
from poseopt.ik.common import IKTerms
from poseopt.ocp.horizon_nlp import COST_SCALE, REST_BOX
from poseopt.ocp.transcription import build_horizon_nlp
from poseopt.solvers.rti import RTI_STATUS

smppo_module = importlib.import_module("poseopt.methods.smppo")
scaled_module = importlib.import_module("poseopt.mpc.scaled_timing")


@pytest.fixture(scope="module")
def short(tmp_path_factory):
    from conftest import write_short_scenario

    return poseopt.load_scenario(write_short_scenario(tmp_path_factory.mktemp("smppo")))


@pytest.fixture(scope="module")
def scaled(short):
    return poseopt.run(short, "smppo")


def _run(short, **changes):
    settings = dataclasses.replace(short.smppo, **changes)
    robot = short.robot
    return smppo_module.smppo(robot, short.drives_for(robot), short.path, start_pose(short, robot), settings)


def test_smppo_settings_start_from_mppo(short):
    assert short.smppo.horizon == short.mppo.horizon == 8 and short.smppo.h == short.mppo.h == 0.05
    assert (short.smppo.feed_min, short.smppo.feed_max) == (0.0, 0.4)


def test_finishes_faster_than_the_reference_timing_law_and_at_rest(scaled, short):
    s = scaled.summary()
    assert s["status"] == "ok" and set(s["solver_status"]) <= {"Solve_Succeeded", RTI_STATUS}  # (every step converged)
    assert s["path_end_s"] is not None and s["path_end_s"] < short.timing.duration
    assert s["duration_s"] < short.timing.duration
    assert s["at_rest"] and np.all(np.abs(scaled.trajectory.qd[-1]) < 1e-6)
    assert scaled.trajectory.s[-1] == pytest.approx(short.path.length, abs=1e-9)


def test_feed_stays_within_its_bounds(scaled, short):
    sd = scaled.trajectory.sd
    assert sd.min() >= short.smppo.feed_min - 1e-9 and sd.max() <= short.smppo.feed_max + 1e-9
    assert np.all(np.diff(scaled.trajectory.s) >= -1e-9)  # never backwards along the path


def test_servo_constraint_holds_at_every_collocation_point(scaled):
    assert scaled.evaluation.max_error_m < 1e-8  # the rows are t_0 and every collocation point
    assert scaled.summary()["limit_violations"] == {}


def test_energy_is_the_quadrature_of_the_applied_power(scaled):
    tr, ev = scaled.trajectory, scaled.evaluation
    power = scaled.drives.evaluate(tr.tau, tr.qd)["P_w"]
    assert ev.energy_J == pytest.approx(float(tr.weights @ power), rel=1e-12)
    assert ev.energy_J == pytest.approx(ev.energy_loss_J + ev.energy_mech_J, rel=1e-9)


def test_cost_rewards_the_feed_not_the_position(short):
    """Eq. (6.10) as poseopt implements it: df/dsd_j = -2 lambda h b_j sd_j; f does not depend on
    s inside the horizon (only the terminal progress term sees s_N)."""
    settings = dataclasses.replace(
        short.smppo, horizon=2, torque_smoothing=0.0, terminal_cost="none", feed_weight=300.0
    )
    nlp = build_horizon_nlp(short.robot, short.drives, settings, short.path)
    grad = ca.Function("grad", [nlp.x, nlp.p], [ca.gradient(nlp.f, nlp.x)])
    rng = np.random.default_rng(1)
    x, p = rng.uniform(0.1, 0.3, nlp.x.numel()), rng.uniform(0.1, 0.3, nlp.p.numel())
    p[-2:] = 0.0, 1.0  # no progress weight; the feed rewarded
    g = nlp.unpack(np.asarray(grad(x, p)).ravel() / COST_SCALE)[0]  # gradient blocks, state part
    xs = nlp.unpack(x)[0]
    i_s = 2 * short.robot.n
    assert np.allclose(g[:, :, i_s], 0.0, atol=1e-12)
    b = nlp.colloc.B
    expected = -2 * settings.feed_weight * settings.h * b[None, :] * xs[:, :, i_s + 1]
    assert np.allclose(g[:, :, i_s + 1], expected, rtol=1e-9)
    p[-1] = 0.0  # once the end time is fixed the feed earns nothing: f does not depend on sd at all
    g = nlp.unpack(np.asarray(grad(x, p)).ravel() / COST_SCALE)[0]
    assert np.allclose(g[:, :, i_s + 1], 0.0, atol=1e-12)


def _path_bounds_after(nlp, task, lbx, ubx, first, length):
    """The end-phase bounds from interval ``first`` on: s = L and sd = 0 at the boundary before it,
    sdd = 0 in it and after it, s <= L, sd >= 0 and s_j >= s_{j-1} let go there."""
    n = nlp.n
    (lo, lo_u), (hi, hi_u) = nlp.unpack(lbx), nlp.unpack(ubx)
    if first > 0:
        assert lo[first - 1, -1, 2 * n] == hi[first - 1, -1, 2 * n] == length
        assert lo[first - 1, -1, 2 * n + 1] == hi[first - 1, -1, 2 * n + 1] == 0.0
        assert lo[first - 1, 0, 2 * n] == 0.0 and np.isinf(hi_u[first - 1, 0, n])  # its interior free
    assert np.all(lo_u[first:, :, n] == 0.0) and np.all(hi_u[first:, :, n] == 0.0)
    assert np.all(hi[first:, :, 2 * n] > length) and np.all(lo[first:, :, 2 * n + 1] < 0.0)
    assert np.all(lo[: max(first - 1, 0), :, 2 * n] == 0.0)
    assert np.all(hi[: max(first - 1, 0), :, 2 * n + 1] == task.settings.feed_max)
    assert task._path_done(0.0).tolist() == [0.0] * first + [1.0] * (nlp.N - first)


def test_after_the_fixed_end_time_the_path_stays_at_its_end(short):
    """From the terminal time on, s = L and sd = 0 at its boundary and sdd = 0 after it: s = L
    and sd = 0 then follow from the collocation equations.  (Left free, s <= L, sd >= 0,
    s_j >= s_{j-1} and s' = sd would all be active at once; fixed by bounds, s' = sd and
    sd' = sdd would be equations in fixed variables only: "too few degrees of freedom".)"""
    nlp = build_horizon_nlp(short.robot, short.drives, short.smppo, short.path)
    task = scaled_module.ScaledTiming(nlp, short.path, short.smppo)
    h, n = short.smppo.h, nlp.n
    task.rest_from = 5 * h  # boundary of interval 4; intervals 5.. start at or after it
    x = np.concatenate([start_pose(short, short.robot), np.zeros(n), [0.5 * short.path.length, 0.2]])
    _, lbx, ubx = task.step(x, 0.0, np.zeros(n + 1), None)
    _path_bounds_after(nlp, task, lbx, ubx, 5, short.path.length)
    assert nlp.N > 5


def test_the_path_state_is_determined_where_the_path_is_done(short):
    """With sdd = 0 from a boundary at s = L, sd = 0, the collocation equations have exactly one
    solution for s and sd: s = L, sd = 0 (a square, regular subsystem: no bound is needed)."""
    nlp = build_horizon_nlp(short.robot, short.drives, short.smppo, short.path)
    d, col, h = nlp.d, nlp.colloc, short.smppo.h
    # s' = sd, sd' = sdd = 0 at the d points of one interval, from (L, 0): unknowns s_1..d, sd_1..d
    a = np.zeros((2 * d, 2 * d))
    for j in range(1, d + 1):
        for r in range(1, d + 1):
            a[j - 1, r - 1] = col.C[r, j] / h
            a[d + j - 1, d + r - 1] = col.C[r, j] / h
        a[j - 1, d + j - 1] = -1.0
    assert np.linalg.matrix_rank(a) == 2 * d
    length = short.path.length
    rhs = np.concatenate([-col.C[0, 1:] * length / h, np.zeros(d)])
    assert np.allclose(np.linalg.solve(a, rhs), np.r_[np.full(d, length), np.zeros(d)])


def test_a_path_left_at_full_feed_is_finished_without_stopping(tmp_path):
    """The last 1.2 m of the reference path, which D reaches at its highest feed: once the horizon
    sees the end, the plan brakes to a stop at the end -- no stop short of it and a dash (seen
    with the feed reward kept on), no relaxing of the end time for ever (seen with the path
    variables left free) -- and the run ends at rest, every step converged."""
    reference = poseopt.load_scenario("paper").path
    s = np.linspace(reference.length - 1.2, reference.length, 61)
    np.savetxt(tmp_path / "end.csv", reference.position(s), delimiter=",", header="x,y", comments="")
    (tmp_path / "end.toml").write_text(
        'base = "paper"\nname = "end"\n[path]\nwaypoints = "end.csv"\n'
        "[timing]\nduration = 6.0\n[methods.mppo]\nhorizon = 8\nh = 0.05\ndegree = 3\n"
    )
    sc = poseopt.load_scenario(tmp_path / "end.toml")
    result = poseopt.run(sc, "smppo")
    summary, tr = result.summary(), result.trajectory
    assert summary["status"] == "ok" and set(summary["solver_status"]) <= {"Solve_Succeeded", RTI_STATUS}
    assert summary["at_rest"] and summary["path_end_s"] is not None
    length = sc.path.length
    inside = (tr.s > 1e-3) & (tr.s < length - 1e-3)
    assert tr.sd[inside].min() > 0.05  # never stopped short of the end
    assert tr.sd.max() > 0.99 * sc.smppo.feed_max  # at the highest feed before it
    assert summary["duration_s"] < length / sc.smppo.feed_max + 1.0


def test_larger_feed_weight_gives_shorter_duration(short):
    slow = _run(short, feed_weight=0.0, progress_weight=20.0)
    fast = _run(short, feed_weight=2000.0, progress_weight=20.0)
    assert slow.info["path_end_s"] is not None and fast.info["path_end_s"] is not None
    assert fast.info["path_end_s"] < 0.8 * slow.info["path_end_s"]


def test_without_a_reward_for_progress_the_robot_stops_and_it_is_said(short, tmp_path, capsys):
    """The trap of the paper's cost with a short horizon: nothing rewards finishing the path."""
    f = tmp_path / "lazy.toml"
    f.write_text(
        f'base = "{short.source}"\n[methods.smppo]\nfeed_weight = 0.0\nprogress_weight = 0.0\nmax_duration = 2.0\n'
    )
    out = tmp_path / "d"
    assert main(["run", str(f), "--method", "smppo", "--out", str(out)]) == 0
    assert "the path was not done within the run" in capsys.readouterr().err
    import json

    s = json.loads((out / "summary.json").read_text())
    assert s["path_end_s"] is None and s["status"] == "degraded"


def test_once_the_path_is_done_the_path_stays_at_its_end_before_the_end_time(short):
    """Between the path's end and the (later) end time the same end-phase bounds, from when the
    path is done (seen on the reference: steps there failing and relaxing the end time); a state
    just short of L gets one interval to close the gap first.  The joints stay free until then."""
    nlp = build_horizon_nlp(short.robot, short.drives, short.smppo, short.path)
    h, n, length = short.smppo.h, nlp.n, short.path.length
    q = start_pose(short, short.robot)
    for s0, sd0, first in ((length, 0.0, 0), (length - 0.5 * scaled_module.END_TOL, 1e-5, 1)):
        task = scaled_module.ScaledTiming(nlp, short.path, short.smppo)
        task.rest_from = 6 * h
        x = np.concatenate([q, np.zeros(n), [s0, sd0]])
        _, lbx, ubx = task.step(x, 0.0, np.zeros(n + 1), None)
        assert task.done_from == pytest.approx(first * h)
        _path_bounds_after(nlp, task, lbx, ubx, first, length)
        lo, hi = nlp.unpack(lbx)[0], nlp.unpack(ubx)[0]
        assert np.all(hi[:5, -1, n : 2 * n] > REST_BOX)  # joints: at rest at 6 h (within the box)
        assert np.all(hi[5, -1, n : 2 * n] == REST_BOX) and np.all(lo[5, -1, n : 2 * n] == -hi[5, -1, n : 2 * n])
    task = scaled_module.ScaledTiming(nlp, short.path, short.smppo)  # not done: nothing fixed
    task.step(np.concatenate([q, np.zeros(n), [length - 2 * scaled_module.END_TOL, 1e-5]]), 0.0, np.zeros(n + 1), None)
    assert task.done_from is None and not task._path_done(0.0).any()


def test_a_plan_within_a_tenth_of_a_millimetre_of_the_end_fixes_the_end_time(short):
    """The progress term's pull on the last micrometres is below IPOPT's tolerance (a reference
    run crept the last 40 um in 3 s): a plan within ARRIVE_TOL of L for the last quarter of its
    horizon has arrived, and from the end time on the bounds ask for s = L exactly."""
    nlp = build_horizon_nlp(short.robot, short.drives, short.smppo, short.path)
    n, length = nlp.n, short.path.length
    x = np.concatenate([start_pose(short, short.robot), np.zeros(n), [length - 0.01, 0.05]])
    guess = scaled_module.ScaledTiming(nlp, short.path, short.smppo).cold_guess(IKTerms(short.robot), x, 0.0)
    xs, us = nlp.unpack(guess)
    for gap, fixed in ((0.5 * scaled_module.ARRIVE_TOL, True), (2 * scaled_module.ARRIVE_TOL, False)):
        task = scaled_module.ScaledTiming(nlp, short.path, short.smppo)
        xs[:, :, 2 * n] = np.minimum(xs[:, :, 2 * n], length - gap)
        _, lbx, _ = task.step(x, 0.0, np.zeros(n + 1), nlp.pack(xs, us))
        assert (task.rest_from is not None) == fixed
        if fixed:
            assert task.rest_from == pytest.approx(nlp.N * short.smppo.h)
            assert nlp.unpack(lbx)[0][-1, -1, 2 * n] == length  # s = L exactly at the end time


def test_a_plan_that_reaches_the_end_by_its_horizons_end_from_the_last_millimetre_fixes_the_end_time(short):
    """Receding arrival: from within NEAR_END of L, a plan that gets to L (within ARRIVE_TOL) only
    at its horizon's end has arrived too (the costs do not care when within the horizon the last
    millimetre is done, so each plan would put it at its own end); from farther away it has not."""
    nlp = build_horizon_nlp(short.robot, short.drives, short.smppo, short.path)
    n, length = nlp.n, short.path.length
    near = scaled_module.NEAR_END
    for left, fixed in ((0.5 * near, True), (2.0 * near, False)):
        x = np.concatenate([start_pose(short, short.robot), np.zeros(n), [length - left, 1e-3]])
        guess = scaled_module.ScaledTiming(nlp, short.path, short.smppo).cold_guess(IKTerms(short.robot), x, 0.0)
        xs, us = nlp.unpack(guess)
        ramp = np.linspace(length - left, length - 0.5 * scaled_module.ARRIVE_TOL, nlp.N * nlp.d)
        xs[:, :, 2 * n] = ramp.reshape(nlp.N, nlp.d)  # at L only at the horizon's end
        task = scaled_module.ScaledTiming(nlp, short.path, short.smppo)
        task.step(x, 0.0, np.zeros(n + 1), nlp.pack(xs, us))
        assert (task.rest_from is not None) == fixed
        if fixed:
            assert task.rest_from == pytest.approx(nlp.N * short.smppo.h)


def test_insert_shift_keeps_the_path_parameter_going_forward(short):
    """sMPPO's primal warm start with ``shift = "insert"``: the inserted copy and what follows it
    move on along the path by the copy's own travel, so s never goes back (s_j >= s_{j-1} holds
    for the guess as for the plan) and stays within [0, L]; the multipliers are shifted as is."""
    settings = short.smppo
    assert settings.shift == "insert"
    nlp = build_horizon_nlp(short.robot, short.drives, settings, short.path)
    task = scaled_module.ScaledTiming(nlp, short.path, settings)
    n = nlp.n
    x = np.concatenate([start_pose(short, short.robot), np.zeros(n), [0.2 * short.path.length, 0.2]])
    plan = task.cold_guess(IKTerms(short.robot), x, 0.0)
    i_s = 2 * n
    s_plan = nlp.unpack(plan)[0][:, :, i_s].ravel()
    assert np.all(np.diff(s_plan) > 0)
    s_next = nlp.unpack(nlp.shift(plan, path_state=True))[0][:, :, i_s].ravel()
    assert np.all(np.diff(s_next) > 0) and s_next.max() <= short.path.length
    assert np.allclose(s_next[: -3 * nlp.d], s_plan[nlp.d : -2 * nlp.d])  # the kept start: the plan, one interval on
    unshifted = nlp.unpack(nlp.shift(plan))[0][:, :, i_s].ravel()  # without path_state (multipliers): as is
    assert np.any(np.diff(unshifted) < 0)
    assert nlp.kept_end(plan) == 2
    at_end = plan.copy().reshape(nlp.N, -1)
    at_end[-1, (nlp.d - 1) * nlp.nx + i_s] = short.path.length  # a plan that reaches the path's end
    assert nlp.kept_end(at_end.ravel()) == 0  # ends at rest there: the last interval is repeated


def test_a_stall_makes_the_next_quarter_horizon_move_on(short):
    """Hovering (the feed below 1 mm/s for PUSH_AFTER) short of the end: the next quarter horizon
    must go on along the path at PUSH_FEED at least, from its first interval on, never past the
    end; before that, and once the end time is fixed, no such bound."""
    nlp = build_horizon_nlp(short.robot, short.drives, short.smppo, short.path)
    task = scaled_module.ScaledTiming(nlp, short.path, short.smppo)
    h, n, length = short.smppo.h, nlp.n, short.path.length
    x = np.concatenate([start_pose(short, short.robot), np.zeros(n), [0.5 * length, 0.0]])
    _, free, _ = task.step(x, 1.0, np.zeros(n + 1), None)
    task.slow_since = 1.0 - scaled_module.PUSH_AFTER
    _, lbx, ubx = task.step(x, 1.0, np.zeros(n + 1), None)
    lo, hi = nlp.unpack(lbx)[0][:, -1, 2 * n], nlp.unpack(ubx)[0][:, -1, 2 * n]
    quarter = max(1, nlp.N // 4)
    wanted = 0.5 * length + scaled_module.PUSH_FEED * h * (np.arange(quarter) + 1)
    assert np.allclose(lo[:quarter], np.minimum(wanted, length - scaled_module.ARRIVE_TOL))
    assert np.all(lo[:quarter] <= hi[:quarter]) and np.array_equal(
        lo[quarter:], nlp.unpack(free)[0][quarter:, -1, 2 * n]
    )
    assert np.all(nlp.unpack(free)[0][:, -1, 2 * n] <= 0.0)  # (s >= 0 only, before the stall)
    task.rest_from = 0.5  # the end time fixed: the end's own bounds, no push
    _, lbx, _ = task.step(x, 1.0, np.zeros(n + 1), None)
    assert np.all(nlp.unpack(lbx)[0][: quarter - 1, -1, 2 * n] <= 0.0)


@pytest.mark.parametrize("duration", [2.2, 3.0, 4.0])  # 2.2 s: the ramped law at 0.35 m/s, near feed_max
def test_finish_duration_is_done_in_time_and_spends_no_more_than_c(short, tmp_path, duration):
    """finish = "duration": D done by the scenario's duration (at rest from then), its timing law
    free, spending no more than C with the ramped law over the same duration -- the question a
    production engineer asks; its trajectory is a feasible point of D's problem."""
    sc = dataclasses.replace(
        short,
        timing=dataclasses.replace(short.timing, duration=duration),
        smppo=dataclasses.replace(short.smppo, finish="duration"),
    )
    c, d = poseopt.run(sc, "mppo"), poseopt.run(sc, "smppo")
    spent = {r.method: r.evaluation.energy_J - r.evaluation.energy_potential_change_J for r in (c, d)}
    summary = d.summary()
    assert summary["status"] == "ok" and summary["finish"] == "duration"
    assert summary["path_end_s"] <= duration + 1e-9 and d.trajectory.duration == pytest.approx(duration)
    assert d.trajectory.s[-1] == pytest.approx(short.path.length, abs=1e-6) and abs(d.trajectory.sd[-1]) < 1e-6
    assert spent["smppo"] <= spent["mppo"]
