"""Result files (spec, "Output files"): ``trajectory.csv`` and ``summary.json``, written atomically."""
from __future__ import annotations

import csv
import io
import json
import os
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from poseopt.api import Result


def trajectory_columns(joints: list[str]) -> list[str]:
    return (["t", "s"] + [f"{p}_{j}" for p in ("q", "qd", "qdd", "tau") for j in joints]
            + ["p_ref_x", "p_ref_y", "tcp_x", "tcp_y", "P_w", "P_loss", "P_mech"])


def write_atomic(path: Path, text: str) -> None:
    """Write a file via a temporary file and a rename: never a half-written file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", newline="") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def trajectory_table(result: Result) -> np.ndarray:
    tr, ev = result.trajectory, result.evaluation
    return np.column_stack([tr.t, tr.s, tr.q, tr.qd, tr.qdd, tr.tau, ev.p_ref, ev.tcp, ev.P_w, ev.P_loss, ev.P_mech])


def write_result(result: Result, folder: str | Path) -> Path:
    """Write ``trajectory.csv`` and ``summary.json`` of one method into ``folder``."""
    folder = Path(folder)
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(trajectory_columns(result.robot.names))
    writer.writerows([[repr(float(v)) for v in row] for row in trajectory_table(result)])
    write_atomic(folder / "trajectory.csv", buffer.getvalue())
    write_atomic(folder / "summary.json", json.dumps(result.summary(), indent=2) + "\n")
    return folder
