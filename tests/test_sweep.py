"""Sweeps on Dask: every case a task on a LocalCluster of 2 processes, reuse, a failing case as a
row, bad sweep files as one line; the energies those tasks give are those of a run in this
process, to the last digit."""

from __future__ import annotations

import contextlib
import csv
import io
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import poseopt
from poseopt.cli import main


def _main(args: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(args)
    return code, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    """C and D on the short path at two durations: 4 cases on 2 worker processes."""
    from conftest import write_short_scenario

    folder = tmp_path_factory.mktemp("sweep")
    scenario = write_short_scenario(folder)
    (folder / "sweep.toml").write_text(
        f'scenario = "{scenario.name}"\nmethods = ["mppo", "smppo"]\n[axes]\n"timing.duration" = [3.0, 4.0]\n'
    )
    code, out, err = _main(["sweep", str(folder / "sweep.toml"), "--out", str(folder / "out"), "--workers", "2"])
    return folder, code, out, err


def _rows(folder: Path) -> list[dict[str, str]]:
    with open(folder / "out" / "sweep.csv", newline="") as fh:
        return list(csv.DictReader(fh))


def test_a_sweep_runs_every_case_and_writes_one_row_each(swept):
    folder, code, out, err = swept
    assert code == 0 and "4 cases (4 computed, 0 reused, 0 failed)" in out, err
    rows = _rows(folder)
    head = ["case", "method", "timing.duration", "energy_J", "energy_potential_change_J", "duration_s", "status"]
    assert list(rows[0])[: len(head)] == head and list(rows[0])[-1] == "folder"
    assert [(r["method"], float(r["timing.duration"])) for r in rows] == [
        ("mppo", 3.0),
        ("smppo", 3.0),
        ("mppo", 4.0),
        ("smppo", 4.0),
    ]
    for r in rows:
        assert r["status"] == "ok" and (folder / "out" / r["folder"] / "trajectory.csv").exists()
    c3, c4 = (r for r in rows if r["method"] == "mppo")
    assert float(c3["duration_s"]) == pytest.approx(3.0) and float(c4["duration_s"]) == pytest.approx(4.0)


def test_a_dask_task_gives_the_energy_of_a_run_in_this_process(swept):
    """Determinism across execution engines: the same case, run here, to the last digit."""
    folder = swept[0]
    row = next(r for r in _rows(folder) if r["method"] == "mppo" and float(r["timing.duration"]) == 3.0)
    result = poseopt.run(poseopt.load_scenario(folder / "out" / row["folder"] / "case.toml"), "mppo")
    assert repr(result.evaluation.energy_J) == row["energy_J"]


def test_a_finished_case_is_reused(swept):
    folder = swept[0]
    summaries = sorted((folder / "out" / "cases").glob("*/summary.json"))
    before = [p.stat().st_mtime_ns for p in summaries]
    code, out, _ = _main(["sweep", str(folder / "sweep.toml"), "--out", str(folder / "out")])
    assert code == 0 and "(0 computed, 4 reused, 0 failed)" in out
    assert [p.stat().st_mtime_ns for p in summaries] == before


def test_the_local_workers_keep_glibcs_own_trim_threshold_and_no_profiler():
    """The LocalCluster's worker processes: without Dask's MALLOC_TRIM_THRESHOLD_ of 64 KiB (every
    large array then mapped and unmapped afresh: 3x the system time in page faults), without the
    statistical profiler, one thread each with the BLAS limited to it."""
    from poseopt.sweep.run import _client

    client, cluster = _client(None, 1)
    try:
        seen = client.run(
            lambda: (
                os.environ.get("MALLOC_TRIM_THRESHOLD_"),
                os.environ.get("OMP_NUM_THREADS"),
                __import__("dask").config.get("distributed.worker.profile.enabled"),
            )
        )
    finally:
        client.close()
        cluster.close()
    assert list(seen.values()) == [(None, "1", False)]


def test_the_longest_receding_horizon_cases_are_handed_out_first(tmp_path):
    """Dask runs the highest priority first: a case's is its timing law's duration, a hundredth of
    it for the methods that are not receding-horizon runs."""
    from poseopt.sweep.run import expected_cost

    for duration in (3.0, 5.0):
        (tmp_path / f"{duration}.toml").write_text(f'base = "paper"\n[timing]\nduration = {duration}\nramp = 0.5\n')
    costs = {(m, d): expected_cost(tmp_path / f"{d}.toml", m) for m in ("mppo", "ik") for d in (3.0, 5.0)}
    assert costs[("mppo", 5.0)] > costs[("mppo", 3.0)] > costs[("ik", 5.0)] > costs[("ik", 3.0)] > 0.0
    assert costs[("mppo", 5.0)] == pytest.approx(5.0) and costs[("ik", 5.0)] == pytest.approx(0.05)
    (tmp_path / "bad.toml").write_text("base = 1\n")
    assert expected_cost(tmp_path / "bad.toml", "mppo") == 0.0  # (it fails in its task, with its reason)


def test_a_failing_case_is_a_row_with_its_status_not_an_aborted_sweep(tmp_path):
    from conftest import write_short_scenario

    scenario = write_short_scenario(tmp_path)
    (tmp_path / "sweep.toml").write_text(  # rail at 3.9 m: the path's start is out of the arm's reach
        f'scenario = "{scenario.name}"\nmethods = ["ik"]\n[axes]\n"start.q.rail" = [0.0, 3.9]\n'
    )
    code, out, err = _main(["sweep", str(tmp_path / "sweep.toml"), "--out", str(tmp_path / "out"), "--workers", "1"])
    rows = _rows(tmp_path)
    assert code == 1 and "1 failed" in out and [r["status"] for r in rows] == ["ok", "failed"]
    assert "out of reach" in err and err.count("warning:") == 1


@pytest.mark.parametrize(
    "text,words",
    [
        (
            'methods = ["ik"]\n[axes]\n"timing.duratoin" = [3.0]\n',
            'axes."timing.duratoin": the value 3.0: timing.duratoin: unknown key',
        ),
        ('methods = ["ik"]\n[axes]\n"timing.duration" = []\n', "must be a non-empty list of values"),
        ('methods = ["ik"]\n[axes]\n"timing.duration" = ["long"]\n', "must be a number > 0 s, got the string 'long'"),
        ('methods = ["fast"]\n', "methods: must be a non-empty list of ik, energy-ik"),
        ('methods = ["ik"]\ncolour = 1\n', "colour: unknown key"),
    ],
    ids=["unknown field", "empty axis", "wrong type", "unknown method", "unknown key"],
)
def test_a_bad_sweep_file_is_one_line_and_exit_2(tmp_path, text, words):
    from conftest import write_short_scenario

    scenario = write_short_scenario(tmp_path)
    (tmp_path / "sweep.toml").write_text(f'scenario = "{scenario.name}"\n' + text)
    code, _, err = _main(["sweep", str(tmp_path / "sweep.toml"), "--out", str(tmp_path / "out")])
    assert code == 2 and err.count("\n") == 1 and words in err and str(tmp_path / "sweep.toml") in err
    assert not (tmp_path / "out" / "sweep.csv").exists()


def test_the_sweep_draws_its_front_and_writes_a_self_contained_report(swept):
    folder = swept[0]
    report = (folder / "out" / "report.html").read_text()
    assert (folder / "out" / "energy_cycle_time.png").stat().st_size > 10_000
    assert "data:image/png;base64," in report and "http" not in report.replace("http-equiv", "")
    assert report.count("<tr>") >= 4 + 2  # every case, and the front of each series
    for row in _rows(folder):  # each case's energy spent, as the front table and case table show it
        spent = float(row["energy_J"]) - float(row["energy_potential_change_J"])
        assert row["case"] in report and f"{spent:.1f}" in report
    rows = {(r["method"], r["timing.duration"]): r for r in _rows(folder)}
    c3, c4 = (rows["mppo", d] for d in ("3.0", "4.0"))
    spent3, spent4 = (float(c["energy_J"]) - float(c["energy_potential_change_J"]) for c in (c3, c4))
    if spent4 < spent3:  # (C's two points 1 s apart: a front of both, and what the second saves)
        assert f"front of C: MPPO (over duration): 3.00 s, {spent3:.1f} J (saves {spent3 - spent4:.1f} J" in swept[2]
    else:  # (the longer cycle dearer: the front is the faster point alone)
        assert f"front of C: MPPO (over duration): 3.00 s, {spent3:.1f} J\n" in swept[2]
    assert f"{spent4 - spent3:+.1f}" in report  # dE/dT in the report's table
    assert "knee" not in swept[2]  # (two points a series: no knee)


def _sweep_process(folder: Path, *extra: str) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "poseopt", "sweep", str(folder / "sweep.toml"), "--out", str(folder / "out")]
    return subprocess.Popen(  # (SIGINT as a terminal's: a shell's background job ignores it, and so would this)
        [*cmd, *extra],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )


def _wait_for(condition, timeout: float = 120.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        found = condition()
        if found:
            return found
        time.sleep(0.02)
    raise AssertionError("timed out")


def _short_sweep(folder: Path, durations: list[float]) -> None:
    from conftest import write_short_scenario

    scenario = write_short_scenario(folder)
    values = ", ".join(repr(d) for d in durations)
    (folder / "sweep.toml").write_text(
        f'scenario = "{scenario.name}"\nmethods = ["mppo"]\n[axes]\n"timing.duration" = [{values}]\n'
    )


def test_a_worker_killed_mid_case_loses_nothing_the_case_runs_again(swept, tmp_path):
    """SIGKILL of the worker running the first case: the sweep finishes every case, says that one
    ran again, and its energy is the one the undisturbed sweep computed."""
    _short_sweep(tmp_path, [3.0, 4.0])
    proc = _sweep_process(tmp_path, "--workers", "2")

    def started():
        files = sorted((tmp_path / "out" / "cases").glob("000-*/attempts.txt"))
        return files and files[0].read_text().strip() and files[0]

    attempts = _wait_for(started)
    os.kill(int(attempts.read_text().split()[-1]), signal.SIGKILL)
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    assert len(attempts.read_text().splitlines()) == 2 and "the case ran again elsewhere" in err
    assert "2 cases (2 computed, 0 reused, 0 failed)" in out
    undisturbed = {r["timing.duration"]: r["energy_J"] for r in _rows(swept[0]) if r["method"] == "mppo"}
    assert {r["timing.duration"]: r["energy_J"] for r in _rows(tmp_path)} == undisturbed


def test_ctrl_c_keeps_the_finished_cases_and_the_next_run_reuses_them(tmp_path):
    _short_sweep(tmp_path, [3.0, 3.25, 3.5, 3.75, 4.0, 4.25])
    proc = _sweep_process(tmp_path, "--workers", "1")
    _wait_for(lambda: list((tmp_path / "out" / "cases").glob("*/summary.json")))
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130 and "interrupted" in err, err
    kept = _rows(tmp_path)
    finished = sorted(p.parent.name for p in (tmp_path / "out" / "cases").glob("*/summary.json"))
    assert 1 <= len(kept) < 6 and sorted(r["case"] for r in kept) == finished
    code, out, _ = _main(["sweep", str(tmp_path / "sweep.toml"), "--out", str(tmp_path / "out"), "--workers", "2"])
    assert code == 0 and f"({6 - len(kept)} computed, {len(kept)} reused, 0 failed)" in out


def test_a_cluster_of_dask_scheduler_and_dask_worker_gives_the_local_energies(swept, tmp_path):
    """`dask scheduler` and `dask worker` on loopback, the sweep sent there with --scheduler: the same
    energies, to the last digit, as on the LocalCluster (determinism across execution engines)."""
    dask = str(Path(sys.executable).parent / "dask")
    info = tmp_path / "scheduler.json"
    common = ["--no-dashboard"]
    scheduler = subprocess.Popen(
        [dask, "scheduler", "--host", "127.0.0.1", "--port", "0", "--scheduler-file", str(info), *common],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    worker = None
    try:
        address = _wait_for(lambda: info.exists() and json.loads(info.read_text() or "{}").get("address"))
        worker = subprocess.Popen(
            [dask, "worker", address, "--nworkers", "2", "--nthreads", "1", *common],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        folder = tmp_path / "remote"
        folder.mkdir()
        (folder / "short.csv").write_text((swept[0] / "short.csv").read_text())
        (folder / "short.toml").write_text((swept[0] / "short.toml").read_text())
        (folder / "sweep.toml").write_text((swept[0] / "sweep.toml").read_text())
        code, out, err = _main(
            ["sweep", str(folder / "sweep.toml"), "--out", str(folder / "out"), "--scheduler", address]
        )
        assert code == 0 and "4 cases (4 computed, 0 reused, 0 failed)" in out, err
        pids = {p.read_text().split()[-1] for p in (folder / "out" / "cases").glob("*/attempts.txt")}
        assert str(os.getpid()) not in pids  # (run by the cluster's workers, not here)
        local = [(r["method"], r["timing.duration"], r["energy_J"]) for r in _rows(swept[0])]
        assert [(r["method"], r["timing.duration"], r["energy_J"]) for r in _rows(folder)] == local
    finally:
        for proc in (worker, scheduler):
            if proc is not None:
                proc.terminate()
                proc.wait(timeout=60)
