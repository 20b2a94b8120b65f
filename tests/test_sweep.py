"""Sweeps on Dask: every case a task on a LocalCluster of 2 processes, reuse, a failing case as a
row, bad sweep files as one line; the energies those tasks give are those of a run in this
process, to the last digit."""

from __future__ import annotations

import contextlib
import csv
import io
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
