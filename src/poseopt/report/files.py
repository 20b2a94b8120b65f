"""Result files (spec, "Output files"): ``trajectory.csv`` and ``summary.json``, written atomically."""

from __future__ import annotations

import csv
import io
import json
import os
import secrets
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from poseopt import __version__
from poseopt.api import SUMMARY_KEYS, Result, robot_for
from poseopt.config.scenario import Scenario
from poseopt.config.writer import scenario_toml
from poseopt.evaluate import evaluate
from poseopt.ocp.collocation import Collocation
from poseopt.path.sources import PATH_SOURCES
from poseopt.trajectory import UNFINISHED, CollocationTrajectory, Trajectory


def trajectory_columns(joints: list[str], task: tuple[str, ...]) -> list[str]:
    """trajectory.csv's header for these joints and task coordinates (("x", "y"): the planar TCP;
    ("x", "y", "z", "axis_x", "axis_y", "axis_z"): a 3-D TCP and its tool axis, spec robots-3d)."""
    position = [a for a in task if not a.startswith("axis_")]
    axis = [a for a in task if a.startswith("axis_")]
    return (
        ["t", "s"]
        + [f"{p}_{j}" for p in ("q", "qd", "qdd", "tau") for j in joints]
        + [f"p_ref_{a}" for a in position]
        + [f"tcp_{a}" for a in position]
        + [f"axis_ref_{a[5:]}" for a in axis]
        + axis
        + ["P_w", "P_loss", "P_mech"]
    )


@contextmanager
def atomic_file(path: Path) -> Iterator[Path]:
    """A temporary file beside ``path`` to write, renamed to ``path`` when the block ends without
    an error (never a half-written file; removed otherwise).  It is created with mode 0666 less the
    user's umask, as any file the user writes (a result copied to a shared folder stays readable)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    while True:
        tmp = path.parent / f".{path.name}.{secrets.token_hex(6)}.tmp"
        try:
            os.close(os.open(tmp, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o666))
            break
        except FileExistsError:  # pragma: no cover - a name taken by a run beside this one
            continue
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through :func:`atomic_file`."""
    with atomic_file(path) as tmp, open(tmp, "w", newline="") as fh:
        fh.write(text)


def trajectory_table(result: Result) -> np.ndarray:
    tr, ev = result.trajectory, result.evaluation
    axes = [ev.axis_ref, ev.axis] if ev.axis is not None else []
    return np.column_stack(
        [tr.t, tr.s, tr.q, tr.qd, tr.qdd, tr.tau, ev.p_ref, ev.tcp, *axes, ev.P_w, ev.P_loss, ev.P_mech]
    )


OUTPUTS = ("trajectory.csv", "summary.json", "scenario.toml")  # the result files of every method


def write_result(result: Result, folder: str | Path) -> Path:
    """Write one method's result files into ``folder`` (docs/output.md), each atomically.

    Args:
        result: what :func:`poseopt.run` returned.
        folder: the output folder (created if missing).

    Returns:
        The folder, holding ``trajectory.csv``, ``summary.json``, ``scenario.toml`` (the merged
        scenario, every field) and a copy of the path's file that ``scenario.toml`` names.
    """
    folder = Path(folder)
    files = {}
    inputs = [v for k, v in result.scenario.path_spec.items() if k in PATH_SOURCES and PATH_SOURCES[k].file]
    cell = result.scenario.cell
    if cell is not None and not cell.name:  # an arm from the scenario's URDF file
        inputs.append(cell.cell.source)
    for value in inputs:
        name = Path(value).name
        files[value] = name if name not in OUTPUTS + ("robot.urdf",) else f"input_{name}"
        with atomic_file(folder / files[value]) as tmp:
            shutil.copyfile(value, tmp)
    if cell is not None:  # the composed robot as solved (spec robots-3d: "robot.urdf")
        write_atomic(folder / "robot.urdf", cell.urdf)
    write_atomic(folder / "scenario.toml", scenario_toml(result.scenario, files))
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(trajectory_columns(result.robot.names, result.robot.task_names))
    writer.writerows([[repr(float(v)) for v in row] for row in trajectory_table(result)])
    write_atomic(folder / "trajectory.csv", buffer.getvalue())
    write_atomic(folder / "summary.json", json.dumps(result.summary(), indent=2) + "\n")
    return folder


def read_result(folder: str | Path, scenario: Scenario, method: str, finished_only: bool = True) -> Result | None:
    """A finished result of ``method`` written before into ``folder``, or None.

    Only a result of the same scenario (its digest: the merged scenario data and the waypoints)
    and the same poseopt version counts, and only one that ran to the end (not "interrupted" or
    "failed"; with ``finished_only=False`` those too: what a run in another process wrote).
    The trajectory is rebuilt from ``trajectory.csv`` (written with every digit, so exactly) and
    evaluated again, so figures and tables come out as from a fresh run.
    """
    folder = Path(folder)
    try:
        summary = json.loads((folder / "summary.json").read_text())
        with open(folder / "trajectory.csv", newline="") as fh:
            rows = list(csv.reader(fh))
        robot = robot_for(scenario, method)
        if (
            summary.get("method") != method
            or summary.get("scenario_digest") != scenario.digest
            or summary.get("poseopt_version") != __version__
            or summary.get("status") is None
            or (finished_only and summary.get("status") in UNFINISHED)
            or rows[0] != trajectory_columns(robot.names, robot.task_names)
        ):
            return None
        data = np.array([[float(v) for v in row] for row in rows[1:]])
    except (OSError, ValueError, IndexError, KeyError):
        return None
    n = robot.n
    t, s = data[:, 0], data[:, 1]
    q, qd, qdd, tau = (data[:, 2 + i * n : 2 + (i + 1) * n] for i in range(4))
    info = {k: v for k, v in summary.items() if k not in SUMMARY_KEYS}
    optimised = summary.get("timing_law") == "optimised"  # sMPPO: s is a collocated state
    if "degree" in summary:  # a collocation result: t_0, then d rows an interval
        colloc, h = Collocation(int(summary["degree"])), float(summary["h_s"])
        d = colloc.degree
        k_count = (len(t) - 1) // d
        x = np.concatenate([q, qd] + ([s[:, None]] if optimised else []), axis=1)
        states = np.array([x[k * d : k * d + d + 1] for k in range(k_count)])
        weights = np.concatenate([[0.0], np.tile(h * colloc.B, k_count)])
        if optimised:  # sd from the s polynomials, as the method itself reports it
            sd = colloc.rates(states[:, :, -1], h)
        else:
            sd = scenario.timing.evaluate(t)[1]
        trajectory: Trajectory = CollocationTrajectory(
            method,
            robot.names,
            t,
            s,
            sd,
            q,
            qd,
            qdd,
            tau,
            weights=weights,
            info=info,
            states=states,
            h=h,
            colloc=colloc,
            path_parameter=None if optimised else scenario.timing.s,
        )
    else:
        sd = scenario.timing.evaluate(t)[1]
        trajectory = Trajectory(method, robot.names, t, s, sd, q, qd, qdd, tau, info=info)
    drives = scenario.drives_for(robot)
    return Result(method, scenario, robot, drives, trajectory, evaluate(trajectory, robot, drives, scenario.path))
