"""The command line end to end on a short scenario: the output file contract."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import SHORT_PATH

from poseopt.cli import main
from poseopt.ocp.collocation import Collocation
from poseopt.report.files import trajectory_columns

CHECK_OUTPUT = Path(__file__).resolve().parents[2] / "shared" / "tools" / "check-output"
KEYS = [
    "method",
    "scenario",
    "joints",
    "duration_s",
    "energy_J",
    "energy_loss_J",
    "energy_mech_J",
    "rmse_m",
    "rmse_dense_m",
    "max_error_dense_m",
    "energy_potential_change_J",
    "energy_no_regen_J",
    "solve_time_s",
]


def _check_folder(folder: Path, joints: list[str]) -> dict:
    summary = json.loads((folder / "summary.json").read_text())
    for key in KEYS:
        assert key in summary
    assert summary["joints"] == joints
    with open(folder / "trajectory.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == trajectory_columns(joints, ("x", "y"))
    data = np.array(rows[1:], float)
    assert np.all(np.isfinite(data)) and np.all(np.diff(data[:, 0]) > 0)
    # the CSV's own columns agree with the summary: P_w = P_loss + P_mech, E = trapezoid of P_w
    p_w, p_loss, p_mech = data[:, -3], data[:, -2], data[:, -1]
    assert np.allclose(p_w, p_loss + p_mech)
    if "degree" in summary:  # collocation rows: t_0, then every collocation point; Radau weights h b_j
        b = Collocation(summary["degree"]).B
        weights = np.concatenate([[0.0], np.tile(summary["h_s"] * b, (len(p_w) - 1) // len(b))])
        assert np.isclose(weights @ p_w, summary["energy_J"], rtol=1e-9)
    else:
        assert np.isclose(np.trapezoid(p_w, data[:, 0]), summary["energy_J"], rtol=1e-9)
    err = np.hypot(data[:, -7] - data[:, -5], data[:, -6] - data[:, -4])
    assert np.isclose(np.sqrt(np.mean(err**2)), summary["rmse_m"], rtol=1e-6, atol=1e-15)
    if CHECK_OUTPUT.exists():
        proc = subprocess.run([sys.executable, str(CHECK_OUTPUT), str(folder)], capture_output=True, text=True)
        assert proc.returncode == 0, proc.stdout
    return summary


def test_run_writes_the_contract(short_scenario, tmp_path, capsys):
    out = tmp_path / "out" / "ik"
    assert main(["run", str(short_scenario), "--method", "ik", "--out", str(out)]) == 0
    assert "energy" in capsys.readouterr().out
    summary = _check_folder(out, ["rail", "shoulder", "elbow"])
    _check_figures(out)
    assert summary["method"] == "ik" and summary["scenario"] == "short"
    assert summary["duration_s"] == 4.0 and summary["rmse_m"] < 1e-6


def test_the_folders_scenario_toml_reproduces_the_result(short_scenario, tmp_path):
    """scenario.toml: the merged scenario, every field (defaults included), beside a copy of the
    waypoint file it names; loaded back it is the same scenario (the same robot, drives, path,
    timing, start and every method's settings), and run from the folder it gives the same
    trajectory to the last digit."""
    import tomllib

    from poseopt import load_scenario

    first, again = tmp_path / "first", tmp_path / "again"
    assert main(["run", str(short_scenario), "--method", "energy-ik", "--out", str(first)]) == 0
    data = tomllib.loads((first / "scenario.toml").read_text())
    assert (
        data["path"] == {"waypoints": "short.csv", "blend_tolerance": 0.0, "corner_angle": 20.0}
        and (first / "short.csv").read_text() == SHORT_PATH
    )
    assert data["methods"]["mppo"]["objective"] == "spent" and "end_phase_margin" in data["methods"]["mppo"]
    assert data["timing"] == {"law": "ramped", "duration": 4.0, "ramp": 0.5}
    original, reloaded = load_scenario(short_scenario), load_scenario(first / "scenario.toml")
    for part in ("name", "chain", "drives", "timing", "start", "ik", "energy_ik", "mppo", "smppo"):
        assert getattr(reloaded, part) == getattr(original, part), part
    assert np.array_equal(reloaded.path.waypoints, original.path.waypoints)
    assert main(["run", str(first / "scenario.toml"), "--method", "energy-ik", "--out", str(again)]) == 0
    assert (again / "trajectory.csv").read_bytes() == (first / "trajectory.csv").read_bytes()


@pytest.mark.parametrize("umask", [0o022, 0o027])
def test_result_files_are_written_with_the_users_umask(short_scenario, tmp_path, umask):
    """Every file a run writes (results, figures, the report) has mode 0666 less the umask, as the
    user's other files do: a report copied to a shared folder stays readable."""
    import os

    from poseopt import api, load_scenario
    from poseopt.report.html import write_html_report

    previous = os.umask(umask)
    try:
        out = tmp_path / "ik"
        assert main(["run", str(short_scenario), "--method", "ik", "--out", str(out)]) == 0
        result = api.run(load_scenario(short_scenario), "ik")
        write_html_report([result], {"ik": result.summary()}, out)
    finally:
        os.umask(previous)
    files = [f for f in out.iterdir() if f.is_file()]
    assert {"trajectory.csv", "summary.json", "scenario.toml", "report.html", "fig3_poses.png"} <= {
        f.name for f in files
    }
    assert {f.name: f.stat().st_mode & 0o777 for f in files} == {f.name: 0o666 & ~umask for f in files}


def test_without_a_c_compiler_mppo_runs_interpreted_and_says_so(short_scenario, tmp_path, monkeypatch, capsys):
    """derivatives = "compiled" on a machine without a C compiler: the run is done (interpreted),
    its summary says so and why, and the CLI warns in one line; with one, the same run's energy
    is the same to the last digit (the same values, docs/performance.md)."""
    out = tmp_path / "compiled"  # (the user's compiler cache: compiled now or before)
    assert main(["run", str(short_scenario), "--method", "mppo", "--out", str(out)]) == 0
    compiled = json.loads((out / "summary.json").read_text())
    assert compiled["derivatives"] == "compiled"
    monkeypatch.setenv("PATH", str(tmp_path / "no-compilers-here"))
    monkeypatch.delenv("CC", raising=False)
    monkeypatch.setenv("POSEOPT_CACHE", str(tmp_path / "empty-cache"))
    capsys.readouterr()
    out = tmp_path / "interpreted"
    assert main(["run", str(short_scenario), "--method", "mppo", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["derivatives"] == "interpreted (no C compiler found (cc, gcc or $CC))"
    assert summary["status"] == "ok" and summary["energy_J"] == compiled["energy_J"]
    err = [line for line in capsys.readouterr().err.splitlines() if "derivatives" in line]
    assert err == [
        "warning: mppo: derivatives interpreted (no C compiler found (cc, gcc or $CC)): "
        "the same results, each step slower"
    ]


def test_without_the_nested_dissection_order_c_runs_in_amd_order_and_warns(
    short_scenario, tmp_path, monkeypatch, capsys
):
    """``kkt_order`` in the summary: C's KKT systems in nested-dissection order; where QDLDL's C
    functions (or METIS) are not to be had, in the binding's AMD order -- the run still done,
    its energy within 1 %, and a warning on stderr."""
    from poseopt.solvers import ldl

    out = tmp_path / "nd"
    assert main(["run", str(short_scenario), "--method", "mppo", "--out", str(out)]) == 0
    ordered = json.loads((out / "summary.json").read_text())
    assert ordered["kkt_order"] == "nested dissection"

    def missing():
        raise ImportError("the installed qdldl does not export QDLDL's C functions")

    monkeypatch.setattr(ldl, "_qdldl_c", missing)
    capsys.readouterr()
    out = tmp_path / "amd"
    assert main(["run", str(short_scenario), "--method", "mppo", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["kkt_order"] == "amd (the installed qdldl does not export QDLDL's C functions)"
    assert summary["status"] == "ok" and abs(summary["energy_J"] / ordered["energy_J"] - 1.0) < 0.01
    err = [line for line in capsys.readouterr().err.splitlines() if "KKT" in line]
    assert err == [
        "warning: mppo: KKT factorisation in amd (the installed qdldl does not export QDLDL's C functions) "
        "order: each step slower"
    ]


def _check_figures(folder: Path, names: tuple[str, ...] = ("fig3_poses", "fig4_states")) -> None:
    for name in names:
        assert (folder / f"{name}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert "<svg" in (folder / f"{name}.svg").read_text()[:2000]


def test_compare_writes_one_folder_per_method_and_a_table(compared):
    out, printed = compared.out, compared.printed
    assert "100.0 %" in printed and "spent J" in printed and "E J" in printed
    for method in ("ik", "energy-ik", "mppo-3joint"):
        _check_folder(out / method, ["rail", "shoulder", "elbow"])
    summary = _check_folder(out / "mppo", ["rail", "shoulder", "elbow", "hex_x", "hex_y"])
    assert summary["steps"] > 0 and set(summary["step_ms"]) == set(summary["step_cpu_ms"]) == {"median", "p95", "max"}
    assert "cpu ms" in printed and "steps by" in printed
    # what solved the steps, a column of its own: C's real-time iterations with the stationarity
    # check, D's without (their defaults), and nothing for the IK methods
    rows = {
        line.split()[0]: line.split()[-1]
        for line in printed.splitlines()
        if line.split()[:1] in (["ik"], ["mppo"], ["smppo"])
    }
    assert rows == {"ik": "-", "mppo": "rti+dual", "smppo": "rti"}
    # every applied step was solved once, or was one of the end phase's plan followed unsolved
    assert summary["end_phase"] == "follow" and summary["end_phase_followed_steps"] > 0
    assert sum(summary["solver_status"].values()) + summary["end_phase_followed_steps"] == summary["steps"]
    scaled = _check_folder(out / "smppo", ["rail", "shoulder", "elbow", "hex_x", "hex_y"])
    assert scaled["timing_law"] == "optimised" and scaled["duration_s"] < summary["duration_s"]
    _check_figures(out / "energy-ik")
    _check_figures(out / "mppo", ("fig6_paths", "fig7_errors", "fig8_states_energy"))
    _check_figures(
        out,
        (
            "path_feed",
            "fig3_poses",
            "fig4_states",
            "fig6_paths",
            "fig7_errors",
            "fig8_states_energy",
            "fig9_paths_smppo",
            "fig10_timing_law",
            "fig11_energy",
            "fig12_energy_mech",
        ),
    )
    report = (out / "report.html").read_text()
    assert report.count("data:image/png;base64,") == 10 and 'src="http' not in report  # self-contained
    for method in ("ik", "energy-ik", "mppo", "mppo-3joint", "smppo"):
        assert f"<td>{method}</td>" in report
    assert "casadi" in report and "poseopt" in report
    assert "4.78 %" not in report and "4.78 %" not in printed  # the paper's figures are for its reference path only
    assert (out / "comparison.txt").read_text().strip() in printed
    assert not list(out.rglob(".*.tmp"))  # no temporary file left behind


def test_same_scenario_gives_identical_files(short_scenario, tmp_path):
    for name in ("a", "b"):
        assert main(["run", str(short_scenario), "--method", "ik", "--out", str(tmp_path / name)]) == 0
    assert (tmp_path / "a" / "trajectory.csv").read_bytes() == (tmp_path / "b" / "trajectory.csv").read_bytes()


def test_validate_reference(capsys):
    assert main(["validate", "paper"]) == 0
    assert "3-joint and 5-joint" in capsys.readouterr().out


def test_a_reader_that_stops_reading_ends_the_command_quietly():
    """``poseopt validate paper | head -1``: stdout's reader gone before the first line, the
    command stops with SIGPIPE's exit code (141, as ``yes | head`` does) and no traceback."""
    read_end, write_end = os.pipe()
    os.close(read_end)  # (every write to write_end now fails with EPIPE)
    try:
        done = subprocess.run(
            [sys.executable, "-m", "poseopt", "validate", "paper"], stdout=write_end, stderr=subprocess.PIPE, text=True
        )
    finally:
        os.close(write_end)
    assert done.returncode == 128 + signal.SIGPIPE and done.stderr == ""


def test_python_dash_m_is_the_command():
    """``python -m poseopt`` runs the same entry point: it knows its version, exit code 0, and a bad
    scenario name fails with exit code 2 and a one-line error."""
    import poseopt

    ok = subprocess.run([sys.executable, "-m", "poseopt", "--version"], capture_output=True, text=True)
    assert ok.returncode == 0 and ok.stdout.strip() == f"poseopt {poseopt.__version__}"
    bad = subprocess.run(
        [sys.executable, "-m", "poseopt", "validate", "no-such-scenario"], capture_output=True, text=True
    )
    assert (
        bad.returncode == 2 and bad.stderr.startswith("poseopt: error:") and len(bad.stderr.strip().splitlines()) == 1
    )


def test_paper_formulation_warns_that_it_never_comes_to_rest(short_scenario, tmp_path, capsys):
    """The flaw of eq. 5.8-5.14 is reported, not hidden: a warning line and the summary say so."""
    f = tmp_path / "paper_form.toml"
    f.write_text(f'base = "{short_scenario.name}"\n[methods.mppo]\nformulation = "paper"\nsettle_limit = 0.5\n')
    assert main(["run", str(f), "--method", "mppo", "--out", str(tmp_path / "c")]) == 0
    err = capsys.readouterr().err
    assert "not at rest 0.5 s after the path's end" in err and "TCP speed left" in err
    summary = json.loads((tmp_path / "c" / "summary.json").read_text())
    assert summary["at_rest"] is False and summary["tcp_speed_end_m_s"] > 1e-3
    assert summary["formulation"] == "paper"


@pytest.mark.parametrize("name", ["short_l", "rectangle_cyclic"])
def test_shipped_example_scenarios_validate(name, capsys):
    example = Path(__file__).resolve().parents[1] / "examples" / f"{name}.toml"
    assert main(["validate", str(example)]) == 0
    assert "every path point within reach" in capsys.readouterr().out


@pytest.mark.parametrize("jobs", ["0", "-1", "two", "1.5"])
def test_compare_refuses_a_bad_jobs_count(jobs, tmp_path, capsys):
    with pytest.raises(SystemExit) as stop:
        main(["compare", "paper", "--out", str(tmp_path / "out"), "--jobs", jobs])
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert f"argument --jobs: must be a whole number >= 1, got '{jobs}'" in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()  # nothing started


@pytest.mark.parametrize("methods", ["", "ik,nope", "A"])
def test_compare_refuses_unknown_methods(methods, tmp_path, capsys):
    with pytest.raises(SystemExit) as stop:
        main(["compare", "paper", "--out", str(tmp_path / "out"), "--methods", methods])
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert "argument --methods: must be methods from ik, energy-ik" in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()


def test_compare_runs_the_methods_asked_for(short_scenario, tmp_path, capsys):
    code = main(["compare", str(short_scenario), "--out", str(tmp_path / "out"), "--methods", "energy-ik,ik"])
    out = capsys.readouterr().out
    assert code == 0
    assert sorted(p.name for p in (tmp_path / "out").iterdir() if p.is_dir()) == ["energy-ik", "ik"]
    table = [line.split()[0] for line in (tmp_path / "out" / "comparison.txt").read_text().splitlines()[2:]]
    assert table == ["ik", "energy-ik"] and "mppo" not in out  # in the table's order


@pytest.mark.parametrize(
    ("cores", "todo", "jobs"),
    [
        (2, ["mppo", "smppo", "mppo-3joint", "energy-ik", "ik"], 3),  # three long runs side by side on 2 cores
        (2, ["mppo", "ik"], 2),
        (2, ["ik", "energy-ik"], 2),
        (1, ["mppo", "smppo", "mppo-3joint"], 1),
        (4, ["mppo", "smppo", "mppo-3joint"], 4),
    ],
)
def test_compare_computes_the_receding_horizon_runs_side_by_side_by_default(monkeypatch, cores, todo, jobs):
    """Default ``--jobs``: one per core, and on 2+ cores at least one per receding-horizon run (three
    about equally long runs on two cores end after ~1.5 runs' time together, not 2); one core: in turn."""
    from poseopt.cli import compare

    monkeypatch.setattr(compare, "_cores", lambda: cores)
    assert compare.default_jobs(todo) == jobs


def test_the_papers_figures_stand_beside_its_reference_path_only(paper, short_scenario):
    """The comparison's "paper" columns: the paper's shares and durations on the reference path,
    "-" on any other path (a part, a contour: the paper measured nothing there)."""
    from poseopt import load_scenario
    from poseopt.report.tables import COLUMNS, comparison_rows, paper_applies

    summary = {
        "energy_J": 1000.0,
        "energy_potential_change_J": 100.0,
        "energy_loss_J": 900.0,
        "energy_mech_J": 100.0,
        "energy_no_regen_J": 1200.0,
        "duration_s": 22.0,
        "rmse_m": 1e-9,
        "max_error_dense_m": 1e-6,
        "solve_time_s": 1.0,
    }
    summaries = {"ik": summary, "smppo": summary}
    share, duration = COLUMNS.index("paper"), COLUMNS.index("paper s")
    assert paper_applies(paper) and not paper_applies(load_scenario(short_scenario))
    on_reference = comparison_rows(summaries, paper=True)[1]
    elsewhere = comparison_rows(summaries, paper=False)[1]
    assert on_reference[share] == "4.78 %" and on_reference[duration] == "25.1"
    assert elsewhere[share] == elsewhere[duration] == "-"
