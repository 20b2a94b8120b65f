"""Solver faults, Ctrl-C, reuse of finished results and determinism (issue 7, items 3-5)."""

from __future__ import annotations

import dataclasses
import importlib
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import poseopt
from poseopt import api
from poseopt.cli import main
from poseopt.ocp.collocation import Collocation
from poseopt.solvers.ipopt import IpoptSolver

ik_module = importlib.import_module("poseopt.ik.pseudo_inverse")
mppo_module = importlib.import_module("poseopt.methods.mppo")  # the module, not the function it exports
TIMING_KEYS = {
    "solve_time_s",
    "step_ms",
    "mpc_step_ms",
    "mpc_solve_time_s",
    "offline_solve_time_s",
    "end_phase_solve_s",
    "step_cpu_ms",
}


def _summary(folder: Path) -> dict:
    return json.loads((folder / "summary.json").read_text())


def _rows(folder: Path) -> int:
    return len((folder / "trajectory.csv").read_text().splitlines()) - 1


def _derived(tmp_path: Path, base: Path, text: str, name: str = "derived") -> Path:
    f = tmp_path / f"{name}.toml"
    f.write_text(f'base = "{base}"\n{text}')
    return f


# ----------------------------------------------------------------------------- Ctrl-C
def _sigint_once(args: list[str], steps: dict[str, int], timeout: float) -> tuple[int, str]:
    """``poseopt ARGS`` in a subprocess with its progress bars on, sent SIGINT once every method in
    ``steps`` shows at least that many steps done (or never, if it ends first or within 240 s);
    its exit code (waited for up to ``timeout`` s) and everything it wrote to stderr."""
    env = dict(os.environ, POSEOPT_PROGRESS="1")
    proc = subprocess.Popen(
        [sys.executable, "-m", "poseopt.cli", *args], stderr=subprocess.PIPE, stdout=subprocess.PIPE, env=env
    )
    seen: list[bytes] = []
    reader = threading.Thread(target=lambda: seen.extend(iter(lambda: proc.stderr.read(1), b"")), daemon=True)
    reader.start()
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and proc.poll() is None:
        text = b"".join(seen).decode(errors="replace")
        done = {
            m: max(
                [int(k) for k in re.findall(rf"(?<![\w-]){re.escape(m)}: steps:[^|]*\|[^|]*\|\s*(\d+)/", text)] or [0]
            )
            for m in steps
        }
        if all(done[m] >= n for m, n in steps.items()):
            proc.send_signal(signal.SIGINT)
            break
        time.sleep(0.05)
    code = proc.wait(timeout=timeout)
    reader.join(timeout=10)
    return code, b"".join(seen).decode(errors="replace")


@pytest.mark.parametrize("solver", ["rti", "ipopt"])
def test_ctrl_c_during_mppo_keeps_the_applied_steps(short_scenario, tmp_path, monkeypatch, capsys, solver):
    """SIGINT during the 5th step's solve (real-time iterations, the default, or IPOPT's): the
    solve is aborted, steps 0-3 are written, exit 130."""
    from poseopt.solvers.rti import RealTimeIteration

    cls = RealTimeIteration if solver == "rti" else IpoptSolver
    real, calls = cls.solve, []

    def solve(self, *args, **kwargs):
        calls.append(1)
        if len(calls) == 5:
            os.kill(os.getpid(), signal.SIGINT)  # the real signal, through the handler
        return real(self, *args, **kwargs)

    monkeypatch.setattr(cls, "solve", solve)
    scenario = _derived(tmp_path, short_scenario, f'[methods.mppo]\nsolver = "{solver}"\n')
    out = tmp_path / "c"
    assert main(["run", str(scenario), "--method", "mppo", "--out", str(out)]) == 130
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("poseopt: interrupted: mppo: wrote what was done")
    s = _summary(out)
    assert s["status"] == "interrupted" and s["steps"] == 4 and sum(s["solver_status"].values()) == 4
    assert s["duration_s"] == pytest.approx(4 * s["h_s"])
    assert _rows(out) == 1 + 4 * s["degree"]
    assert s["max_error_m"] < 1e-8  # what was written is the converged, applied motion
    assert not list(out.glob(".*.tmp")) and not list(out.glob("*.png"))


def test_ctrl_c_during_ik_keeps_the_samples_done(short_scenario, tmp_path, monkeypatch, capsys):
    real, calls = ik_module.converge_pose, []

    def converge(*args, **kwargs):
        calls.append(1)
        if len(calls) == 30:
            os.kill(os.getpid(), signal.SIGINT)
        return real(*args, **kwargs)

    monkeypatch.setattr(ik_module, "converge_pose", converge)
    out = tmp_path / "a"
    assert main(["run", str(short_scenario), "--method", "ik", "--out", str(out)]) == 130
    s = _summary(out)
    assert s["status"] == "interrupted" and _rows(out) == 30 and s["samples"] == 30
    assert s["duration_s"] == pytest.approx(29 * s["dt_s"])
    assert "interrupted" in capsys.readouterr().err


@pytest.mark.parametrize("method", ["ik", "mppo"])
def test_ctrl_c_after_the_run_has_ended_still_writes_it_whole(short_scenario, tmp_path, monkeypatch, capsys, method):
    """SIGINT while a finished run is evaluated (its loop done, nothing written yet): the result is
    written whole (status ok, every sample), no figures, exit 130 -- before, that second lost the
    run ("interrupted before anything was finished").  And a SIGINT during the set-up, before any
    loop, still stops at once."""
    real = api.evaluate

    def evaluate(*args, **kwargs):
        os.kill(os.getpid(), signal.SIGINT)
        return real(*args, **kwargs)

    monkeypatch.setattr(api, "evaluate", evaluate)
    out = tmp_path / "done"
    assert main(["run", str(short_scenario), "--method", method, "--out", str(out)]) == 130
    s = _summary(out)
    assert s["status"] == "ok" and s["duration_s"] >= 4.0 and _rows(out) == s["samples"]
    assert not list(out.glob("*.png"))
    assert f"poseopt: interrupted: {method}: the run was done; wrote it whole" in capsys.readouterr().err

    def check(*args, **kwargs):
        os.kill(os.getpid(), signal.SIGINT)

    monkeypatch.setattr(api, "check", check)
    assert main(["run", str(short_scenario), "--method", method, "--out", str(tmp_path / "early")]) == 130
    assert not (tmp_path / "early").exists()
    assert "interrupted before anything was finished" in capsys.readouterr().err


def test_sigint_to_a_running_process(short_scenario, tmp_path):
    """The real thing: a subprocess, SIGINT once its progress bar shows three steps done."""
    out = tmp_path / "c"
    # 1,200 steps: still running when the signal comes (the short scenario's 80 steps of a few ms
    # each were seen to be done before it, the run then interrupted while writing its result)
    slow = _derived(tmp_path, short_scenario, "[timing]\nduration = 60.0\n")
    code, err = _sigint_once(["run", str(slow), "--method", "mppo", "--out", str(out)], {"mppo": 3}, 120)
    assert code == 130, err[-3000:]  # (once 1: a KeyboardInterrupt that ctypes turned into ArgumentError)
    assert "Traceback" not in err and "poseopt: interrupted: mppo: wrote what was done" in err
    s = _summary(out)
    assert s["status"] == "interrupted" and 3 <= s["steps"] and _rows(out) == 1 + s["steps"] * s["degree"]
    assert not list(out.glob(".*.tmp"))


# ----------------------------------------------------------------------------- solver faults
def test_iteration_limit_of_one_is_recovered_by_the_cold_retry(short_scenario, tmp_path):
    """Every warm IPOPT solve stops after 1 iteration; every cold retry converges: the run recovers."""
    f = _derived(tmp_path, short_scenario, '[methods.mppo]\nsolver = "ipopt"\nmax_iter = 1\n')
    result = poseopt.run(poseopt.load_scenario(f), "mppo")
    s = result.summary()
    solved = s["steps"] - s["end_phase_followed_steps"]  # (the end phase's plan is followed unsolved)
    assert s["status"] == "ok" and s["solver_status"] == {"Solve_Succeeded": solved}
    assert s["retried_steps"] == solved - 1  # all but the first (cold anyway) step
    assert s["fallback_steps"] == [] and s["at_rest"] and s["max_error_m"] < 1e-8


def test_iteration_limit_of_one_everywhere_is_counted_and_never_called_success(short_scenario, tmp_path, capsys):
    f = _derived(tmp_path, short_scenario, "[methods.mppo]\nmax_iter = 1\ncold_max_iter = 1\nsettle_limit = 0.2\n")
    out = tmp_path / "c"
    assert main(["run", str(f), "--method", "mppo", "--out", str(out)]) == 0
    s = _summary(out)
    assert s["status"] == "degraded"
    assert s["solver_status"] == {"Maximum_Iterations_Exceeded": s["steps"]}  # every step, counted once
    assert len(s["fallback_steps"]) == s["steps"] and s["unconverged_steps"]
    err = capsys.readouterr().err
    assert "not every step converged" in err and "steps applied a fallback" in err
    assert "the TCP leaves the path" in err  # and the consequence is said, not hidden


def _poisoned_gravity(robot, y_limit: float) -> ca.Function:
    """g(q) that turns NaN once the TCP is above ``y_limit``: a model function failing mid-path."""
    q = ca.SX.sym("q", robot.n)
    tcp_y = robot.forward_kinematics(q)[1]
    return ca.Function("gravity", [q], [ca.if_else(tcp_y > y_limit, ca.DM.nan(robot.n), robot.gravity(q))])


def test_nan_from_a_model_function_stops_the_run_with_a_clear_status(short_scenario, tmp_path, monkeypatch, capsys):
    real = mppo_module.build_horizon_nlp

    def build(robot, drives, settings):
        return real(dataclasses.replace(robot, gravity=_poisoned_gravity(robot, 0.9)), drives, settings)

    monkeypatch.setattr(mppo_module, "build_horizon_nlp", build)
    out = tmp_path / "c"
    assert main(["run", str(short_scenario), "--method", "mppo", "--out", str(out)]) == 1
    err = capsys.readouterr().err
    line = [x for x in err.splitlines() if x.startswith("poseopt: error:")]
    assert len(line) == 1 and "Invalid_Number_Detected" in line[0] and "wrote what was done" in line[0]
    assert "Traceback" not in err
    s = _summary(out)
    assert s["status"] == "failed" and "Invalid_Number_Detected" in s["failure"]
    assert s["solver_status"]["Invalid_Number_Detected"] >= 1
    assert len(s["fallback_steps"]) == s["horizon"] - 1  # the last plan was used up before stopping
    assert s["duration_s"] < 4.0 and s["limit_violations"] == {} and s["max_error_m"] < 1e-8
    data = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    assert np.all(np.isfinite(data)) and data[:, -4].max() < 0.9 + 1e-9  # tcp_y never entered the NaN region


# ----------------------------------------------------------------------------- reuse, determinism
def _snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_compare_again_reuses_finished_results(compared, tmp_path, monkeypatch, capsys):
    out = tmp_path / "out"
    shutil.copytree(compared.out, out)
    before = _snapshot(out)
    monkeypatch.setattr(api, "run", lambda *a, **k: pytest.fail("a finished result was recomputed"))
    assert main(["compare", str(compared.scenario), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert printed.count("reusing the finished result") == 5
    assert _snapshot(out) == before  # the same table, figures and report, from the rebuilt results


def test_compare_recomputes_what_is_interrupted_stale_or_asked_for(compared, tmp_path, monkeypatch):
    """Which results count as finished; the recomputation itself is stood in for by the first
    compare's result (a real recomputation is the determinism test below), and the figures are
    not drawn (what this test is about is which methods run)."""
    from poseopt.cli import compare
    from poseopt.report.files import read_result

    monkeypatch.setattr(compare, "write_figures", lambda *args, **kwargs: [])

    out = tmp_path / "out"
    shutil.copytree(compared.out, out)
    s = _summary(out / "energy-ik")
    (out / "energy-ik" / "summary.json").write_text(json.dumps({**s, "status": "interrupted"}))
    s = _summary(out / "mppo-3joint")
    (out / "mppo-3joint" / "summary.json").write_text(json.dumps({**s, "scenario_digest": "0" * 16}))
    s = _summary(out / "ik")
    (out / "ik" / "summary.json").write_text(json.dumps({**s, "poseopt_version": "0.0.0"}))
    ran: list[str] = []
    monkeypatch.setattr(
        api, "run", lambda sc, method, **k: ran.append(method) or read_result(compared.out / method, sc, method)
    )
    assert main(["compare", str(compared.scenario), "--out", str(out), "--jobs", "1"]) == 0  # in this process
    assert ran == ["ik", "energy-ik", "mppo-3joint"]
    assert _summary(out / "energy-ik")["status"] == "ok"  # rewritten
    assert _summary(out / "ik")["poseopt_version"] == poseopt.__version__
    ran.clear()
    assert main(["compare", str(compared.scenario), "--out", str(out), "--fresh", "--jobs", "1"]) == 0
    assert ran == ["ik", "energy-ik", "mppo", "mppo-3joint", "smppo"]


def test_same_scenario_gives_identical_result_files(compared, tmp_path):
    """Determinism: a fresh MPPO run in this process gives the files compare's worker process wrote
    (``--jobs 2``) byte for byte, timings aside."""
    out = tmp_path / "again"
    assert main(["run", str(compared.scenario), "--method", "mppo", "--out", str(out)]) == 0
    first = compared.out / "mppo"
    assert (out / "trajectory.csv").read_bytes() == (first / "trajectory.csv").read_bytes()
    a, b = _summary(out), _summary(first)
    assert {k: v for k, v in a.items() if k not in TIMING_KEYS} == {k: v for k, v in b.items() if k not in TIMING_KEYS}


def test_a_rebuilt_result_evaluates_as_the_original(compared):
    """trajectory.csv keeps every digit: the rebuilt collocation result has the same energy and
    dense error as the solver's, and its interval polynomials join up."""
    from poseopt.report.files import read_result

    scenario = poseopt.load_scenario(compared.scenario)
    result = read_result(compared.out / "mppo", scenario, "mppo")
    s = _summary(compared.out / "mppo")
    assert result is not None and result.summary()["energy_J"] == s["energy_J"]
    assert result.summary()["max_error_dense_m"] == s["max_error_dense_m"]
    states = result.trajectory.states
    assert np.array_equal(states[1:, 0], states[:-1, -1])
    assert np.allclose(result.trajectory.weights.sum(), len(states) * s["h_s"] * Collocation(s["degree"]).B.sum())
    assert read_result(compared.out / "mppo", scenario, "ik") is None  # another method's folder


def test_ctrl_c_in_compare_keeps_the_table_of_what_is_done(compared, tmp_path, monkeypatch, capsys):
    out = tmp_path / "out"
    shutil.copytree(compared.out, out)
    s = _summary(out / "smppo")
    (out / "smppo" / "summary.json").write_text(json.dumps({**s, "status": "interrupted"}))  # to be redone
    from poseopt.solvers.rti import RealTimeIteration  # (the default step solver: one solve a step)

    real, calls = RealTimeIteration.solve, []

    def solve(self, *args, **kwargs):
        calls.append(1)
        if len(calls) == 5:
            os.kill(os.getpid(), signal.SIGINT)
        return real(self, *args, **kwargs)

    monkeypatch.setattr(RealTimeIteration, "solve", solve)
    assert main(["compare", str(compared.scenario), "--out", str(out), "--jobs", "1"]) == 130
    table = (out / "comparison.txt").read_text()
    assert "smppo (interrupted)" in table and "mppo-3joint" in table and "100.0 %" in table
    assert _summary(out / "smppo")["status"] == "interrupted" and _summary(out / "smppo")["steps"] == 4
    assert "smppo (interrupted)" in (out / "report.html").read_text()
    assert "poseopt: interrupted: smppo" in capsys.readouterr().err


def test_sigint_to_compare_running_methods_side_by_side(short_scenario, tmp_path):
    """compare --jobs 2 in a subprocess, SIGINT to it (only: its workers are in process groups of
    their own) once both running methods show steps done: each keeps what it applied, the table
    says so, nothing later is started, exit code 130, no traceback."""
    out = tmp_path / "out"
    # C 2,400 steps, D at most 0.02 m/s: both still running when the signal comes
    slow = _derived(tmp_path, short_scenario, "[timing]\nduration = 120.0\n[methods.smppo]\nfeed_max = 0.02\n")
    code, err = _sigint_once(["compare", str(slow), "--out", str(out), "--jobs", "2"], {"mppo": 2, "smppo": 2}, 180)
    assert code == 130, err
    assert "Traceback" not in err, err
    for method in ("mppo", "smppo"):  # the two started first, both stopped part-way and kept
        assert f"poseopt: interrupted: {method}: wrote what was done" in err, err
        s = _summary(out / method)
        assert s["status"] == "interrupted" and s["steps"] >= 2 and s["max_error_m"] < 1e-8, (s, err)
    assert not (out / "ik").exists() and not (out / "mppo-3joint").exists(), err  # never started
    table = (out / "comparison.txt").read_text()
    assert "mppo (interrupted)" in table and "smppo (interrupted)" in table, (table, err)
    assert not list(out.rglob(".*.tmp"))


def test_an_interrupt_casadi_wraps_in_a_runtime_error_is_taken_as_ctrl_c():
    """A SIGINT that lands while CasADi (not IPOPT) has control comes back from the solver call as
    a RuntimeError naming the KeyboardInterrupt the handler raised (seen in a compare worker): an
    abortable block takes it as the Ctrl-C it is; any other RuntimeError, or one without a
    pending Ctrl-C, still propagates."""
    from poseopt.runtime.interrupt import trap

    with trap() as ctrl_c:
        with ctrl_c.abortable():
            ctrl_c.requested = True  # what the handler records before it raises
            raise RuntimeError("Error in Function::call for 'mppo_horizon' [IpoptInterface]: KeyboardInterrupt")
    assert ctrl_c.requested
    for requested, text in ((False, "... KeyboardInterrupt"), (True, "Error in Function::call: Invalid_Number")):
        with trap() as ctrl_c, pytest.raises(RuntimeError):
            with ctrl_c.abortable():
                ctrl_c.requested = requested
                raise RuntimeError(text)


def test_an_interrupt_casadi_wraps_before_any_step_ends_the_run_as_interrupted(
    short_scenario, tmp_path, monkeypatch, capsys
):
    def building(*args, **kwargs):  # Ctrl-C while CasADi builds a solver, outside any abortable block
        raise RuntimeError("Error in Function::Function for 'mppo_horizon' [IpoptInterface]: KeyboardInterrupt")

    monkeypatch.setattr(api, "run", building)
    assert main(["run", str(short_scenario), "--method", "mppo", "--out", str(tmp_path / "c")]) == 130
    err = capsys.readouterr().err
    assert err.startswith("poseopt: interrupted before anything was finished") and "Traceback" not in err
    monkeypatch.setattr(api, "run", lambda *a, **k: (_ for _ in ()).throw(RuntimeError("a real bug")))
    with pytest.raises(RuntimeError, match="a real bug"):
        main(["run", str(short_scenario), "--method", "mppo", "--out", str(tmp_path / "c")])
